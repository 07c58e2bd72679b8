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
- ``goal-probability`` (section 4, a form the paper names): the agent announces P_A, its
  plan's chance of reaching the goal (or the trap: optimistic) within the horizon in its mixed
  model; the teacher gives a trace iff P_A < P_T - ((k-1)/k) epsilon_G
  (:mod:`~strips_apprentice.agent.communications`: what carries over from Theorem 2).
- ``equivalence-query`` (section 4, likewise): the agent exposes its mixed model; the teacher
  gives a trace iff U_T < V_T - epsilon/k (Definition 5) and V_A < V_T - epsilon.
- ``autonomous``: no teacher.

``observe_episodes = "auto"`` takes the observation phase's length from Remark 1's
m = A_1 + A_2 (:func:`~strips_apprentice.agent.communications.observation_length`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import Protocol

import numpy as np

from strips_apprentice.agent.agents import Agent, AgentSettings
from strips_apprentice.agent.bounds import (
    EPSILON_FRACTION,
    ValueBounds,
    accuracy_warning,
    trace_warning,
)
from strips_apprentice.agent.communications import (
    EquivalenceQuery,
    GoalAnswer,
    ObservationLength,
    goal_probability,
    observation_length,
    teacher_goal_probability,
)
from strips_apprentice.agent.compact import StagePolicy
from strips_apprentice.agent.environment import LearningEnvironment
from strips_apprentice.agent.teachers import Chooser, Stepper, Teacher
from strips_apprentice.errors import ProtocolError
from strips_apprentice.planning import Solution, StageChanges, evaluate_policy

PROTOCOL_TABLE: dict[str, str] = {
    "value": "the teacher demonstrates when the agent's expected value falls short of its own "
             "(Algorithm 1, default)",
    "no-communication": "after an episode whose return fell short (Example 1)",
    "observation": "after watching --observe-episodes episodes whose mean return fell short "
                   "(section 5)",
    "goal-probability": "when the agent's announced chance of reaching the goal (the trap "
                        "counted as the goal) falls short of the teacher's by the margin",
    "equivalence-query": "the agent exposes its model; a trace only when it undervalues the "
                         "teacher's policy by epsilon/k and the agent's plan is not within "
                         "epsilon",
    "autonomous": "no teacher",
}
"""Every protocol with what makes the teacher step in: the CLI's choices and help, experiment
files and the library read this one table."""
PROTOCOLS = tuple(PROTOCOL_TABLE)
AUTO = "auto"
MINIMUM_K = {"observation": 4.0}
"""The least accuracy factor k of a protocol (2 for the others): the observation protocol's
bound holds for k >= 4 (Remark 1, section 5); it is also the protocol's default k."""
MAX_EPISODE_STEPS = 1000  # cut of an infinite-horizon episode
EPSILON_FLOOR = 0.001
"""The least default epsilon where the value of waiting makes it smaller than the range's 10%,
as a fraction of the value range."""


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
    goal_probability: float | None = None
    """P_A (goal-probability protocol): the agent's announced chance of the goal or the trap."""
    teacher_goal_probability: float | None = None
    """P_T (goal-probability protocol)."""
    told: int = 0
    """What the teacher learned of the agent this episode, in numbers: 1 (U_A, P_A, or the
    return), the episode's steps watched (observation), the exposed model's size
    (equivalence query), 0 (autonomous)."""

    def as_json(self) -> dict[str, object]:
        out = asdict(self)
        out["return"] = out.pop("return_")
        return out


@dataclass(frozen=True)
class ProtocolSettings:
    """The protocol and its tolerance. ``epsilon`` None means the default, fixed by
    :meth:`resolved` when a run starts: ``EPSILON_FRACTION`` (10%) of the problem's value range
    V_max - V_min (:mod:`strips_apprentice.agent.bounds`), or less where that would silence the
    teacher (see :meth:`resolved`). ``k`` None means the protocol's least k
    (:data:`MINIMUM_K`: 4 for the observation protocol, section 5; else 2)."""

    protocol: str = "value"
    epsilon: float | None = None
    k: float = None  # type: ignore[assignment]  # None: the protocol's least k, made a number
    observe_episodes: int | str = 5
    """Episodes per observation phase, or ``"auto"``: Remark 1's m (resolved by :func:`run`)."""
    goal_epsilon: float | None = None
    """epsilon_G, the goal-probability protocol's tolerance on a probability (None:
    EPSILON_FRACTION of the probability range [0, 1], as epsilon is of the value range)."""

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise ProtocolError(f"unknown protocol '{self.protocol}' "
                                f"(one of {', '.join(PROTOCOLS)})")
        if self.epsilon is not None and self.epsilon <= 0:
            raise ProtocolError(f"epsilon must be positive, not {self.epsilon}")
        minimum = MINIMUM_K.get(self.protocol, 2.0)
        if self.k is None:  # frozen: the default set once, here
            object.__setattr__(self, "k", minimum)
        if self.k < minimum:
            raise ProtocolError(f"the {self.protocol} protocol needs k >= {minimum}, "
                                f"not {self.k}")
        if isinstance(self.observe_episodes, str):
            if self.observe_episodes != AUTO:
                raise ProtocolError(f"the observation phase's length is a number of episodes "
                                    f"or 'auto', not '{self.observe_episodes}'")
        elif self.observe_episodes < 1:
            raise ProtocolError("the observation phase needs at least one episode")
        if self.goal_epsilon is not None and not 0 < self.goal_epsilon <= 1:
            raise ProtocolError(f"the goal-probability margin epsilon_G must be in (0, 1], not "
                                f"{self.goal_epsilon}")

    def resolved(self, bounds: ValueBounds, teacher_value: float | None = None,
                 waiting_value: float | None = None) -> ProtocolSettings:
        """These settings with the default epsilon made a number: 10% of the value range, or,
        where the trace threshold that gives lies at or below ``waiting_value`` (what an agent
        that believes nothing applies reports: :attr:`LearningEnvironment.waiting_value`) while
        the teacher's ``teacher_value`` is above it, 10% of V_T - waiting value (at least
        ``EPSILON_FLOOR`` of the value range where that floor still leaves the threshold above
        the waiting value). Otherwise such an agent plans to wait, reports
        U_A(s0) at or above the threshold, and never gets the trace it needs (issue 17: V_T 1.71,
        waiting 0, the range's epsilon 7, threshold -1.79). epsilon_G (the goal-probability
        protocol's margin) defaults to 10% of a probability's range."""
        out = self
        if self.goal_epsilon is None:  # epsilon_G: 10% of a probability's range
            out = replace(out, goal_epsilon=EPSILON_FRACTION)
        if out.epsilon is not None:
            return out
        wide = replace(out, epsilon=bounds.default_epsilon())
        if waiting_value is None or teacher_value is None or teacher_value <= waiting_value:
            return wide
        threshold = wide.trace_threshold(teacher_value)
        if threshold is None or threshold > waiting_value:
            return wide
        gap = teacher_value - waiting_value
        floor = EPSILON_FLOOR * bounds.value_range
        return replace(out, epsilon=max(EPSILON_FRACTION * gap, floor)
                       if floor * self.threshold_ratio < gap else EPSILON_FRACTION * gap)

    def epsilon_origin(self, bounds: ValueBounds) -> str:
        """How the default epsilon was chosen, for a header (once :meth:`resolved`)."""
        if math.isclose(self.tolerance, bounds.default_epsilon()):
            return "10% of the value range"
        return "10% of V_T(s0) minus the value of waiting: the range's 10% would silence the " \
            "teacher"

    @property
    def threshold_ratio(self) -> float:
        """How much of epsilon the trace threshold lies below V_T (:meth:`trace_threshold`): 1
        for the return (no-communication), 1/k for U_T (equivalence-query), (k-1)/k for U_A or
        the observed mean return."""
        if self.protocol == "no-communication":
            return 1.0
        if self.protocol == "equivalence-query":
            return 1.0 / self.k
        return (self.k - 1) / self.k

    def goal_threshold(self, teacher_probability: float) -> float:
        """P_T - ((k-1)/k) epsilon_G: below it the goal-probability teacher steps in."""
        margin = EPSILON_FRACTION if self.goal_epsilon is None else self.goal_epsilon
        return teacher_probability - (self.k - 1) / self.k * margin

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
        if self.protocol == "goal-probability":  # on probabilities: goal_threshold
            return None
        # equivalence-query: on U_T, with V_A < V_T - epsilon besides
        return teacher_value - self.threshold_ratio * self.tolerance

    def warnings(self, teacher_value: float | None, bounds: ValueBounds,
                 waiting_value: float | None = None) -> list[str]:
        """Why these settings may say nothing on this problem (an empty list if they do)."""
        threshold = self.trace_threshold(teacher_value)
        if threshold is None or teacher_value is None:
            return []
        message = trace_warning(teacher_value, teacher_value - threshold, bounds)
        if message is None and waiting_value is not None and threshold <= waiting_value \
                < teacher_value:
            message = (f"the trace threshold V_T(s0) - {self.threshold_ratio:.3g} epsilon = "
                       f"{threshold:.4g} is "
                       f"at or below {waiting_value:.4g}, what an agent that believes nothing "
                       "applies reports (it plans to wait): the teacher never steps in for it; "
                       f"give an --epsilon below "
                       f"{(teacher_value - waiting_value) / self.threshold_ratio:.4g}")
        return [message] if message else []


def resolve_protocol(settings: ProtocolSettings, env: LearningEnvironment,
                     teacher_value: float | None) -> ProtocolSettings:
    """``settings`` resolved on this problem (:meth:`ProtocolSettings.resolved` with its bounds,
    V_T(s0) and the value of waiting)."""
    return settings.resolved(env.bounds, teacher_value, env.waiting_value)


def settings_warnings(env: LearningEnvironment, protocol: ProtocolSettings,
                      agent: AgentSettings, teacher_value: float | None) -> list[str]:
    """What makes these settings say nothing on this problem: an epsilon so large that the
    teacher can never step in, or never for an agent that believes nothing applies; an
    epsilon_T above the probability of some outcome."""
    notes = resolve_protocol(protocol, env, teacher_value).warnings(
        teacher_value, env.bounds, env.waiting_value)
    if "probabilities" in env.hidden:
        parts = env.parts  # per schema (or lifted part): the distributions to learn
        note = accuracy_warning(parts.probability, agent.epsilon_t, parts.names,
                                np.arange(parts.n_parts))
        if note:
            notes.append(note)
    return notes


def policy_value(agent: Agent) -> float:
    """V_A(s0): the agent's current plan (the policy U_A(s0) values) valued exactly on the true
    model (what neither the agent nor the teacher of Algorithm 1 knows; for experiments, tests
    and benchmarks), once per plan."""
    solution = agent.plan()
    if agent.plan_value is not None and agent.plan_value[0] is solution:
        return agent.plan_value[1]
    value = _policy_value(agent, solution)
    agent.plan_value = (solution, value)
    return value


def _policy_value(agent: Agent, solution: Solution) -> float:
    env, lay = agent.env, agent.env.layout
    row_action = agent.plan_actions
    true = env.true_mdp.probability.reshape(-1, lay.slots)

    def layout_rows(states: np.ndarray, rows: np.ndarray) -> np.ndarray:
        acting = rows >= 0
        out = np.full(len(states), -1, dtype=np.int64)
        out[acting] = lay.row_of(states[acting], row_action[rows[acting]])
        return out

    if math.isinf(env.horizon):
        weights = np.zeros(env.true_mdp.n_rows)
        rows = layout_rows(np.arange(len(solution.policy)), solution.policy)
        weights[rows[rows >= 0]] = 1.0
        return float(evaluate_policy(env.true_mdp, weights, env.gamma)[env.initial_state])
    stages = solution.stage_changes or StageChanges(solution.policy)
    ones = np.ones((len(stages.first), 1))
    first = layout_rows(np.arange(len(stages.first)), stages.first)[:, None]
    changes = [(states, layout_rows(states, rows)[:, None], np.ones((len(states), 1)))
               for states, rows in zip(stages.states, stages.rows, strict=True)]
    return float(StagePolicy.of(lay, (first, ones * (first >= 0)), changes).values(
        lay, true, env.gamma, int(env.horizon))[env.initial_state])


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


def resolved_for(agent: Agent, settings: ProtocolSettings, episodes: int,
                 teacher_value: float | None = None) -> ProtocolSettings:
    """``settings`` resolved for a run of ``episodes`` episodes of ``agent``: epsilon a number
    (:func:`resolve_protocol`, with V_T(s0) ``teacher_value`` and the value of waiting), and
    ``observe_episodes = "auto"`` Remark 1's m (:func:`observation_phase`)."""
    settings = resolve_protocol(settings, agent.env, teacher_value)
    if settings.observe_episodes == AUTO:
        length = observation_phase(agent, settings, episodes).episodes
        settings = replace(settings, observe_episodes=length)
    return settings


def observation_phase(agent: Agent, settings: ProtocolSettings, episodes: int
                      ) -> ObservationLength:
    """Remark 1's m = A_1 + A_2 for this agent and a run of ``episodes`` episodes; ``settings``
    resolved (epsilon a number: :func:`resolved_for`), so that m is the run's own."""
    if settings.epsilon is None:
        raise ProtocolError("the observation phase's length needs epsilon resolved on the "
                            "problem first (resolved_for or resolve_protocol)")
    return observation_length(agent, settings.tolerance, settings.k, episodes,
                              MAX_EPISODE_STEPS)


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

    protocol = settings.protocol
    v_t = teacher.value() if teacher is not None and protocol != "autonomous" else None
    settings = resolved_for(agent, settings, episodes, v_t)
    p_t = (teacher_goal_probability(teacher, MAX_EPISODE_STEPS)
           if teacher is not None and protocol == "goal-probability" else None)
    query = (EquivalenceQuery(teacher, settings.tolerance, settings.k)
             if teacher is not None and protocol == "equivalence-query" else None)
    records: list[EpisodeRecord] = []
    phase_returns: list[float] = []
    announced: tuple[object, float] | None = None  # P_A of the last plan: once per plan
    for episode in range(1, episodes + 1):
        u_a = agent.expected_utility()
        # the equivalence query's teacher computes V_A itself, once per model
        v_a = policy_value(agent) if evaluate_agent and query is None else None
        u_t = None
        if protocol in ("value", "goal-probability", "equivalence-query") \
                and teacher is not None and agent.mixed is not None:
            u_t = teacher.value_in(agent.mixed, agent.mixed_reward, agent.mixed_optimistic)
        threshold = settings.trace_threshold(v_t)
        trace, trace_steps, told = False, 0, 1 if protocol != "autonomous" else 0
        wants_trace = protocol == "value" and threshold is not None and u_a < threshold
        goal: GoalAnswer | None = None
        if p_t is not None:
            if announced is None or announced[0] is not agent.solution:
                announced = (agent.solution, goal_probability(agent, MAX_EPISODE_STEPS))
            goal = GoalAnswer(announced[1], p_t, settings.goal_threshold(p_t))
            threshold, wants_trace = goal.threshold, goal.trace
        if query is not None:
            answer = query.ask(agent)
            v_a, told, wants_trace = answer.agent_value, answer.told, answer.trace
        if wants_trace:
            assert teacher is not None
            trace_steps = give_trace(teacher, agent, rng, observer(episode))
            trace = True
        ret, steps = run_episode(agent, rng)
        if protocol == "no-communication" and threshold is not None and ret < threshold:
            assert teacher is not None
            trace_steps = give_trace(teacher, agent, rng, observer(episode))
            trace = True
        if protocol == "observation" and threshold is not None:
            told = steps  # the teacher watched the episode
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
                               u_t, undervalued, v_a, trace_steps,
                               goal.student if goal is not None else None, p_t, told)
        records.append(record)
        if progress is not None:
            progress(record)
    return records
