"""A goal-probability domain with dead ends, learned near the teacher (issue 17, item 5).

The tireworld of ``tests/fixtures/learning/tireworld``: a flat tyre without a spare is a dead
end, the two spares lie far down the road, and the optimal teacher reaches the goal with
probability V_T(s0) = 0.233 within 100 steps. Its tyre change is stochastic, so KWIK-MBP must
learn that distribution too, and it can only be tried with a flat tyre and a spare in hand:
rare on any path.

Read as the paper's trap (a step into S_max, worth the goal reward at once), the unknown tyre
change makes the agent seek a flat tyre with a spare instead of the goal; it believes it is
above the teacher (U_A > V_T, no trace) while it reaches the goal almost never. Read as its best
outcome (the default), the agent heads for the goal and learns the change where it needs it.
Both keep Algorithm 1's trace rule (line 8) and Definition 5 in every trace (U_T < V_T -
epsilon/k: the model undervalues the teacher). Neither keeps the count of traces against the
pessimistic mistakes observed so far on every seed: a trace is a random path of the teacher, and
here most of them end in a dead end (a flat tyre, no spare) before they reach the part of the
model that is wrong, so they show no mistake (with the trap, seeds 0 and 3 fall short at
episodes 22-26).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import load
from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    give_trace,
    policy_value,
    run,
)
from strips_apprentice.cli import main
from strips_apprentice.language import load_teacher
from strips_apprentice.solving import planning_settings

from .trace_rule import assert_trace_rule, traces

TIREWORLD = Path(__file__).parent.parent / "fixtures" / "learning" / "tireworld"
EPISODES, SEEDS = 40, range(5)


@pytest.fixture(scope="module")
def tireworld() -> tuple[LearningEnvironment, Teacher]:
    loaded = load(TIREWORLD / "domain.pddl", TIREWORLD / "p11.pddl")
    assert loaded.problem is not None
    gamma, horizon = planning_settings(loaded.problem)
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma, horizon)
    return env, Teacher(env, load_teacher(None, loaded))


def learned(tireworld: tuple[LearningEnvironment, Teacher], reading: str
            ) -> tuple[list[float], list[float], list[int]]:
    """Per seed: the final plan's value on the true model, and the returns of the second
    half; and the traces of each run."""
    env, teacher = tireworld
    settings = ProtocolSettings("value").resolved(env.bounds)
    values, returns, counts = [], [], []
    for seed in SEEDS:
        agent = Agent(env, AgentSettings.preset("kwik-mbp", unknown_outcomes=reading))
        records = run(agent, teacher, ProtocolSettings("value"), EPISODES,
                      np.random.default_rng(seed))
        assert_trace_rule(records, settings, teacher.value(), theorem_2=False)
        values.append(policy_value(agent))
        returns.extend(r.return_ for r in records[EPISODES // 2:])
        counts.append(len(traces(records)))
    return values, returns, counts


@pytest.mark.slow
def test_kwik_mbp_learns_a_goal_probability_domain_near_the_teacher(
        tireworld: tuple[LearningEnvironment, Teacher]) -> None:
    env, teacher = tireworld
    v_t = teacher.value()
    epsilon = ProtocolSettings("value").resolved(env.bounds).tolerance
    assert v_t == pytest.approx(0.23328) and epsilon == pytest.approx(0.1)
    values, returns, counts = learned(tireworld, "best")
    # the final plan near V_T on 4 of 5 seeds; on seed 1 no trace of 3 came past the first
    # spare, so MBP still holds that a spare is loaded only with a flat tyre (V_A = 0.13)
    assert sum(v >= v_t - epsilon for v in values) >= 4, values
    assert np.mean(returns) >= v_t / 2, np.mean(returns)  # issue 17's target
    assert max(counts) <= 10, counts  # 9, 3, 8, 4, 1
    # the paper's trap on the same seeds: plans that seek the unknown tyre change
    values, returns, _ = learned(tireworld, "trap")
    assert sum(v < v_t - epsilon for v in values) >= 3, values
    assert np.mean(returns) < v_t / 2, np.mean(returns)


def test_learn_says_how_it_reads_an_unknown_outcome_distribution(
        capsys: pytest.CaptureFixture[str]) -> None:
    files = [str(TIREWORLD / "domain.pddl"), str(TIREWORLD / "p11.pddl")]
    assert main(["learn", *files, "--episodes", "1"]) == 0
    header = capsys.readouterr().out.splitlines()[2]
    assert header.startswith("optimistic bound: ")
    assert header.endswith("; an unknown outcome distribution: its best outcome (beyond the "
                           "paper)")
    for reading in ("best", "trap"):
        assert main(["learn", *files, "--episodes", "1", "--format", "json",
                     "--unknown-outcomes", reading]) == 0
        assert json.loads(capsys.readouterr().out)["settings"]["unknown_outcomes"] == reading
    with pytest.raises(SystemExit) as exit_:
        main(["learn", *files, "--unknown-outcomes", "rmax"])
    assert exit_.value.code == 2 and "invalid choice: 'rmax'" in capsys.readouterr().err


def test_a_row_read_as_its_best_outcome_is_worth_the_best_of_them(
        tireworld: tuple[LearningEnvironment, Teacher]) -> None:
    """One trace shows the teacher's moves: MBP then holds those moves applicable where it saw
    them, their flat-tyre distribution unknown. Read as the best outcome, a move keeps the
    tyre, so U_A(s0) is the goal reached for sure along the roads MBP holds open (1, or 0 if
    none reaches it); the trap reading gives those moves the bound, 1. The planned model holds
    one certain row per outcome of each such move, and U_T <= U_A under both readings."""
    env, teacher = tireworld
    for reading in ("best", "trap"):
        agent = Agent(env, AgentSettings.preset("kwik-mbp", unknown_outcomes=reading))
        give_trace(teacher, agent, np.random.default_rng(3))
        u_a = agent.expected_utility()
        assert agent.mixed is not None and agent.mixed_optimistic is not None
        assert teacher.value_in(agent.mixed, agent.mixed_reward,
                                agent.mixed_optimistic) <= u_a + 1e-12
        flagged = agent.mixed_optimistic
        if reading == "trap":
            assert not flagged.any() and u_a == 1.0
            continue
        assert flagged.any() and u_a in (0.0, 1.0)
        assert agent.model is not None
        rows = np.flatnonzero(agent.optimistic_rows)
        assert np.all(np.diff(agent.model.row_ptr)[rows] == 1)  # certain rows
        assert np.all(agent.model.probability[agent.model.row_ptr[rows]] == 1.0)
        # each flagged (state, action) appears once per outcome slot of positive mass
        per_row = agent.mixed[:, :env.max_outcomes][flagged] > 0
        assert len(rows) == int(per_row.sum())
