"""The sparse layout (issue 18): a row per pair whose action applies and two aggregate rows per
state for the rest give the same compact models, so the same decisions, as the dense layout
with a row for every (state, action) pair, wherever each true precondition is a conjunction of
its schema's literals (the learners are then never wrong about "applies")."""

from __future__ import annotations

from dataclasses import astuple
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    run,
)
from strips_apprentice.agent.compact import compact_layout
from strips_apprentice.errors import ProtocolError
from strips_apprentice.language import load, load_teacher

DOMAINS = Path(__file__).resolve().parents[2] / "domains"
LEARNING_FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "learning"

CASES = [  # (domain, problem, teacher file or None, agents, factored, hidden rewards)
    (DOMAINS / "blocksworld" / "domain.pddl", DOMAINS / "blocksworld" / "p4.pddl", None,
     ("kwik-mbp", "mbp", "kwik"), False, False),
    (DOMAINS / "blocksworld" / "domain.pddl", DOMAINS / "blocksworld" / "p3.pddl",
     DOMAINS / "blocksworld" / "half-unreliable.teacher", ("kwik-mbp", "kwik"), False, True),
    (LEARNING_FIXTURES / "lift" / "domain.pddl", LEARNING_FIXTURES / "lift" / "p3.pddl",
     LEARNING_FIXTURES / "lift" / "rushed-half.teacher", ("kwik-mbp", "mbp", "kwik"), False,
     False),
    (LEARNING_FIXTURES / "tireworld" / "domain.pddl",
     LEARNING_FIXTURES / "tireworld" / "p11.pddl", None, ("kwik-mbp", "kwik"), False, False),
    (LEARNING_FIXTURES / "gripper" / "domain.pddl", LEARNING_FIXTURES / "gripper" / "p2.pddl",
     LEARNING_FIXTURES / "gripper" / "risky-half.teacher", ("kwik-mbp", "kwik"), False, False),
    (DOMAINS / "combination-lock" / "domain.pddl", DOMAINS / "combination-lock" / "p8.pddl",
     DOMAINS / "combination-lock" / "optimal.teacher", ("kwik-mbp", "kwik"), False, False),
    (DOMAINS / "wumpus" / "domain.pddl", DOMAINS / "wumpus" / "p5.pddl",
     DOMAINS / "wumpus" / "optimal-hunting.teacher", ("kwik-mbp-dbn",), True, True),
]


def environments(domain: Path, problem: Path, factored: bool, rewards: bool
                 ) -> tuple[object, LearningEnvironment, LearningEnvironment]:
    loaded = load(domain, problem)
    assert loaded.problem is not None
    hidden = ("preconditions", "probabilities") + (("rewards",) if rewards else ())
    horizon = float(loaded.problem.horizon or 40)
    gamma = 1.0 if loaded.problem.discount is None else float(loaded.problem.discount)
    dense, sparse = (LearningEnvironment(loaded.domain, loaded.problem, gamma, horizon,
                                         hidden=hidden, factored=factored, pairs=pairs)
                     for pairs in ("dense", "sparse"))
    return loaded, dense, sparse


@pytest.mark.parametrize("case", CASES, ids=[f"{c[1].parent.name}-{c[1].stem}" for c in CASES])
def test_the_sparse_layout_makes_the_dense_layouts_decisions(case: tuple) -> None:
    domain, problem, teacher_file, agents, factored, rewards = case
    loaded, dense, sparse = environments(domain, problem, factored, rewards)
    assert dense.dense and not sparse.dense
    assert sparse.n_rows <= dense.n_rows
    spec = load_teacher(teacher_file, loaded)
    teachers = [Teacher(env, spec) for env in (dense, sparse)]
    assert teachers[0].value() == pytest.approx(teachers[1].value(), abs=1e-9)
    for name in agents:
        records, counts = [], []
        for env, teacher in zip((dense, sparse), teachers, strict=True):
            agent = Agent(env, AgentSettings.preset(name, explore_dead_ends=True))
            records.append([astuple(r) for r in run(agent, teacher, ProtocolSettings("value"),
                                                     6, np.random.default_rng(5))])
            counts.append((agent.counts.steps, agent.counts.replans,
                           astuple(agent.counts.total)))
        assert records[0] == records[1], name
        assert counts[0] == counts[1], name


