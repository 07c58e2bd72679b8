"""``python -m strips_apprentice`` and the installed ``strips-apprentice`` script: the process
itself, which :func:`main` prepares before it imports the command line (and with it numpy)."""

import os
import sys

BLAS_THREADS = "1"
"""OpenBLAS's thread count in the program's processes where the environment names none
(``OPENBLAS_NUM_THREADS``). numpy's OpenBLAS starts a thread per core when numpy is imported,
which spins a while waiting for work: on this 2-core machine 0.08-0.09 s of CPU in every
process (``import numpy`` 0.21 s of user+sys CPU, 0.12 s with one thread; issue 19's start-up,
``bench/NOTES-issue19.md`` section 11), for work the toolkit does not give to BLAS: its
planners sum by ``np.bincount`` and ``scipy.sparse``, and its dense algebra (the linear reward
learner's) is of a few features. Worker processes inherit it (no more threads than cores)."""


def main() -> int:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", BLAS_THREADS)
    from strips_apprentice.cli import main as run  # after: numpy reads it when imported

    return run()


if __name__ == "__main__":
    sys.exit(main())
