"""Files no one here wrote (tests/fixtures/corpus, each folder with its origin and licence): every
one loads (or is refused with a located error naming what is unsupported), and the planner's
V*(s0) agrees with a breadth-first search of this test's own (deterministic tasks: the optimal
plan length) or with the reference planner of tests/reference_planner.py (probabilistic ones)."""

from __future__ import annotations

import heapq
import math
import re
import warnings
from collections import deque
from dataclasses import replace
from pathlib import Path

import pytest

from strips_apprentice.errors import GroundingError, ModelError
from strips_apprentice.grounding import GroundMDP, ground, reachable_mdp
from strips_apprentice.language import Loaded, load
from strips_apprentice.model import RewardEffect
from strips_apprentice.model.effects import walk_effect
from strips_apprentice.planning import solve
from tests.reference_planner import optimal_value
from tests.round_trip import assert_round_trip

FIXTURES = Path(__file__).parent / "fixtures"
CORPUS = FIXTURES / "corpus"
MAX_STATES = 20_000  # the size bound of the comparison
GAMMA = 0.9

# optimal plan lengths (unit costs) from the corpus README (an A* planner's)
_TABLE = re.compile(r"^\| (\w+) \| ([\d-]+) \| ([\d-]+) \| ([\d-]+) \|", re.MULTILINE)
PLAN_LENGTHS = {
    (m[1], f"task0{i}"): int(m[i + 1])
    for m in _TABLE.finditer((CORPUS / "ipc" / "README.md").read_text(encoding="utf-8"))
    for i in (1, 2, 3) if m[i + 1] != "-"}

IPC_TASKS = sorted((t.parent.name, t.stem) for t in (CORPUS / "ipc").glob("*/task*.pddl"))
PDDL_PACKAGE = CORPUS / "pddl-package"
REFUSED = {"depots-numeric-automatic": "the numeric fluent (current_load ?z) can take more than"}


def _load(domain: Path, problem: Path | None = None) -> Loaded:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load(domain, problem)


def _reachable(loaded: Loaded, max_states: int = MAX_STATES) -> GroundMDP | None:
    assert loaded.problem is not None
    try:
        return reachable_mdp(ground(loaded.domain, loaded.problem), max_states=max_states)
    except GroundingError:
        return None


def _shortest_plan(g: GroundMDP) -> int | None:
    """Breadth-first search over the reachable MDP's transitions: the fewest steps to a goal."""
    mdp = g.mdp
    seen = {mdp.initial_state: 0}
    queue = deque([mdp.initial_state])
    while queue:
        s = queue.popleft()
        if mdp.goal[s]:
            return seen[s]
        for row in range(mdp.state_ptr[s], mdp.state_ptr[s + 1]):
            for e in range(mdp.row_ptr[row], mdp.row_ptr[row + 1]):
                t = int(mdp.next_state[e])
                if t not in seen and mdp.probability[e] > 0:
                    seen[t] = seen[s] + 1
                    queue.append(t)
    return None


@pytest.mark.parametrize("domain, task", IPC_TASKS, ids=lambda x: x)
def test_ipc_task_loads_and_its_value_is_the_optimal_plan_length(domain: str, task: str) -> None:
    loaded = _load(CORPUS / "ipc" / domain / "domain.pddl",
                   CORPUS / "ipc" / domain / f"{task}.pddl")
    g = _reachable(loaded)
    if g is None:
        pytest.skip(f"more than {MAX_STATES:,} reachable states")
    length = _shortest_plan(g)
    assert length is not None and length == PLAN_LENGTHS[(domain, task)]
    value = solve(g.mdp, GAMMA, float("inf"), 1e-9).values[0]
    assert value == pytest.approx(GAMMA ** (length - 1), abs=1e-6)


@pytest.mark.parametrize("name", ["blocksworld/p03", "blocksworld/p04", "blocksworld/p05",
                                  "triangle-tireworld/p04"])
def test_ippc_2008_files_with_the_bare_reward_spelling_load(name: str) -> None:
    loaded = _load(FIXTURES / "ippc" / "ippc2008" / f"{name}.pddl")
    assert loaded.problem is not None and loaded.problem.metric == ("maximize", "reward")
    effects = [e for a in loaded.domain.actions for e in walk_effect(a.effect)]
    spelled_bare = name in ("blocksworld/p03", "blocksworld/p04")  # (decrease reward 1)
    assert any(isinstance(e, RewardEffect) for e in effects) == spelled_bare


def test_the_corpus_table_covers_what_the_test_checks() -> None:
    assert len(PLAN_LENGTHS) >= 20 and len(IPC_TASKS) == 24


@pytest.mark.parametrize("folder", sorted(p.name for p in PDDL_PACKAGE.iterdir() if p.is_dir()))
def test_pddl_package_fixtures_load_or_are_refused_with_a_location(folder: str) -> None:
    domain = PDDL_PACKAGE / folder / "domain.pddl"
    for problem in sorted(domain.parent.glob("p*.pddl")):
        if folder in REFUSED:
            with pytest.raises(ModelError, match=re.escape(REFUSED[folder])) as info:
                _load(domain, problem)
            assert info.value.location is not None and info.value.location.line > 1
            continue
        loaded = _load(domain, problem)
        assert loaded.problem is not None


