"""The communications study (issue 21): its table and figure from a results folder, and the wall
time of the run that made it. Not a test: it prints a table.

    python -m strips_apprentice experiment communications --workers 2 --out results/communications
    python bench/bench_communications.py results/communications          # table + figure
    python bench/bench_communications.py results/communications --figure docs/communications.png
    python bench/bench_communications.py --interleaved          # the protocols' cost per run

The table (Markdown) has a row per domain, protocol and agent: traces per trial, the first
episode whose plan is within epsilon of the teacher (trials that never got there in
parentheses), the cumulative reward, what the teacher learned of the student (numbers per
trial), and the share of traces given on a model that undervalued the teacher (U_T < V_T -
epsilon/k). Then the trials' total and per-protocol seconds, summed over the trials (CPU time of
the workers, not wall time: the run's wall time is what `experiment` prints).

``--interleaved``: the library's ``run`` of each protocol on the study's three problems, KWIK-MBP,
20 episodes, the protocols interleaved seed by seed (so that load changes hit them alike), with
and without ``evaluate_agent`` (V_A every episode, as the runner asks); seconds and the ratio to
``value``, whose U_T the equivalence query's must not exceed.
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


def interleaved(seeds: int = 6, episodes: int = 20) -> None:
    import time

    import numpy as np

    from strips_apprentice import load
    from strips_apprentice.agent import ProtocolSettings, learning_run, run

    protocols = ("value", "goal-probability", "equivalence-query")
    print("| problem | evaluate_agent | " + " | ".join(protocols) + " | ratios to value |")
    print("|---|---|" + "---:|" * (len(protocols) + 1))
    for domain, problem, teacher in (("blocksworld", "p3", "half-unreliable"),
                                     ("combination-lock", "p8", None), ("ferry", "p5", None)):
        loaded = load(domain, problem)
        setups = {p: learning_run(loaded, "kwik-mbp", ProtocolSettings(p), teacher=teacher)
                  for p in protocols}
        for evaluate in (False, True):
            seconds = dict.fromkeys(protocols, 0.0)
            for seed in range(seeds):
                for name, setup in setups.items():
                    agent = setup.agent()
                    start = time.perf_counter()
                    run(agent, setup.teacher, setup.protocol, episodes,
                        np.random.default_rng(seed), evaluate_agent=evaluate)
                    seconds[name] += time.perf_counter() - start
            ratios = ", ".join(f"{seconds[p] / seconds['value']:.2f}" for p in protocols[1:])
            print(f"| {domain} {problem} | {evaluate} | "
                  + " | ".join(f"{seconds[p]:.2f} s" for p in protocols) + f" | {ratios} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out", type=Path, nargs="?",
                        help="results folder of the communications study")
    parser.add_argument("--figure", type=Path, help="figure file (default OUT/communications.png)")
    parser.add_argument("--interleaved", action="store_true",
                        help="time the protocols' runs interleaved instead")
    args = parser.parse_args()
    if args.interleaved or args.out is None:
        interleaved()
        return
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
