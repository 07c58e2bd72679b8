"""Example 1: why the student must tell the teacher its expected utility.

On ``fixtures/learning/disjunction.pddl`` (``go`` works iff one of x1, x2, x3 is set) the
disjunction learner is optimistic, so under the value protocol its U_A(s0) never falls below
V_T(s0) and the teacher stands back while it learns from its own failures. A teacher who only
watches returns (``no-communication``) steps in during that exploration, with traces whose
positive examples teach the learner nothing: its state, its predictions and the agent's later
behaviour are the same as without them.

The domain is deterministic, so the learners take one failure as proof
(``min_effect_probability=1``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import load
from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    EpisodeRecord,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    TeacherSpec,
    run,
)
from strips_apprentice.learning import KWIKMBDisjunction

from .trace_rule import assert_trace_rule, traces

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "learning" / "disjunction.pddl"
SETTINGS = AgentSettings(preconditions="kwik-mb", outcomes="kwik", min_effect_probability=1.0)
HIDDEN = [("preconditions",), ("preconditions", "probabilities")]
EPISODES = 10


def setup(hidden: tuple[str, ...]) -> tuple[LearningEnvironment, Teacher]:
    loaded = load(FIXTURE)
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0,
                              horizon=loaded.problem.horizon or 0, hidden=hidden)
    return env, Teacher(env, TeacherSpec("optimal", "disjunction"))


def learner_state(agent: Agent) -> dict[str, tuple[object, ...]]:
    """Each precondition learner's state, and its predictions on every reachable state."""
    out: dict[str, tuple[object, ...]] = {}
    states = np.arange(len(agent.env.states))
    for name, learner in agent.precondition_learners.items():
        assert isinstance(learner, KWIKMBDisjunction)
        feats = agent.features[name]
        predicted = [learner.predict(feats.literals(agent.extended, np.full(len(states), local),
                                                    states)) for local in range(len(feats.actions))]
        codes = [(p.value.tobytes(), p.known.tobytes()) for p in predicted]
        out[name] = (learner.state.tobytes(), tuple(learner.pairs), tuple(codes))
    return out


def run_watching_traces(env: LearningEnvironment, teacher: Teacher, settings: ProtocolSettings,
                        seed: int, monkeypatch: pytest.MonkeyPatch
                        ) -> tuple[Agent, list[EpisodeRecord], list[bool]]:
    """Run the protocol; for every step of a trace, whether it changed a learner."""
    agent = Agent(env, SETTINGS)
    taught: list[bool] = []
    teacher_acting = []
    act, observe = teacher.act, agent.observe

    def teacher_act(state: int, steps_to_go: int, rng: np.random.Generator) -> int:
        teacher_acting.append(True)
        return act(state, steps_to_go, rng)

    def agent_observe(state: int, action: int, next_state: int, reward: float = 0.0) -> None:
        if not teacher_acting:
            observe(state, action, next_state, reward)
            return
        teacher_acting.clear()
        before = learner_state(agent)
        observe(state, action, next_state, reward)
        taught.append(learner_state(agent) != before)

    monkeypatch.setattr(teacher, "act", teacher_act)
    monkeypatch.setattr(agent, "observe", agent_observe)
    records = run(agent, teacher, settings, EPISODES, np.random.default_rng(seed))
    return agent, records, taught


