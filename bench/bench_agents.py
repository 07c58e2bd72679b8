"""Agent speed: steps per second and replans per episode, replanning on change vs every step;
and learning on competition files with the default settings.

Table 1: for the three agents of Figure 2 on blocksworld with 4 and 5 blocks (the shipped
teacher, the value protocol) and on the Wumpus world (probabilities and rewards hidden, factored
learners, the ``optimal-hunting`` teacher), prints per agent: episodes, observed steps (the
agent's and the teacher's), replans per episode, agent steps per second; then the same run with
a replan at every step (the same seed, so the same decisions) and the speed ratio.

Table 2: per file (the IPPC-2008 triangle tireworld p02 and p03, pddlgym's exploding blocks
problem3, and the goal-probability tireworld of the tests, whose tyre change is stochastic: all in
tests/fixtures), agent and seed, in a fresh interpreter each (so the peak RSS is that run's):
set-up seconds (load, learning environment, teacher with V_T, agent) and the peak RSS after
it, V_T and the default epsilon, the first episode whose plan is worth V_T - epsilon on the true
model (valued exactly, outside the timing), traces, the mean return of the second half of the
episodes, observed steps per second, replans. ``kwik-mbp/trap`` is KWIK-MBP with the paper's
reading of an unknown outcome distribution (a step into S_max) instead of the default (its best
outcome), run in turn with the default so that their speeds compare under the same load.

Table 3: issue 17's domains of the IPPC form (tests/fixtures/learning: a lift whose moves pay
their cost beside their ``probabilistic`` part, with rushed twins at 0.3, on 3 and on 5 floors,
the second with a goal reward low beside the value range; a gripper of the same form), per agent
with the default settings over ``--seeds`` seeds: V* and V_T, the epsilon used, traces (mean and
range), the first episode whose plan is worth V_T - epsilon (median over seeds, valued exactly
outside the timing), the mean return of the last 5 episodes, the seeds whose last plan is within
epsilon of V*, observed steps per second; ``--dead-ends`` adds KWIK-MBP with
``explore_dead_ends``. The same script runs on an older checkout (PYTHONPATH) for a before/after.

Table 4 (issue 18, learn small, act big): per agent, learners saved after
``--transfer-episodes`` episodes on blocksworld p4, then per bigger problem (p5, p6, p8) 5
episodes from those learners against 5 of a fresh agent (same seed), each in a fresh
interpreter: the layout and its rows, set-up seconds (load, learning environment, teacher with
V_T, agent, learners loaded) and its peak RSS, V_T, epsilon (the default), traces, mean return,
whether it is within epsilon of V_T, seconds of the episodes, observed steps per second, peak
RSS; then the same for a fresh KWIK-MBP on ``--scale-files`` (the IPPC-2006 blocksworld p01). A
problem over the memory budget is shown refused, with the time and peak RSS of refusing.

Not a test: it prints tables.

    python bench/bench_agents.py [--blocks 4 5] [--wumpus] [--episodes 10]
                                 [--every-step-episodes 2] [--tables 1 2 3 4] [--wild-episodes 40]
                                 [--wild-seeds 3] [--wild-agents kwik-mbp kwik-mbp/trap ...]
                                 [--wild-files tireworld ...] [--seeds 5] [--issue-episodes 40]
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
from typing import Any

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
    "triangle-tireworld p03 (IPPC-2008)": (FIXTURES / "ippc/ippc2008/triangle-tireworld/p03.pddl",
                                           None),
    "explodingblocks problem3 (pddlgym)": (FIXTURES / "pddlgym/explodingblocks/domain.pddl",
                                           FIXTURES / "pddlgym/explodingblocks/problem3.pddl"),
    "tireworld p11 (tests, V_T 0.233)": (FIXTURES / "learning/tireworld/domain.pddl",
                                         FIXTURES / "learning/tireworld/p11.pddl"),
}
WILD_AGENTS: dict[str, tuple[str, dict[str, object]]] = {
    "kwik-mbp": ("kwik-mbp", {}), "kwik-mbp/trap": ("kwik-mbp", {"unknown_outcomes": "trap"}),
    "mbp": ("mbp", {}), "kwik": ("kwik", {})}
"""Table 2's agents: a preset and its overrides."""


