"""Problem generators for the shipped domains (plain registries feeding the CLI's choices).

Each generator takes a size and a seeded ``numpy.random.Generator``; :data:`STREAMS` gives its
text piece by piece (memory independent of the text's size), :data:`GENERATORS` as one string.
:func:`generate_problem` refuses, before writing, a file over the size limit.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from strips_apprentice.errors import StripsApprenticeError
from strips_apprentice.files import STDOUT, output_file

_CHUNK = 1 << 16
"""Characters gathered before a piece of text is handed on (the writes, not the memory, cost)."""

_RANDOM_BATCH = 1 << 12
"""Uniform draws taken at once: the same stream as one call per block, without an array per
block."""


def _chunked(pieces: Iterable[str]) -> Iterator[str]:
    """``pieces`` gathered into strings of about :data:`_CHUNK` characters."""
    batch: list[str] = []
    held = 0
    for piece in pieces:
        batch.append(piece)
        held += len(piece)
        if held >= _CHUNK:
            yield "".join(batch)
            batch, held = [], 0
    if batch:
        yield "".join(batch)


def _separated(items: Iterable[str], separator: str) -> Iterator[str]:
    """``separator.join(items)``, piece by piece."""
    for i, item in enumerate(items):
        yield separator + item if i else item


def blocksworld_text(size: int, rng: np.random.Generator, horizon: int | None = 100,
                     layout: str = "random") -> Iterator[str]:
    """``size`` blocks ``b1..bn``; the goal is the tower b1 on b2 on ... on bn on the table.

    ``layout`` is ``table`` (every block on the table) or ``random`` (towers drawn uniformly at
    random among the orderings and splittings of a random permutation: a new tower after each
    block with probability 1/2). The text comes piece by piece; it holds the permutation (8
    bytes a block), not the text.
    """
    if size < 1:
        raise StripsApprenticeError(f"blocksworld needs at least 1 block, not {size}")
    if layout not in ("table", "random"):
        raise StripsApprenticeError(f"unknown layout '{layout}' (table or random)")
    return _chunked(_blocksworld_pieces(size, rng, horizon, layout))


def _blocksworld_pieces(size: int, rng: np.random.Generator, horizon: int | None,
                        layout: str) -> Iterator[str]:
    yield f"(define (problem blocksworld-{size})\n  (:domain blocksworld)\n  (:objects "
    yield from _separated((f"b{i}" for i in range(1, size + 1)), " ")
    yield " - block)\n  (:init (emptyhand)\n         (clear table)"
    atom = "\n         "
    if layout == "table":
        for i in range(1, size + 1):
            yield f"{atom}(on b{i} table){atom}(clear b{i})"
    else:
        order = rng.permutation(size)  # block numbers - 1, bottom first within a tower
        below = f"b{order[0] + 1}"
        yield f"{atom}(on {below} table)"
        for start in range(1, size, _RANDOM_BATCH):
            numbers = order[start:start + _RANDOM_BATCH] + 1
            for number, new_tower in zip(numbers.tolist(),
                                         (rng.random(len(numbers)) < 0.5).tolist(), strict=True):
                block = f"b{number}"
                yield (f"{atom}(clear {below}){atom}(on {block} table)" if new_tower
                       else f"{atom}(on {block} {below})")
                below = block
        yield f"{atom}(clear {below})"
    yield ")\n  (:goal (and "
    yield from _separated((f"(on b{i} b{i + 1})" for i in range(1, size)), " ")
    yield f"{' ' if size > 1 else ''}(on b{size} table)))"
    if horizon is not None:
        yield f"\n  (:horizon {horizon})"
    yield ")\n"


def combination_lock_text(size: int, rng: np.random.Generator,
                          horizon: int | None = None) -> Iterator[str]:
    """A domain and problem in one file: ``size`` bits, all off at the start; ``open`` works only
    in the one setting drawn here (a precondition of ``size`` literals over the constants)."""
    if size < 1:
        raise StripsApprenticeError(f"a combination lock needs at least 1 bit, not {size}")
    combination = rng.random(size) < 0.5
    if not combination.any():  # the lock must not open in the start state
        combination[rng.integers(size)] = True
    horizon = horizon if horizon is not None else 3 * size
    bits = (f"b{i}" for i in range(1, size + 1))
    literals = (f"(set b{i})" if on else f"(not (set b{i}))"
                for i, on in enumerate(combination.tolist(), start=1))
    return _chunked(itertools.chain([
        f"""; A combination lock of {size} bits (Walsh, Hewlett and Morrison, section 2.2): the
