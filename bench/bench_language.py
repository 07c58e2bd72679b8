"""Start-up, parsing and grounding on files from the wild, side by side with pyperplan.

    python bench/bench_language.py            # all tables (pyperplan: pip install pyperplan)
    python bench/bench_language.py --repeat 5

Tables (seconds, the best of --repeat runs; each run of the start table is a new process):

1. start: ``--help`` and ``check blocksworld p4`` against pyperplan's ``--help``;
2. grounding: the IPC tasks of tests/fixtures/corpus and the pddl package's sokoban, parse and
   ground for both (pyperplan: ``Parser`` + ``grounding.ground``), with the ground action counts
   (pyperplan's count also drops the operators irrelevant to the goal, ours does not); the two
   groundings are timed in turn (:func:`interleaved`), as in bench_grounding.py;
3. end to end: ``solve_problem`` on the probabilistic files whose outcome merge was quadratic.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from strips_apprentice.grounding import ground  # noqa: E402
from strips_apprentice.language import load  # noqa: E402
from strips_apprentice.solving import solve_problem  # noqa: E402

CORPUS = ROOT / "tests" / "fixtures" / "corpus"
GROUNDING_TASKS = [
    *[(CORPUS / "ipc" / d / "domain.pddl", CORPUS / "ipc" / d / f"task0{i}.pddl")
      for d in ("blocks", "depot", "gripper", "logistics", "miconic", "rovers", "satellite",
                "zenotravel") for i in (1, 2, 3)],
    (CORPUS / "pddl-package" / "sokoban-sequential-optimal" / "domain.pddl",
     CORPUS / "pddl-package" / "sokoban-sequential-optimal" / "p01.pddl"),
]
END_TO_END = [CORPUS / "written" / "sysadmin-p01.pddl",
              ROOT / "tests" / "fixtures" / "ippc" / "ippc2008" / "blocksworld" / "p03.pddl"]


def best(repeat: int, run: Callable[[], Any]) -> tuple[float, Any]:
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = run()
        times.append(time.perf_counter() - start)
    return min(times), result


_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
"""The commands' environment: compiled modules cached as an installed package has them (with
PYTHONDONTWRITEBYTECODE set, as on some machines, every start would compile every module)."""


def process(args: list[str]) -> Callable[[], float]:
    """A run of the command; returns the CPU seconds (user + system) it took, which a busy
    machine inflates less than the wall clock."""
    def run() -> float:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([sys.executable, *args], cwd=ROOT, check=True, capture_output=True,
                       env=_ENV)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return run


def start_table(repeat: int) -> None:
    print("start (a new process each run, after one untimed run that caches the compiled "
          "modules; wall clock and CPU seconds, best of the runs)")
    print(f"{'command':<52} {'wall':>7} {'cpu':>7}")
    rows = [("python -m strips_apprentice --help", ["-m", "strips_apprentice", "--help"]),
            ("python -m strips_apprentice check blocksworld p4",
             ["-m", "strips_apprentice", "check", "blocksworld", "p4"]),
            ("python -m pyperplan --help", ["-m", "pyperplan", "--help"])]
    rows.append(("python -c pass (the interpreter alone)", ["-c", "pass"]))
    for name, args in rows:
        try:
            process(args)()  # a first run, not timed: it writes the compiled modules
            runs = [best(1, process(args)) for _ in range(repeat)]
            print(f"{name:<52} {min(r[0] for r in runs):>7.3f} {min(r[1] for r in runs):>7.3f}")
        except subprocess.CalledProcessError:
            print(f"{name:<52} {'failed':>7}")
    print()


def ours(domain: Path, problem: Path, repeat: int) -> tuple[float, Callable[[], int]]:
    """The best parse time, and the grounding of what was parsed (returning its action count)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parse, loaded = best(repeat, lambda: load(domain, problem))
    assert loaded.problem is not None
    return parse, lambda: len(ground(loaded.domain, loaded.problem).actions)


