"""Interaction protocols between a learning agent and a teacher.

- ``value`` (Algorithm 1): each episode the agent computes U_A(s0) on its mixed model and tells
  the teacher, who gives a trace from s0 iff V_T(s0) - ((k-1)/k) epsilon > U_A(s0) (lines 6-10);
  the learners observe every step of the trace; then the agent runs its episode (lines 11-16).
  Its records also carry U_T(s0), the teacher's policy evaluated exactly in the agent's
  model: Theorem 2's proof rests on U_T <= U_A, so a trace (U_A < V_T - ((k-1)/k) epsilon)
  implies U_T < V_T - epsilon/k, a pessimistic mistake by Definition 5 (``undervalued``).
- ``no-communication`` (Example 1): the teacher gives a trace after every episode whose return
  fell short of V_T(s0) - epsilon.
- ``observation`` (section 5): the teacher watches ``observe_episodes`` episodes from s0,
  estimates V_A by their mean return, and steps in when the estimate is below
  V_T - ((k-1)/k) epsilon (Remark 1 needs k >= 4).
- ``autonomous``: no teacher.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import Protocol

import numpy as np

from strips_apprentice.agent.agents import Agent, AgentSettings
from strips_apprentice.agent.bounds import ValueBounds, accuracy_warning, trace_warning
from strips_apprentice.agent.compact import StagePolicy
from strips_apprentice.agent.environment import LearningEnvironment
from strips_apprentice.agent.teachers import Chooser, Stepper, Teacher
from strips_apprentice.errors import ProtocolError
from strips_apprentice.planning import evaluate_policy

PROTOCOLS = ("value", "no-communication", "observation", "autonomous")
MAX_EPISODE_STEPS = 1000  # cut of an infinite-horizon episode


@dataclass(frozen=True)
class EpisodeRecord:
    episode: int
    expected_utility: float
    teacher_value: float | None
    trace: bool
    return_: float
    steps: int
    dont_knows: int
    mistakes: int
    pessimistic: int
    replans: int
    trace_threshold: float | None
    teacher_in_model: float | None = None
    """U_T(s0): the teacher's policy valued in the agent's model at the episode's start (value
    protocol)."""
    undervalued: bool = False
    """U_T(s0) < V_T(s0) - epsilon/k: the model holds a pessimistic mistake (Definition 5)."""
    agent_value: float | None = None
    """V_A(s0): the policy that U_A(s0) values (the agent's plan at the episode's start),
    evaluated exactly on the true model. Replans later in the episode are not part of it."""
    trace_steps: int = 0
    """Length of the episode's trace (0 without one)."""

    def as_json(self) -> dict[str, object]:
        out = asdict(self)
        out["return"] = out.pop("return_")
        return out


@dataclass(frozen=True)
class ProtocolSettings:
    """The protocol and its tolerance. ``epsilon`` None means ``EPSILON_FRACTION`` (10%) of the
    problem's value range V_max - V_min (:mod:`strips_apprentice.agent.bounds`), fixed by
    :meth:`resolved` when a run starts."""

    protocol: str = "value"
    epsilon: float | None = None
    k: float = 2.0
    observe_episodes: int = 5

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise ProtocolError(f"unknown protocol '{self.protocol}' "
                                f"(one of {', '.join(PROTOCOLS)})")
        if self.epsilon is not None and self.epsilon <= 0:
            raise ProtocolError(f"epsilon must be positive, not {self.epsilon}")
        minimum = 4 if self.protocol == "observation" else 2
        if self.k < minimum:
            raise ProtocolError(f"the {self.protocol} protocol needs k >= {minimum}, "
                                f"not {self.k}")
        if self.observe_episodes < 1:
            raise ProtocolError("the observation phase needs at least one episode")

    def resolved(self, bounds: ValueBounds) -> ProtocolSettings:
        """These settings with the default epsilon made a number: 10% of the value range."""
        if self.epsilon is not None:
            return self
        return replace(self, epsilon=bounds.default_epsilon())

    @property
    def tolerance(self) -> float:
        """epsilon (once :meth:`resolved`)."""
        if self.epsilon is None:
            raise ProtocolError("epsilon is unset: resolve the settings against the problem's "
                                "value bounds first (ProtocolSettings.resolved)")
        return self.epsilon

    @property
    def threshold_margin(self) -> float:
        """((k-1)/k) epsilon: how far below V_T the agent's estimate must be for a trace."""
        return (self.k - 1) / self.k * self.tolerance

    def trace_threshold(self, teacher_value: float | None) -> float | None:
        """Below what the teacher steps in: V_T - epsilon for the return (no-communication),
        V_T - ((k-1)/k) epsilon for U_A or the observed mean return; None without a teacher."""
        if teacher_value is None or self.protocol == "autonomous":
            return None
        if self.protocol == "no-communication":
            return teacher_value - self.tolerance
        return teacher_value - self.threshold_margin

    def warnings(self, teacher_value: float | None, bounds: ValueBounds) -> list[str]:
        """Why these settings may say nothing on this problem (an empty list if they do)."""
        threshold = self.trace_threshold(teacher_value)
        if threshold is None or teacher_value is None:
            return []
        message = trace_warning(teacher_value, teacher_value - threshold, bounds)
        return [message] if message else []


