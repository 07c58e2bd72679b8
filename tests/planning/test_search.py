"""Heuristic search from s0 (ILAO*, LRTDP) against value iteration on the whole reachable MDP.

Every planner must agree with value iteration to 1e-6 on V*(s0), over finite, discounted and SSP
criteria, on the shipped and IPPC files small enough for both; the greedy policy it returns,
evaluated exactly on its closed explicit graph, must be as good; and its values must stay upper
bounds (admissible heuristics, monotone backups).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from strips_apprentice import ArrayMDP, PlanningError, evaluate_policy, ground, load, solve
from strips_apprentice.errors import GroundingError, LanguageWarning
from strips_apprentice.grounding import GroundTask, reachable_mdp
from strips_apprentice.grounding.successors import Successors
from strips_apprentice.planning.heuristics import HMax, RewardBounds, value_bound
from strips_apprentice.planning.search import (
    ArrayModel,
    SearchResult,
    TaskModel,
    heuristic_of,
    ilao,
    lrtdp,
)

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "domains" / "blocksworld"
IPPC = ROOT / "tests" / "fixtures" / "ippc"
TIRE = IPPC / "ippc2008" / "triangle-tireworld"
EPSILON = 1e-10
AGREE = 1e-6

FILES = {
    "shipped-p3": (SHIPPED / "domain.pddl", SHIPPED / "p3.pddl"),
    "shipped-p4": (SHIPPED / "domain.pddl", SHIPPED / "p4.pddl"),
    "shipped-p5": (SHIPPED / "domain.pddl", SHIPPED / "p5.pddl"),
    "tire-p01": (TIRE / "p01.pddl", None),
    "tire-p02": (TIRE / "p02.pddl", None),
    "tire-p02-step-reward": (TIRE / "p02-step-reward.pddl", None),
    "zenotravel-p01": (IPPC / "ippc2006" / "zenotravel" / "domain.pddl",
                       IPPC / "ippc2006" / "zenotravel" / "p01.pddl"),
}
LATE_DEAD_ENDS = {"fragile-p8": (ROOT / "tests" / "fixtures" / "search" / "fragile-corridor.pddl",
                                 None)}
"""Dead ends without rows whose heuristic value is not 0 (tests/fixtures/search)."""
CRITERIA = {"finite": (1.0, 10.0), "discounted": (0.9, math.inf), "ssp": (1.0, math.inf)}


def _ilao(*args: Any, rng: np.random.Generator | None = None, **kwargs: Any) -> SearchResult:
    """ILAO* called as LRTDP is: it draws nothing, so the generator is dropped."""
    return ilao(*args, **kwargs)


PLANNERS = {"lao": _ilao, "lrtdp": lrtdp}


@functools.cache
def task_of(name: str) -> GroundTask:
    domain, problem = {**FILES, **LATE_DEAD_ENDS}[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LanguageWarning)  # tireworld repeats an init atom
        loaded = load(domain, problem) if problem else load(domain)
    assert loaded.problem is not None
    return ground(loaded.domain, loaded.problem)


@functools.cache
def optimum(name: str, criterion: str) -> float:
    gamma, horizon = CRITERIA[criterion]
    mdp = reachable_mdp(task_of(name)).mdp
    return solve(mdp, gamma, horizon, EPSILON).value(0)


def policy_graph(result: SearchResult) -> set[int]:
    """The nodes of the returned policy's graph from s0."""
    mdp, policy = result.mdp, result.solution.policy
    reached, frontier = {0}, [0]
    while frontier:
        state = frontier.pop()
        if policy[state] >= 0:
            for entry in mdp.entries_of(int(policy[state])):
                nxt = int(mdp.next_state[entry])
                if nxt not in reached:
                    reached.add(nxt)
                    frontier.append(nxt)
    return reached