def test_compact_models_agree_on_the_true_model() -> None:
    """The teacher's true model, compacted on either layout: the same rows, actions and
    entries, state by state."""
    loaded, dense, sparse = environments(DOMAINS / "blocksworld" / "domain.pddl",
                                         DOMAINS / "blocksworld" / "p4.pddl", False, False)
    models = []
    for env in (dense, sparse):
        teacher = Teacher(env, load_teacher(None, loaded))
        models.append(compact_layout(env.layout, env.true_probabilities(), None,
                                     teacher.keys).mdp)
    a, b = models
    for field in ("state_ptr", "row_action", "row_ptr", "next_state", "probability", "reward"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field


def test_auto_chooses_the_dense_layout_for_small_problems_only() -> None:
    loaded = load("blocksworld", "p4")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, 1.0, 100.0)
    assert env.dense
    # a budget the dense arrays overrun, the sparse ones fit
    small = LearningEnvironment(loaded.domain, loaded.problem, 1.0, 100.0,
                                max_memory=env._held + env.n_rows * 100)
    assert not small.dense


def test_tabular_outcomes_need_the_dense_layout() -> None:
    _, _, sparse = environments(DOMAINS / "blocksworld" / "domain.pddl",
                                DOMAINS / "blocksworld" / "p3.pddl", False, False)
    with pytest.raises(ProtocolError, match="tabular outcome learners"):
        Agent(sparse, AgentSettings.preset("kwik-mbp", granularity="tabular"))


def test_successors_looked_up_in_batches_are_each_slots_own(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The environment looks its successors up many (action, slot) groups at a time
    (``_Lookups``, flushed every few keys here so that several batches are made); each row's
    slot o holds the state that the action's outcome o (its branches, as the joint slots order
    them) leads to from the row's state, looked up alone (a sparse layout's pair rows)."""
    from strips_apprentice.agent import environment
    from strips_apprentice.grounding.reachability import state_keys

    monkeypatch.setattr(environment, "LOOKUP_ROWS", 7)
    _, dense, sparse = environments(LEARNING_FIXTURES / "gripper" / "domain.pddl",
                                    LEARNING_FIXTURES / "gripper" / "p2.pddl", False, False)
    for env in (dense, sparse):
        checked = 0
        pair_rows = (range(len(env.row_state)) if env.aggregate is None
                     else np.flatnonzero(env.aggregate == 0).tolist())  # not an aggregate
        for row in pair_rows:
            state, action = int(env.row_state[row]), int(env.row_action[row])
            branches, _ = environment._branches(env.task.actions[action].outcomes)
            for o, outcome in enumerate(branches):
                nxt, _ = outcome.apply(env.states[[state]])
                expected = int(env._index.lookup(state_keys(nxt))[0])
                assert env.successor[row, o] == expected, (env.dense, row, o)
                checked += expected >= 0
        assert checked > 100


def test_a_members_slots_are_its_dense_rows() -> None:
    """A sparse layout builds a member's slots (an action where it does not apply) when asked,
    one pair at a time; they are the dense layout's row of the same pair."""
    _, dense, sparse = environments(LEARNING_FIXTURES / "gripper" / "domain.pddl",
                                    LEARNING_FIXTURES / "gripper" / "p2.pddl", False, False)
    members = 0
    for state in np.flatnonzero(~sparse.goal).tolist():
        for action in range(sparse.n_actions):
            pair = sparse.pair(state, action)
            if pair.row >= 0:
                continue
            members += 1
            row = dense.row(state, action)
            k = dense.max_outcomes
            assert np.array_equal(pair.successor[:k], dense.successor[row]), (state, action)
            assert np.array_equal(pair.slot_exists[:k], dense.slot_exists[row])
            assert np.array_equal(pair.probability[:k], dense.probability[row])
    assert members > 100