def settings_warnings(env: LearningEnvironment, protocol: ProtocolSettings,
                      agent: AgentSettings, teacher_value: float | None) -> list[str]:
    """What makes these settings say nothing on this problem: an epsilon so large that the
    teacher can never step in, an epsilon_T above the probability of some outcome."""
    notes = protocol.resolved(env.bounds).warnings(teacher_value, env.bounds)
    if "probabilities" in env.hidden:
        note = accuracy_warning(env.probability, agent.epsilon_t, env.layout.action_names)
        if note:
            notes.append(note)
    return notes


def policy_value(agent: Agent) -> float:
    """V_A(s0): the agent's current plan (the policy U_A(s0) values) valued exactly on the true
    model (what neither the agent nor the teacher of Algorithm 1 knows; for experiments, tests
    and benchmarks)."""
    solution = agent.plan()
    env, lay = agent.env, agent.env.layout
    assert agent.model is not None
    row_action = agent.model.row_action
    true = env.true_mdp.probability.reshape(-1, lay.slots)

    def layout_rows(policy: np.ndarray) -> np.ndarray:
        states = np.flatnonzero(policy >= 0)
        return lay.row_of(states, row_action[policy[states]])

    if math.isinf(env.horizon):
        weights = np.zeros(env.true_mdp.n_rows)
        weights[layout_rows(solution.policy)] = 1.0
        return float(evaluate_policy(env.true_mdp, weights, env.gamma)[env.initial_state])
    stages = solution.stages if solution.stages is not None else solution.policy[None, :]
    weighted = [(rows, np.ones(len(rows))) for rows in map(layout_rows, stages)]
    return float(StagePolicy.of(lay, weighted).values(lay, true, env.gamma, int(env.horizon))[
        env.initial_state])


def _steps(horizon: float) -> int:
    return MAX_EPISODE_STEPS if math.isinf(horizon) else int(horizon)


StepObserver = Callable[[int, int, float, int], None]
"""Sees each step of a run: (state, action, reward, next state)."""


class Demonstrator(Protocol):
    """Anything that gives traces: a :class:`Teacher`, a replayed recording, a person."""

    def demonstrator(self, rng: np.random.Generator) -> tuple[Chooser, Stepper | None]: ...


def _rollout(agent: Agent, rng: np.random.Generator,
             choose: Chooser, step: Stepper | None = None,
             observer: StepObserver | None = None) -> tuple[float, int]:
    """From s0 until the horizon or a terminal state, ``choose(state, steps_to_go)`` picking
    each action (None ends the run: a teacher ending its trace) and ``step(state, action)``
    giving (reward, next state) (default: the simulator); the agent observes every step, then
    ``observer``. Returns (return, steps)."""
    env = agent.env
    state, total, discount = env.initial_state, 0.0, 1.0
    horizon = _steps(env.horizon)
    steps = 0
    for t in range(horizon):
        if env.is_terminal(state):
            break
        action = choose(state, horizon - t)
        if action is None:
            break
        reward, nxt = env.step(state, action, rng) if step is None else step(state, action)
        agent.observe(state, action, nxt, reward)
        if observer is not None:
            observer(state, action, reward, nxt)
        total += discount * reward
        discount *= env.gamma
        state = nxt
        steps += 1
    return total, steps


