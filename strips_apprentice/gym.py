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
- **Relational observations** (``observation="relational"``): the state as pddlgym gives it,
  a ``frozenset`` of the true atoms as tuples ``("on", "b1", "b2")``, the static facts included
  (space :class:`AtomSet`).
- **Rendering**: ``ansi`` (the true atoms as text) and ``rgb_array`` (an image drawn with
  matplotlib: the towers of the blocks world, the grid of the gridworld, the true atoms as text
  for other domains). ``render()`` without a render mode warns and returns None, as Gymnasium's
  own environments do.

:class:`StripsProblemsEnv` is one environment over several problems of a domain (the train
problems of pddlgym's ``PDDLEnv``): each ``reset`` draws one with ``np_random`` (or takes
``options={"problem": NAME}``), and the spaces are those of the largest problem, the actions
past the drawn problem's own never applicable.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable, Sequence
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

Relational = frozenset[tuple[str, ...]]
"""A relational observation: the true atoms as tuples ``(predicate, arg, ...)``."""

OBSERVATIONS = ("bits", "relational")
"""The observation kinds of :class:`StripsEnv` (``observation=``)."""


class AtomSet(spaces.Space[Relational]):
    """Every set of atoms drawn from ``universe`` (tuples ``(predicate, arg, ...)``), as
    pddlgym's literal spaces hold its states. ``sample`` draws each atom with probability 1/2
    (it knows nothing of which sets are states)."""

    def __init__(self, universe: Iterable[tuple[str, ...]],
                 seed: int | np.random.Generator | None = None) -> None:
        self.universe: Relational = frozenset(universe)
        self._order = sorted(self.universe)
        super().__init__(None, None, seed)

    def sample(self, mask: Any | None = None, probability: Any | None = None) -> Relational:
        if mask is not None or probability is not None:
            raise ProtocolError("AtomSet.sample takes no mask or probability")
        picked = self.np_random.random(len(self._order)) < 0.5
        return frozenset(a for a, p in zip(self._order, picked.tolist(), strict=True) if p)

    def contains(self, x: Any) -> bool:
        return isinstance(x, frozenset) and x <= self.universe

    @property
    def is_np_flattenable(self) -> bool:
        return False

    def __eq__(self, other: object) -> bool:
        return isinstance(other, AtomSet) and other.universe == self.universe

    def __hash__(self) -> int:
        return hash(self.universe)

    def __repr__(self) -> str:
        return f"AtomSet({len(self.universe)} atoms)"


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

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(self, domain: str | Path, problem: str | Path | None = None, *,
                 horizon: float | None = None, gamma: float | None = None,
                 render_mode: str | None = None, observation: str = "bits") -> None:
        _check_render_mode(render_mode, self.metadata["render_modes"])
        if observation not in OBSERVATIONS:
            raise ProtocolError(f"observation '{observation}' is not one of "
                                f"{', '.join(OBSERVATIONS)}")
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
        self.observation = observation
        self._static: Relational = frozenset(_as_tuple(a) for a in self.task.static_true)
        self.observation_space: spaces.Space[Any] = (
            spaces.MultiBinary(self._bits) if observation == "bits" else
            AtomSet([*map(_as_tuple, self.task.atoms), *self._static]))
        self._applicable = _Applicability(self.task)
        self._steps = 0
        self._enter(self.task.initial_state.copy())

    # ------------------------------------------------------------------ what the agent sees
    @property
    def state(self) -> np.ndarray:
        """The current state row (64-bit words, bit ``i`` = ``atoms[i]``), a copy."""
        return self._state.copy()

    def _observation(self) -> Any:
        bits = self._bits_now()
        if self.observation == "relational":
            return self.true_atoms()
        return bits

    def _bits_now(self) -> np.ndarray:
        bits = np.unpackbits(self._state.astype("<u8").view(np.uint8), bitorder="little")
        out = np.zeros(self._bits, dtype=np.int8)
        out[: len(self.atoms)] = bits[: len(self.atoms)]
        return out

    def true_atoms(self) -> Relational:
        """The atoms true now as tuples, the static facts included (the relational
        observation)."""
        return self._static | frozenset(_as_tuple(a) for a in self.task.true_atoms(self._state))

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

    def render(self) -> str | np.ndarray | None:
        """``ansi``: the true fluent atoms as a line of text; ``rgb_array``: an (H, W, 3)
        ``uint8`` image (module docstring). Without a render mode: a warning, and None."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() was called without a render mode: make the environment with "
                "render_mode='ansi' or 'rgb_array' (gymnasium.make(id, render_mode=...))")
            return None
        true = [self.atoms[i] for i in np.flatnonzero(self._bits_now()[: len(self.atoms)])]
        goal = ", goal reached" if self._goal else ""
        caption = f"step {self._steps}{goal}"
        if self.render_mode == "ansi":
            return f"{caption}: {' '.join(true) or '(no fluent true)'}\n"
        drawer = DRAWINGS.get(self.task.domain.name, _draw_atoms)
        return _rgb(lambda axes: drawer(axes, self), caption)


def _as_tuple(atom: Any) -> tuple[str, ...]:
    return (atom.predicate, *atom.args)


def _check_render_mode(render_mode: str | None, modes: Sequence[str]) -> None:
    if render_mode is not None and render_mode not in modes:
        raise ProtocolError(f"render mode '{render_mode}' is not one of {', '.join(modes)}")


# ---------------------------------------------------------------------- rgb_array drawings
def _rgb(draw: Callable[[Any], None], caption: str) -> np.ndarray:
    """An (H, W, 3) uint8 image of what ``draw(axes)`` draws, on matplotlib's Agg canvas."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise ProtocolError("render_mode='rgb_array' needs matplotlib: pip install "
                            "'strips_apprentice[plot]'") from None
    figure = Figure(figsize=(4, 4), dpi=80)
    canvas = FigureCanvasAgg(figure)
    axes = figure.add_axes((0.02, 0.02, 0.96, 0.88))
    axes.set_axis_off()
    draw(axes)
    figure.suptitle(caption, fontsize=10)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()


