"""Agent speed: steps per second and replans per episode, replanning on change vs every step;
and learning on competition files with the default settings.

Table 1: for the three agents of Figure 2 on blocksworld with 4 and 5 blocks (the shipped
teacher, the value protocol) and on the Wumpus world (probabilities and rewards hidden, factored
learners, the ``optimal-hunting`` teacher), prints per agent: episodes, observed steps (the
agent's and the teacher's), replans per episode, agent steps per second; then the same run with
a replan at every step (the same seed, so the same decisions) and the speed ratio.

Table 2: per competition file (the IPPC-2008 triangle tireworld p02, pddlgym's exploding blocks
problem3, both in tests/fixtures) and agent, in a fresh interpreter each (so the peak RSS is that
run's): set-up seconds (load, learning environment, teacher with V_T, agent) and the peak RSS
after it, V_T and the default epsilon, the first episode whose plan is worth V_T - epsilon on the
true model (valued exactly, outside the timing), traces, observed steps per second, replans.

Table 3 (issue 18, learn small, act big): per agent, learners saved after
``--transfer-episodes`` episodes on blocksworld p4, then per bigger problem (p5, p6, p8) 5
episodes from those learners against 5 of a fresh agent (same seed), each in a fresh
interpreter: set-up seconds (load, learning environment, teacher with V_T, agent, learners
loaded) and its peak RSS, V_T, epsilon (the default), traces, mean return, whether it is within
epsilon of V_T, seconds of the episodes, observed steps per second, peak RSS. A problem over the
memory budget is shown refused, with the time and peak RSS of refusing.

Not a test: it prints tables.

    python bench/bench_agents.py [--blocks 4 5] [--wumpus] [--episodes 10]
                                 [--every-step-episodes 2] [--tables 1 2 3] [--wild-episodes 40]
                                 [--transfer-problems p5 p6 p8] [--transfer-episodes 30]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from strips_apprentice import load
from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    policy_value,
    run,
)
from strips_apprentice.errors import StripsApprenticeError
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


FIXTURES = Path(__file__).resolve().parent.parent / "tests" / "fixtures"
WILD = {
    "triangle-tireworld p02 (IPPC-2008)": (FIXTURES / "ippc/ippc2008/triangle-tireworld/p02.pddl",
                                           None),
    "explodingblocks problem3 (pddlgym)": (FIXTURES / "pddlgym/explodingblocks/domain.pddl",
                                           FIXTURES / "pddlgym/explodingblocks/problem3.pddl"),
}


def peak_mib() -> float:
    """This process's peak resident set so far (Linux reports ``ru_maxrss`` in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def wild_worker(name: str, agent_name: str, episodes: int, seed: int) -> dict[str, object]:
    """One (file, agent) run with the default settings, in this process."""
    warnings.simplefilter("ignore")  # files from the wild warn about undeclared requirements
    domain, problem = WILD[name]
    start = time.perf_counter()
    loaded = load(domain, problem)
    assert loaded.problem is not None
    gamma, horizon = planning_settings(loaded.problem)
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma, horizon)
    teacher = Teacher(env, load_teacher(None, loaded))
    v_t = teacher.value()
    agent = Agent(env, AgentSettings.preset(agent_name))
    setup = time.perf_counter() - start
    setup_peak = peak_mib()
    settings = ProtocolSettings("value").resolved(env.bounds)
    values: list[float] = []
    judging = 0.0

    def judge(_: object) -> None:  # V_A exactly, after each episode, not timed
        nonlocal judging
        begin = time.perf_counter()
        values.append(policy_value(agent))
        judging += time.perf_counter() - begin

    begin = time.perf_counter()
    records = run(agent, teacher, settings, episodes, np.random.default_rng(seed), judge)
    seconds = time.perf_counter() - begin - judging
    reach = next((i + 1 for i, v in enumerate(values) if v >= v_t - settings.tolerance), None)
    return {"states": len(env.states), "actions": env.n_actions,
            "rows": int(env.layout.row_ptr.size - 1), "setup": setup, "setup_mib": setup_peak,
            "v_t": v_t, "epsilon": settings.tolerance, "reach": reach,
            "traces": sum(r.trace for r in records), "steps": agent.counts.steps,
            "rate": agent.counts.steps / seconds, "replans": agent.counts.replans,
            "peak_mib": peak_mib()}


