"""The size limit on a source file: checked before any work on its text, since parsing holds 15
to 50 bytes of memory per byte of input.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

from strips_apprentice.errors import InputFileError

MB = 1_000_000

DEFAULT_MAX_FILE_SIZE = 100 * MB
"""The largest source parsed unless raised (``--max-file-size``, :func:`max_file_size`), in
characters (bytes, for ASCII): parsing holds 15 to 50 bytes of memory per byte of input and takes
3 to 8 CPU seconds per MB (``bench/bench_parse.py``), so 100 MB is up to 5 GB and 15 minutes."""

_MAX_FILE_SIZE: ContextVar[int | None] = ContextVar("strips_apprentice_max_file_size",
                                                    default=DEFAULT_MAX_FILE_SIZE)


@contextmanager
def max_file_size(limit: int | None) -> Iterator[None]:
    """Parse sources up to ``limit`` characters inside the block (``None``: no limit)."""
    if limit is not None and limit < 1:
        raise ValueError(f"a file size limit is a positive number of bytes, not {limit}")
    token = _MAX_FILE_SIZE.set(limit)
    try:
        yield
    finally:
        _MAX_FILE_SIZE.reset(token)


def check_size(path: str, text: str) -> None:
    """Refuse ``text`` above the size limit (:func:`max_file_size`), before any work on it."""
    limit = _MAX_FILE_SIZE.get()
    if limit is not None and len(text) > limit:
        raise InputFileError(
            f"{path}: {len(text) / MB:.1f} MB, above the limit of {limit / MB:g} MB for a file "
            f"(parsing holds up to 50 bytes of memory per byte); raise it with "
            f"--max-file-size, e.g. --max-file-size {max(2 * limit, len(text) + MB) // MB}MB, "
            "or 0 for no limit")
