"""Problem generators for the shipped domains (a plain registry feeding the CLI's choices).

Each generator takes a size and a seeded ``numpy.random.Generator`` and returns problem text.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from strips_apprentice.errors import StripsApprenticeError


def blocksworld(size: int, rng: np.random.Generator, horizon: int | None = 100,
                layout: str = "random") -> str:
    """``size`` blocks ``b1..bn``; the goal is the tower b1 on b2 on ... on bn on the table.

    ``layout`` is ``table`` (every block on the table) or ``random`` (towers drawn uniformly at
    random among the orderings and splittings of a random permutation).
    """
    if size < 1:
        raise StripsApprenticeError(f"blocksworld needs at least 1 block, not {size}")
    blocks = [f"b{i}" for i in range(1, size + 1)]
    if layout == "table":
        towers = [[b] for b in blocks]
    elif layout == "random":
        order = [blocks[i] for i in rng.permutation(size)]
        towers, current = [], [order[0]]
        for block in order[1:]:
            if rng.random() < 0.5:
                towers.append(current)
                current = [block]
            else:
                current.append(block)
        towers.append(current)
    else:
        raise StripsApprenticeError(f"unknown layout '{layout}' (table or random)")
    init = ["(emptyhand)", "(clear table)"]
    for tower in towers:  # tower[0] is on the table
        init.append(f"(on {tower[0]} table)")
        init.extend(f"(on {upper} {lower})" for lower, upper in zip(tower, tower[1:], strict=False))
        init.append(f"(clear {tower[-1]})")
    goal = [f"(on {upper} {lower})" for upper, lower in zip(blocks, blocks[1:], strict=False)]
    goal.append(f"(on {blocks[-1]} table)")
    lines = [
        f"(define (problem blocksworld-{size})",
        "  (:domain blocksworld)",
        f"  (:objects {' '.join(blocks)} - block)",
        "  (:init " + "\n         ".join(init) + ")",
        "  (:goal (and " + " ".join(goal) + "))",
    ]
    if horizon is not None:
        lines.append(f"  (:horizon {horizon})")
    return "\n".join(lines) + ")\n"


def combination_lock(size: int, rng: np.random.Generator, horizon: int | None = None) -> str:
    """A domain and problem in one file: ``size`` bits, all off at the start; ``open`` works only
    in the one setting drawn here (a precondition of ``size`` literals over the constants)."""
    if size < 1:
        raise StripsApprenticeError(f"a combination lock needs at least 1 bit, not {size}")
    bits = [f"b{i}" for i in range(1, size + 1)]
    combination = rng.random(size) < 0.5
    if not combination.any():  # the lock must not open in the start state
        combination[rng.integers(size)] = True
    literals = " ".join(f"(set {b})" if on else f"(not (set {b}))"
                        for b, on in zip(bits, combination, strict=True))
    horizon = horizon if horizon is not None else 3 * size
    return f"""; A combination lock of {size} bits (Walsh, Hewlett and Morrison, section 2.2): the
; lock opens only when every bit has its one right setting.
(define (domain combination-lock)
  (:requirements :strips :typing :negative-preconditions :rewards)
  (:types bit)
  (:constants {' '.join(bits)} - bit)
  (:predicates (set ?b - bit) (open))
  (:step-reward -1)
  (:action flip-on
    :parameters (?b - bit)
    :precondition (not (set ?b))
    :effect (set ?b))
  (:action flip-off
    :parameters (?b - bit)
    :precondition (set ?b)
    :effect (not (set ?b)))
  (:action open
    :parameters ()
    :precondition (and {literals})
    :effect (open))
)