@pytest.mark.parametrize("hidden", HIDDEN, ids=["probabilities-known", "both-hidden"])
def test_value_communication_gives_no_trace(hidden: tuple[str, ...],
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    env, teacher = setup(hidden)
    assert env.hidden == hidden
    v_t = teacher.value()
    assert v_t == -2.0  # prepare, go
    for seed in range(3):
        settings = ProtocolSettings("value", epsilon=0.5, k=2)
        agent, records, taught = run_watching_traces(env, teacher, settings, seed, monkeypatch)
        assert_trace_rule(records, settings, v_t)
        assert not traces(records) and not taught
        assert all(r.expected_utility >= v_t for r in records)  # never pessimistic
        assert records[0].expected_utility == -1.0  # it believes go works at once
        assert records[0].return_ < v_t  # ... it does not: it explores on its own
        assert all(r.return_ == v_t for r in records[-5:])  # and learns the task alone
        assert records[-1].pessimistic == 0
        # each mistake settled three variables: at most n/3 of go's 13 features
        assert 0 < records[-1].mistakes <= 13 // 3
        go = agent.precondition_learners["go"]
        assert isinstance(go, KWIKMBDisjunction)
        irrelevant = [name for name, s in zip(go.literal_names, go.state, strict=False) if s == -1]
        assert irrelevant == [f"(set x{i})" for i in range(4, 13)]
        monkeypatch.undo()


@pytest.mark.parametrize("hidden", HIDDEN, ids=["probabilities-known", "both-hidden"])
def test_without_communication_the_traces_teach_nothing(hidden: tuple[str, ...],
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    env, teacher = setup(hidden)
    v_t = teacher.value()
    for seed in range(3):
        silent = ProtocolSettings("no-communication", epsilon=0.5, k=2)
        agent, records, taught = run_watching_traces(env, teacher, silent, seed, monkeypatch)
        assert_trace_rule(records, silent, v_t)
        assert traces(records) == [1, 2]  # while the agent explores
        assert len(taught) == 2 * 2  # prepare, go: twice
        assert not any(taught), "a trace step changed a precondition learner"
        # no pessimistic mistake caused them: Theorem 2's count does not hold without the
        # communication of U_A
        assert records[-1].pessimistic == 0 < len(traces(records))
        monkeypatch.undo()
        # and the agent does exactly what it does when no trace is given
        value = ProtocolSettings("value", epsilon=0.5, k=2)
        _, alone, _ = run_watching_traces(env, teacher, value, seed, monkeypatch)
        assert [(r.return_, r.steps, r.mistakes) for r in records] == [
            (r.return_, r.steps, r.mistakes) for r in alone]
        monkeypatch.undo()


def test_a_failed_attempt_predicted_true_is_no_outcome_sample() -> None:
    env, teacher = setup(("preconditions", "probabilities"))
    agent = Agent(env, AgentSettings(preconditions="kwik-mb", outcomes="kwik"))
    records = run(agent, teacher, ProtocolSettings("value", epsilon=0.5), 3,
                  np.random.default_rng(0))
    assert len(records) == 3


NO_OP_DOMAIN = """
(define (domain marks)
  (:requirements :strips :rewards)
  (:predicates (a) (b) (c) (marked) (done))
  (:step-reward -1)
  (:action mark :parameters () :precondition () :effect (marked))
  (:action finish :parameters () :precondition (marked) :effect (done)))
(define (problem marks-1)
  (:domain marks)
  (:init (a) (b) (c))
  (:goal (done))
  (:horizon 5))
"""


def test_an_applicable_no_op_is_no_negative_example(tmp_path: Path) -> None:
    path = tmp_path / "marks.pddl"
    path.write_text(NO_OP_DOMAIN)
    loaded = load(path)
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, 1.0, 5, hidden=("preconditions",))
    agent = Agent(env, SETTINGS)
    mark = [a.name for a in env.task.actions].index("(mark)")
    marked = int(env.pair(env.initial_state, mark).successor[0])
    assert env.applies(marked, mark) and env.step(marked, mark, np.random.default_rng(0)) == (
        -1.0, marked)  # a real transition: mark applies and changes nothing
    agent.observe(marked, mark, marked)
    learner = agent.precondition_learners["mark"]
    literals = agent.features["mark"].literals(agent.extended, np.array([0]),
                                               np.array([env.initial_state]))[0]
    assert learner.predict_one(literals) is not False
    agent.observe(env.initial_state, mark, marked)