def _cheapest_plan(g: GroundMDP) -> float | None:
    """Dijkstra over the deterministic MDP's transitions, a cost being minus a reward."""
    mdp = g.mdp
    best = {mdp.initial_state: 0.0}
    heap = [(0.0, mdp.initial_state)]
    while heap:
        cost, s = heapq.heappop(heap)
        if cost > best[s]:
            continue
        if mdp.goal[s]:
            return cost
        for row in range(mdp.state_ptr[s], mdp.state_ptr[s + 1]):
            for e in range(mdp.row_ptr[row], mdp.row_ptr[row + 1]):
                t = int(mdp.next_state[e])
                c = cost - float(mdp.reward[e]) + g.task.goal_reward * bool(mdp.goal[t])
                if c < best.get(t, math.inf):
                    best[t] = c
                    heapq.heappush(heap, (c, t))
    return None


def test_sokoban_with_action_costs_matches_the_cheapest_plan() -> None:
    """Moves are free and pushes cost 1 here, so the goal is worth reaching only with a goal
    reward (the README's rule for costs): with 100, V*(s0) = 100 - the cheapest plan's cost."""
    folder = PDDL_PACKAGE / "sokoban-sequential-optimal"
    loaded = _load(folder / "domain.pddl", folder / "p01.pddl")
    assert loaded.problem is not None
    loaded = replace(loaded, problem=replace(loaded.problem, goal_reward=100.0))
    g = _reachable(loaded, 50_000)  # 22,361 states
    assert g is not None
    cost = _cheapest_plan(g)
    assert cost is not None and cost > 0
    assert solve(g.mdp, 1.0, 300).values[0] == pytest.approx(100.0 - cost)


FOND_AND_IPPC = [
    (PDDL_PACKAGE / "blocksworld_fond" / "domain.pddl", PDDL_PACKAGE / "blocksworld_fond" /
     "p01.pddl", 6),
    (PDDL_PACKAGE / "triangle-tireworld" / "domain.pddl", PDDL_PACKAGE / "triangle-tireworld" /
     "p01.pddl", 4),
    (FIXTURES / "ippc" / "ippc2008" / "blocksworld" / "p03.pddl", None, 2),
    (CORPUS / "written" / "sysadmin-p01.pddl", None, 4),
    (PDDL_PACKAGE / "hello-world-functions" / "domain.pddl", PDDL_PACKAGE /
     "hello-world-functions" / "p0.pddl", 4),
]


@pytest.mark.parametrize("domain, problem, horizon", FOND_AND_IPPC,
                         ids=lambda x: x.parent.name if isinstance(x, Path) else None)
def test_probabilistic_files_match_the_reference_planner(domain: Path, problem: Path | None,
                                                         horizon: int) -> None:
    loaded = _load(domain, problem)
    assert loaded.problem is not None
    g = _reachable(loaded)
    assert g is not None
    gamma = loaded.problem.discount or 1.0
    ours = solve(g.mdp, gamma, horizon).values[0]
    theirs = optimal_value(loaded.domain, loaded.problem, horizon, gamma)
    assert ours == pytest.approx(theirs, abs=1e-9)


PDDLGYM = sorted(p.parent for p in (CORPUS / "pddlgym").glob("*/domain.pddl"))


@pytest.mark.parametrize("folder", PDDLGYM, ids=lambda p: p.name)
def test_pddlgym_domains_match_the_reference_planner(folder: Path) -> None:
    """Deterministic ones to the optimal plan length (from a breadth-first search), the
    probabilistic ones to a few steps."""
    (problem,) = [p for p in folder.glob("*.pddl") if p.name != "domain.pddl"]
    loaded = _load(folder / "domain.pddl", problem)
    assert loaded.problem is not None
    g = _reachable(loaded)
    assert g is not None
    deterministic = all(len(a.outcomes) == 1 for a in g.task.actions)
    length = _shortest_plan(g)
    horizon = length if deterministic and length is not None and length <= 12 else 4
    ours = solve(g.mdp, GAMMA, horizon).values[0]
    theirs = optimal_value(loaded.domain, loaded.problem, horizon, GAMMA)
    assert ours == pytest.approx(theirs, abs=1e-9)
    if deterministic and length is not None and horizon == length:
        assert ours == pytest.approx(GAMMA ** (length - 1) * g.task.goal_reward, abs=1e-9)


ALL_FILES = sorted({*CORPUS.rglob("*.pddl"), *(FIXTURES / "ippc").rglob("*.pddl")})


@pytest.mark.parametrize("path", ALL_FILES, ids=lambda p: str(p.relative_to(FIXTURES)))
def test_every_corpus_file_round_trips_through_the_writer(path: Path) -> None:
    """parse(write(parse(f))) == parse(f), the written text stable."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert_round_trip(path.read_text(encoding="utf-8"), str(path))