def run_episode(agent: Agent, rng: np.random.Generator,
                observer: StepObserver | None = None) -> tuple[float, int]:
    """One episode of the agent from s0 (lines 11-16 of Algorithm 1): (return, steps)."""
    return _rollout(agent, rng, agent.act, observer=observer)


def give_trace(teacher: Demonstrator, agent: Agent, rng: np.random.Generator,
               observer: StepObserver | None = None) -> int:
    """The teacher gives one trace from s0 (its policy, or a replayed recording:
    :meth:`Teacher.demonstrator`); the agent observes every step, then ``observer`` (a
    recorder). Returns its length."""
    choose, step = teacher.demonstrator(rng)
    return _rollout(agent, rng, choose, step, observer)[1]


def run(agent: Agent, teacher: Teacher | None, settings: ProtocolSettings, episodes: int,
        rng: np.random.Generator,
        progress: Callable[[EpisodeRecord], None] | None = None,
        traces: Callable[[int], StepObserver] | None = None,
        evaluate_agent: bool = False) -> list[EpisodeRecord]:
    """Run ``episodes`` episodes of the protocol; one record per episode. ``traces(episode)``
    is called as each trace starts and returns the observer of its steps (a recorder,
    :class:`strips_apprentice.agent.traces.TraceRecorder`). With ``evaluate_agent`` each record
    also holds V_A(s0) (:func:`policy_value`)."""
    if settings.protocol != "autonomous" and teacher is None:
        raise ProtocolError(f"the {settings.protocol} protocol needs a teacher")

    def observer(episode: int) -> StepObserver | None:
        return traces(episode) if traces is not None else None

    settings = settings.resolved(agent.env.bounds)
    v_t = teacher.value() if teacher is not None and settings.protocol != "autonomous" else None
    records: list[EpisodeRecord] = []
    phase_returns: list[float] = []
    for episode in range(1, episodes + 1):
        u_a = agent.expected_utility()
        v_a = policy_value(agent) if evaluate_agent else None
        u_t = None
        if settings.protocol == "value" and teacher is not None and agent.mixed is not None:
            u_t = teacher.value_in(agent.mixed, agent.mixed_reward, agent.mixed_optimistic)
        threshold = settings.trace_threshold(v_t)
        trace, trace_steps = False, 0
        if settings.protocol == "value" and threshold is not None and u_a < threshold:
            assert teacher is not None
            trace_steps = give_trace(teacher, agent, rng, observer(episode))
            trace = True
        ret, steps = run_episode(agent, rng)
        if settings.protocol == "no-communication" and threshold is not None \
                and ret < threshold:
            assert teacher is not None
            trace_steps = give_trace(teacher, agent, rng, observer(episode))
            trace = True
        if settings.protocol == "observation" and threshold is not None:
            phase_returns.append(ret)
            if len(phase_returns) == settings.observe_episodes:
                if float(np.mean(phase_returns)) < threshold:
                    assert teacher is not None
                    trace_steps = give_trace(teacher, agent, rng, observer(episode))
                    trace = True
                phase_returns = []
        total = agent.counts.total
        undervalued = u_t is not None and v_t is not None and u_t < v_t - settings.tolerance / \
            settings.k
        record = EpisodeRecord(episode, u_a, v_t, trace, ret, steps, total.dont_knows,
                               total.mistakes, total.pessimistic, agent.counts.replans, threshold,
                               u_t, undervalued, v_a, trace_steps)
        records.append(record)
        if progress is not None:
            progress(record)
    return records
