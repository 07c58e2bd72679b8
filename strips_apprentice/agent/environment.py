"""The learning task: the true model that only the simulator and the teacher see.

From a domain and problem the agent is told the objects, the predicates, every action schema with
its outcomes (add and delete lists) and the rewards; what is *hidden* (by default the
preconditions and the outcome probabilities) it must learn. Attempting an action whose true
precondition is false changes nothing and costs the step reward.

States are the ones reachable from s0 under the true model, indexed once; when preconditions are
hidden, actions are all typed bindings of every schema (:func:`~strips_apprentice.grounding.ground`
with ``keep_inapplicable``), since the agent does not know which ones can ever apply; when they
are told, the bindings that static facts rule out are dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from strips_apprentice.agent.bounds import value_bounds
from strips_apprentice.errors import ProtocolError
from strips_apprentice.grounding import DEFAULT_MAX_STATES, ArrayMDP, ground, reachable_mdp
from strips_apprentice.grounding.reachability import StateIndex, state_keys
from strips_apprentice.model import Domain, Problem

HIDDEN = ("preconditions", "probabilities")


@dataclass(frozen=True, eq=False)
class SlotLayout:
    """Fixed array layout of every model the agent plans on (true or learned).

    One row per (non-goal state, ground action) plus one row for the trap state ``S_max`` (index
    ``n_states``); each row has ``max_outcomes + 2`` entry slots: the outcomes' successors, a
    self-loop (an attempt that changes nothing), and the trap. Only the probabilities change from
    one model to the next, so building a model is filling one array.
    """

    n_states: int
    n_actions: int
    max_outcomes: int
    row_states: np.ndarray  # non-goal states, in row-block order
    state_ptr: np.ndarray
    row_action: np.ndarray
    row_ptr: np.ndarray
    next_state: np.ndarray  # (rows, slots)
    reward: np.ndarray  # (rows, slots)
    action_names: tuple[str, ...]

    @property
    def slots(self) -> int:
        return self.max_outcomes + 2

    @property
    def trap(self) -> int:
        return self.n_states

    def row_of(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        return self.state_ptr[states] + actions

    def mdp(self, probability: np.ndarray, reward: np.ndarray | None = None) -> ArrayMDP:
        """An ArrayMDP with these (rows, slots) probabilities (and rewards, when changed)."""
        return ArrayMDP(self.state_ptr, self.row_action, self.row_ptr, self.next_state.ravel(),
                        probability.ravel(),
                        (self.reward if reward is None else reward).ravel(),
                        self.action_names, 0)


class LearningEnvironment:
    """The true model, its simulator, and the truth an evaluator needs to count mistakes."""

    def __init__(self, domain: Domain, problem: Problem, gamma: float, horizon: float,
                 hidden: tuple[str, ...] = HIDDEN, max_states: int = DEFAULT_MAX_STATES,
                 rmax: float | None = None) -> None:
        unknown = set(hidden) - set(HIDDEN)
        if unknown:
            raise ProtocolError(f"cannot hide {sorted(unknown)}: hidden parts are "
                                f"{', '.join(HIDDEN)}")
        if math.isinf(horizon) and gamma >= 1:
            raise ProtocolError("learning needs a finite horizon or a discount below 1")
        self.domain, self.problem = domain, problem
        self.gamma, self.horizon = gamma, horizon
        self.hidden = tuple(h for h in HIDDEN if h in hidden)
        # told the preconditions, the agent knows which bindings can ever apply
        self.task = ground(domain, problem,
                           keep_inapplicable="preconditions" in self.hidden)
        reachable = reachable_mdp(self.task, max_states=max_states)
        self.states = reachable.states
        self.describe = reachable.describe
        self.goal = reachable.mdp.goal if reachable.mdp.goal is not None else np.zeros(
            len(self.states), dtype=bool)
        self.initial_state = 0
        actions = self.task.actions
        n_s, n_a = len(self.states), len(actions)
        self.max_outcomes = max((len(a.outcomes) for a in actions), default=1)
        k = self.max_outcomes
        self.applicable = np.stack([a.applicable(self.states) for a in actions], axis=1) \
            if n_a else np.zeros((n_s, 0), dtype=bool)
        index = StateIndex.of_rows(self.states)
        self.successor = np.full((n_s, n_a, k), -1, dtype=np.int64)
        self.outcome_reward = np.zeros((n_s, n_a, k))
        self.probability = np.zeros((n_a, k))
        self.n_outcomes = np.array([len(a.outcomes) for a in actions], dtype=np.int64)
        self.no_change = np.full(n_a, -1, dtype=np.int64)
        for j, action in enumerate(actions):
            for o, outcome in enumerate(action.outcomes):
                nxt, rew = outcome.apply(self.states)
                self.successor[:, j, o] = index.lookup(state_keys(nxt))
                self.outcome_reward[:, j, o] = rew
                self.probability[j, o] = outcome.probability
                base = outcome.unconditional
                if not outcome.is_conditional and not base.add_bits and not base.delete_bits \
                        and base.reward == 0 and self.no_change[j] < 0:
                    self.no_change[j] = o
        step, goal_reward = self.task.step_reward, self.task.goal_reward
        known = self.successor >= 0
        reaches_goal = np.zeros_like(known)
        reaches_goal[known] = self.goal[self.successor[known]]
        self.effect_reward = self.outcome_reward  # the reward effects alone
        self.reaches_goal = reaches_goal
        self.outcome_reward = self.outcome_reward + step + goal_reward * reaches_goal
        self.step_reward = step
        # the trap's rewards: the optimistic bound of agent/bounds.py, or R_max if given
        self.bounds = value_bounds(step_reward=step, goal_reward=goal_reward,
                                   effect_rewards=self.effect_reward, gamma=gamma,
                                   horizon=horizon)
        if rmax is not None:
            self.bounds = self.bounds.with_rmax(rmax)
        self.rmax = self.bounds.trap_reward
        k_valid = np.arange(k)[None, None, :] < self.n_outcomes[None, :, None]
        same = (self.successor == np.arange(n_s)[:, None, None]) & (
            self.outcome_reward == step)
        self.no_op = np.all(same | ~k_valid, axis=2)
        """(S, A): every outcome of the action keeps the state and pays only the step reward, so
        an attempt there looks the same whether or not the action applies."""
        self.layout = self._layout()
        self.true_mdp = self.layout.mdp(self.true_probabilities())

    # ------------------------------------------------------------------ the layout
    def _layout(self) -> SlotLayout:
        n_s, n_a, k = len(self.states), len(self.task.actions), self.max_outcomes
        slots = k + 2
        row_states = np.flatnonzero(~self.goal)
        per_state = np.where(self.goal, 0, n_a)
        state_ptr = np.zeros(n_s + 2, dtype=np.int64)
        state_ptr[1:n_s + 1] = np.cumsum(per_state)
        state_ptr[n_s + 1] = state_ptr[n_s] + 1  # the trap's row
        n_rows = int(state_ptr[-1])
        row_action = np.concatenate([np.tile(np.arange(n_a, dtype=np.int32), len(row_states)),
                                     [0]]).astype(np.int32)
        next_state = np.full((n_rows, slots), n_s, dtype=np.int32)
        reward = np.full((n_rows, slots), self.bounds.trap_entry)
        reward[-1] = self.bounds.trap_reward  # the trap's own row
        succ = self.successor[row_states].reshape(-1, k)
        next_state[:-1, :k] = np.where(succ >= 0, succ, n_s)
        reward[:-1, :k] = self.outcome_reward[row_states].reshape(-1, k)
        next_state[:-1, k] = np.repeat(row_states, n_a)
        reward[:-1, k] = self.step_reward
        names = tuple(a.name for a in self.task.actions)
        return SlotLayout(n_s, n_a, k, row_states, state_ptr, row_action,
                          np.arange(n_rows + 1, dtype=np.int64) * slots, next_state, reward,
                          names)

    def true_probabilities(self) -> np.ndarray:
        """(rows, slots) probabilities of the true model in the learning semantics."""
        lay = self.layout
        k = self.max_outcomes
        prob = np.zeros((lay.row_ptr.size - 1, lay.slots))
        app = self.applicable[lay.row_states].reshape(-1)
        outcome_probs = np.tile(self.probability, (len(lay.row_states), 1))
        prob[:-1, :k] = np.where(app[:, None], outcome_probs, 0.0)
        prob[:-1, k] = np.where(app, 1.0 - outcome_probs.sum(axis=1), 1.0)
        prob[-1, k + 1] = 1.0
        np.clip(prob, 0.0, 1.0, out=prob)
        return prob

    # ------------------------------------------------------------------ simulation
    @property
    def n_actions(self) -> int:
        return len(self.task.actions)

    def is_terminal(self, state: int) -> bool:
        return bool(self.goal[state])

    def step(self, state: int, action: int, rng: np.random.Generator) -> tuple[float, int]:
        """Execute ``action`` in ``state`` under the true model: (reward, next state)."""
        if not self.applicable[state, action]:
            return self.step_reward, state
        probs = self.probability[action, : self.n_outcomes[action]]
        u = rng.random()
        cumulative = np.cumsum(probs)
        o = int(np.searchsorted(cumulative, u, side="right"))
        if o >= len(probs):  # the leftover mass: nothing happens
            return self.step_reward, state
        return float(self.outcome_reward[state, action, o]), int(self.successor[state, action, o])

    def consistent_outcomes(self, state: int, action: int, next_state: int) -> np.ndarray:
        """Which of the action's known outcomes turn ``state`` into ``next_state``."""
        k = self.n_outcomes[action]
        return self.successor[state, action, :k] == next_state