def peak_mib() -> float:
    """This process's peak resident set so far (Linux reports ``ru_maxrss`` in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def wild_worker(name: str, agent_name: str, episodes: int, seed: int) -> dict[str, object]:
    """One (file, agent) run with the default settings, in this process."""
    warnings.simplefilter("ignore")  # files from the wild warn about undeclared requirements
    domain, problem = WILD[name]
    preset, overrides = WILD_AGENTS[agent_name]
    start = time.perf_counter()
    loaded = load(domain, problem)
    assert loaded.problem is not None
    gamma, horizon = planning_settings(loaded.problem)
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma, horizon)
    teacher = Teacher(env, load_teacher(None, loaded))
    v_t = teacher.value()
    agent = Agent(env, AgentSettings.preset(preset, **overrides))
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
            "late_return": float(np.mean([r.return_ for r in records[episodes // 2:]])),
            "rate": agent.counts.steps / seconds, "replans": agent.counts.replans,
            "peak_mib": peak_mib()}


def wild_table(episodes: int, seeds: int, agents: list[str], files: list[str]) -> None:
    header = (f"{'file':<34} {'agent':>13} {'seed':>4} {'states':>6} {'actions':>7} "
              f"{'setup s':>7} {'setup MiB':>9} {'V_T':>6} {'eps':>5} {'reach ep':>8} "
              f"{'traces':>6} {'return 2nd half':>15} {'steps':>6} {'steps/s':>8} "
              f"{'replans':>7} {'peak MiB':>8}")
    print(header)
    print("-" * len(header))
    worst_setup, worst_mib, worst_rate = 0.0, 0.0, float("inf")
    summary: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for name in (n for n in WILD if any(f in n for f in files)):
        for seed in range(seeds):
            for agent in agents:  # in turn, seed by seed: their speeds see the same load
                out = subprocess.run(
                    [sys.executable, __file__, "--worker", name, agent, str(episodes),
                     str(seed)], check=True, capture_output=True, text=True).stdout
                r = json.loads(out.strip().splitlines()[-1])
                summary.setdefault((name, agent), []).append(r)
                reach = "-" if r["reach"] is None else str(r["reach"])
                print(f"{name:<34} {agent:>13} {seed:>4} {r['states']:>6,} {r['actions']:>7} "
                      f"{r['setup']:>7.2f} {r['setup_mib']:>9.0f} {r['v_t']:>6.3g} "
                      f"{r['epsilon']:>5.3g} {reach:>8} {r['traces']:>6} "
                      f"{r['late_return']:>15.3g} {r['steps']:>6} {r['rate']:>8.0f} "
                      f"{r['replans']:>7} {r['peak_mib']:>8.0f}", flush=True)
                worst_setup = max(worst_setup, r["setup"])
                worst_mib = max(worst_mib, r["setup_mib"])
                worst_rate = min(worst_rate, r["rate"])
    print(f"\n{episodes} episodes, default settings. reach ep: the first episode after which "
          "the agent's plan, valued exactly on the true model, is within epsilon of V_T ('-': "
          "not within the episodes run); return 2nd half: the mean return of the last "
          f"{episodes - episodes // 2} episodes; steps: observed transitions (the agent's and "
          "the teacher's); steps/s excludes that valuation. Below, per (file, agent): mean "
          "(max) traces, the runs whose plan came within epsilon of V_T, the second half's "
          "return over V_T, steps/s and seconds per episode (a run that reaches its goal "
          "sooner has fewer steps per replan: compare both).\n")
    print(f"{'file':<34} {'agent':>13} {'seeds':>5} {'traces (max)':>12} {'reached':>7} "
          f"{'return 2nd half / V_T':>21} {'steps/s':>8} {'s/episode':>9}")
    for (name, agent), rows in summary.items():
        v_t = float(rows[0]["v_t"])
        late = float(np.mean([r["late_return"] for r in rows]))
        rate = float(np.mean([r["rate"] for r in rows]))
        traces = [int(r["traces"]) for r in rows]
        reached = sum(r["reach"] is not None for r in rows)
        per_episode = float(np.mean([r["steps"] / r["rate"] for r in rows])) / episodes
        print(f"{name:<34} {agent:>13} {len(rows):>5} "
              f"{np.mean(traces):>6.1f} ({max(traces):>3}) {reached:>4}/{len(rows):<2} "
              f"{late / v_t if v_t else float('nan'):>21.2f} {rate:>8.0f} {per_episode:>9.3f}")
    for label, ok in ((f"set-up at most 2 s: worst {worst_setup:.2f} s", worst_setup <= 2),
                      (f"set-up peak at most 300 MiB: worst {worst_mib:.0f} MiB",
                       worst_mib <= 300),
                      (f"at least 1,000 steps/s: worst {worst_rate:.0f}", worst_rate >= 1000)):
        print(f"target {label}: {'met' if ok else 'MISSED'}")


ISSUE_17 = {
    "lift p3": ("lift", "p3", "rushed-half"),
    "lift p5 (low goal)": ("lift", "p5", "rushed-half"),
    "gripper p2": ("gripper", "p2", "risky-half"),
}
LEARNING = FIXTURES / "learning"


def issue_run(label: str, agent_name: str, episodes: int, seed: int,
              overrides: dict[str, object]) -> dict[str, float | int | None]:
    """One seed of one agent on one of issue 17's domains, default settings."""
    from strips_apprentice.solving import solve_problem

    folder, problem, teacher_name = ISSUE_17[label]
    loaded = load(LEARNING / folder / "domain.pddl", LEARNING / folder / f"{problem}.pddl")
    assert loaded.problem is not None
    gamma, horizon = planning_settings(loaded.problem)
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma, horizon)
    teacher = Teacher(env, load_teacher(LEARNING / folder / f"{teacher_name}.teacher", loaded))
    v_t = teacher.value()
    v_star = solve_problem(loaded, gamma=gamma, horizon=horizon).value
    agent = Agent(env, AgentSettings.preset(agent_name, **overrides))
    values: list[float] = []
    judging = 0.0

    def judge(_: object) -> None:
        nonlocal judging
        begin = time.perf_counter()
        values.append(policy_value(agent))
        judging += time.perf_counter() - begin

    begin = time.perf_counter()
    records = run(agent, teacher, ProtocolSettings("value"), episodes,
                  np.random.default_rng(seed), judge)
    seconds = time.perf_counter() - begin - judging
    first = records[0]
    assert first.trace_threshold is not None
    epsilon = (v_t - first.trace_threshold) * 2  # k = 2: the threshold is V_T - epsilon/2
    reach = next((i + 1 for i, v in enumerate(values) if v >= v_t - epsilon), None)
    return {"v_t": v_t, "v_star": v_star, "epsilon": epsilon,
            "traces": sum(r.trace for r in records), "reach": reach,
            "last5": float(np.mean([r.return_ for r in records[-5:]])),
            "cumulative": float(sum(r.return_ for r in records)),
            "at_v_star": int(values[-1] >= v_star - epsilon),
            "rate": agent.counts.steps / seconds}


