"""The learning task: the true model that only the simulator and the teacher see.

From a domain and problem the agent is told the objects, the predicates, every action schema with
its outcomes (add and delete lists) and the structure of the rewards; what is *hidden* (by default
the preconditions and the outcome probabilities; optionally the reward amounts) it must learn.
Attempting an action whose true precondition is false changes nothing and costs the step reward.

States are the ones reachable from s0 under the true model, indexed once; when preconditions are
hidden, actions are all typed bindings of every schema (:func:`~strips_apprentice.grounding.ground`
with ``keep_inapplicable``), since the agent does not know which ones can ever apply; when they
are told, the bindings that static facts rule out are dropped.

**Slots.** Every (state, action) pair has up to ``max_outcomes`` outcome *slots*, and each slot
is a combination of *branches* of the action's *parts* (``EffectPart`` of the grounder):

- jointly (the default): one part per action whose branches are its joint outcomes, the same in
  every state (slot ``o`` is outcome ``o``);
- factored (``factored=True``, a dynamic Bayes net): the parts whose guards hold in the state,
  each with its own branches; a slot picks one branch of each, and its true probability is the
  product of theirs.

A part with several branches but none that changes nothing gets one more, *virtual* branch
"nothing happens" (true probability 0): the pessimistic prediction of an MBP learner ("no change
for this factor", section 4.2) needs a slot to put its mass on.

**Reward features.** Each slot's reward is linear in its features (:attr:`reward_features`): the
firings of each lifted reward term (``increase``/``decrease (reward)`` effect,
:class:`~strips_apprentice.grounding.task.RewardTerm`), then the step reward (every attempt) and
the goal reward (entering the goal), those two where the task has them. The agent told the
rewards' structure but not their amounts sees these features and learns the weights.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from strips_apprentice.agent.bounds import discounted_steps, value_bounds
from strips_apprentice.agent.footprint import (
    bytes_per_pair,
    check_learning_memory,
    reachability_watch,
)
from strips_apprentice.errors import ProtocolError
from strips_apprentice.grounding import DEFAULT_MAX_STATES, ArrayMDP, ground, reachable_mdp
from strips_apprentice.grounding.budget import MemoryBudget
from strips_apprentice.grounding.reachability import StateIndex, state_keys
from strips_apprentice.grounding.task import (
    MAX_JOINT_OUTCOMES,
    Change,
    GroundAction,
    Outcome,
    product,
)
from strips_apprentice.model import Domain, Problem

HIDDEN = ("preconditions", "probabilities", "rewards")
REWARD_TOLERANCE = 1e-9
"""Observed and modelled rewards closer than this are the same amount (sums of decimals)."""
DEFAULT_HIDDEN = ("preconditions", "probabilities")


@dataclass(frozen=True, eq=False)
class SlotLayout:
    """Fixed array layout of every model the agent plans on (true or learned).

    One row per (non-goal state, ground action) plus one row for the trap state ``S_max`` (index
    ``n_states``); each row has ``max_outcomes + 2`` entry slots: the outcome slots, a self-loop
    (an attempt that changes nothing), and the trap. Only the probabilities (and, when rewards are
    learned, the rewards) change from one model to the next, so building a model is filling an
    array.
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


@dataclass(frozen=True, eq=False)
class PartStructure:
    """How the slots of every (state, action) decompose into parts' branches.

    ``part[s, a, j]``: the id (an index into ``part_schema``) of the j-th active part, -1 past the
    last; ``branch[s, a, o, j]``: the branch of that part in slot ``o``. Jointly there is one part
    per schema (its outcomes are the branches), and ``branch`` is a broadcast view. Each part id
    has ``n_branches`` branches (virtual ones included) with true ``probability``, ``no_change``
    the index of its branch that changes nothing (``virtual`` where that branch is the added
    "nothing happens", of true probability 0), and ``deterministic`` parts (one real branch)
    need no learning. ``lifted`` is the part's leaf in its schema's lifted effect (0 jointly).
    """

    part: np.ndarray
    branch: np.ndarray
    part_schema: np.ndarray
    lifted: np.ndarray
    n_branches: np.ndarray
    no_change: np.ndarray
    deterministic: np.ndarray
    probability: np.ndarray
    names: tuple[str, ...]
    virtual: np.ndarray

    @property
    def n_parts(self) -> int:
        return len(self.part_schema)


def _changes_nothing(outcome: Outcome) -> bool:
    base = outcome.unconditional
    return (not outcome.is_conditional and not base.add_bits and not base.delete_bits
            and base.reward == 0 and not base.terms)


def _nothing(n_words: int) -> Outcome:
    """The virtual branch "nothing happens" (true probability 0)."""
    zero = np.zeros(n_words, dtype=np.uint64)
    return Outcome(0.0, (Change(None, zero, zero, 0.0),))


