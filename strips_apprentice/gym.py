"""Gymnasium environments for any domain and problem (``pip install "strips_apprentice[gym]"``).

Importing this module registers every shipped problem under the ``strips_apprentice`` namespace,
``strips_apprentice/DOMAIN-PROBLEM-v0`` with the problem's file name (for example
``strips_apprentice/blocksworld-p4-v0``), so that ``gymnasium.make`` finds it; any other domain and
problem is one ``StripsEnv("path/domain.pddl", "path/p1.pddl")`` away.

The environment, in the toolkit's semantics (README, "Semantics"):

- **Actions**: ``Discrete(n)`` over the ground actions of ``ground(domain, problem)``, i.e. every
  typed binding of every schema whose precondition the static facts do not falsify, in the order
  ``solve`` uses (``env.action_names[i]`` is action ``i``). A binding that static facts rule out
  can never apply, so dropping it loses nothing; keeping one fixed list (rather than the actions
  applicable in the current state) keeps an action's index the same in every state.
  ``info["action_mask"]`` (``int8``, 1 where the action's precondition holds) is the mask that
  ``action_space.sample(mask=...)`` and masked policies take; ``env.action_masks()`` gives it
  as booleans.
- **An action whose precondition is false** changes nothing and costs the step reward, as an
  attempt does for the learning agents.
- **Observations**: ``MultiBinary(len(atoms))``, bit ``i`` the truth of fluent atom
  ``info["atoms"][i]`` (the atoms some effect changes; static atoms never change and are left
  out).
- **Rewards**: the reward effects of the outcome that happened, plus the step reward, plus the
  goal reward on entering the goal; undiscounted (``env.gamma`` is the problem's discount, for
  whoever computes returns).
- **Termination**: on reaching the goal, and in a dead end (no applicable action) when the
  domain charges no step reward (a terminal state of value 0). With a step reward a dead end is
  not terminal: every attempt keeps paying it, until truncation. A step from a terminal state
  (a problem whose initial state is a goal) is absorbing: reward 0, terminated.
- **Truncation** when ``horizon`` steps have been taken (the problem's ``(:horizon H)``, else 100;
  none for an infinite horizon).
- **Randomness**: outcomes are drawn with ``self.np_random``, seeded by ``reset(seed=...)``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as error:  # an optional dependency: say how to get it
    raise ImportError("strips_apprentice.gym needs gymnasium: pip install "
                      "'strips_apprentice[gym]' (or pip install gymnasium)") from error

from strips_apprentice.errors import ProtocolError
from strips_apprentice.grounding import GroundTask, ground
from strips_apprentice.grounding.conditions import GroundCondition
from strips_apprentice.language import load
from strips_apprentice.language.loader import problem_names
from strips_apprentice.resources import shipped_domains
from strips_apprentice.solving import planning_settings

NAMESPACE = "strips_apprentice"
VERSION = 0


class _Applicability:
    """Which ground actions apply in one state, as two (actions x words) mask tests; the few
    preconditions with disjunctions are evaluated apart."""

    def __init__(self, task: GroundTask) -> None:
        n, w = len(task.actions), task.n_words
        self.pos = np.zeros((n, w), dtype=np.uint64)
        self.neg = np.zeros((n, w), dtype=np.uint64)
        self.constant = np.full(n, -1, dtype=np.int8)  # 0 never, 1 always, -1 the state decides
        self.disjunctive: list[tuple[int, GroundCondition]] = []
        for i, action in enumerate(task.actions):
            pre = action.precondition
            if isinstance(pre, bool):
                self.constant[i] = int(pre)
                continue
            self.pos[i], self.neg[i] = pre.pos, pre.neg
            if not pre.is_conjunction:
                self.disjunctive.append((i, pre))

    def __call__(self, state: np.ndarray) -> np.ndarray:
        ok = np.all((state & self.pos) == self.pos, axis=1) & np.all((state & self.neg) == 0,
                                                                       axis=1)
        for i, pre in self.disjunctive:
            ok[i] = bool(pre.holds(state[None, :])[0])
        ok[self.constant == 0] = False
        ok[self.constant == 1] = True
        return ok


class StripsEnv(gymnasium.Env[np.ndarray, np.int64]):
    """One problem of one domain as a Gymnasium environment (see the module docstring)."""

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(self, domain: str | Path, problem: str | Path | None = None, *,
                 horizon: float | None = None, gamma: float | None = None,
                 render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ProtocolError(f"render mode '{render_mode}' is not one of "
                                f"{', '.join(self.metadata['render_modes'])}")
        loaded = load(domain, problem)
        if loaded.problem is None:
            raise ProtocolError(f"{loaded.domain_source.path} holds no problem: name one")
        self.gamma, self.horizon = planning_settings(loaded.problem, gamma, horizon)
        self.task = ground(loaded.domain, loaded.problem)
        if not self.task.actions:
            raise ProtocolError(f"problem '{loaded.problem.name}' has no ground action")
        self.render_mode = render_mode
        self.atoms: tuple[str, ...] = tuple(str(a) for a in self.task.atoms)
        self.action_names: tuple[str, ...] = tuple(a.name for a in self.task.actions)
        self.action_space = spaces.Discrete(len(self.task.actions))
        self._bits = max(len(self.atoms), 1)  # a problem without fluents still has a bit
        self.observation_space = spaces.MultiBinary(self._bits)
        self._applicable = _Applicability(self.task)
        self._steps = 0
        self._enter(self.task.initial_state.copy())

    # ------------------------------------------------------------------ what the agent sees
    @property
    def state(self) -> np.ndarray:
        """The current state row (64-bit words, bit ``i`` = ``atoms[i]``), a copy."""
        return self._state.copy()

    def _observation(self) -> np.ndarray:
        bits = np.unpackbits(self._state.astype("<u8").view(np.uint8), bitorder="little")
        out = np.zeros(self._bits, dtype=np.int8)
        out[: len(self.atoms)] = bits[: len(self.atoms)]
        return out

    def _enter(self, state: np.ndarray) -> None:
        """Make ``state`` current, with what is known of it once: its applicable actions, goal
        and terminal flags."""
        self._state = state
        self._mask = self._applicable(state)
        self._goal = bool(self.task.is_goal(state[None, :])[0])
        # a dead end is terminal (value 0) unless every attempt there keeps paying a step reward
        self._terminal = self._goal or (not self._mask.any() and not self.task.step_reward)

    def action_masks(self) -> np.ndarray:
        """Which actions' preconditions hold now (bool), for masked policies that ask the
        environment (as sb3-contrib's ``MaskablePPO`` does); the same as
        ``info["action_mask"]``."""
        return self._mask.copy()

    def _info(self) -> dict[str, Any]:
        return {"action_mask": self._mask.astype(np.int8), "atoms": self.atoms,
                "steps": self._steps, "goal": self._goal}

    # ------------------------------------------------------------------ the API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._steps = 0
        self._enter(self.task.initial_state.copy())
        return self._observation(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ProtocolError(f"action {action!r} is not in {self.action_space}")
        if self._terminal:  # absorbing, reward 0
            return self._observation(), 0.0, True, False, self._info()
        a = int(action)
        state, reward = self._state, self.task.step_reward
        if self._mask[a]:
            # the action's distribution in this state (the product of its active parts)
            nexts, probs, effects = self.task.actions[a].successors(state[None, :])
            cumulative = np.cumsum(probs[0])
            o = int(np.searchsorted(cumulative, self.np_random.random(), side="right"))
            if o < len(cumulative):  # beyond: rounding left over, nothing happens
                state, reward = nexts[0, o], reward + float(effects[0, o])
        self._steps += 1
        self._enter(state)
        if self._goal:
            reward += self.task.goal_reward
        truncated = not self._terminal and not math.isinf(self.horizon) and \
            self._steps >= self.horizon
        return self._observation(), float(reward), self._terminal, truncated, self._info()

    def render(self) -> str | None:
        if self.render_mode != "ansi":
            return None
        true = [self.atoms[i] for i in np.flatnonzero(self._observation()[: len(self.atoms)])]
        goal = ", goal reached" if self._goal else ""
        return f"step {self._steps}{goal}: {' '.join(true) or '(no fluent true)'}\n"


# ---------------------------------------------------------------------- registration
def env_id(domain: str, problem: str) -> str:
    """The registered id of a shipped problem: ``strips_apprentice/DOMAIN-PROBLEM-v0``."""
    return f"{NAMESPACE}/{domain}-{problem.replace('/', '-')}-v{VERSION}"


def shipped_ids() -> dict[str, tuple[str, str]]:
    """Every shipped problem's id, with its (domain, problem) names."""
    out: dict[str, tuple[str, str]] = {}
    for domain, folder in shipped_domains().items():
        for problem in problem_names(folder / "domain.pddl"):
            out[env_id(domain, problem)] = (domain, problem)
    return out


def register_shipped() -> list[str]:
    """Register every shipped problem (once); returns the ids."""
    ids = shipped_ids()
    for id_, (domain, problem) in ids.items():
        if id_ not in gymnasium.registry:
            gymnasium.register(id=id_, entry_point=f"{__name__}:StripsEnv",
                               kwargs={"domain": domain, "problem": problem})
    return list(ids)


register_shipped()