def issue_table(seeds: int, episodes: int, dead_ends: bool) -> None:
    header = (f"{'domain':<19} {'agent':>17} {'V*':>6} {'V_T':>6} {'eps':>6} {'traces':>6} "
              f"{'[min,max]':>9} {'reach ep':>8} {'last5 ret':>9} {'cumul':>7} "
              f"{'at V*':>5} {'steps/s':>8}")
    print(header)
    print("-" * len(header))
    agents: list[tuple[str, str, dict[str, object]]] = [
        ("kwik", "kwik", {}), ("mbp", "mbp", {}), ("kwik-mbp", "kwik-mbp", {})]
    if dead_ends:
        agents.append(("kwik-mbp dead-ends", "kwik-mbp", {"explore_dead_ends": True}))
    for label in ISSUE_17:
        for name, preset, overrides in agents:
            rows = [issue_run(label, preset, episodes, seed, overrides) for seed in range(seeds)]
            traces = [int(r["traces"] or 0) for r in rows]
            reached = [r["reach"] for r in rows if r["reach"] is not None]
            reach = f"{np.median(reached):g}" if reached else "-"
            if 0 < len(reached) < len(rows):
                reach += f" ({len(reached)})"
            r0 = rows[0]
            print(f"{label:<19} {name:>17} {r0['v_star']:>6.2f} {r0['v_t']:>6.2f} "
                  f"{r0['epsilon']:>6.3g} {np.mean(traces):>6.1f} "
                  f"{f'[{min(traces)},{max(traces)}]':>9} {reach:>8} "
                  f"{np.mean([r['last5'] for r in rows]):>9.2f} "
                  f"{np.mean([r['cumulative'] for r in rows]):>7.0f} "
                  f"{sum(int(r['at_v_star'] or 0) for r in rows):>3}/{len(rows)} "
                  f"{np.mean([r['rate'] for r in rows]):>8.0f}")
    print(f"\n{seeds} seeds x {episodes} episodes, default settings (the value protocol, k = 2). "
          "reach ep: median first episode whose plan is within epsilon of V_T (in brackets: "
          "the seeds that got there, where not all); cumul: mean cumulative return; at V*: "
          "seeds whose last plan is within epsilon of V*.")


