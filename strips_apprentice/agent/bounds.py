"""The optimistic value of a "don't know", and the value scale the protocol's defaults follow.

Section 3.2 replaces every "don't know" with a transition to the trap state S_max, which is
worth R_max at every remaining step. The KWIK guarantees need only *optimism*: the trap must be
worth at least what the true model could give from there. R_max per step is optimistic but far
from tight: with a goal reward of 1 and a horizon of 100 a "don't know" is worth 100 where no
policy earns more than 1, and an agent chases don't-knows long after its model is good enough.

:func:`value_bounds` computes, from what the agent is told (the reward structure, the horizon,
gamma), a per-stage bound B_t on the value of any non-goal state of the true model with t steps
to go, and the trap rewards that make the trap worth exactly B_t at every t. Let

- rho = step reward + max(0, largest reward effect of one transition): the most any transition
  pays apart from the goal reward (a failed attempt pays the step reward alone, hence the 0);
- G+ = max(goal reward, 0): the goal reward, paid at most once (goal states absorb, reward 0);
- S_t = 1 + gamma + ... + gamma^(t-1).

A t-step return from a non-goal state that enters the goal at transition j <= t is at most
S_j rho + gamma^(j-1) G+, and one that never does is at most S_t rho. So every t-step return is
at most

    B_t = S_t rho + G+   when rho >= 0   (S_j <= S_t, gamma^(j-1) G+ <= G+),
    B_t = rho + G+       when rho < 0    (S_j rho <= rho and S_t rho <= rho for j, t >= 1),

which is B_t = rho + G+ + gamma max(rho, 0) S_(t-1) in both cases: the value, with t steps to go,
of a transition paying ``trap_entry = rho + G+`` into an absorbing trap paying ``trap_reward =
max(rho, 0)`` per step. The trap is therefore an upper bound at every steps-to-go, not only at the
horizon, which is what optimism needs at every stage of backward induction; for gamma = 1 it is
attained whenever the goal can be entered on the last step after collecting rho at every step
(and, with a step cost, by reaching the goal at once). Infinite horizons (gamma < 1) take
S_inf = 1 / (1 - gamma).

Where the reward amounts are hidden (learned, not told), the agent cannot compute rho and G+;
then, as in R-max, a range [lo, hi] holding every transition's reward (goal reward included) is
assumed known (``reward_range``), and the same argument with rho = hi and G+ = 0 gives the bound.

The least value, used for the value range and the warnings, follows the same way from
rho- = step reward + min(0, smallest reward effect) and G- = min(goal reward, 0):
L_t = min(rho-, S_t rho-) + G-. Every policy of the true model, and of the agent's mixed model
(whose trap pays at least that much), is worth at least L_H from s0.

The default epsilon of the protocol is ``EPSILON_FRACTION`` of the value range B_H - L_H.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

EPSILON_FRACTION = 0.1
"""The default epsilon as a fraction of the value range V_max - V_min."""


def discounted_steps(gamma: float, steps: float) -> float:
    """S_t = 1 + gamma + ... + gamma^(t-1) (t may be infinite when gamma < 1)."""
    if steps <= 0:
        return 0.0
    if gamma >= 1:
        return float(steps)
    if math.isinf(steps):
        return 1.0 / (1.0 - gamma)
    return (1.0 - gamma ** steps) / (1.0 - gamma)


@dataclass(frozen=True)
class ValueBounds:
    """Per-stage bounds on the values of the true model, and the trap that realises the upper
    one (see the module docstring for why it is an upper bound)."""

    gamma: float
    horizon: float
    trap_entry: float
    """Reward of the transition into S_max (rho + G+, or R_max with an override)."""
    trap_reward: float
    """Reward per step in S_max (max(rho, 0), or R_max with an override)."""
    step_max: float
    """rho: the most one transition pays apart from the goal reward."""
    step_min: float
    """rho-: the least one transition pays apart from the goal reward."""
    goal_max: float
    goal_min: float
    source: str = "bound"
    """``bound`` (computed from the reward structure) or ``rmax`` (the paper's R_max trap)."""

    def upper(self, steps_to_go: float) -> float:
        """The trap's value with ``steps_to_go`` steps left (B_t; 0 for t = 0)."""
        if steps_to_go <= 0:
            return 0.0
        return self.trap_entry + self.gamma * self.trap_reward * discounted_steps(
            self.gamma, steps_to_go - 1)

    def lower(self, steps_to_go: float) -> float:
        """L_t: no policy is worth less from a non-goal state with ``steps_to_go`` left."""
        if steps_to_go <= 0:
            return 0.0
        s = discounted_steps(self.gamma, steps_to_go)
        return min(self.step_min, s * self.step_min) + self.goal_min

    @property
    def v_max(self) -> float:
        """B_H: the bound on any value with the whole horizon to go."""
        return self.upper(self.horizon)

    @property
    def v_min(self) -> float:
        return self.lower(self.horizon)

    @property
    def value_range(self) -> float:
        return max(self.v_max - self.v_min, 0.0)

    def default_epsilon(self, fraction: float = EPSILON_FRACTION) -> float:
        """``fraction`` of the value range (1 where the range is empty: all values equal)."""
        width = self.value_range
        return fraction * width if width > 0 else 1.0

    def with_rmax(self, rmax: float) -> ValueBounds:
        """The paper's trap: R_max on entry and at every step (``--rmax``). Optimistic only if
        R_max bounds every transition's reward; the lower bound takes it into account."""
        return ValueBounds(self.gamma, self.horizon, rmax, rmax, self.step_max,
                           min(self.step_min, rmax), self.goal_max, self.goal_min, "rmax")

    def describe(self) -> str:
        """One line for a header: the bound, the trap, the range."""
        how = ("R_max given" if self.source == "rmax"
               else "goal reward once, the largest step and effect rewards at every step")
        return (f"a don't-know is worth at most {self.v_max:.4g} from s0 ({how}: trap entry "
                f"{self.trap_entry:g}, then {self.trap_reward:g} per step); values lie in "
                f"[{self.v_min:.4g}, {self.v_max:.4g}]")


def value_bounds(*, step_reward: float, goal_reward: float, effect_rewards: np.ndarray | None,
                 gamma: float, horizon: float,
                 reward_range: tuple[float, float] | None = None) -> ValueBounds:
    """The optimistic bound of the module docstring.

    ``effect_rewards`` holds what the reward effects of one transition can pay: an array over
    (state, action, outcome), or any array whose largest and smallest entries bound what one
    transition's effects pay (e.g. per action, the sums of its positive and of its negative
    terms); None or empty for no reward effects. ``reward_range`` (lo, hi) replaces all of
    them where the amounts are hidden: every transition's reward, goal included, lies in
    [lo, hi] (the R-max assumption).
    """
    if reward_range is not None:
        lo, hi = (float(x) for x in reward_range)
        if lo > hi:
            raise ValueError(f"the reward range [{lo:g}, {hi:g}] is empty")
        step_max, step_min, goal_max, goal_min = hi, lo, 0.0, 0.0
    else:
        effects = np.asarray(effect_rewards if effect_rewards is not None else [], dtype=float)
        step_max = step_reward + max(0.0, float(effects.max(initial=0.0)))
        step_min = step_reward + min(0.0, float(effects.min(initial=0.0)))
        goal_max, goal_min = max(goal_reward, 0.0), min(goal_reward, 0.0)
    return ValueBounds(gamma, horizon, step_max + goal_max, max(step_max, 0.0), step_max,
                       step_min, goal_max, goal_min)


# ---------------------------------------------------------------------- settings that say nothing
def trace_warning(teacher_value: float, margin: float, bounds: ValueBounds) -> str | None:
    """A warning when V_T - ((k-1)/k) epsilon lies below every value the agent can report:
    U_A(s0) >= L_H always, so the teacher of Algorithm 1 can never step in."""
    threshold = teacher_value - margin
    if threshold >= bounds.v_min:
        return None
    if teacher_value <= bounds.v_min:
        return (f"V_T(s0) = {teacher_value:.4g} is the smallest value any policy can have: the "
                "teacher can never step in, and there is nothing to learn from it")
    return (f"the trace threshold V_T(s0) - ((k-1)/k) epsilon = {threshold:.4g} is below the "
            f"smallest value any policy can have ({bounds.v_min:.4g}): the teacher can never "
            f"step in; give a smaller --epsilon (the value range is {bounds.value_range:.4g})")


def accuracy_warning(probability: np.ndarray, epsilon_t: float,
                     names: tuple[str, ...] | None = None,
                     actions: np.ndarray | None = None) -> str | None:
    """A warning when epsilon_T exceeds the probability of some outcome of a stochastic action:
    a prediction that the outcome never happens is then within epsilon_T of the truth, so it is
    never counted a mistake (Definition 2), and m samples rarely show it.

    ``probability`` has the outcome probabilities on its last axis (0 where an action has fewer
    outcomes; the leftover mass is the "nothing happens" outcome) and the actions on the one
    before, as in (actions, outcomes) or (states, actions, outcomes), unless ``actions`` gives
    the action of each (rows, outcomes) row; ``names`` name the actions.
    """
    p = np.asarray(probability, dtype=float)
    if p.size == 0:
        return None
    flat = p.reshape(-1, p.shape[-1])
    leftover = np.clip(1.0 - flat.sum(axis=1), 0.0, 1.0)
    full = np.concatenate([flat, leftover[:, None]], axis=1)
    tol = 1e-9
    stochastic = np.flatnonzero((full > tol).sum(axis=1) > 1)
    if not len(stochastic):
        return None
    smallest = np.where(full > tol, full, np.inf)[stochastic].min(axis=1)
    which = int(np.argmin(smallest))
    p_min = float(smallest[which])
    if epsilon_t <= p_min + tol:
        return None
    label = ""
    if names is not None and p.ndim >= 2:
        action = (int(stochastic[which]) % p.shape[-2] if actions is None
                  else int(actions[stochastic[which]]))
        label = f" (an outcome of {names[action]})" if action < len(names) else ""
    return (f"epsilon_T = {epsilon_t:g} is above the smallest outcome probability "
            f"{p_min:.4g}{label}: a prediction that such an outcome never happens is not "
            f"counted a mistake; give a smaller --epsilon-t")