def _draw_blocks(axes: Any, env: StripsEnv) -> None:
    """The towers on the table, bottom up, and the block held above them."""
    on = {a[1]: a[2] for a in env.true_atoms() if a[0] == "on" and len(a) == 3}
    held = [a[1] for a in env.true_atoms() if a[0] == "holding"]
    blocks = sorted({*on, *held, *(o for o in env.task.objects if o != "table")},
                    key=_natural)
    above = {below: block for block, below in on.items()}
    bottoms = [b for b in blocks if on.get(b) == "table"]
    width = max(len(bottoms) + len(held), 1)
    height = max([1, *(_tower_height(b, above) for b in bottoms)]) + 2
    for column, bottom in enumerate(bottoms):
        block: str | None = bottom
        level = 0
        while block is not None and level <= len(blocks):
            _block(axes, column, level, block, "#6fa8dc")
            block, level = above.get(block), level + 1
    for i, block in enumerate(held):  # in the hand, above the towers
        _block(axes, len(bottoms) + i, height - 1, block, "#f6b26b")
    axes.plot([-0.5, width - 0.5], [-0.05, -0.05], color="black", lw=3)
    axes.set_xlim(-0.6, width - 0.4)
    axes.set_ylim(-0.3, height + 0.1)
    axes.set_aspect("equal")


def _tower_height(bottom: str, above: dict[str, str]) -> int:
    n, block = 0, bottom  # type: tuple[int, str | None]
    while block is not None and n <= len(above) + 1:
        n, block = n + 1, above.get(block)
    return n


def _block(axes: Any, x: float, y: float, name: str, colour: str) -> None:
    from matplotlib.patches import Rectangle

    axes.add_patch(Rectangle((x - 0.45, y), 0.9, 0.9, facecolor=colour, edgecolor="black"))
    axes.text(x, y + 0.45, name, ha="center", va="center", fontsize=9)


def _natural(name: str) -> tuple[Any, ...]:
    return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name))


_CELL = re.compile(r"c-(\d+)-(\d+)$")


def _draw_grid(axes: Any, env: StripsEnv) -> None:
    """The grid (row 1 at the bottom), the agent's cell and the goal's."""
    cells = [tuple(map(int, m.groups())) for o in env.task.objects if (m := _CELL.match(o))]
    rows = max((r for r, _ in cells), default=1)
    columns = max((c for _, c in cells), default=1)
    at = [_CELL.match(a[1]) for a in env.true_atoms() if a[0] == "at" and len(a) == 2]
    goal = re.findall(r"\(at (c-\d+-\d+)\)", str(env.task.problem.goal))
    from matplotlib.patches import Circle, Rectangle

    for r, c in cells:
        axes.add_patch(Rectangle((c - 1, r - 1), 1, 1, facecolor="white", edgecolor="grey"))
    for name in goal:
        if (m := _CELL.match(name)) is not None:
            r, c = map(int, m.groups())
            axes.add_patch(Rectangle((c - 1, r - 1), 1, 1, facecolor="#93c47d"))
    for m in at:
        if m is not None:
            r, c = map(int, m.groups())
            axes.add_patch(Circle((c - 0.5, r - 0.5), 0.35, facecolor="#cc0000"))
    axes.set_xlim(0, columns)
    axes.set_ylim(0, rows)
    axes.set_aspect("equal")


