"""The communications section 4 names but does not build, and section 5's observation length.

Section 4: "there are many other possible forms of this communication such as announcing the
probability of reaching a goal or an equivalence query [10] type model, where the student
exposes its entire internal model to the teacher. We focus here on the communication of
utility". This module gives the student's side and the teacher's test of both, and Remark 1's
length m = A_1 + A_2 of an observation phase.

- **Goal probability** (:func:`goal_probability`, :func:`teacher_goal_probability`). The student
  announces P_A, the probability that its plan enters a goal state within the horizon in its
  own mixed model, entering the trap S_max counted as reaching the goal: the optimistic reading,
  as the mixed model's trap is worth the most any state can give. The teacher computes P_T, the
  probability that its own policy reaches the goal on the true model, and gives a trace when
  P_A < P_T - ((k-1)/k) epsilon_G, where epsilon_G is the margin on a probability, derived as
  epsilon is: :data:`~strips_apprentice.agent.bounds.EPSILON_FRACTION` of its range [0, 1].

  *What carries over from Theorem 2.* Where the only reward is a goal reward G > 0, with
  gamma = 1 and no step or effect rewards, a value is G times a goal probability and the trap
  is worth exactly G (:mod:`~strips_apprentice.agent.bounds`: rho = 0, G+ = G), so P_A = U_A / G,
  P_T = V_T / G, and the protocol is Algorithm 1 with epsilon = G epsilon_G: Theorem 2's bound
  on traces (at most the pessimistic mistakes) holds as it is. *What does not.* With costs,
  effect rewards or discounting the probability is not the value: the agent's plan is optimal
  for its value in its model, not for its goal probability, so U_T <= U_A has no counterpart
  P_T-in-model <= P_A; a trace may then come with no pessimistic mistake behind it (an agent
  that rightly avoids a goal not worth its costs is traced for ever), and an agent whose plan
  reaches the goal by a needlessly expensive route is never traced. The protocol's records keep
  U_T(s0) so that a study can count how many of its traces were useful (Definition 5).
- **Equivalence query** (:func:`equivalence_query`). The student exposes its whole mixed model;
  the teacher values its own policy in it (U_T, exactly) and on the true model (V_T), and the
  student's plan on the true model (V_A: the teacher knows the true model). It gives a trace
  only when U_T < V_T - epsilon/k, that is only when the model undervalues the teacher's policy
  (Definition 5: a trace is guaranteed to teach something), and the student's plan is not
  already within epsilon (V_A < V_T - epsilon). Every trace is then a pessimistic mistake shown,
  as in Theorem 2, and the teacher needs no estimate: what it pays is reading the whole model
  (:func:`model_size`), against one number for the value protocol.
- **Observation length** (:func:`observation_length`). Remark 1: the teacher watches
  m = A_1 + A_2 episodes, A_1 the PAC-MDP bound of the zone of tractable exploration (each
  episode may hold only one of its don't-knows) and A_2 the episodes from s0 that estimate
  V_A(s0) within epsilon/k (a Chernoff bound; here Hoeffding's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from strips_apprentice.agent.agents import Agent
from strips_apprentice.agent.teachers import Teacher
from strips_apprentice.learning import KWIKConjunction, KWIKMBDisjunction
from strips_apprentice.learning.preconditions import failures_needed
from strips_apprentice.learning.rewards import KWIKLinearRegression
from strips_apprentice.planning import evaluate_policy

PRACTICAL_OBSERVE_EPISODES = 5
"""The observation phase's length where Remark 1's m is larger than the run: a phase that
never ends would keep the teacher silent."""


# ---------------------------------------------------------------------- goal probability
def _episode_steps(horizon: float, cut: int) -> int:
    return cut if math.isinf(horizon) else int(horizon)


def goal_probability(agent: Agent, cut: int) -> float:
    """P_A: the probability that the agent's current plan, in its own mixed model, enters a goal
    state or the trap S_max within the horizon (``cut`` steps for an infinite one) from s0.
    The trap counts as the goal: the optimistic reading of a don't-know."""
    agent.plan()
    model, solution, env = agent.model, agent.solution, agent.env
    assert model is not None and solution is not None
    trap = env.layout.trap
    entry_state = np.repeat(model.row_state, np.diff(model.row_ptr))
    reached = np.append(env.goal, False)[model.next_state] | (
        (model.next_state == trap) & (entry_state != trap))
    policy = solution.stages if solution.stages is not None else solution.policy
    mdp = replace(model, reward=reached.astype(np.float64))
    return float(evaluate_policy(mdp, policy, 1.0, _episode_steps(env.horizon, cut))[
        env.initial_state])