; lock opens only when every bit has its one right setting.
(define (domain combination-lock)
  (:requirements :strips :typing :negative-preconditions :rewards)
  (:types bit)
  (:constants """], _separated(bits, " "), [""" - bit)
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
    :precondition (and """], _separated(literals, " "), [f""")
    :effect (open))
)

(define (problem combination-lock-{size})
  (:domain combination-lock)
  (:init)
  (:goal (open))
  (:horizon {horizon})
)
"""]))


def gridworld_text(size: int, rng: np.random.Generator, horizon: int | None = None,
                   success: float = 0.8) -> Iterator[str]:
    """A ``size`` x ``size`` grid from the corner c-1-1 to the goal c-n-n (rows grow to the
    north, columns to the east). The domain's moves slip sideways; a cell beyond the edge is the
    cell itself. A flat MDP: one state per cell, learnable by exploration alone."""
    if size < 2:
        raise StripsApprenticeError(f"a grid needs a side of at least 2, not {size}")
    return _chunked(_gridworld_pieces(size, horizon if horizon is not None else 4 * size))


def _gridworld_pieces(size: int, horizon: int) -> Iterator[str]:
    def cell(r: int, c: int) -> str:
        return f"c-{min(max(r, 1), size)}-{min(max(c, 1), size)}"

    yield f"(define (problem gridworld-{size})\n  (:domain gridworld)\n  (:objects "
    yield from _separated((f"c-{r}-{c}" for r in range(1, size + 1)
                           for c in range(1, size + 1)), " ")
    yield " - cell)\n  (:init (at c-1-1)"
    for r in range(1, size + 1):
        for c in range(1, size + 1):
            here = cell(r, c)
            yield (f"\n         (north {here} {cell(r + 1, c)})"
                   f"\n         (south {here} {cell(r - 1, c)})"
                   f"\n         (east {here} {cell(r, c + 1)})"
                   f"\n         (west {here} {cell(r, c - 1)})")
    yield f"\n  )\n  (:goal (at c-{size}-{size}))\n  (:horizon {horizon}))\n"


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


def wumpus_text(size: int, rng: np.random.Generator,
                horizon: int | None = 20) -> Iterator[str]:
    """The paper's Wumpus world (section 4.2) on a chain of ``size`` locations, domain and
    problem in one file: moves (0.9 success), an arrow whose kill probability depends on the
    exact locations of agent and wumpus (:func:`kill_probability`), berries, a wumpus that
    wanders (1/3 each way, else stays) while alive; -5 per step while it lives, +2 per berry
    picked. Written out as one ``when`` part per parent configuration: a factored (DBN) domain
    whose joint outcome distributions are too large to enumerate."""
    if size < 3:
        raise StripsApprenticeError(f"the Wumpus chain needs at least 3 locations, not {size}")
    return _chunked(itertools.chain(_separated(_wumpus_lines(size, horizon), "\n"), ["\n"]))


def _wumpus_lines(size: int, horizon: int | None) -> Iterator[str]:
    def loc(i: int) -> str:  # 0-based
        return f"l{i + 1}"

    def moved(what: str, a: int, b: int) -> str:
        return f"(and (not ({what} {loc(a)})) ({what} {loc(b)}))"

    def wander() -> Iterator[str]:
        for i in range(size):
            steps = " ".join(f"1/3 {moved('wumpus-at', i, j)}" for j in (i - 1, i + 1)
                             if 0 <= j < size)
            yield f"      (when (and (alive) (wumpus-at {loc(i)})) (probabilistic {steps}))"

    def action(name: str, parts: Iterable[str], comment: str) -> Iterator[str]:
        yield from (f"  ; {comment}", f"  (:action {name}", "    :effect (and")
        yield from parts
        yield "      (when (alive) (decrease (reward) 5))"
        yield from wander()
        yield "    ))"

    def shoot() -> Iterator[str]:  # a kill needs the wumpus within 2 locations
        for a in range(size):
            for w in range(max(a - 2, 0), min(a + 3, size)):
                p = kill_probability(size, a + 1, w + 1)
                if p:
                    yield (f"      (when (and (alive) (at {loc(a)}) (wumpus-at {loc(w)})) "
                           f"(probabilistic {p} (not (alive))))")

    yield from (
        f"; The Wumpus world of Walsh, Hewlett and Morrison (section 4.2) on {size} locations,",
        "; written by `python -m strips_apprentice generate wumpus --size N`. Every action lets",
        "; the wumpus wander while it lives and costs 5 while it lives; the kill probability of",
        "; an arrow has one `when` part per (agent, wumpus) location pair (see",
        "; strips_apprentice.generators.kill_probability).",
        "(define (domain wumpus)",
        "  (:requirements :strips :typing :conditional-effects :probabilistic-effects :rewards)",
        "  (:types location)",
        "  (:constants " + " ".join(loc(i) for i in range(size)) + " - location)",
        "  (:predicates (at ?l - location) (wumpus-at ?l - location) (alive))")
    yield from action("left", (f"      (when (at {loc(i)}) (probabilistic 0.9 "
                               f"{moved('at', i, i - 1)}))" for i in range(1, size)),
                      "move one location left (0.9), else stay")
    yield from action("right", (f"      (when (at {loc(i)}) (probabilistic 0.9 "
                                f"{moved('at', i, i + 1)}))" for i in range(size - 1)),
                      "move one location right (0.9), else stay")
    yield from action("shoot", shoot(), "fire an arrow (unlimited): it may kill the wumpus")
    yield from action("pick", ["      (increase (reward) 2)"], "pick berries (unlimited): +2")
    yield from (")", "", f"(define (problem wumpus-{size})", "  (:domain wumpus)",
                f"  (:init (at {loc(0)}) (wumpus-at {loc(size - 1)}) (alive))")
    if horizon is not None:
        yield f"  (:horizon {horizon})"
    yield ")"


def _whole_text(stream: Callable[..., Iterator[str]]) -> Callable[..., str]:
    def text(*args: Any, **kwargs: Any) -> str:
        return "".join(stream(*args, **kwargs))

    text.__name__ = stream.__name__.removesuffix("_text")
    text.__doc__ = f"The text of :func:`{stream.__name__}` as one string."
    return text


blocksworld = _whole_text(blocksworld_text)
combination_lock = _whole_text(combination_lock_text)
gridworld = _whole_text(gridworld_text)
wumpus = _whole_text(wumpus_text)

STREAMS: dict[str, Callable[..., Iterator[str]]] = {
    "blocksworld": blocksworld_text,
    "combination-lock": combination_lock_text,
    "gridworld": gridworld_text,
    "wumpus": wumpus_text,
}
"""Generator name -> the function that writes its text piece by piece (size, Generator)."""

GENERATORS: dict[str, Callable[..., str]] = {
    "blocksworld": blocksworld,
    "combination-lock": combination_lock,
    "gridworld": gridworld,
    "wumpus": wumpus,
}
"""Generator name -> the function that returns its whole text (for small sizes)."""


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
it (``generate`` refuses a file over its limit, :data:`LARGE_FILE` unless raised)."""

