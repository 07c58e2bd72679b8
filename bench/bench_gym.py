"""Gymnasium environment speed: construction and steps per second on every shipped problem.

For each registered id (``strips_apprentice/DOMAIN-PROBLEM-v0``) prints the ground actions, the
observation bits, the seconds of ``gymnasium.make`` (load, check, ground), and the steps per
second of a uniformly random policy over the applicable actions (``info["action_mask"]``),
resetting when an episode ends, through the raw environment and through ``gymnasium.make``'s
wrappers (order enforcing, the passive checker). Not a test: it prints a table.

    python bench/bench_gym.py [--steps 20000] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import numpy as np

from strips_apprentice.gym import shipped_ids


def steps_per_second(env: gymnasium.Env, steps: int, seed: int) -> tuple[float, int]:
    rng = np.random.default_rng(seed)
    _, info = env.reset(seed=seed)
    episodes = 0
    start = time.perf_counter()
    for _ in range(steps):
        applicable = np.flatnonzero(info["action_mask"])
        action = int(rng.choice(applicable)) if len(applicable) else 0
        _, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            episodes += 1
            _, info = env.reset()
    return steps / (time.perf_counter() - start), episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"{'id':<42} {'actions':>7} {'bits':>5} {'make s':>7} {'raw steps/s':>12} "
          f"{'made steps/s':>13} {'episodes':>8}")
    for id_ in shipped_ids():
        start = time.perf_counter()
        made = gymnasium.make(id_)
        make_seconds = time.perf_counter() - start
        raw = made.unwrapped
        raw_speed, episodes = steps_per_second(raw, args.steps, args.seed)
        made_speed, _ = steps_per_second(made, args.steps, args.seed)
        print(f"{id_:<42} {raw.action_space.n:>7} {raw.observation_space.n:>5} "
              f"{make_seconds:>7.3f} {raw_speed:>12,.0f} {made_speed:>13,.0f} {episodes:>8}")


if __name__ == "__main__":
    main()
