"""Agent speed: steps per second and replans per episode, replanning on change vs every step.

For the three agents of Figure 2 on blocksworld with 4 and 5 blocks (the shipped teacher, the
value protocol) and on the Wumpus world (probabilities and rewards hidden, factored learners,
the ``optimal-hunting`` teacher), prints per agent: episodes, observed steps (the agent's and
the teacher's), replans per episode, agent steps per second; then the same run with a replan at
every step (the same seed, so the same decisions) and the speed ratio. Not a test: it prints a
table.

    python bench/bench_agents.py [--blocks 4 5] [--wumpus] [--episodes 10]
                                 [--every-step-episodes 2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from strips_apprentice import load
from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    run,
)
from strips_apprentice.language import load_teacher
from strips_apprentice.solving import planning_settings

WUMPUS_AGENTS = {"kwik": {"granularity": "factored"},
                 "mbp": {"granularity": "factored", "samples": 3},
                 "kwik-mbp-dbn": {"samples": 3}}


def measure(env: LearningEnvironment, teacher: Teacher, agent_name: str, episodes: int,
            every_step: bool, seed: int, **overrides: object) -> tuple[int, int, float]:
    agent = Agent(env, AgentSettings.preset(agent_name, replan_every_step=every_step,
                                            **overrides))
    start = time.perf_counter()
    run(agent, teacher, ProtocolSettings("value"), episodes, np.random.default_rng(seed))
    seconds = time.perf_counter() - start
    return agent.counts.steps, agent.counts.replans, seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blocks", type=int, nargs="*", default=[4, 5])
    parser.add_argument("--wumpus", action=argparse.BooleanOptionalAction, default=True,
                        help="also the Wumpus world (default: yes)")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--every-step-episodes", type=int, default=None,
                        help="episodes of the replan-every-step runs (default: --episodes)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.every_step_episodes is None:
        args.every_step_episodes = args.episodes
    header = (f"{'world':>6} {'agent':>12} {'episodes':>8} {'steps':>7} {'replans/ep':>10} "
              f"{'steps/s':>9} | {'every-step eps':>14} {'steps/s':>9} {'replans/ep':>10} "
              f"{'speed-up':>8}")
    print(header)
    print("-" * len(header))
    worlds = []
    for blocks in args.blocks:
        loaded = load("blocksworld", f"p{blocks}")
        gamma, horizon = planning_settings(loaded.problem)
        env = LearningEnvironment(loaded.domain, loaded.problem, gamma, horizon)
        agents: dict[str, dict[str, object]] = {"kwik": {}, "mbp": {}, "kwik-mbp": {}}
        worlds.append((f"bw{blocks}", env, Teacher(env, load_teacher(None, loaded)), agents))
    if args.wumpus:
        loaded = load("wumpus", "p5")
        gamma, horizon = planning_settings(loaded.problem)
        env = LearningEnvironment(loaded.domain, loaded.problem, gamma, horizon,
                                  ("probabilities", "rewards"), factored=True)
        worlds.append(("wumpus", env, Teacher(env, load_teacher(None, loaded)), WUMPUS_AGENTS))
    for label, env, teacher, agents in worlds:
        teacher.value()
        for name, overrides in agents.items():
            steps, replans, seconds = measure(env, teacher, name, args.episodes, False,
                                              args.seed, **overrides)
            e_steps, e_replans, e_seconds = measure(env, teacher, name,
                                                    args.every_step_episodes, True, args.seed,
                                                    **overrides)
            rate, e_rate = steps / seconds, e_steps / e_seconds
            print(f"{label:>6} {name:>12} {args.episodes:>8} {steps:>7} "
                  f"{replans / args.episodes:>10.1f} {rate:>9.0f} | "
                  f"{args.every_step_episodes:>14} {e_rate:>9.1f} "
                  f"{e_replans / args.every_step_episodes:>10.1f} {rate / e_rate:>7.1f}x")
    print("\nsteps: observed transitions (the agent's own and the teacher's traces); a replan "
          "builds the mixed model and solves it by backward induction over the horizon.")


if __name__ == "__main__":
    main()