MINIMUM_SIZE = {"blocksworld": 1, "combination-lock": 1, "gridworld": 2, "wumpus": 3}
"""The smallest size each generator takes (blocks, bits, grid side, locations)."""

LARGE_FILE = 100 * 1000**2
"""100 MB."""


def estimated_bytes(name: str, size: int) -> int:
    return ESTIMATES[name](size)


def generate_problem(name: str, size: int, rng: np.random.Generator,
                  output: str | Path = STDOUT, limit: int | None = LARGE_FILE) -> Path:
    """Write generator ``name``'s problem of ``size`` to ``output`` (a file, as
    :mod:`strips_apprentice.files` writes one, or ``-``), streamed; refused before anything is
    written when its estimated size (:func:`estimated_bytes`) is over ``limit`` bytes (``None``:
    no limit)."""
    estimate = estimated_bytes(name, size)
    if limit is not None and estimate > limit:
        raise StripsApprenticeError(
            f"{name} --size {size} would write about {_megabytes(estimate)} MB, above the limit "
            f"of {_megabytes(limit)} MB for a file; raise it with --max-file-size, e.g. "
            f"--max-file-size {max(2 * limit, estimate) // 10**6 + 1}M, or 0 for no limit")
    chunks = STREAMS[name](size, rng)  # a bad size is refused here, before the file is opened
    with output_file(output) as handle:
        for chunk in chunks:
            handle.write(chunk)
    return Path(output)


def _megabytes(n: int) -> str:
    return f"{n / 10**6:,.0f}" if n >= 10**6 else f"{n / 10**6:.2g}"