def policy_value(result: SearchResult, gamma: float, horizon: float) -> float:
    """V_pi(s0) of the returned policy, exactly, on the part of the explicit graph it reaches
    from s0 (all expanded: the graph is closed under pi). Off that part the greedy rows of an
    SSP need not be proper, so it is cut out first."""
    mdp, policy = result.mdp, result.solution.policy
    reached = policy_graph(result)
    order = sorted(reached)
    index = {s: i for i, s in enumerate(order)}
    table = {index[s]: {0: [(float(mdp.probability[e]), index[int(mdp.next_state[e])],
                             float(mdp.reward[e])) for e in mdp.entries_of(int(policy[s]))]}
             for s in order if policy[s] >= 0}
    sub = ArrayMDP.from_table(table, n_states=len(order))
    rows = np.array([sub.state_ptr[i] if i in table else -1 for i in range(len(order))],
                    dtype=np.int32)
    return float(evaluate_policy(sub, rows, gamma, horizon)[0])


def has_cost(name: str) -> bool:
    return task_of(name).step_reward < 0


@pytest.mark.parametrize("planner", PLANNERS)
@pytest.mark.parametrize("criterion", CRITERIA)
@pytest.mark.parametrize("name", [*FILES, *LATE_DEAD_ENDS])
def test_search_agrees_with_value_iteration(name: str, criterion: str, planner: str) -> None:
    gamma, horizon = CRITERIA[criterion]
    model = TaskModel(Successors(task_of(name)))
    run = functools.partial(PLANNERS[planner], model, gamma, horizon, EPSILON, "hmax",
                            rng=np.random.default_rng(0))
    # an SSP without costs here pays only on entering the goal: the goal-probability search
    result = run(dead_end_penalty=500.0 if criterion == "ssp" else None)
    best = optimum(name, criterion)
    value = result.solution.value(0)
    assert value == pytest.approx(best, abs=AGREE)
    assert value >= best - 1e-9  # an upper bound all the way
    assert policy_value(result, gamma, horizon) == pytest.approx(best, abs=AGREE)
    stats = result.stats
    reachable = reachable_mdp(task_of(name)).mdp.n_states
    assert stats.states_expanded <= stats.states_generated <= reachable
    assert stats.residual <= stats.threshold


def test_lao_expands_a_fraction_of_the_reachable_space() -> None:
    task = task_of("shipped-p5")
    reachable = reachable_mdp(task).mdp.n_states
    model = TaskModel(Successors(task))
    hmax = ilao(model, 1.0, math.inf, EPSILON, "hmax")
    blind = ilao(model, 1.0, math.inf, EPSILON, "blind")
    assert hmax.solution.value(0) == pytest.approx(blind.solution.value(0), abs=AGREE)
    assert hmax.stats.states_expanded < reachable / 10  # 37 of 866
    assert hmax.stats.states_expanded < blind.stats.states_expanded


def test_finite_horizon_nodes_carry_the_steps_to_go() -> None:
    result = ilao(TaskModel(Successors(task_of("shipped-p4"))), 1.0, 6, EPSILON)
    togo = result.node_togo
    assert togo[0] == 6 and togo.min() >= 0
    mdp = result.mdp
    # every transition goes one step down
    sources = mdp.row_state[np.repeat(np.arange(mdp.n_rows), np.diff(mdp.row_ptr))]
    assert np.all(togo[mdp.next_state] == togo[sources] - 1)
    assert result.stats.nodes > result.stats.states_generated


def test_lrtdp_is_reproducible_from_its_seed() -> None:
    model = TaskModel(Successors(task_of("shipped-p5")))
    a, b = (lrtdp(model, 0.9, math.inf, 1e-6, rng=np.random.default_rng(3)) for _ in range(2))
    assert dataclasses.replace(a.stats, seconds=0) == dataclasses.replace(b.stats, seconds=0)
    assert np.array_equal(a.solution.values, b.solution.values)


