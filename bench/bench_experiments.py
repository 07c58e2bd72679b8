"""Experiment runner: wall time of `experiment figure2` and the speed-up of 2 workers over 1.

Every run is the command line itself (`python -m strips_apprentice experiment ...`) in a fresh
process, timed from start to exit (interpreter start, loading, the pool, the trials, the
summary, the figure), each into its own results folder. Not a test: it prints tables.

    python bench/bench_experiments.py             # speed-up on 4 trials, then the full run
    python bench/bench_experiments.py --speedup-trials 6 --full-out results/figure2
    python bench/bench_experiments.py --skip-full # only the speed-up table

Table 1 (speed-up): the same experiment files with `--trials N`, on 1 and on 2 worker
processes; `same records` compares every stored episode of the two runs (all fields but the
wall-clock seconds). Table 2 (full): `experiment figure2` as shipped (30 trials per agent and
problem) on `--workers` processes, against the 10-minute target; its results folder is kept
(`--full-out`) for `plot` and docs/figure2.md.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from strips_apprentice.experiments import ResultStore, load_experiment, study_files  # noqa: E402


def timed_run(study: str, out: Path, workers: int, trials: int | None) -> float:
    argv = [sys.executable, "-m", "strips_apprentice", "experiment", study, "--out", str(out),
            "--workers", str(workers)]
    if trials is not None:
        argv += ["--trials", str(trials)]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    start = time.perf_counter()
    done = subprocess.run(argv, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"{' '.join(argv)} failed:\n{done.stderr}")
    return seconds


def episodes(out: Path) -> list[dict[str, object]]:
    with ResultStore(out, create=False) as store:
        return [{k: v for k, v in r.items() if k != "seconds"} for r in store.episodes()]


def trial_seconds(out: Path) -> tuple[float, float]:
    """The trials' own wall and CPU seconds, summed."""
    with ResultStore(out, create=False) as store:
        trials = store.trials()
    return (sum(float(t["seconds"]) for t in trials),
            sum(float(t["info"].get("cpu_seconds", "nan")) for t in trials))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", default="figure2")
    parser.add_argument("--speedup-trials", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2, help="workers of the full run")
    parser.add_argument("--full-out", type=Path, default=ROOT / "results" / "figure2")
    parser.add_argument("--skip-full", action="store_true")
    parser.add_argument("--skip-speedup", action="store_true")
    args = parser.parse_args()
    experiments = [load_experiment(f) for f in study_files(args.study)]
    print(f"study {args.study}: {', '.join(e.name for e in experiments)}; "
          f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f} at the start")
    if not args.skip_speedup:
        n = args.speedup_trials
        trials = sum(n * len(e.agents) * len(e.problems) for e in experiments)
        print(f"\nTable 1: --trials {n} ({trials} trials), 1 worker against 2")
        head = (f"{'workers':>7} {'wall s':>8} {'trial s (sum)':>13} {'trial CPU s':>11} "
                f"{'speed-up':>8}")
        print(head + "\n" + "-" * len(head))
        with tempfile.TemporaryDirectory() as tmp:
            walls, records = {}, {}
            for workers in (1, 2):
                out = Path(tmp) / f"w{workers}"
                walls[workers] = timed_run(args.study, out, workers, n)
                records[workers] = episodes(out)
                wall, cpu = trial_seconds(out)
                print(f"{workers:>7} {walls[workers]:>8.1f} {wall:>13.1f} {cpu:>11.1f} "
                      f"{walls[1] / walls[workers]:>8.2f}", flush=True)
            ratio = walls[1] / walls[2]
            print(f"same records: {records[1] == records[2]}; speed-up {ratio:.2f} (target "
                  f">= 1.7: {'met' if ratio >= 1.7 else 'MISSED'})")
    if not args.skip_full:
        trials = sum(e.trials * len(e.agents) * len(e.problems) for e in experiments)
        print(f"\nTable 2: experiment {args.study} as shipped ({trials} trials) on "
              f"{args.workers} workers, into {args.full_out}")
        existing = args.full_out / "results.sqlite"
        if existing.exists():
            sys.exit(f"{existing} exists: the full run would only resume it; remove it first")
        wall = timed_run(args.study, args.full_out, args.workers, None)
        head = (f"{'trials':>6} {'wall s':>8} {'trial s (sum)':>13} {'trial CPU s':>11} "
                f"{'target':>8}")
        print(head + "\n" + "-" * len(head))
        summed, cpu = trial_seconds(args.full_out)
        print(f"{trials:>6} {wall:>8.1f} {summed:>13.1f} {cpu:>11.1f} "
              f"{'met' if wall <= 600 else 'MISSED':>8}")
        with ResultStore(args.full_out, create=False) as store:
            by = {}
            for t in store.trials():
                key = (t["experiment"], t["agent"])
                by.setdefault(key, []).append(float(t["seconds"]))
        print(f"\n{'experiment':<24} {'agent':<10} {'trials':>6} {'mean trial s':>12}")
        for (experiment, agent), seconds in by.items():
            print(f"{experiment:<24} {agent:<10} {len(seconds):>6} "
                  f"{sum(seconds) / len(seconds):>12.2f}")
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end (the machine is shared)")


if __name__ == "__main__":
    main()