def wild_table(episodes: int, seed: int) -> None:
    header = (f"{'file':<36} {'agent':>8} {'states':>7} {'actions':>7} {'setup s':>7} "
              f"{'setup MiB':>9} {'V_T':>6} {'eps':>5} {'reach ep':>8} {'traces':>6} "
              f"{'steps':>6} {'steps/s':>8} {'replans':>7} {'peak MiB':>8}")
    print(header)
    print("-" * len(header))
    worst_setup, worst_mib, worst_rate = 0.0, 0.0, float("inf")
    for name in WILD:
        for agent in ("kwik-mbp", "mbp", "kwik"):
            out = subprocess.run(
                [sys.executable, __file__, "--worker", name, agent, str(episodes), str(seed)],
                check=True, capture_output=True, text=True).stdout
            r = json.loads(out.strip().splitlines()[-1])
            reach = "-" if r["reach"] is None else str(r["reach"])
            print(f"{name:<36} {agent:>8} {r['states']:>7,} {r['actions']:>7} "
                  f"{r['setup']:>7.2f} {r['setup_mib']:>9.0f} {r['v_t']:>6.3g} "
                  f"{r['epsilon']:>5.3g} {reach:>8} {r['traces']:>6} {r['steps']:>6} "
                  f"{r['rate']:>8.0f} {r['replans']:>7} {r['peak_mib']:>8.0f}")
            worst_setup = max(worst_setup, r["setup"])
            worst_mib = max(worst_mib, r["setup_mib"])
            worst_rate = min(worst_rate, r["rate"])
    print(f"\n{episodes} episodes, seed {seed}, default settings. reach ep: the first episode "
          "after which the agent's plan, valued exactly on the true model, is within epsilon "
          "of V_T ('-': not within the episodes run); steps: observed transitions (the "
          "agent's and the teacher's); steps/s excludes that valuation.")
    for label, ok in ((f"set-up at most 2 s: worst {worst_setup:.2f} s", worst_setup <= 2),
                      (f"set-up peak at most 300 MiB: worst {worst_mib:.0f} MiB",
                       worst_mib <= 300),
                      (f"at least 1,000 steps/s: worst {worst_rate:.0f}", worst_rate >= 1000)):
        print(f"target {label}: {'met' if ok else 'MISSED'}")


TRANSFER_EPISODES_ON_TARGET = 5


def transfer_worker(problem: str, agent_name: str, learners: str, seed: int
                    ) -> dict[str, object]:
    """5 episodes on blocksworld ``problem`` from saved ``learners`` ('-': a fresh agent), the
    defaults of ``learn`` otherwise, in this process."""
    start = time.perf_counter()
    loaded = load("blocksworld", problem)
    assert loaded.problem is not None
    gamma, horizon = planning_settings(loaded.problem)
    try:
        env = LearningEnvironment(loaded.domain, loaded.problem, gamma, horizon)
    except StripsApprenticeError as error:
        return {"refused": error.message, "setup": time.perf_counter() - start,
                "setup_mib": peak_mib()}
    teacher = Teacher(env, load_teacher(None, loaded))
    v_t = teacher.value()
    agent = Agent(env, AgentSettings.preset(agent_name))
    if learners != "-":
        agent.load_learners(learners)
    setup, setup_peak = time.perf_counter() - start, peak_mib()
    settings = ProtocolSettings("value").resolved(env.bounds)
    begin = time.perf_counter()
    records = run(agent, teacher, settings, TRANSFER_EPISODES_ON_TARGET,
                  np.random.default_rng(seed))
    seconds = time.perf_counter() - begin
    mean = float(np.mean([r.return_ for r in records]))
    return {"states": len(env.states), "setup": setup, "setup_mib": setup_peak, "v_t": v_t,
            "epsilon": settings.tolerance, "traces": sum(r.trace for r in records),
            "mean": mean, "within": mean >= v_t - settings.tolerance, "seconds": seconds,
            "rate": agent.counts.steps / seconds, "peak_mib": peak_mib()}