def greedy_values(result: SearchResult) -> dict[bytes, float]:
    """V of every state of the returned policy's graph from s0, by state row."""
    values = result.solution.values
    reached = policy_graph(result)
    return {result.states[s].tobytes() + bytes([int(result.node_togo[s]) & 255]):
            float(values[s]) for s in reached}


@pytest.mark.parametrize(("name", "criterion"), [
    ("fragile-p8", "discounted"),  # dead ends without rows, h > 0: marked when LRTDP meets them
    ("fragile-p8", "finite"),
    ("tire-p02", "discounted"),  # dead ends without rows, h = 0
    ("tire-p02", "finite"),
    ("tire-p02-step-reward", "ssp"),  # dead ends self-loop on the step cost
    ("shipped-p5", "ssp"),
])
def test_lrtdp_batches_change_no_trial(name: str, criterion: str,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """Expanding other tips with the node a trial meets (fewer calls, more states) leaves the
    trials as they were with one state per call, seed for seed: the same number of trials,
    V(s0) and the values on the policy's graph bit for bit. A dead end found in a batch is
    marked only when LRTDP meets it (before, it would still have been unexpanded)."""
    from strips_apprentice.planning.search import graph
    lrtdp_module = importlib.import_module("strips_apprentice.planning.search.lrtdp")
    gamma, horizon = CRITERIA[criterion]
    marked: list[int] = []
    mark = graph.Search.mark_dead_one
    monkeypatch.setattr(graph.Search, "mark_dead_one",
                        lambda self, node: (marked.append(node), mark(self, node))[1])

    def run(batch: int) -> tuple[SearchResult, TaskModel]:
        monkeypatch.setattr(lrtdp_module, "BATCH", batch)
        model = TaskModel(Successors(task_of(name)))
        return lrtdp(model, gamma, horizon, 1e-8, rng=np.random.default_rng(5),
                     dead_end_penalty=500.0 if criterion == "ssp" else None), model

    (one, one_model), (batched, batched_model) = run(1), run(64)
    assert batched.stats.iterations == one.stats.iterations
    assert batched.solution.value(0) == one.solution.value(0)
    assert greedy_values(batched) == greedy_values(one)
    assert batched_model.rounds < one_model.rounds  # fewer calls
    assert batched.stats.states_expanded >= one.stats.states_expanded
    if name in ("fragile-p8", "tire-p02"):
        assert marked  # some batch held a dead end that a trial met later


@pytest.mark.slow
def test_lrtdp_agrees_with_ilao_on_triangle_tireworld_p03_with_dead_ends(
        tmp_path: Path) -> None:
    """IPPC-2008 triangle tireworld p03 as an SSP (a cost of 1 per step, dead-end penalty 500):
    LRTDP's batched expansions find ILAO*'s V(s0), and the same seed gives the same result."""
    text = (TIRE / "p03.pddl").read_text()
    at = text.lower().index("(:action")
    problem = tmp_path / "p03-step-reward.pddl"
    problem.write_text(text[:at] + "(:step-reward -1)\n  " + text[at:])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loaded = load(problem)
    task = ground(loaded.domain, loaded.require_problem())
    best = ilao(TaskModel(Successors(task)), 1.0, math.inf, 1e-6, dead_end_penalty=500.0)
    runs = [lrtdp(TaskModel(Successors(task)), 1.0, math.inf, 1e-6, dead_end_penalty=500.0,
                  rng=np.random.default_rng(0)) for _ in range(2)]
    assert runs[0].solution.value(0) == pytest.approx(best.solution.value(0), abs=1e-5)
    assert dataclasses.replace(runs[0].stats, seconds=0) == \
        dataclasses.replace(runs[1].stats, seconds=0)
    assert np.array_equal(runs[0].solution.values, runs[1].solution.values)


@pytest.mark.parametrize("planner", ["lao", "lrtdp"])
def test_search_stops_at_its_memory_budget(planner: str) -> None:
    """The search's arrays and its Python objects are counted against ``max_memory`` before
    they grow: a budget too small (32 KiB; ILAO*'s whole graph here holds about 57 KiB)
    stops it with the count reached; one large enough changes nothing."""
    model = TaskModel(Successors(task_of("shipped-p5")))
    search = PLANNERS[planner]
    with pytest.raises(GroundingError, match=r"out of memory budget: the search generated "
                                             r"[\d,]+ states, about .* held, .* over "
                                             r"--max-memory 32\.0 KiB; raise --max-memory, "
                                             r"try another heuristic or solve a smaller problem"):
        search(model, 1.0, 10.0, EPSILON, rng=np.random.default_rng(0), max_memory=32 << 10)
    free, bounded = (search(model, 1.0, 10.0, EPSILON, rng=np.random.default_rng(0),
                            max_memory=budget) for budget in (None, 1 << 30))
    assert dataclasses.replace(free.stats, seconds=0) == \
        dataclasses.replace(bounded.stats, seconds=0)
    assert np.array_equal(free.solution.values, bounded.solution.values)


def test_the_finite_horizon_graph_holds_under_a_kilobyte_per_generated_state(
        tmp_path: Path) -> None:
    """Issue 19 item 2, by the memory budget's own count (not the RSS): a node (state, steps
    to go) keeps only its value, greedy row and flags, its state's rows and entries stored
    once. Before, every node copied them and had a dict entry and a list of successors:
    about 600 B per node, some 17 KB per generated state here (28 nodes per state)."""
    from strips_apprentice.generators import GENERATORS

    problem = tmp_path / "b5.pddl"  # generate blocksworld --size 5
    problem.write_text(GENERATORS["blocksworld"](5, np.random.default_rng(0)))
    loaded = load(SHIPPED / "domain.pddl", problem)
    task = ground(loaded.domain, loaded.require_problem())
    result = ilao(TaskModel(Successors(task)), 1.0, 40, EPSILON)
    stats = result.stats
    assert stats.nodes > 20 * stats.states_generated  # many stages of each state
    assert stats.held < 1024 * stats.states_generated, stats.held / stats.states_generated


# ---------------------------------------------------------------------- any ArrayMDP
def random_mdp(seed: int, n: int = 16, actions: int = 3) -> ArrayMDP:
    rng = np.random.default_rng(seed)
    table: dict[int, dict[int, list[tuple[float, int, float]]]] = {}
    for s in range(n - 2):  # the last two states are terminal
        table[s] = {}
        for a in range(actions):
            targets = rng.choice(n, size=3, replace=False)
            p = rng.dirichlet(np.ones(3))
            table[s][a] = [(float(q), int(t), float(-rng.integers(1, 4)))
                           for q, t in zip(p, targets, strict=True)]
    return ArrayMDP.from_table(table, n_states=n)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("criterion", CRITERIA)
@pytest.mark.parametrize("heuristic", ["hmax", "blind"])
@pytest.mark.parametrize("planner", PLANNERS)
def test_search_on_random_array_mdps(planner: str, heuristic: str, criterion: str,
                                     seed: int) -> None:
    gamma, horizon = CRITERIA[criterion]
    mdp = random_mdp(seed)
    best = solve(mdp, gamma, horizon, 1e-9).value(0)
    result = PLANNERS[planner](ArrayModel(mdp), gamma, horizon, 1e-9, heuristic,
                               dead_end_penalty=500.0, rng=np.random.default_rng(seed))
    assert result.solution.value(0) == pytest.approx(best, abs=AGREE)


# ---------------------------------------------------------------------- heuristics
def test_hmax_is_a_lower_bound_on_the_steps_to_the_goal() -> None:
    task = task_of("shipped-p4")
    g = reachable_mdp(task)
    steps = HMax(task).steps(g.states)
    exact = heuristic_of(ArrayModel(g.mdp), "hmax").steps(
        np.arange(g.mdp.n_states, dtype=np.uint64)[:, None])
    assert np.all(steps <= exact)
    assert np.all((steps == 0) == g.mdp.goal)
    assert steps.max() >= 2  # informative, not blind


def _hmax_by_sets(task: GroundTask, row: np.ndarray) -> float:
    """h_max of one state row by its definition, on Python integers as atom sets: the first
    layer of the relaxed reachability from the state in which the positive goal atoms hold."""
    def bits(words: np.ndarray) -> int:
        return sum(int(w) << (64 * k) for k, w in enumerate(words))

    h = HMax(task)
    if task.is_goal(row[None, :])[0]:
        return 0.0
    actions = [(bits(p), bits(a)) for p, a in zip(h._pre, h._add, strict=True)]
    goal, reached, layer = bits(h._goal), bits(row), 0
    while True:
        layer += 1
        grown = reached
        for pre, add in actions:
            if pre & reached == pre:
                grown |= add
        if grown & goal == goal:
            return float(layer)
        if grown == reached:
            return math.inf
        reached = grown


@pytest.mark.parametrize("name", ["shipped-p4", "tire-p02", "zenotravel-p01"])
def test_hmax_matches_its_definition_on_every_reachable_state(name: str) -> None:
    # batches in which actions leave the arrays at different layers, and single states
    task = task_of(name)
    rows = reachable_mdp(task).states
    expected = [_hmax_by_sets(task, row) for row in rows]
    h = HMax(task)
    assert h.steps(rows).tolist() == expected
    assert [h.steps(row[None, :])[0] for row in rows[:50]] == expected[:50]
    rng = np.random.default_rng(0)  # states no action reaches: random atom sets
    noise = rows[rng.integers(len(rows), size=200)] ^ rng.integers(
        0, 2**63, size=(200, rows.shape[1]), dtype=np.uint64) & rows.max(axis=0)
    assert h.steps(noise).tolist() == [_hmax_by_sets(task, row) for row in noise]


@pytest.mark.parametrize("gamma, togo", [(1.0, 10.0), (0.9, math.inf), (0.5, 3.0)])
def test_value_bound_is_the_best_trajectory_of_its_kind(gamma: float, togo: float) -> None:
    # a path of exactly L steps, each paying -1, then the goal reward 5 on the last one
    bounds = RewardBounds(step=-1.0, goal=4.0)
    for length in (1, 2, 3, 8):
        direct = sum(-gamma**i for i in range(length - 1)) + gamma ** (length - 1) * 4.0
        never = sum(-gamma**i for i in range(int(min(togo, 500))))
        expected = max(direct, never) if length <= togo else never
        got = float(value_bound(np.array([length]), togo, gamma, bounds)[0])
        assert got == pytest.approx(expected, abs=1e-9)
    assert value_bound(np.array([math.inf]), math.inf, 1.0, bounds, penalty=50.0)[0] == -50.0
    with pytest.raises(PlanningError, match="no admissible"):
        value_bound(np.array([1.0]), math.inf, 1.0, RewardBounds(1.0, 1.0))


def test_auto_enumerates_where_its_search_passes_its_rounds(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from strips_apprentice import solving
    from strips_apprentice.planning import planners

    monkeypatch.setattr(solving, "PROBE_STATES", 20)
    searched = solving.solve_problem("blocksworld", "p4", horizon=math.inf)  # 125 states
    assert searched.planner == "lao" and searched.search is not None
    # past the budget, likewise; where vi's enumeration does not fit either, both say where
    # they stopped, located at the problem
    with pytest.raises(GroundingError, match=(
            r"p4\.pddl:1:1: error: auto: out of memory budget: the search generated [\d,]+ "
            r"states, .*; then value iteration: out of memory budget: [\d,]+ reachable states "
            r"found within \d+ steps of the initial state, .* over --max-memory 32\.0 KiB; "
            "raise --max-memory")):
        solving.solve_problem("blocksworld", "p4", horizon=math.inf, max_memory=32 << 10)
    monkeypatch.setattr(planners, "AUTO_SEARCH_ROUNDS", 5)
    switched = solving.solve_problem("blocksworld", "p4", horizon=math.inf)
    assert switched.planner == "vi" and switched.search is None
    assert switched.ground_mdp.mdp.n_states == 125  # the whole reachable MDP
    assert ("the search expanded 5 states in 5 rounds of expansion, its cap: switched to vi"
            in switched.planner_reason)
    for report in (searched, switched):
        assert report.value == pytest.approx(-10.0, abs=1e-5)
        assert report.first_action == "(pickup b1 b4)"


# ---------------------------------------------------------------------- goal probability
def trap_mdp(dead_end: bool) -> ArrayMDP:
    """Only the goal pays (10 on entering state 2); every other reward is 0, so "loop" (state 0
    to itself) and "wait" (state 1 to itself) are zero-reward traps an optimistic search can
    stall in: they keep the bound 10 as a fixed point. The goal is reached with probability 1
    (V* = 10) unless ``dead_end``, where "go" drops into the dead end 3 half the time instead
    of going back to 0 (P* = 1/2, V* = 5)."""
    back = 3 if dead_end else 0
    table = {0: {0: [(1.0, 0, 0.0)], 1: [(0.5, 1, 0.0), (0.5, back, 0.0)]},
             1: {0: [(1.0, 1, 0.0)], 1: [(1.0, 2, 10.0)]},
             3: {0: [(1.0, 3, 0.0)]}}
    return ArrayMDP.from_table(table, n_states=4)


@pytest.mark.parametrize("planner", PLANNERS)
def test_goal_probability_search_escapes_zero_reward_traps(planner: str) -> None:
    mdp = trap_mdp(dead_end=False)
    model = ArrayModel(mdp)
    assert model.goal_reward_only and model.goal_reward == 10.0
    result = PLANNERS[planner](model, 1.0, math.inf, 1e-6, "hmax", dead_end_penalty=500.0,
                               rng=np.random.default_rng(0))
    assert result.solution.value(0) == pytest.approx(10.0, abs=1e-6)
    assert result.solution.value(0) <= 10.0  # a lower bound: the policy's own goal probability
    # the greedy policy leaves both traps: "go" in state 0, "finish" in state 1
    names = [result.mdp.action_names[result.mdp.row_action[int(result.solution.policy[n])]]
             for n in range(2)]
    assert names == [mdp.action_names[1]] * 2
    assert policy_value(result, 1.0, math.inf) == pytest.approx(10.0, abs=1e-6)
    assert result.solution.goal_probability is not None
    assert result.solution.goal_probability[0] >= 1 - 1e-7
    # value iteration from 0 (the least fixed point) agrees
    assert solve(mdp, 1.0, math.inf, 1e-9).value(0) == pytest.approx(10.0, abs=1e-6)


def test_goal_probability_search_reports_an_open_gap() -> None:
    mdp = trap_mdp(dead_end=True)
    assert solve(mdp, 1.0, math.inf, 1e-9).value(0) == pytest.approx(5.0, abs=1e-6)
    with pytest.raises(PlanningError, match=r"probability 0\.5\b.*bound is 1"):
        ilao(ArrayModel(mdp), 1.0, math.inf, 1e-6, "hmax", dead_end_penalty=500.0)


def test_goal_count_guides_without_bounding() -> None:
    from strips_apprentice.planning.heuristics import GoalCount

    task = task_of("shipped-p4")
    g = reachable_mdp(task)
    count = GoalCount(task).steps(g.states)
    assert np.all((count == 0) == g.mdp.goal)
    goal_atoms = len(task.goal.pos_bits)
    assert count.max() <= goal_atoms and count.min() == 0 and np.all(count[~g.mdp.goal] >= 1)


@pytest.mark.parametrize("name", ["shipped-p4", "tire-p02", "zenotravel-p01", "ex-bw-p01"])
def test_plain_actions_expand_as_one_call_per_action(name: str) -> None:
    files = {**FILES, "ex-bw-p01": (IPPC / "ippc2008" / "ex-blocksworld-fixed" / "p01.pddl",
                                    None)}
    domain, problem = files[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LanguageWarning)
        loaded = load(domain, problem) if problem else load(domain)
    assert loaded.problem is not None
    task = ground(loaded.domain, loaded.problem)
    rows = reachable_mdp(task).states
    rows = rows[~task.is_goal(rows)][:400]
    fast, slow = Successors(task), Successors(task)
    slow._plain.column_of[:] = -1  # every action through its own call
    a, b = fast.expand(rows), slow.expand(rows)
    for field in dataclasses.fields(a):
        assert np.array_equal(getattr(a, field.name), getattr(b, field.name)), field.name


@pytest.mark.slow
@pytest.mark.parametrize("planner", PLANNERS)
def test_ippc2008_blocksworld_p05_reaches_the_goal_to_epsilon(planner: str) -> None:
    from strips_apprentice.solving import solve_problem

    # 10 blocks, no costs, goal reward 1: the goal probability (the competition's score);
    # the reachable space is far beyond enumeration (vi stops at its 2,000,000 states)
    report = solve_problem(IPPC / "ippc2008" / "blocksworld" / "p05.pddl", gamma=1.0,
                           horizon=math.inf, planner=planner, epsilon=1e-3)
    assert 1 - 1e-3 <= report.value <= 1.0
    assert report.goal_probability == pytest.approx(report.value)
    assert report.search is not None and report.search.states_expanded < 20_000
    rollouts = report.simulate(200, np.random.default_rng(0))
    assert rollouts.reached_goal.mean() >= 0.95  # P(goal) >= 0.999: all but a few of 200


def test_a_task_model_reports_the_states_expanded_as_the_search_goes() -> None:
    loaded = load("blocksworld", "p4")
    seen: list[int] = []
    model = TaskModel(Successors(ground(loaded.domain, loaded.require_problem())), seen.append)
    result = ilao(model, 1.0, math.inf)
    assert seen and seen == sorted(seen) and len(set(seen)) == len(seen)  # growing
    assert seen[-1] == result.stats.states_expanded


@pytest.mark.parametrize("words", [1, 3])
def test_the_state_table_finds_the_same_ids_one_by_one_and_batched(
        words: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """The search's hash table of state ids answers a few rows in Python (probing one at a
    time, the hash mod 2**64) and many in numpy: both find every row entered, and no other,
    whichever way the rows went in (growing the table on the way)."""
    from strips_apprentice.grounding.budget import MemoryBudget
    from strips_apprentice.planning.search import arrays

    rng = np.random.default_rng(words)
    memory = arrays.Memory(MemoryBudget(None))
    rows = arrays.Grow(np.uint64, words, memory=memory)
    table = arrays.StateTable(rows, 1 << 20, memory)
    pool = np.unique(rng.integers(0, 1 << 63, size=(4000, words), dtype=np.uint64)
                     * np.uint64(3), axis=0)  # the top bit set in some words
    rng.shuffle(pool)
    entered = 0
    for size in [*rng.integers(1, 40, size=60), 300, 700]:  # both insertion paths
        start = rows.extend(pool[entered:entered + size])
        table.add(start, int(size))
        entered += int(size)
    queries = pool[rng.permutation(min(len(pool), entered + 500))]
    few = np.concatenate([table.find(queries[i:i + 7]) for i in range(0, len(queries), 7)])
    monkeypatch.setattr(arrays, "FEW_ROWS", 0)
    batched = table.find(queries)
    assert np.array_equal(few, batched)
    known = batched >= 0
    assert known.sum() == entered
    assert np.array_equal(rows.data[batched[known]], queries[known])
