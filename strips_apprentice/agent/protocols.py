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
from dataclasses import asdict, dataclass
from typing import Protocol

import numpy as np

from strips_apprentice.agent.agents import Agent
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
    protocol: str = "value"
    epsilon: float = 1.0
    k: float = 2.0
    observe_episodes: int = 5

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise ProtocolError(f"unknown protocol '{self.protocol}' "
                                f"(one of {', '.join(PROTOCOLS)})")
        if self.epsilon <= 0:
            raise ProtocolError(f"epsilon must be positive, not {self.epsilon}")
        minimum = 4 if self.protocol == "observation" else 2
        if self.k < minimum:
            raise ProtocolError(f"the {self.protocol} protocol needs k >= {minimum}, "
                                f"not {self.k}")
        if self.observe_episodes < 1:
            raise ProtocolError("the observation phase needs at least one episode")

    @property
    def threshold_margin(self) -> float:
        """((k-1)/k) epsilon: how far below V_T the agent's estimate must be for a trace."""
        return (self.k - 1) / self.k * self.epsilon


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


def agent_value(agent: Agent) -> float:
    """V_A(s0): the agent's current plan (the policy U_A(s0) values) evaluated exactly on the
    true model, which has the same slot layout as the agent's mixed model."""
    env, solution = agent.env, agent.plan()
    policy = solution.stages if solution.stages is not None else solution.policy
    return float(evaluate_policy(env.true_mdp, policy, env.gamma, env.horizon)[env.initial_state])


def run(agent: Agent, teacher: Teacher | None, settings: ProtocolSettings, episodes: int,
        rng: np.random.Generator,
        progress: Callable[[EpisodeRecord], None] | None = None,
        traces: Callable[[int], StepObserver] | None = None,
        evaluate_agent: bool = False) -> list[EpisodeRecord]:
    """Run ``episodes`` episodes of the protocol; one record per episode. ``traces(episode)``
    is called as each trace starts and returns the observer of its steps (a recorder,
    :class:`strips_apprentice.agent.traces.TraceRecorder`). With ``evaluate_agent`` each record
    also holds V_A(s0) (:func:`agent_value`)."""
    if settings.protocol != "autonomous" and teacher is None:
        raise ProtocolError(f"the {settings.protocol} protocol needs a teacher")

    def observer(episode: int) -> StepObserver | None:
        return traces(episode) if traces is not None else None

    v_t = teacher.value() if teacher is not None and settings.protocol != "autonomous" else None
    records: list[EpisodeRecord] = []
    phase_returns: list[float] = []
    for episode in range(1, episodes + 1):
        u_a = agent.expected_utility()
        v_a = agent_value(agent) if evaluate_agent else None
        u_t = None
        if settings.protocol == "value" and teacher is not None and agent.model is not None:
            u_t = float(teacher.values(agent.model)[agent.env.initial_state])
        threshold = None if v_t is None else v_t - settings.threshold_margin
        trace, trace_steps = False, 0
        if settings.protocol == "value" and threshold is not None and u_a < threshold:
            assert teacher is not None
            trace_steps = give_trace(teacher, agent, rng, observer(episode))
            trace = True
        ret, steps = run_episode(agent, rng)
        if settings.protocol == "no-communication" and v_t is not None:
            threshold = v_t - settings.epsilon
            if ret < threshold:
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
        undervalued = u_t is not None and v_t is not None and u_t < v_t - settings.epsilon / \
            settings.k
        record = EpisodeRecord(episode, u_a, v_t, trace, ret, steps, total.dont_knows,
                               total.mistakes, total.pessimistic, agent.counts.replans, threshold,
                               u_t, undervalued, v_a, trace_steps)
        records.append(record)
        if progress is not None:
            progress(record)
    return records