def transfer_table(problems: list[str], episodes: int, seed: int) -> None:
    import tempfile

    header = (f"{'problem':>7} {'agent':>8} {'start':>9} {'states':>7} {'setup s':>7} "
              f"{'setup MiB':>9} {'V_T':>6} {'eps':>5} {'traces':>6} {'mean ret':>8} "
              f"{'in eps':>6} {'run s':>6} {'steps/s':>7} {'peak MiB':>8}")
    print(header)
    print("-" * len(header))
    loaded = load("blocksworld", "p4")
    assert loaded.problem is not None
    gamma, horizon = planning_settings(loaded.problem)
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma, horizon)
    teacher = Teacher(env, load_teacher(None, loaded))
    with tempfile.TemporaryDirectory() as folder:
        files = {}
        for name in ("kwik-mbp", "mbp", "kwik"):
            agent = Agent(env, AgentSettings.preset(name))
            run(agent, teacher, ProtocolSettings("value").resolved(env.bounds), episodes,
                np.random.default_rng(seed))
            files[name] = str(agent.save_learners(Path(folder) / f"{name}.json"))
        for problem in problems:
            for name in ("kwik-mbp", "mbp", "kwik"):
                for start, learners in (("fresh", "-"), (f"p4 x{episodes}", files[name])):
                    out = subprocess.run(
                        [sys.executable, __file__, "--transfer-worker", problem, name,
                         learners, str(seed)], check=True, capture_output=True,
                        text=True).stdout
                    r = json.loads(out.strip().splitlines()[-1])
                    if "refused" in r:
                        print(f"{problem:>7} {name:>8} {start:>9} refused after "
                              f"{r['setup']:.1f} s at {r['setup_mib']:.0f} MiB: "
                              f"{r['refused'][:150]}...")
                        continue
                    print(f"{problem:>7} {name:>8} {start:>9} {r['states']:>7,} "
                          f"{r['setup']:>7.1f} {r['setup_mib']:>9.0f} {r['v_t']:>6.3g} "
                          f"{r['epsilon']:>5.3g} {r['traces']:>6} {r['mean']:>8.3g} "
                          f"{'yes' if r['within'] else 'no':>6} {r['seconds']:>6.1f} "
                          f"{r['rate']:>7.0f} {r['peak_mib']:>8.0f}")
    print(f"\nlearners saved after {episodes} episodes on p4 (seed {seed}), then "
          f"{TRANSFER_EPISODES_ON_TARGET} episodes per row, the defaults of learn (the shipped "
          "teacher, the value protocol, epsilon 10% of the value range); in eps: the mean "
          "return within epsilon of V_T(s0).")


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        name, agent, episodes, seed = sys.argv[2:6]
        print(json.dumps(wild_worker(name, agent, int(episodes), int(seed))))
        return
    if len(sys.argv) > 1 and sys.argv[1] == "--transfer-worker":
        problem, agent, learners, seed = sys.argv[2:6]
        print(json.dumps(transfer_worker(problem, agent, learners, int(seed))))
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blocks", type=int, nargs="*", default=[4, 5])
    parser.add_argument("--wumpus", action=argparse.BooleanOptionalAction, default=True,
                        help="also the Wumpus world (default: yes)")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--every-step-episodes", type=int, default=None,
                        help="episodes of the replan-every-step runs (default: --episodes)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tables", type=int, nargs="+", default=[1, 2, 3], choices=[1, 2, 3])
    parser.add_argument("--transfer-problems", nargs="+", default=["p5", "p6", "p8"])
    parser.add_argument("--transfer-episodes", type=int, default=30,
                        help="episodes on p4 before the learners are saved (Table 3)")
    parser.add_argument("--wild-episodes", type=int, default=40,
                        help="episodes per agent on the competition files (Table 2)")
    args = parser.parse_args()
    if args.every_step_episodes is None:
        args.every_step_episodes = args.episodes
    if 1 in args.tables:
        blocks_table(args)
    if 2 in args.tables:
        if 1 in args.tables:
            print()
        wild_table(args.wild_episodes, args.seed)
    if 3 in args.tables:
        if 1 in args.tables or 2 in args.tables:
            print()
        transfer_table(args.transfer_problems, args.transfer_episodes, args.seed)


def blocks_table(args: argparse.Namespace) -> None:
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
