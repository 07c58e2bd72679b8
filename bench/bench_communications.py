"""The communications study (issue 21): its table and figure from a results folder, and the wall
time of the run that made it. Not a test: it prints a table.

    python -m strips_apprentice experiment communications --workers 2 --out results/communications
    python bench/bench_communications.py results/communications          # table + figure
    python bench/bench_communications.py results/communications --figure docs/communications.png

The table (Markdown) has a row per domain, protocol and agent: traces per trial, the first
episode whose plan is within epsilon of the teacher (trials that never got there in
parentheses), the cumulative reward, what the teacher learned of the student (numbers per
trial), and the share of traces given on a model that undervalued the teacher (U_T < V_T -
epsilon/k). Then the trials' total and per-protocol seconds, summed over the trials (CPU time of
the workers, not wall time: the run's wall time is what `experiment` prints).
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from strips_apprentice.experiments import ResultStore  # noqa: E402
from strips_apprentice.experiments.communications import (  # noqa: E402
    communication_rows,
    format_communications,
    plot_communications,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out", type=Path, help="results folder of the communications study")
    parser.add_argument("--figure", type=Path, help="figure file (default OUT/communications.png)")
    args = parser.parse_args()
    with ResultStore(args.out, create=False) as store:
        print(format_communications(communication_rows(store)))
        figure = plot_communications(store, args.figure or args.out / "communications.png")
        seconds: dict[str, float] = defaultdict(float)
        for trial in store.trials():
            seconds[trial["experiment"].split("-communications-")[1]] += trial["seconds"]
            seconds["all"] += trial["seconds"]
        print()
        print("| protocol | trial seconds (sum) |\n|---|---:|")
        for name, total in sorted(seconds.items(), key=lambda kv: -kv[1]):
            print(f"| {name} | {total:.1f} |")
    print(f"\nwrote {figure}", file=sys.stderr)


if __name__ == "__main__":
    main()
