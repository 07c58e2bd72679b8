"""Benchmark: our ILAO* and LRTDP beside mdp-lib's LAO* and LRTDP on the IPPC files, as SSPs.

Run from the repository root, with a driver binary built over mdp-lib's libraries (see
``bench/README.md``, section ``bench_mdplib.py``, for how to build one; nothing of mdp-lib is in
this repository)::

    PYTHONPATH=. python bench/bench_mdplib.py --mdplib /path/to/mdplib_driver
    PYTHONPATH=. python bench/bench_mdplib.py --mdplib DRIVER --repeat 3 --cases ippc06-bw-p01

Every run is a whole process: ``python -m strips_apprentice solve ... --format json`` for ours,
the driver for mdp-lib, each timed by the user CPU seconds the child used (``RUSAGE_CHILDREN``),
which a loaded machine disturbs less than wall time. The four planners take turns within every
repetition and the median is printed. The problem is an SSP with a cost of 1 per step and a
dead-end penalty of 500 on both sides: mdp-lib (mini-gpt's parser) charges 1 per action and
ignores rewards, so it reads the original files; ours reads copies with the step cost written in
(``bench_planner.case_files``), without their goal rewards. Without
``--mdplib`` only our side runs. A benchmark, not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import resource
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_planner import DEFAULT_CORPUS, case_files, table  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EX_BLOCKS = "ippc08-exbw-p01"
CASES = ("ippc06-bw-p01", "ippc06-bw-p02", "ippc06-bw-p03", "ippc08-tire-p03",
         "ippc08-tire-p04", EX_BLOCKS)
"""The issue 19 table's files: bench_planner's cases plus the exploding blocksworld p01."""

ORIGINALS = {
    "ippc06-bw-p01": ("ippc2006/blocksworld/domain.pddl", "ippc2006/blocksworld/p01.pddl"),
    "ippc06-bw-p02": ("ippc2006/blocksworld/domain.pddl", "ippc2006/blocksworld/p02.pddl"),
    "ippc06-bw-p03": ("ippc2006/blocksworld/domain.pddl", "ippc2006/blocksworld/p03.pddl"),
    "ippc08-tire-p03": ("ippc2008/triangle-tireworld/p03.pddl",),
    "ippc08-tire-p04": ("ippc2008/triangle-tireworld/p04.pddl",),
    EX_BLOCKS: ("ippc2008/ex-blocksworld-fixed/p01.pddl",),
}
"""The files mdp-lib reads, unchanged, relative to the corpus."""

PLANNERS = (("ours", "lao"), ("mdplib", "lao"), ("ours", "lrtdp"), ("mdplib", "lrtdp"))


def our_files(case: str, folder: Path, corpus: Path) -> list[str]:
    """The files our solver reads (copies with the step cost written in)."""
    if case == EX_BLOCKS:
        text = (corpus / ORIGINALS[case][0]).read_text()
        at = text.lower().index("(:action")
        out = folder / "ex-blocksworld-p01.pddl"
        out.write_text(text[:at] + "(:step-reward -1)\n  " + text[at:])
        files = [str(out)]
    else:
        domain, problem = case_files(case, folder, corpus)
        files = [domain] + ([problem] if problem is not None else [])
    for name in files:  # mdp-lib ignores the goal reward: the same SSP without it
        path = Path(name)
        path.write_text(re.sub(r"\(:goal-reward\s+[^)]*\)", "", path.read_text()))
    return files


def problem_name(path: Path) -> str:
    match = re.search(r"\(\s*problem\s+([^\s)]+)", path.read_text(), re.IGNORECASE)
    if match is None:
        raise ValueError(f"{path}: no (problem NAME)")
    return match.group(1)


def child_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime


def run_once(command: list[str], timeout: float) -> tuple[float, str | None, str]:
    """(user CPU seconds of the child, its stdout or None on failure, the reason). The child
    gets ``timeout`` seconds of CPU (``RLIMIT_CPU``): on a loaded machine a wall-clock limit
    would stop a run after a fraction of that."""

    def limit_cpu() -> None:
        resource.setrlimit(resource.RLIMIT_CPU, (math.ceil(timeout), math.ceil(timeout) + 5))

    before = child_cpu()
    done = subprocess.run(command, capture_output=True, text=True, check=False, cwd=ROOT,
                          preexec_fn=limit_cpu)
    cpu = child_cpu() - before
    if done.returncode < 0 and cpu >= timeout - 1:
        return cpu, None, f"over {timeout:g} s CPU"
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["?"])[-1]
        return cpu, None, last[:70]
    return cpu, done.stdout, ""


def measure(case: str, side: str, planner: str, args: argparse.Namespace, folder: Path
            ) -> dict[str, Any]:
    if side == "ours":
        command = [sys.executable, "-m", "strips_apprentice", "solve",
                   *our_files(case, folder, args.corpus), "--gamma", "1", "--horizon", "inf",
                   "--planner", planner, "--epsilon", repr(args.epsilon), "--format", "json",
                   "--max-states", str(args.max_states)]
    else:
        files = [args.corpus / f for f in ORIGINALS[case]]
        command = [str(args.mdplib), planner, problem_name(files[-1]), repr(args.epsilon),
                   args.mdplib_heuristic, *map(str, files)]
    cpu, out, reason = run_once(command, args.timeout)
    result: dict[str, Any] = {"case": case, "side": side, "planner": planner, "cpu": cpu}
    if out is None:
        result["error"] = reason
        return result
    if side == "ours":
        report = json.loads(out)
        result.update(value=-report["value"], expanded=report["states_expanded"],
                      generated=report["states_generated"],
                      solve=report["timings"]["search"])
    else:
        report = json.loads(out.strip().splitlines()[-1])
        result.update(value=report["value"], expanded=report["expanded"],
                      generated=report["generated"], solve=report["solve_cpu_s"])
    return result


def print_tables(results: list[dict[str, Any]], args: argparse.Namespace) -> None:
    by_key: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in results:
        by_key.setdefault((r["case"], r["side"], r["planner"]), []).append(r)

    def cell(case: str, side: str, planner: str, field: str = "cpu") -> str:
        runs = by_key.get((case, side, planner), [])
        ok = [r for r in runs if "error" not in r]
        if not runs:
            return "-"
        if not ok:
            return "failed: " + runs[0]["error"]
        value = statistics.median(r[field] for r in ok)
        return f"{value:.2f}" if field in ("cpu", "solve") else f"{value:,.0f}"

    print(f"User CPU seconds of the whole process, median of {args.repeat} interleaved runs "
          f"(SSP, 1 per step, dead-end penalty 500, epsilon {args.epsilon:g}; "
          f"mdp-lib heuristic {args.mdplib_heuristic}, ours h_max)")
    heads = ["file", "ILAO* ours", "LAO* mdp-lib", "LRTDP ours", "LRTDP mdp-lib"]
    print(table(heads, [[c, *(cell(c, s, p) for s, p in PLANNERS)] for c in args.cases]))
    print("\nThe planner alone, seconds (ours: the search's own timer, wall clock; mdp-lib: CPU, "
          "clock() around solve())")
    print(table(heads, [[c, *(cell(c, s, p, "solve") for s, p in PLANNERS)]
                        for c in args.cases]))
    print("\nStates expanded (generated)")
    rows = []
    for c in args.cases:
        row = [c]
        for s, p in PLANNERS:
            e, g = cell(c, s, p, "expanded"), cell(c, s, p, "generated")
            row.append(f"{e} ({g})" if not e.startswith(("failed", "-")) else e)
        rows.append(row)
    print(table(heads, rows))
    print("\nExpected cost V(s0), and the largest difference between the four")
    rows = []
    for c in args.cases:
        values = [r["value"] for s, p in PLANNERS for r in by_key.get((c, s, p), [])
                  if "error" not in r]
        row = [c, *(f"{by_key[(c, s, p)][0]['value']:.8f}"
                    if by_key.get((c, s, p)) and "error" not in by_key[(c, s, p)][0] else "-"
                    for s, p in PLANNERS)]
        row.append(f"{max(values) - min(values):.1e}" if values else "-")
        rows.append(row)
    print(table([*heads, "max diff"], rows))


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--mdplib", type=Path, metavar="PATH",
                        help="the mdp-lib driver binary (bench/README.md); without it only "
                             "our side runs")
    parser.add_argument("--mdplib-heuristic", choices=("min1", "zero"), default="min1",
                        help="mdp-lib's heuristic: mini-gpt's atom-min-1-forward (default, as "
                             "its testPPDDL) or 0")
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--epsilon", type=float, default=1e-6)
    parser.add_argument("--timeout", type=float, default=300.0, help="CPU seconds per run")
    parser.add_argument("--max-states", type=int, default=2_000_000)
    parser.add_argument("--corpus", type=Path, default=DEFAULT_CORPUS)
    parser.add_argument("--skip", nargs="*", default=[], metavar="CASE:SIDE:PLANNER",
                        help="runs to leave out, e.g. ippc08-tire-p04:ours:lrtdp")
    parser.add_argument("--once", nargs="*", default=[], metavar="CASE:SIDE:PLANNER",
                        help="runs made once, not --repeat times (the long ones)")
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.repeat):
            for case in args.cases:
                for side, planner in PLANNERS:
                    key = f"{case}:{side}:{planner}"
                    if (side == "mdplib" and args.mdplib is None) or key in args.skip or (
                            rep and key in args.once):
                        continue
                    folder = Path(tmp) / f"{case}-{rep}-{side}-{planner}"
                    folder.mkdir()
                    r = measure(case, side, planner, args, folder)
                    print(f"  {key} run {rep + 1}: {json.dumps(r)}", file=sys.stderr,
                          flush=True)
                    results.append(r)
    print_tables(results, args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