(define (problem combination-lock-{size})
  (:domain combination-lock)
  (:init)
  (:goal (open))
  (:horizon {horizon})
)
"""


def gridworld(size: int, rng: np.random.Generator, horizon: int | None = None,
              success: float = 0.8) -> str:
    """A ``size`` x ``size`` grid from the corner c-1-1 to the goal c-n-n (rows grow to the
    north, columns to the east). The domain's moves slip sideways; a cell beyond the edge is the
    cell itself. A flat MDP: one state per cell, learnable by exploration alone."""
    if size < 2:
        raise StripsApprenticeError(f"a grid needs a side of at least 2, not {size}")
    cells = [f"c-{r}-{c}" for r in range(1, size + 1) for c in range(1, size + 1)]

    def cell(r: int, c: int) -> str:
        return f"c-{min(max(r, 1), size)}-{min(max(c, 1), size)}"

    adjacent = []
    for r in range(1, size + 1):
        for c in range(1, size + 1):
            here = cell(r, c)
            adjacent.extend([f"(north {here} {cell(r + 1, c)})", f"(south {here} {cell(r - 1, c)})",
                             f"(east {here} {cell(r, c + 1)})", f"(west {here} {cell(r, c - 1)})"])
    horizon = horizon if horizon is not None else 4 * size
    lines = [
        f"(define (problem gridworld-{size})",
        "  (:domain gridworld)",
        f"  (:objects {' '.join(cells)} - cell)",
        "  (:init (at c-1-1)",
        *(f"         {a}" for a in adjacent),
        "  )",
        f"  (:goal (at c-{size}-{size}))",
        f"  (:horizon {horizon})",
    ]
    return "\n".join(lines) + ")\n"


def kill_probability(size: int, agent: int, wumpus: int) -> float:
    """P(an arrow kills the wumpus) with the agent at location ``agent`` and the wumpus at
    ``wumpus`` (1-based, on a chain of ``size``): 0.8 from a neighbour, 0.4 from two cells away,
    0 otherwise (nor from the wumpus's own cell), scaled by the shooter's line of sight, which is
    best from the middle of the chain (1) and worst at its ends (1/2). The exact locations matter,
    not only their distance."""
    distance = abs(agent - wumpus)
    base = {1: 0.8, 2: 0.4}.get(distance, 0.0)
    middle = (size + 1) / 2
    sight = 1.0 - 0.5 * abs(agent - middle) / max(middle - 1, 1)
    return round(base * sight, 2)


def wumpus(size: int, rng: np.random.Generator, horizon: int | None = 20) -> str:
    """The paper's Wumpus world (section 4.2) on a chain of ``size`` locations, domain and
    problem in one file: moves (0.9 success), an arrow whose kill probability depends on the
    exact locations of agent and wumpus (:func:`kill_probability`), berries, a wumpus that
    wanders (1/3 each way, else stays) while alive; -5 per step while it lives, +2 per berry
    picked. Written out as one ``when`` part per parent configuration: a factored (DBN) domain
    whose joint outcome distributions are too large to enumerate."""
    if size < 3:
        raise StripsApprenticeError(f"the Wumpus chain needs at least 3 locations, not {size}")
    locs = [f"l{i}" for i in range(1, size + 1)]

    def moved(what: str, a: int, b: int) -> str:
        return f"(and (not ({what} {locs[a]})) ({what} {locs[b]}))"

    wander = []
    for i in range(size):
        steps = " ".join(f"1/3 {moved('wumpus-at', i, j)}" for j in (i - 1, i + 1)
                         if 0 <= j < size)
        wander.append(f"      (when (and (alive) (wumpus-at {locs[i]})) (probabilistic {steps}))")
    alive = "      (when (alive) (decrease (reward) 5))"

    def action(name: str, parts: list[str], comment: str) -> list[str]:
        return [f"  ; {comment}", f"  (:action {name}", "    :effect (and",
                *parts, alive, *wander, "    ))"]

    right = [f"      (when (at {locs[i]}) (probabilistic 0.9 {moved('at', i, i + 1)}))"
             for i in range(size - 1)]
    left = [f"      (when (at {locs[i]}) (probabilistic 0.9 {moved('at', i, i - 1)}))"
            for i in range(1, size)]
    shoot = [f"      (when (and (alive) (at {locs[a]}) (wumpus-at {locs[w]})) "
             f"(probabilistic {kill_probability(size, a + 1, w + 1)} (not (alive))))"
             for a in range(size) for w in range(size) if kill_probability(size, a + 1, w + 1)]
    lines = [
        f"; The Wumpus world of Walsh, Hewlett and Morrison (section 4.2) on {size} locations,",
        "; written by `python -m strips_apprentice generate wumpus --size N`. Every action lets",
        "; the wumpus wander while it lives and costs 5 while it lives; the kill probability of",
        "; an arrow has one `when` part per (agent, wumpus) location pair (see",
        "; strips_apprentice.generators.kill_probability).",
        "(define (domain wumpus)",
        "  (:requirements :strips :typing :conditional-effects :probabilistic-effects :rewards)",
        "  (:types location)",
        f"  (:constants {' '.join(locs)} - location)",
        "  (:predicates (at ?l - location) (wumpus-at ?l - location) (alive))",
        *action("left", left, "move one location left (0.9), else stay"),
        *action("right", right, "move one location right (0.9), else stay"),
        *action("shoot", shoot, "fire an arrow (unlimited): it may kill the wumpus"),
        *action("pick", ["      (increase (reward) 2)"], "pick berries (unlimited): +2"),
        ")",
        "",
        f"(define (problem wumpus-{size})",
        "  (:domain wumpus)",
        f"  (:init (at {locs[0]}) (wumpus-at {locs[-1]}) (alive))",
        *([f"  (:horizon {horizon})"] if horizon is not None else []),
        ")",
    ]
    return "\n".join(lines) + "\n"


GENERATORS: dict[str, Callable[..., str]] = {
    "blocksworld": blocksworld,
    "combination-lock": combination_lock,
    "gridworld": gridworld,
    "wumpus": wumpus,
}


def _digits(n: int) -> int:
    """The digits of 1, 2, ..., n written out (e.g. 192 for n = 100)."""
    total, width, low = 0, 1, 1
    while low <= n:
        high = min(n, low * 10 - 1)
        total += (high - low + 1) * width
        low, width = low * 10, width + 1
    return total


def _average_digits(n: int) -> float:
    return _digits(n) / max(n, 1)


def _gridworld_bytes(n: int) -> int:
    # n^2 cells named c-R-C, each in the objects and in 4 adjacency lines of 18 + two names
    names = 3 * n * n + 2 * n * _digits(n)
    return 75 * n * n + 9 * names + 150


ESTIMATES: dict[str, Callable[[int], int]] = {
    # per block, bit or location: a constant and a share per digit of the names (fitted to the
    # generators' output: within 25% from size 10 on, 6% from size 30 on; gridworld's is exact
    # within 16 bytes)
    "blocksworld": lambda n: int(200 + n * (38.6 + 5.2 * _average_digits(n))),
    "combination-lock": lambda n: int(700 + n * (14 + 2 * _average_digits(n))),
    "gridworld": _gridworld_bytes,
    "wumpus": lambda n: int(3000 + n * (970 + 60 * _average_digits(n))),
}
"""Generator name -> the size in bytes of what it writes for a size, estimated without writing
it (``generate`` warns before a file over :data:`LARGE_FILE`)."""

MINIMUM_SIZE = {"blocksworld": 1, "combination-lock": 1, "gridworld": 2, "wumpus": 3}
"""The smallest size each generator takes (blocks, bits, grid side, locations)."""

LARGE_FILE = 100 * 1000**2
"""100 MB."""


def estimated_bytes(name: str, size: int) -> int:
    return ESTIMATES[name](size)
