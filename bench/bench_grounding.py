"""Grounding time against pyperplan's grounder, same files, same process.

    python bench/bench_grounding.py                     # tests/fixtures/corpus/ipc
    python bench/bench_grounding.py --corpus ../shared/corpus/ipc --repeat 7
    python bench/bench_grounding.py --scaling 40 80     # also generated gridworlds

What each side's seconds include (parsing is excluded on both sides: each file is parsed once,
before the clock starts):

- ours: ``strips_apprentice.grounding.ground(domain, problem)``: typed bindings pruned by the
  static atoms, the fluent atoms, preconditions compiled to bit masks, effects expanded into
  outcome distributions and their independent parts, the goal compiled;
- pyperplan: ``pyperplan.grounding.ground(problem)`` with its defaults: static atoms, typed
  bindings pruned by the static atoms, operators as sets of fact strings, its relevance analysis
  (which drops operators that cannot matter for the goal; ours keeps them, so its action counts
  can be smaller) and the removal of static facts.

Times are the best of ``--repeat`` runs (default: as many as fit in about 0.3 s per side, at
least 5) in milliseconds, the two sides' runs interleaved (ours, then pyperplan's, then ours
again, ...): this machine's speed drifts by a third from one minute to the next, and alternating
makes both sides see the same drift. The ratio is ours / pyperplan's.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench_language import (  # noqa: E402  (this folder: the same timers and sides)
    best,
    interleaved,
    ours,
    pyperplan,
)

from strips_apprentice.grounding import ground  # noqa: E402
from strips_apprentice.language import load  # noqa: E402

CORPUS = ROOT / "tests" / "fixtures" / "corpus" / "ipc"


def tasks(corpus: Path) -> list[tuple[str, Path, Path]]:
    out = []
    for folder in sorted(p for p in corpus.iterdir() if (p / "domain.pddl").is_file()):
        for problem in sorted(folder.glob("task*.pddl")):
            out.append((f"{folder.name}/{problem.stem}", folder / "domain.pddl", problem))
    return out


def grounding_table(corpus: Path, repeat: int | None) -> list[float]:
    rounds = "as many as fit in 0.3 s, at least 5" if repeat is None else repeat
    print(f"grounding {corpus} (milliseconds, best of {rounds}, interleaved; parsing excluded "
          "on both sides)")
    print(f"{'task':<22} {'actions':>8} {'pyperplan':>10} | {'ms':>8} {'pyperplan':>10} | "
          f"{'ratio':>6}")
    ratios = []
    for name, domain, problem in tasks(corpus):
        _, grounding = ours(domain, problem, 1)  # parse times: bench_language.py
        theirs = pyperplan(domain, problem, 1)
        if isinstance(theirs, str):
            ((seconds, n),) = interleaved(repeat, grounding)
            print(f"{name:<22} {n:>8} {theirs:>10} | {seconds * 1e3:>8.3f}")
            continue
        (seconds, n), (their_seconds, their_n) = interleaved(repeat, grounding, theirs[1])
        ratio = seconds / max(their_seconds, 1e-9)
        ratios.append(ratio)
        print(f"{name:<22} {n:>8} {their_n:>10} | {seconds * 1e3:>8.3f} "
              f"{their_seconds * 1e3:>10.3f} | {ratio:>6.2f}")
    if ratios:
        print(f"{'largest ratio':<22} {'':>8} {'':>10} | {'':>8} {'':>10} | {max(ratios):>6.2f}")
    print()
    return ratios


def scaling_table(sizes: list[int]) -> None:
    """The generated gridworlds (4 ground actions per cell): parsing, grounding, and the
    reachable states (one run each)."""
    import tempfile

    import numpy as np

    from strips_apprentice.generators import GENERATORS
    from strips_apprentice.grounding import reachable_mdp
    print("generated gridworld (seconds, one run each)")
    print(f"{'size':>5} {'actions':>9} {'parse':>8} {'ground':>8} {'states':>8} {'reach':>8}")
    for size in sizes:
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "grid.pddl"
            path.write_text(GENERATORS["gridworld"](size, np.random.default_rng(0)))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                parse, loaded = best(1, lambda p=path: load("gridworld", p))
        problem = loaded.problem
        assert problem is not None
        seconds, task = best(1, lambda d=loaded.domain, p=problem: ground(d, p))
        reach, g = best(1, lambda t=task: reachable_mdp(t))
        print(f"{size:>5} {len(task.actions):>9} {parse:>8.2f} {seconds:>8.2f} "
              f"{g.mdp.n_states:>8} {reach:>8.2f}")
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--corpus", type=Path, action="append",
                        help=f"a folder of DOMAIN/domain.pddl and DOMAIN/task*.pddl (default "
                             f"{CORPUS.relative_to(ROOT)}); may be repeated")
    parser.add_argument("--repeat", type=int, default=None,
                        help="timed runs per side (default: as many as fit in about 0.3 s, at "
                             "least 5)")
    parser.add_argument("--scaling", type=int, nargs="*", metavar="SIZE",
                        help="also the generated gridworlds of these sizes (default 10 20 40 80)")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores\n")
    for corpus in args.corpus or [CORPUS]:
        grounding_table(corpus, args.repeat)
    if args.scaling is not None:
        scaling_table(args.scaling or [10, 20, 40, 80])


if __name__ == "__main__":
    main()
