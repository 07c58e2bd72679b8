"""``auto``'s choice (issue 19): made from an estimate before anything is enumerated, tested on
the choice and its reason, never on the time. The big cases are probed (a few thousand states),
never solved: the generated 9- and 30-block problems, IPPC-2008 blocksworld p05 with its default
horizon and IPPC-2006 blocksworld p01 as an SSP with a step cost (tests/fixtures/ippc), and the
decision function on estimates as the probe measured them."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice.errors import PlanningError
from strips_apprentice.generators import GENERATORS
from strips_apprentice.grounding import ground
from strips_apprentice.grounding.successors import Successors
from strips_apprentice.language import load
from strips_apprentice.planning.planners import (
    AUTO_SEARCH_ROUNDS,
    AUTO_VI_STATES,
    Estimate,
    choose_planner,
)
from strips_apprentice.planning.search import TaskModel
from strips_apprentice.solving import estimate, planning_settings, solve_problem

GIB = 1 << 30
BUDGET = 4 * GIB  # the targets: 4 GiB
IPPC = Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "ippc"


def probe(domain: str, problem: str | None, horizon: float | None = None,
          gamma: float | None = None) -> Estimate:
    loaded = load(domain, problem)
    task = ground(loaded.domain, loaded.require_problem())
    g, h = planning_settings(loaded.require_problem(), gamma, horizon)
    return estimate(task, TaskModel(Successors(task)), g, h, 20_000_000, BUDGET)


def generated(blocks: int, folder: Path) -> str:
    path = folder / f"bw{blocks}.pddl"
    path.write_text(GENERATORS["blocksworld"](blocks, np.random.default_rng(0)))
    return str(path)


def measured(**changes: object) -> Estimate:
    """An estimate as the probe makes them; ``changes`` from the one measured on IPPC-2008
    blocksworld p05 (default horizon 100, the goal the only reward)."""
    base = {"ground_actions": 2210, "states_seen": 4280, "exhausted": False, "layers": 6,
            "last_layers": (242, 855, 3085), "bytes_per_state": 511.0, "gamma": 1.0,
            "horizon": 100.0, "step_costs": False, "goal_only": True, "max_memory": BUDGET,
            "max_states": 20_000_000}
    base.update(changes)
    return Estimate(**base)  # type: ignore[arg-type]


def test_nine_blocks_finite_horizon_is_backward_induction(tmp_path: Path) -> None:
    e = probe("blocksworld", generated(9, tmp_path))
    assert (e.horizon, e.exhausted, e.step_costs, e.goal_only) == (100, False, True, False)
    choice = choose_planner(e)
    assert (choice.planner, choice.route) == ("vi", "vi")
    assert "backward induction" in choice.reason and "100 times" in choice.reason


def test_thirty_blocks_finite_horizon_is_refused_at_once(tmp_path: Path) -> None:
    e = probe("blocksworld", generated(30, tmp_path))
    assert e.growth > 5 and e.vi_bytes > BUDGET  # x9.3 per layer on the probe
    choice = choose_planner(e)
    assert choice.route == "refuse" and "--horizon inf" in choice.reason
    with pytest.raises(PlanningError, match=r"auto: more than [\d,]+ reachable states"):
        solve_problem("blocksworld", generated(30, tmp_path), max_memory=BUDGET)


def test_a_goal_only_finite_horizon_is_the_goal_probability_within_the_horizon() -> None:
    choice = choose_planner(measured())
    assert (choice.planner, choice.vi_states, choice.fallback) == ("vi", AUTO_VI_STATES,
                                                                   "goal-bounds")
    assert "within 100 steps" in choice.reason
    # the same problem with a step cost is backward induction, uncapped: no search is better
    costs = choose_planner(measured(goal_only=False, step_costs=True))
    assert (costs.route, costs.vi_states, costs.fallback) == ("vi", None, None)
    # with --horizon inf, the goal-probability search at once, vi if its bounds do not meet
    goal = choose_planner(measured(horizon=math.inf))
    assert (goal.planner, goal.route, goal.fallback) == ("lao", "search", "vi")


def test_an_ssp_with_a_step_cost_beyond_the_probe_is_searched_then_enumerated() -> None:
    # IPPC-2006 blocksworld p01 with (:step-reward -1), as measured by the probe: ILAO* (4x
    # faster than vi there), value iteration only past its rounds or the budget
    e = measured(ground_actions=330, states_seen=5369, layers=7, last_layers=(590, 1427, 3030),
                 bytes_per_state=485.0, horizon=math.inf, step_costs=True, goal_only=False)
    choice = choose_planner(e)
    assert (choice.planner, choice.route, choice.fallback, choice.search_rounds) == (
        "lao", "search", "vi", AUTO_SEARCH_ROUNDS)
    assert "SSP" in choice.reason and "ILAO*" in choice.reason
    assert f"at most {AUTO_SEARCH_ROUNDS:,} rounds" in choice.reason
    free = choose_planner(Estimate(**{**e.__dict__, "step_costs": False}))
    assert free.fallback is None and "unsound" in free.reason  # zero-cost cycles: no search
    discounted = choose_planner(Estimate(**{**e.__dict__, "gamma": 0.9}))
    assert (discounted.route, discounted.fallback) == ("search", "vi")
    assert "discounted" in discounted.reason
    # layers that shrink: the space closes, value iteration at once
    closing = choose_planner(Estimate(**{**e.__dict__, "last_layers": (3030, 1427, 590)}))
    assert (closing.route, closing.fallback) == ("vi", None) and "closes" in closing.reason


@pytest.mark.filterwarnings("ignore:.*a step reward used without declaring")  # the fixture's
def test_the_ippc_cases_probed() -> None:
    p05 = probe(str(IPPC / "ippc2008" / "blocksworld" / "p05.pddl"), None)
    assert (p05.horizon, p05.goal_only, p05.exhausted) == (100, True, False)
    assert choose_planner(p05).fallback == "goal-bounds"
    blocks = IPPC / "ippc2006" / "blocksworld"
    p01 = probe(str(blocks / "domain-step-reward.pddl"), str(blocks / "p01.pddl"),
                horizon=math.inf, gamma=1.0)
    assert p01.step_costs and not p01.exhausted
    choice = choose_planner(p01)
    assert (choice.planner, choice.route, choice.fallback) == ("lao", "search", "vi")


@pytest.mark.filterwarnings("ignore:.*a step reward used without declaring")  # the fixture's
def test_the_ippc_2006_ssp_is_searched_to_the_end() -> None:
    # the case: ILAO* about 4x faster than vi there; it finishes within its rounds
    blocks = IPPC / "ippc2006" / "blocksworld"
    report = solve_problem(blocks / "domain-step-reward.pddl", blocks / "p01.pddl", gamma=1.0,
                           horizon=math.inf)
    assert report.planner == "lao" and report.search is not None
    assert "switched" not in report.planner_reason
    assert report.search.states_expanded < report.search.states_generated < 103_120
    assert report.value == pytest.approx(-19.444444, abs=1e-5)


def test_a_space_the_probe_exhausts_is_solved_exactly() -> None:
    e = probe("blocksworld", "p3")
    assert e.exhausted and e.states == e.states_seen == 22
    choice = choose_planner(e)
    assert choice.planner == "vi" and "all 22 reachable states" in choice.reason
    report = solve_problem("blocksworld", "p3")
    assert report.planner == "vi" and report.planner_reason == choice.reason


def test_the_projection_is_the_probe_grown_for_a_few_layers() -> None:
    e = measured(last_layers=(100, 200, 400), states_seen=1000)
    assert e.growth == pytest.approx(2.0)
    assert e.states == pytest.approx(1000 + 400 * (2 + 4 + 8 + 16))
    shrinking = measured(last_layers=(400, 200, 100), states_seen=1000)
    assert shrinking.states == pytest.approx(1000 + 100 * 0.5 / 0.5)


def test_the_cli_prints_the_choice_and_its_reason(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from strips_apprentice.cli import main

    assert main(["solve", "blocksworld", "p3"]) == 0
    out = capsys.readouterr().out
    assert "planner:      auto chose vi: all 22 reachable states seen by the probe" in out
    assert main(["solve", "blocksworld", "p3", "--format", "json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["planner"] == "vi" and report["planner_reason"].startswith("all 22 ")
    assert main(["solve", "blocksworld", "p3", "--planner", "vi", "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)["planner_reason"] is None  # named: no reason