def _branches(outcomes: tuple[Outcome, ...]) -> tuple[tuple[Outcome, ...], int]:
    """A part's branches with the virtual "nothing happens" added where needed, and the index of
    the branch that changes nothing."""
    for i, outcome in enumerate(outcomes):
        if _changes_nothing(outcome):
            return outcomes, i
    if len(outcomes) == 1:
        return outcomes, -1
    return (*outcomes, _nothing(len(outcomes[0].unconditional.add))), len(outcomes)


class LearningEnvironment:
    """The true model, its simulator, and the truth an evaluator needs to count mistakes."""

    def __init__(self, domain: Domain, problem: Problem, gamma: float, horizon: float,
                 hidden: tuple[str, ...] = DEFAULT_HIDDEN, max_states: int = DEFAULT_MAX_STATES,
                 rmax: float | None = None, factored: bool = False,
                 max_memory: int | None = None) -> None:
        unknown = set(hidden) - set(HIDDEN)
        if unknown:
            raise ProtocolError(f"cannot hide {sorted(unknown)}: hidden parts are "
                                f"{', '.join(HIDDEN)}")
        if math.isinf(horizon) and gamma >= 1:
            raise ProtocolError("learning needs a finite horizon or a discount below 1")
        self.domain, self.problem = domain, problem
        self.gamma, self.horizon = gamma, horizon
        self.hidden = tuple(h for h in HIDDEN if h in hidden)
        self.factored = factored
        # told the preconditions, the agent knows which bindings can ever apply
        self.task = ground(domain, problem,
                           keep_inapplicable="preconditions" in self.hidden)
        self._budget = MemoryBudget(max_memory)
        # K at least: the joint outcomes of each action (one slot per pattern when factored)
        k_low = max((len(_branches(a.outcomes)[0]) for a in self.task.actions
                     if a.outcomes is not None and not factored), default=1)
        watch = reachability_watch(self._budget, len(self.task.actions), bytes_per_pair(
            k_low, 1, 0, 0, factored), per_state=8 * self.task.n_words + 16)
        reachable = reachable_mdp(self.task, max_states=max_states, max_memory=max_memory,
                                  progress=watch)
        self.states = reachable.states
        self.describe = reachable.describe
        self.goal = reachable.mdp.goal if reachable.mdp.goal is not None else np.zeros(
            len(self.states), dtype=bool)
        self.initial_state = 0
        actions = self.task.actions
        n_s = len(self.states)
        self._held = reachable.mdp.nbytes + self.states.nbytes
        self._index = StateIndex.of_rows(self.states)
        self._build_slots()  # first: it checks the memory budget before any dense array
        self.applicable = np.stack([a.applicable(self.states) for a in actions], axis=1) \
            if actions else np.zeros((n_s, 0), dtype=bool)
        self._build_rewards(rmax)
        same = self.successor == np.arange(n_s)[:, None, None]
        self.no_op = np.all((same & ~self._fires) | ~self.slot_exists, axis=2)
        """(S, A): every outcome of the action keeps the state and no reward term fires (it pays
        only the step reward), so an attempt there looks the same whether or not the action
        applies."""
        self.layout = self._layout()
        self.true_mdp = self.layout.mdp(self.true_probabilities())

    # ------------------------------------------------------------------ slots
    def _build_slots(self) -> None:
        """successor, probability, effect reward and term firings per (state, action, slot),
        and the part structure of the slots."""
        actions = self.task.actions
        n_s, n_a, n_t = len(self.states), len(actions), len(self.task.reward_terms)
        schema_index = {a.name: i for i, a in enumerate(self.task.domain.actions)}
        per_action = [self._factored_slots(a) if self.factored else self._joint_slots(a)
                      for a in actions]
        k = max((len(slots) for groups in per_action for _, slots, _ in groups), default=1)
        j_max = max((len(active) for groups in per_action for _, _, active in groups), default=1)
        self.max_outcomes = k
        features = (len(self.task.reward_terms) + 2) if "rewards" in self.hidden else 0
        check_learning_memory(self._budget, self._held, n_s, n_a, bytes_per_pair(
            k, max(j_max, 1), n_t, features, self.factored))
        self.successor = np.full((n_s, n_a, k), -1, dtype=np.int64)
        """-1 where the slot does not exist, or where its successor is not reachable under the
        true model (the action does not apply there): the layout sends those to the trap."""
        self.slot_exists = np.zeros((n_s, n_a, k), dtype=bool)
        self.probability = np.zeros((n_s, n_a, k))
        self.effect_reward = np.zeros((n_s, n_a, k))
        self.term_counts = np.zeros((n_s, n_a, k, n_t), dtype=np.int16)
        part = np.full((n_s, n_a, max(j_max, 1)), -1, dtype=np.int32)
        branch = None if not self.factored else np.zeros((n_s, n_a, k, max(j_max, 1)),
                                                          dtype=np.int16)
        part_ids: dict[tuple[int, int], int] = {}
        part_info: list[tuple[int, int, int, int, bool, tuple[float, ...], str, bool]] = []
        for j, (action, groups) in enumerate(zip(actions, per_action, strict=True)):
            schema = schema_index[action.schema]
            for rows, slots, active in groups:
                ids = []
                for lifted, probabilities, no_change, deterministic, virtual in active:
                    key = (schema, lifted)
                    if key not in part_ids:
                        part_ids[key] = len(part_info)
                        part_info.append((schema, lifted, len(probabilities), no_change,
                                          deterministic, probabilities,
                                          f"{action.schema}#{lifted}" if self.factored
                                          else action.schema, virtual))
                    ids.append(part_ids[key])
                part[rows[:, None], j, np.arange(len(ids))[None, :]] = ids
                states = self.states[rows]
                for o, (probability, outcome, branches) in enumerate(slots):
                    nxt, rew = outcome.apply(states)
                    self.successor[rows, j, o] = self._index.lookup(state_keys(nxt))
                    self.slot_exists[rows, j, o] = True
                    self.probability[rows, j, o] = probability
                    self.effect_reward[rows, j, o] = rew
                    self.term_counts[rows, j, o] = outcome.term_counts(states, n_t)
                    if branch is not None:
                        branch[rows[:, None], j, o, np.arange(len(branches))[None, :]] = branches
        if branch is None:  # jointly, the branch of slot o is o
            branch = np.broadcast_to(np.arange(k, dtype=np.int16)[None, None, :, None],
                                     (n_s, n_a, k, 1))
        info = list(zip(*part_info, strict=True)) if part_info else [()] * 8
        width = max((len(p) for p in info[5]), default=1)
        probability = np.zeros((len(part_info), width))
        for i, p in enumerate(info[5]):
            probability[i, : len(p)] = p
        columns = [np.array(c, dtype=np.int64) for c in info[:4]]
        self.parts = PartStructure(part, branch, columns[0], columns[1], columns[2], columns[3],
                                   np.array(info[4], dtype=bool), probability, tuple(info[6]),
                                   np.array(info[7], dtype=bool))
        # a slot is virtual where one of its parts takes its virtual branch (probability 0)
        self.slot_virtual = np.zeros_like(self.slot_exists)
        if self.parts.n_parts:
            safe = np.maximum(part, 0)
            on_virtual = ((part >= 0) & self.parts.virtual[safe])[:, :, None, :] & (
                branch == self.parts.no_change[safe][:, :, None, :])
            self.slot_virtual = on_virtual.any(axis=3) & self.slot_exists
        """(S, A, K): slots that take a virtual "nothing happens" branch: the agent, told the
        outcomes, knows the true model never lands there."""

    def _joint_slots(self, action: GroundAction) -> list[tuple[np.ndarray, list, list]]:
        """One group of all states: the action's joint outcomes as one part."""
        if action.outcomes is None:
            raise ProtocolError(
                f"{action.name} has more than {MAX_JOINT_OUTCOMES} joint outcomes (a factored "
                "effect): learn its probabilities per part with --granularity factored")
        branches, no_change = _branches(action.outcomes)
        slots = [(o.probability, o, (i,)) for i, o in enumerate(branches)]
        return [(np.arange(len(self.states)), slots,
                 [(0, tuple(o.probability for o in branches), no_change,
                   len(action.outcomes) == 1, no_change == len(action.outcomes))])]

    def _factored_slots(self, action: GroundAction) -> list[tuple[np.ndarray, list, list]]:
        """Per pattern of active parts, the states showing it and the product of the parts'
        branches (the slots)."""
        n_words = self.states.shape[1]
        if not action.parts:
            return [(np.arange(len(self.states)), [(1.0, _nothing(n_words), ())], [])]
        patterns, inverse = np.unique(action.active_parts(self.states), axis=0,
                                      return_inverse=True)
        inverse = np.asarray(inverse).reshape(-1)
        groups = []
        for i, pattern in enumerate(patterns):
            parts = [p for p, on in zip(action.parts, pattern, strict=True) if on]
            options = [_branches(p.outcomes) for p in parts]
            slots = []
            for choice in itertools.product(*(range(len(b)) for b, _ in options)):
                chosen = [branches[c] for (branches, _), c in zip(options, choice, strict=True)]
                joint = product([(o,) for o in chosen], n_words)[0]
                slots.append((math.prod(o.probability for o in chosen), joint, choice))
            active = [(p.lifted, tuple(o.probability for o in b), nc, len(p.outcomes) == 1,
                       nc == len(p.outcomes)) for p, (b, nc) in zip(parts, options, strict=True)]
            groups.append((np.flatnonzero(inverse == i), slots, active))
        return groups

    def _build_rewards(self, rmax: float | None) -> None:
        n_s = len(self.states)
        step, goal_reward = self.task.step_reward, self.task.goal_reward
        known = self.successor >= 0
        reaches_goal = np.zeros_like(known, dtype=bool)
        reaches_goal[known] = self.goal[self.successor[known]]
        self.reaches_goal = reaches_goal
        self.step_reward = step
        self._fires = self.term_counts.any(axis=3)
        self.outcome_reward = self.effect_reward + step + goal_reward * reaches_goal
        # reward features: term firings, then step and goal where the task has them
        terms = self.task.reward_terms
        # (name, amount, its feature in a failed attempt): the step reward is paid, no goal
        extra = [e for e in (("step", step, 1.0), ("goal", goal_reward, 0.0)) if e[1]]
        self.reward_names = [t.name for t in terms] + [name for name, _, _ in extra]
        self.reward_weights = [t.amount for t in terms] + [amount for _, amount, _ in extra]
        self.failure_features = np.array([0.0] * len(terms) + [f for _, _, f in extra])
        self.reward_features = np.zeros((n_s, 0, 0, len(self.reward_names)))
        if "rewards" in self.hidden:  # built only where learned: (S, A, K) per feature
            columns = [self.term_counts.astype(np.float64)]
            if step:
                columns.append(np.ones((*self.successor.shape, 1)))
            if goal_reward:
                columns.append(reaches_goal[..., None].astype(np.float64))
            self.reward_features = np.concatenate(columns, axis=3)
        """(S, A, K, F) per slot (only when rewards are hidden): the slot's reward is
        ``reward_features @ reward_weights``; a failed attempt has ``failure_features``."""
        # the trap's rewards: the optimistic bound of agent/bounds.py, or R_max if given. With
        # the amounts hidden the bound is computed from them all the same: as in R-max, the
        # agent is assumed to know a bound on the rewards, and this one is the tightest
        self.bounds = value_bounds(step_reward=step, goal_reward=goal_reward,
                                   effect_rewards=self.effect_reward[self.slot_exists],
                                   gamma=self.gamma, horizon=self.horizon)
        if rmax is not None:
            self.bounds = self.bounds.with_rmax(rmax)
        self.rmax = self.bounds.trap_reward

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
        outcome_probs = self.probability[lay.row_states].reshape(-1, k)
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
        cumulative = np.cumsum(self.probability[state, action])
        o = int(np.searchsorted(cumulative, rng.random(), side="right"))
        if o >= len(cumulative) or self.successor[state, action, o] < 0:
            return self.step_reward, state  # the leftover mass: nothing happens
        return float(self.outcome_reward[state, action, o]), int(self.successor[state, action, o])

    @property
    def waiting_value(self) -> float:
        """The value from s0 of a world where nothing applies: every attempt fails and pays the
        step reward, H times (discounted). An agent whose learners believe that (MBP's
        preconditions before any positive example, MBP's "nothing happens" before m samples)
        plans to wait and reports this U_A(s0)."""
        return self.step_reward * discounted_steps(self.gamma, self.horizon)

    @property
    def rewards_told(self) -> bool:
        """The agent knows every reward amount, so an observed reward tells outcomes apart."""
        return "rewards" not in self.hidden

    def consistent_outcomes(self, state: int, action: int, next_state: int,
                            reward: float | None = None) -> np.ndarray:
        """(K,) bool: the slots of the action in ``state`` that explain the observation: they
        lead to ``next_state`` and, where the amounts are told and ``reward`` was observed, pay
        it. Virtual slots ("nothing happens" where no told outcome is that, probability 0) never
        explain an observation: where only one does, the action did not apply (no slot)."""
        consistent = self.successor[state, action] == next_state
        consistent &= ~self.slot_virtual[state, action]
        if reward is not None and self.rewards_told:  # np.isclose costs 100 us a call here
            consistent &= np.abs(self.outcome_reward[state, action] - reward) <= REWARD_TOLERANCE
        return consistent

    def shows_applied(self, state: int, action: int, next_state: int,
                      reward: float | None = None) -> bool:
        """Whether the observation proves that the action applied: the state changed, or (the
        amounts told) the reward is not what a failed attempt pays (the step reward), as when a
        move that fails inside its ``probabilistic`` still pays the cost written beside it."""
        if next_state != state:
            return True
        return reward is not None and self.rewards_told and not math.isclose(
            reward, self.step_reward, rel_tol=0.0, abs_tol=REWARD_TOLERANCE)