def teacher_goal_probability(teacher: Teacher, cut: int) -> float:
    """P_T: the probability that the teacher's (possibly noisy) policy enters a goal state
    within the horizon (``cut`` steps for an infinite one) on the true model."""
    env, lay = teacher.env, teacher.env.layout
    reached = np.zeros(lay.next_state.shape)
    reached[:-1] = np.append(env.goal, False)[lay.next_state[:-1]]  # the trap's row: none
    return teacher.indicator_probability(reached, _episode_steps(env.horizon, cut))


@dataclass(frozen=True)
class GoalAnswer:
    student: float
    """P_A (optimistic)."""
    teacher: float
    """P_T."""
    threshold: float
    """P_T - ((k-1)/k) epsilon_G."""

    @property
    def trace(self) -> bool:
        return self.student < self.threshold


# ---------------------------------------------------------------------- equivalence query
def model_size(agent: Agent) -> int:
    """What the student exposes in an equivalence query, in numbers: the non-zero transition
    probabilities of its mixed model on the layout, and its rewards where they are learned."""
    assert agent.mixed is not None
    present = agent.mixed > 0
    return int(present.sum()) * (2 if agent.mixed_reward is not None else 1)


@dataclass(frozen=True)
class EquivalenceAnswer:
    teacher_in_model: float
    """U_T(s0): the teacher's policy valued exactly in the student's mixed model."""
    agent_value: float
    """V_A(s0): the student's plan valued exactly on the true model."""
    teacher_value: float
    undervalued: bool
    """U_T < V_T - epsilon/k (Definition 5)."""
    within_epsilon: bool
    """V_A >= V_T - epsilon."""
    told: int
    """The numbers the teacher read (:func:`model_size`)."""

    @property
    def trace(self) -> bool:
        return self.undervalued and not self.within_epsilon


class EquivalenceQuery:
    """The teacher's side of the equivalence query, one per run. U_T and V_A are recomputed only
    when the student's model changed: keyed on the model's arrays, which the agent builds anew
    exactly when a prediction changed (the same key as :meth:`Teacher.value_in`, the value
    protocol's U_T), so an episode costs what the value protocol's U_T costs plus one exact
    evaluation of the student's plan per model."""

    def __init__(self, teacher: Teacher, epsilon: float, k: float) -> None:
        self.teacher, self.epsilon, self.k = teacher, epsilon, k
        self._key: np.ndarray | None = None
        self._answer: EquivalenceAnswer | None = None
        self.evaluations = 0
        """How often U_T and V_A were computed (once per model)."""

    def ask(self, agent: Agent) -> EquivalenceAnswer:
        from strips_apprentice.agent.protocols import policy_value  # protocols imports us

        agent.plan()
        if self._answer is None or self._key is not agent.mixed:
            assert agent.mixed is not None
            v_t = self.teacher.value()
            u_t = self.teacher.value_in(agent.mixed, agent.mixed_reward, agent.mixed_optimistic)
            v_a = policy_value(agent)
            self._answer = EquivalenceAnswer(u_t, v_a, v_t, u_t < v_t - self.epsilon / self.k,
                                             v_a >= v_t - self.epsilon, model_size(agent))
            self._key = agent.mixed
            self.evaluations += 1
        return self._answer