TRANSFER_EPISODES_ON_TARGET = 5
_IPPC = Path(__file__).resolve().parents[2] / "shared" / "corpus" / "ippc" / "ippc2006"
IPPC_BLOCKS_P01 = f"{_IPPC / 'blocksworld' / 'domain.pddl'}:{_IPPC / 'blocksworld' / 'p01.pddl'}"
"""Table 4's competition file (103,120 states): the shared corpus beside the checkout."""


def transfer_worker(problem: str, agent_name: str, learners: str, seed: int
                    ) -> dict[str, object]:
    """5 episodes on blocksworld ``problem`` from saved ``learners`` ('-': a fresh agent), the
    defaults of ``learn`` otherwise, in this process."""
    start = time.perf_counter()
    loaded = (load(*problem.split(":")) if ":" in problem  # a competition file: DOMAIN:PROBLEM
              else load("blocksworld", problem))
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
    return {"states": len(env.states), "layout": "dense" if env.dense else "sparse",
            "rows": env.n_rows, "setup": setup, "setup_mib": setup_peak, "v_t": v_t,
            "epsilon": settings.tolerance, "traces": sum(r.trace for r in records),
            "mean": mean, "within": mean >= v_t - settings.tolerance, "seconds": seconds,
            "rate": agent.counts.steps / seconds, "peak_mib": peak_mib()}


def transfer_row(problem: str, name: str, start: str, learners: str, seed: int) -> None:
    out = subprocess.run([sys.executable, __file__, "--transfer-worker", problem, name,
                          learners, str(seed)], check=True, capture_output=True,
                         text=True).stdout
    r = json.loads(out.strip().splitlines()[-1])
    label = problem if ":" not in problem else Path(problem.split(":")[1]).stem
    if "refused" in r:
        print(f"{label:>7} {name:>8} {start:>9} refused after {r['setup']:.1f} s at "
              f"{r['setup_mib']:.0f} MiB: {r['refused'][:150]}...")
        return
    print(f"{label:>7} {name:>8} {start:>9} {r['states']:>7,} {r['layout']:>6} "
          f"{r['rows']:>9,} {r['setup']:>7.1f} {r['setup_mib']:>9.0f} {r['v_t']:>6.3g} "
          f"{r['epsilon']:>5.3g} {r['traces']:>6} {r['mean']:>8.3g} "
          f"{'yes' if r['within'] else 'no':>6} {r['seconds']:>6.1f} {r['rate']:>7.0f} "
          f"{r['peak_mib']:>8.0f}")


