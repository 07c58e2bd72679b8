"""Teachers: policies on the true model, with V_T(s0) computed exactly by policy evaluation.

A teacher is optimal on the true model, or optimal under a modified reward (ignoring some reward
terms, as the paper's Wumpus "hunting" teacher ignores berries), or optimal over a restricted set
of action schemas; or it follows explicit rules from conditions to actions. Any of them can be
noisy: with probability ``noise`` its chosen action is replaced by a named twin (the paper's
blocks-world teacher uses the unreliable actions half the time). Teachers are written as files
(:mod:`strips_apprentice.language`, start symbol ``teacher_file``) or built in code.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from strips_apprentice.agent.compact import StagePolicy, compact_layout
from strips_apprentice.agent.environment import LearningEnvironment
from strips_apprentice.errors import ProtocolError
from strips_apprentice.grounding.conditions import ConditionCompiler, typed_bindings
from strips_apprentice.model import TeacherSpec, TypeRef, type_names
from strips_apprentice.planning import StageChanges, evaluate_policy, solve

FORBIDDEN = -1e9  # planning reward of a row the teacher may not use

Chooser = Callable[[int, int], int | None]
"""The action of a trace in (state, steps to go); None ends the trace."""
Stepper = Callable[[int, int], tuple[float, int]]
"""(reward, next state) of an action in a state, in place of the simulator."""


class Teacher:
    """A (possibly noisy, non-stationary) policy on a :class:`LearningEnvironment`."""

    def __init__(self, env: LearningEnvironment, spec: TeacherSpec) -> None:
        self.env, self.spec = env, spec
        if not 0 <= spec.noise <= 1:
            raise ProtocolError(f"teacher noise must be in [0, 1], not {spec.noise}")
        schemas = {a.name for a in env.domain.actions}
        for name in list(spec.actions or ()) + [n for pair in spec.twins for n in pair] + [
                n for n in spec.ignore_rewards if n not in ("step", "goal")]:
            if name not in schemas:
                raise ProtocolError(f"teacher '{spec.name}' names no action schema '{name}'")
        self.twin = self._twins()
        lay = env.layout
        self.keys = self._keys()
        """The action each layout row stands for (-1: none), as the teacher plans it: a sparse
        layout's aggregate stay its lowest member the teacher may use."""
        self._forbidden = None if spec.actions is None else ~np.isin(
            self._schemas()[np.maximum(self.keys, 0)], list(spec.actions))
        """The layout rows of schemas a restricted teacher may not use (the trap's included)."""
        self._rule_members: dict[int, int] = {}
        """A sparse layout's states where a rule names an action that does not apply there."""
        if spec.policy == "optimal":
            self.policy = self._optimal_stages()
        elif spec.policy == "rules":
            self.policy = StageChanges(self._rule_policy())
        else:
            raise ProtocolError(f"unknown teacher policy '{spec.policy}' (optimal or rules)")
        """The base (noise-free) layout row per state and stage (-1: no action there)."""
        self.n_rows = lay.row_ptr.size - 1
        self._value: float | None = None
        self._value_in: tuple[np.ndarray, float] | None = None
        self._policy: StagePolicy | None = None  # indexed for U_T and P_T, once

    # ------------------------------------------------------------------ construction
    def _twins(self) -> np.ndarray:
        env = self.env
        by_name = {(a.schema, a.args): i for i, a in enumerate(env.task.actions)}
        twin = np.arange(env.n_actions)
        pairs = dict(self.spec.twins)
        for i, a in enumerate(env.task.actions):
            if a.schema in pairs:
                twin[i] = by_name.get((pairs[a.schema], a.args), i)
        return twin

    def _schemas(self) -> np.ndarray:
        return np.array([a.schema for a in self.env.task.actions])

    def _keys(self) -> np.ndarray:
        env, lay = self.env, self.env.layout
        if lay.aggregate is None:
            return lay.row_action
        keys = lay.row_action.astype(np.int64)
        actions = np.arange(env.n_actions)
        if self.spec.actions is not None:
            actions = actions[np.isin(self._schemas(), list(self.spec.actions))]
        lowest = env.lowest_member(actions)
        keys[lay.aggregate == 1] = lowest[lay.row_state[lay.aggregate == 1]]
        keys[lay.aggregate == 2] = -1  # the members' trap: no such step in the true model
        return keys

    def _planning_reward(self) -> np.ndarray:
        env, lay, spec = self.env, self.env.layout, self.spec
        if not spec.ignore_rewards and spec.actions is None:
            return lay.reward  # the true rewards
        k = env.max_outcomes
        ignored = set(spec.ignore_rewards)
        schema = self._schemas()[np.maximum(self.keys[:-1], 0)]
        effect = env.effect_reward.copy()
        for name in ignored - {"step", "goal"}:
            effect[schema == name] = 0.0
        step = 0.0 if "step" in ignored else env.step_reward
        goal = 0.0 if "goal" in ignored else env.task.goal_reward
        reward = lay.reward.copy()
        reward[:-1, :k] = effect + step + goal * env.reaches_goal
        reward[:-1, k] = step
        if self._forbidden is not None:
            reward[:-1][self._forbidden[:-1]] = FORBIDDEN
        return reward

    def _true_probabilities(self) -> np.ndarray:
        env = self.env
        return env.true_mdp.probability.reshape(-1, env.layout.slots)

    def _optimal_stages(self) -> StageChanges:
        """Layout rows per stage of the optimal policy (planned on the model with duplicate
        rows merged, which chooses the same rows); -1 in a state where the teacher has no
        allowed action (a terminal state, or one where none of a restricted teacher's schemas
        applies: it never takes a forbidden action, :meth:`act` refuses there)."""
        env = self.env
        compact = compact_layout(env.layout, self._true_probabilities(), self._planning_reward(),
                                 self.keys)
        solution = solve(compact.mdp, env.gamma, env.horizon)
        stages = solution.stage_changes or StageChanges(solution.policy)
        return stages.mapped(lambda rows: self._without_forbidden(compact.layout_rows(rows)))

    def _without_forbidden(self, stages: np.ndarray) -> np.ndarray:
        """-1 where a stage picks a row of a schema the teacher may not use (the FORBIDDEN
        reward makes that the planner's last resort: an allowed attempt that changes nothing
        is preferred, so this happens only where rewards dwarf it)."""
        if self._forbidden is None:
            return stages
        forbidden = self._forbidden[np.maximum(stages, 0)] & (stages != len(self._forbidden) - 1)
        return np.where((stages >= 0) & forbidden, -1, stages)  # the trap's row is allowed

    def _rule_policy(self) -> np.ndarray:
        env = self.env
        task = env.task
        def objects_of(type_: TypeRef) -> tuple[str, ...]:  # (either a b): the union
            return tuple(dict.fromkeys(o for t in type_names(type_)
                                       for o in task.objects_of.get(t, ())))

        compiler = ConditionCompiler(task.bit_of, task.static_true, objects_of, task.n_words)
        by_name = {(a.schema, a.args): i for i, a in enumerate(task.actions)}
        optimal = self._optimal_stages()
        fallback = optimal.at(len(optimal))
        lay = env.layout
        chosen = np.full(len(env.states), -1, dtype=np.int64)
        for rule in self.spec.rules:
            parameters = [(p.name, p.type) for p in rule.parameters]
            for binding in typed_bindings(parameters, objects_of):
                key = (rule.action.predicate, tuple(binding.get(a, a) for a in rule.action.args))
                if key not in by_name:
                    raise ProtocolError(f"teacher rule action ({' '.join((key[0], *key[1]))}) "
                                        "is no ground action of the task")
                compiled = compiler.compile(rule.condition, binding)
                if compiled is False:
                    continue
                holds = (np.ones(len(env.states), dtype=bool) if compiled is True
                         else compiled.holds(env.states))
                fire = holds & (chosen < 0)
                chosen[fire] = by_name[key]
        policy = fallback.copy()
        states = np.flatnonzero((chosen >= 0) & ~env.goal)
        rows = lay.find(states, chosen[states])
        members = rows < 0  # a sparse layout's: the rule's action does not apply there
        if members.any():
            rows[members] = lay.members_row(states[members])
            self._rule_members = dict(zip(states[members].tolist(),
                                          chosen[states[members]].tolist(), strict=True))
        policy[states] = rows
        return policy

    # ------------------------------------------------------------------ the policy
    def stage(self, steps_to_go: int) -> np.ndarray:
        """The base (noise-free) row per state with ``steps_to_go`` steps left."""
        return self.policy.at(steps_to_go)

    def weights(self, steps_to_go: int) -> np.ndarray:
        """The teacher's stochastic policy at that stage: a weight per row."""
        base = self.stage(steps_to_go)
        rows, w = self._noisy(np.arange(len(base)), base)
        out = np.zeros(self.n_rows)
        np.add.at(out, rows[rows >= 0], w[rows >= 0])
        return out

    def _noisy(self, states: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n, 2) layout rows and weights of the stochastic policy in these states, whose base
        rows are ``base`` (-1: none): the base row, then its twin (-1 where it has none)."""
        lay = self.env.layout
        rows = np.full((len(states), 2), -1, dtype=np.int64)
        weights = np.zeros((len(states), 2))
        acting = np.flatnonzero(base >= 0)
        chosen = base[acting]
        twins = chosen.copy()
        real = states[acting] < lay.trap  # the trap's one row has no twin
        actions = np.maximum(self.keys[chosen[real]], 0)
        twins[real] = lay.row_of(states[acting][real], self.twin[actions])
        has_twin = twins != chosen
        rows[acting, 0] = chosen
        weights[acting, 0] = np.where(has_twin, 1.0 - self.spec.noise, 1.0)
        rows[acting, 1] = np.where(has_twin, twins, -1)
        weights[acting, 1] = np.where(has_twin, self.spec.noise, 0.0)
        return rows, weights

    def _stage_policy(self) -> StagePolicy:
        """The stochastic policy over all stages, indexed once for exact evaluation."""
        if self._policy is None:
            policy = self.policy
            first = self._noisy(np.arange(len(policy.first)), policy.first)
            changes = [(states, *self._noisy(states, rows))
                       for states, rows in zip(policy.states, policy.rows, strict=True)]
            self._policy = StagePolicy.of(self.env.layout, first, changes)
        return self._policy

    def value(self) -> float:
        """V_T(s0): the exact expected return of the teacher on the true model."""
        if self._value is None:
            self._value = float(self.values()[self.env.initial_state])
        return self._value

    def value_in(self, probability: np.ndarray, reward: np.ndarray | None = None,
                 optimistic: np.ndarray | None = None) -> float:
        """U_T(s0): the teacher's policy valued exactly in the model of these (rows, slots)
        layout probabilities and rewards (the agent's mixed model; the layout's rewards where
        None; rows flagged ``optimistic`` worth their best outcome, as the agent plans them),
        computed once per model: the agent builds a new one only when a prediction changed."""
        cached = self._value_in
        if cached is None or cached[0] is not probability:
            cached = (probability, float(self.values(probability, reward, optimistic)[
                self.env.initial_state]))
            self._value_in = cached
        return cached[1]

    def values(self, probability: np.ndarray | None = None,
               reward: np.ndarray | None = None,
               optimistic: np.ndarray | None = None) -> np.ndarray:
        """The teacher's values on the true model, or on the model of any (rows, slots)
        probabilities on the layout (the agent's mixed model: U_T, the value of the teacher's
        policy in the agent's model, where a row flagged ``optimistic`` is worth its best
        outcome).

        Finite horizons: H backups restricted to the rows the teacher ever uses (its chosen
        rows and their twins over all stages, a few per state), not the whole model. Infinite
        ones with optimistic rows: as many backups as bring gamma^n below 1e-12 (a max over
        outcomes is no linear system)."""
        env, lay = self.env, self.env.layout
        probability = self._true_probabilities() if probability is None else probability
        optimistic = optimistic if optimistic is not None and optimistic.any() else None
        if math.isinf(env.horizon) and optimistic is None:
            return evaluate_policy(lay.mdp(probability, reward), self.weights(1), env.gamma)
        horizon = int(env.horizon) if not math.isinf(env.horizon) else (
            math.ceil(math.log(1e-12) / math.log(env.gamma)) if env.gamma > 0 else 1)
        return self._stage_policy().values(lay, probability, env.gamma, horizon, reward,
                                           optimistic)

    def indicator_probability(self, indicator: np.ndarray, steps: int,
                              probability: np.ndarray | None = None) -> float:
        """The expected number of entries flagged in ``indicator`` ((rows, slots) on the layout,
        0 or 1) that the teacher's policy takes from s0 in ``steps`` steps, undiscounted, on the
        true model or the model of these layout probabilities: a probability where the flagged
        entries lead into absorbing states (the goal probability P_T,
        :mod:`~strips_apprentice.agent.communications`). An infinite horizon's stationary
        policy is run for ``steps`` steps."""
        probability = self._true_probabilities() if probability is None else probability
        values = self._stage_policy().values(self.env.layout, probability, 1.0, steps,
                                             indicator)
        return float(values[self.env.initial_state])

    def demonstrator(self, rng: np.random.Generator) -> tuple[Chooser, Stepper | None]:
        """How the next trace is given: the action per (state, steps to go), and the step
        function (None: the simulator). A replaying teacher
        (:class:`strips_apprentice.agent.traces.ReplayTeacher`) overrides this."""
        return (lambda state, steps_to_go: self.act(state, steps_to_go, rng)), None

    def act(self, state: int, steps_to_go: int, rng: np.random.Generator) -> int:
        """The teacher's ground action in ``state`` (its twin with probability ``noise``)."""
        row = self.policy.row_at(state, steps_to_go)
        if row < 0:
            allowed = (f" (it may use only {', '.join(self.spec.actions)})"
                       if self.spec.actions is not None else "")
            raise ProtocolError(f"teacher '{self.spec.name}' has no action in state {state}"
                                f"{allowed}")
        action = self._rule_members.get(state, int(self.keys[row]))
        twin = int(self.twin[action])
        if twin != action and rng.random() < self.spec.noise:
            return twin
        return action