def pyperplan(domain: Path, problem: Path, repeat: int
              ) -> tuple[float, Callable[[], int]] | str:
    """pyperplan's best parse time and its grounding, or why it cannot."""
    try:
        import logging

        from pyperplan.grounding import ground as pp_ground
        from pyperplan.pddl.parser import Parser
        logging.disable(logging.CRITICAL)
    except ImportError:
        return "not installed"

    def parse() -> Any:
        parser = Parser(str(domain), str(problem))
        return parser.parse_problem(parser.parse_domain())

    try:
        seconds, parsed = best(repeat, parse)
        pp_ground(parsed)
    except BaseException as error:  # noqa: BLE001 - pyperplan exits or raises on what it lacks
        return f"refused ({type(error).__name__})"
    return seconds, lambda: len(pp_ground(parsed).operators)


def interleaved(repeat: int | None, *runs: Callable[[], int]) -> list[tuple[float, int]]:
    """Each run's best time and result, the runs timed in turn ``repeat`` times (None: as many
    times as fit in about 0.3 s for each, at least 5): this machine's speed drifts by a third
    from one minute to the next, and alternating makes every run see the same drift."""
    times: list[list[float]] = [[] for _ in runs]
    results = [0] * len(runs)
    rounds = 0
    while rounds < (repeat or 5) or (repeat is None and sum(times[0]) < 0.3 and rounds < 1000):
        for i, run in enumerate(runs):
            start = time.perf_counter()
            results[i] = run()
            times[i].append(time.perf_counter() - start)
        rounds += 1
    return [(min(t), n) for t, n in zip(times, results, strict=True)]


def strip_costs(folder: Path) -> tuple[Path, Path]:
    """Sokoban without its action costs, which pyperplan does not read (and the code before this
    benchmark could not either): a copy in a temporary folder."""
    import re
    import tempfile
    source = CORPUS / "pddl-package" / "sokoban-sequential-optimal"
    domain = re.sub(r"\(increase \(total-cost\) 1\)|:action-costs|\(:functions[^\n]*\)", "",
                    (source / "domain.pddl").read_text())
    problem = re.sub(r"\(:metric[^\n]*\)|\(= \(total-cost\) 0\)", "",
                     (source / "p01.pddl").read_text())
    out = Path(tempfile.mkdtemp(prefix="sokoban-"))
    (out / "domain.pddl").write_text(domain)
    (out / "p01.pddl").write_text(problem)
    return out / "domain.pddl", out / "p01.pddl"


def grounding_table(repeat: int) -> None:
    print("grounding (seconds; ground actions; the grounding of both sides timed in turn, best "
          "of as many runs as fit in 0.3 s)")
    print(f"{'task':<36} {'parse':>7} {'ground':>7} {'actions':>8} | {'pyperplan':>9} "
          f"{'ground':>7} {'actions':>8} | {'ground ratio':>12}")
    stripped = strip_costs(CORPUS)
    for domain, problem in [*GROUNDING_TASKS, stripped]:
        name = f"{domain.parent.name}/{problem.stem}"
        if (domain, problem) == stripped:
            name = "sokoban/p01 (costs stripped)"
        parse, grounding = ours(domain, problem, repeat)
        theirs = pyperplan(domain, problem, repeat)
        if isinstance(theirs, str):
            ((seconds, n),) = interleaved(None, grounding)
            print(f"{name:<36} {parse:>7.3f} {seconds:>7.3f} {n:>8} | {theirs:>26} |")
            continue
        (seconds, n), (their_seconds, their_n) = interleaved(None, grounding, theirs[1])
        print(f"{name:<36} {parse:>7.3f} {seconds:>7.3f} {n:>8} | {theirs[0]:>9.3f} "
              f"{their_seconds:>7.3f} {their_n:>8} | {seconds / max(their_seconds, 1e-9):>12.2f}")
    print()


def end_to_end_table(repeat: int) -> None:
    print("end to end (solve_problem: load, ground, reachable MDP, solve)")
    print(f"{'file':<44} {'seconds':>8} {'reach':>7} {'states':>7} {'V*(s0)':>10}")
    for path in END_TO_END:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            seconds, report = best(repeat, lambda p=path: solve_problem(p))
        name = f"{path.parent.name}/{path.name}"
        print(f"{name:<44} {seconds:>8.3f} {report.seconds['reachability']:>7.3f} "
              f"{report.ground_mdp.mdp.n_states:>7} {report.value:>10.4g}")
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores\n")
    start_table(args.repeat)
    grounding_table(args.repeat)
    end_to_end_table(args.repeat)


if __name__ == "__main__":
    main()