def transfer_table(problems: list[str], episodes: int, seed: int, files: list[str]) -> None:
    import tempfile

    header = (f"{'problem':>7} {'agent':>8} {'start':>9} {'states':>7} {'layout':>6} "
              f"{'rows':>9} {'setup s':>7} {'setup MiB':>9} {'V_T':>6} {'eps':>5} "
              f"{'traces':>6} {'mean ret':>8} {'in eps':>6} {'run s':>6} {'steps/s':>7} "
              f"{'peak MiB':>8}")
    print(header)
    print("-" * len(header))
    loaded = load("blocksworld", "p4")
    assert loaded.problem is not None
    gamma, horizon = planning_settings(loaded.problem)
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma, horizon)
    teacher = Teacher(env, load_teacher(None, loaded))
    with tempfile.TemporaryDirectory() as folder:
        saved = {}
        for name in ("kwik-mbp", "mbp", "kwik"):
            agent = Agent(env, AgentSettings.preset(name))
            run(agent, teacher, ProtocolSettings("value").resolved(env.bounds), episodes,
                np.random.default_rng(seed))
            saved[name] = str(agent.save_learners(Path(folder) / f"{name}.json"))
        for problem in problems:
            for name in ("kwik-mbp", "mbp", "kwik"):
                for start, learners in (("fresh", "-"), (f"p4 x{episodes}", saved[name])):
                    transfer_row(problem, name, start, learners, seed)
    for file in files:  # competition files: a fresh agent of the defaults
        transfer_row(file, "kwik-mbp", "fresh", "-", seed)
    print(f"\nlearners saved after {episodes} episodes on p4 (seed {seed}), then "
          f"{TRANSFER_EPISODES_ON_TARGET} episodes per row, the defaults of learn (the shipped "
          "teacher, the value protocol, epsilon 10% of the value range); in eps: the mean "
          "return within epsilon of V_T(s0). layout: the learning environment's (dense: a row "
          "per (state, action) pair; sparse: a row per pair that applies, two per state for "
          "the rest); the competition files, a fresh agent of the defaults.")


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
    parser.add_argument("--tables", type=int, nargs="+", default=[1, 2, 3, 4], choices=[1, 2, 3, 4])
    parser.add_argument("--seeds", type=int, default=5, help="seeds per agent in Table 3")
    parser.add_argument("--issue-episodes", type=int, default=40,
                        help="episodes per seed in Table 3")
    parser.add_argument("--dead-ends", action=argparse.BooleanOptionalAction, default=True,
                        help="Table 3 also runs KWIK-MBP with explore_dead_ends")
    parser.add_argument("--transfer-problems", nargs="+", default=["p5", "p6", "p8"])
    parser.add_argument("--transfer-episodes", type=int, default=30,
                        help="episodes on p4 before the learners are saved (Table 4)")
    parser.add_argument("--scale-files", nargs="*", default=[IPPC_BLOCKS_P01],
                        help="Table 4's competition files, as DOMAIN:PROBLEM (default: the "
                             "IPPC-2006 blocksworld p01)")
    parser.add_argument("--wild-episodes", type=int, default=40,
                        help="episodes per agent on the competition files (Table 2)")
    parser.add_argument("--wild-seeds", type=int, default=3,
                        help="seeds 0, 1, ... per file and agent (Table 2)")
    parser.add_argument("--wild-agents", nargs="+", default=list(WILD_AGENTS),
                        choices=list(WILD_AGENTS), help="Table 2's agents")
    parser.add_argument("--wild-files", nargs="+", default=[""],
                        help="Table 2's files: those whose name holds one of these words "
                             "(default: all)")
    args = parser.parse_args()
    if args.every_step_episodes is None:
        args.every_step_episodes = args.episodes
    if 1 in args.tables:
        blocks_table(args)
    if 2 in args.tables:
        if 1 in args.tables:
            print()
        wild_table(args.wild_episodes, args.wild_seeds, args.wild_agents, args.wild_files)
    if 3 in args.tables:
        if {1, 2} & set(args.tables):
            print()
        issue_table(args.seeds, args.issue_episodes, args.dead_ends)
    if 4 in args.tables:
        if {1, 2, 3} & set(args.tables):
            print()
        transfer_table(args.transfer_problems, args.transfer_episodes, args.seed,
                       args.scale_files)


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