def _draw_atoms(axes: Any, env: StripsEnv) -> None:
    """Any other domain: the true fluent atoms, one a line."""
    true = sorted(" ".join(a) for a in env.true_atoms() - env._static)
    shown = true[:24] + ([f"... {len(true) - 24} more"] if len(true) > 24 else [])
    axes.text(0.0, 1.0, "\n".join(shown) or "(no fluent true)", va="top", ha="left",
              family="monospace", fontsize=8, transform=axes.transAxes)


DRAWINGS: dict[str, Callable[[Any, StripsEnv], None]] = {
    "blocksworld": _draw_blocks,
    "gridworld": _draw_grid,
}
"""Domain name -> its ``rgb_array`` drawing (other domains: the true atoms as text)."""


# ---------------------------------------------------------------------- several problems
class StripsProblemsEnv(gymnasium.Env[Any, np.int64]):
    """Several problems of one domain as one environment: each ``reset`` draws a problem
    uniformly with ``np_random`` (``options={"problem": NAME}`` picks one), then behaves as that
    problem's :class:`StripsEnv` (see the module docstring), drawing its outcomes from the same
    generator. The spaces are the largest problem's: an action index past the drawn problem's
    own is never applicable (``info["action_mask"]`` is 0 there: it changes nothing and costs
    the step reward); bits past its own atoms are 0. ``action_names`` and ``atoms`` are the drawn
    problem's; ``info["problem"]`` names it."""

    metadata = StripsEnv.metadata

    def __init__(self, domain: str | Path, problems: Sequence[str | Path] | None = None, *,
                 horizon: float | None = None, gamma: float | None = None,
                 render_mode: str | None = None, observation: str = "bits") -> None:
        if problems is None:
            problems = problem_names(_domain_file(domain))
        if not problems:
            raise ProtocolError(f"no problems for the domain {domain}: name them")
        self.problems = {Path(str(p)).stem: StripsEnv(domain, p, horizon=horizon, gamma=gamma,
                                                     render_mode=render_mode,
                                                     observation=observation)
                         for p in problems}
        if len(self.problems) < len(problems):
            raise ProtocolError("two problems have the same name")
        envs = list(self.problems.values())
        self.render_mode = render_mode
        self._actions = max(len(e.action_names) for e in envs)
        self.action_space = spaces.Discrete(self._actions)
        self._bits = max(e._bits for e in envs)
        self.observation_space: spaces.Space[Any] = (
            spaces.MultiBinary(self._bits) if observation == "bits" else
            AtomSet(set().union(*(e.observation_space.universe for e in envs))))  # type: ignore[attr-defined]
        self.current = envs[0]

    @property
    def problem(self) -> str:
        """The name of the problem drawn at the last reset."""
        return next(n for n, e in self.problems.items() if e is self.current)

    @property
    def action_names(self) -> tuple[str, ...]:
        return self.current.action_names

    @property
    def atoms(self) -> tuple[str, ...]:
        return self.current.atoms

    def action_masks(self) -> np.ndarray:
        out = np.zeros(self._actions, dtype=np.bool_)
        mask = self.current.action_masks()
        out[: len(mask)] = mask
        return out

    def _pad(self, obs: Any, info: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
        info = dict(info, problem=self.problem, action_mask=self.action_masks().astype(np.int8))
        if isinstance(obs, np.ndarray):
            padded = np.zeros(self._bits, dtype=np.int8)
            padded[: len(obs)] = obs
            obs = padded
        return obs, info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        names = list(self.problems)
        chosen = (options or {}).get("problem")
        if chosen is None:
            chosen = names[int(self.np_random.integers(len(names)))]
        elif chosen not in self.problems:
            raise ProtocolError(f"no problem '{chosen}' here (problems: {', '.join(names)})")
        self.current = self.problems[chosen]
        self.current.np_random = self.np_random  # one generator for the draws and the outcomes
        return self._pad(*self.current.reset())

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ProtocolError(f"action {action!r} is not in {self.action_space}")
        if int(action) >= len(self.current.action_names):  # not an action of this problem
            env = self.current
            if env._terminal:
                obs, info = self._pad(env._observation(), env._info())
                return obs, 0.0, True, False, info
            env._steps += 1
            truncated = not math.isinf(env.horizon) and env._steps >= env.horizon
            obs, info = self._pad(env._observation(), env._info())
            return obs, float(env.task.step_reward), False, truncated, info
        obs, reward, terminated, truncated, info = self.current.step(action)
        obs, info = self._pad(obs, info)
        return obs, reward, terminated, truncated, info

    def render(self) -> str | np.ndarray | None:
        return self.current.render()


def _domain_file(domain: str | Path) -> Path:
    from strips_apprentice.language.loader import resolve_domain

    return resolve_domain(domain)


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