# ---------------------------------------------------------------------- observation length
@dataclass(frozen=True)
class ObservationLength:
    """Remark 1's m = A_1 + A_2 and the length used."""

    a1: float
    """A_1: the don't-know bounds of the rows the trap may make attractive
    (:func:`dont_know_bounds`; math.inf where a learner states none)."""
    a1_parts: tuple[tuple[str, float], ...]
    """A_1 by learner."""
    a2: int
    """A_2: episodes from s0 for V_A(s0) within epsilon/k with probability 1 - delta
    (Hoeffding over the value range)."""
    value_range: float
    tolerance: float
    """epsilon/k."""
    delta: float
    limit: int
    """The longest phase that lets the teacher speak (the run's episodes)."""

    @property
    def m(self) -> float:
        return self.a1 + self.a2

    @property
    def episodes(self) -> int:
        """The phase's length: m, or :data:`PRACTICAL_OBSERVE_EPISODES` where m exceeds the
        run (the teacher would never see a phase end)."""
        if self.practical:
            return PRACTICAL_OBSERVE_EPISODES
        return max(int(math.ceil(self.m)), 1)

    @property
    def practical(self) -> bool:
        return not self.m <= self.limit

    def describe(self) -> str:
        parts = ", ".join(f"{name} {_count(v)}" for name, v in self.a1_parts) or "none"
        line = (f"observation phase m = A_1 + A_2 = {_count(self.m)} (Remark 1): A_1 = "
                f"{_count(self.a1)} don't-knows the trap may make attractive ({parts}), A_2 = "
                f"{self.a2:,} episodes (Hoeffding: range {self.value_range:.4g}, epsilon/k "
                f"{self.tolerance:.4g}, delta {self.delta:g})")
        if self.practical:
            line += (f"; far longer than the run's {self.limit:,} episodes, so the teacher "
                     f"would never speak: using the practical {PRACTICAL_OBSERVE_EPISODES}")
        return line


def _count(value: float) -> str:
    if math.isinf(value):
        return "unbounded"
    return f"{value:,.0f}" if value < 1e9 else f"{value:.3g}"


def hoeffding_episodes(value_range: float, tolerance: float, delta: float) -> int:
    """The i.i.d. returns in [V_min, V_max] whose mean is within ``tolerance`` of their
    expectation with probability 1 - delta: 2 exp(-2 n t^2 / R^2) <= delta, so
    n >= R^2 ln(2/delta) / (2 t^2)."""
    if value_range <= 0:
        return 1
    return max(int(math.ceil(value_range ** 2 * math.log(2.0 / delta)
                             / (2.0 * tolerance ** 2))), 1)


def dont_know_bounds(agent: Agent, steps: int) -> tuple[tuple[str, float], ...]:
    """Per KWIK learner, the most don't-knows it can still answer, from its own stated bound:
    every one of them is a row the trap may make attractive during the run (a row goes to the
    trap when any learner says "don't know" on it, and an MBP precondition that later holds
    uncovers the outcome keys behind it, so all unknown keys count, not only today's trap
    rows): m samples per unknown outcome key; per KWIK conjunction, a failure count per live
    hypothesis to rule out; KWIK linear regression's determinant bound over ``steps``
    observations. MBP learners give no don't-knows (their mistakes are the teacher's to
    fix); the KWIK-MB disjunction states no bound of its don't-knows alone (math.inf)."""
    out: list[tuple[str, float]] = []
    if agent.outcome_learner is not None and agent.settings.outcomes == "kwik":
        keys = np.arange(agent.outcome_learner.n_keys)
        unknown = keys[~agent.outcome_learner.predict(keys).known] if len(keys) else keys
        out.append(("outcomes", float(len(unknown) * agent.samples)))
    if agent.precondition_learners:
        total = 0.0
        for learner in agent.precondition_learners.values():
            if isinstance(learner, KWIKConjunction):
                failures = failures_needed(agent.settings.delta,
                                           agent.settings.min_effect_probability)
                total += max(learner.surviving - 1, 0) * max(failures, 1)
            elif isinstance(learner, KWIKMBDisjunction):
                total = math.inf
        if any(isinstance(lr, KWIKConjunction | KWIKMBDisjunction)
               for lr in agent.precondition_learners.values()):
            out.append(("preconditions", total))
    rewards = agent.reward_learner
    if isinstance(rewards, KWIKLinearRegression):
        norm = float(np.linalg.norm(agent.row_features, axis=-1).max(initial=1.0))
        out.append(("rewards", math.ceil(rewards.dont_know_bound(steps, norm))))
    return tuple(out)


def observation_length(agent: Agent, epsilon: float, k: float, episodes: int,
                       cut: int) -> ObservationLength:
    """Remark 1's m for this agent at the start of a run of ``episodes`` episodes."""
    env = agent.env
    steps = episodes * _episode_steps(env.horizon, cut)
    parts = dont_know_bounds(agent, steps)
    a1 = float(sum(v for _, v in parts))
    delta = agent.settings.delta
    a2 = hoeffding_episodes(env.bounds.value_range, epsilon / k, delta)
    return ObservationLength(a1, parts, a2, env.bounds.value_range, epsilon / k, delta,
                             episodes)
