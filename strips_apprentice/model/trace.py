"""What a trace file says: recorded demonstrations (see :mod:`strips_apprentice.agent.traces`
for recording and replaying them)."""

from __future__ import annotations

from dataclasses import dataclass, field

from strips_apprentice.model.conditions import Atom
from strips_apprentice.model.span import Span


@dataclass(frozen=True, slots=True)
class RecordedStep:
    """``(step (ACTION ...) :reward R :add ATOMS :delete ATOMS)``: the ground action taken, the
    fluent atoms it made true and false (the observed change of state) and the reward paid."""

    action: Atom
    reward: float
    add: tuple[Atom, ...] = ()
    delete: tuple[Atom, ...] = ()
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Demonstration:
    """``(demonstration N :episode E :teacher NAME)`` and the steps below it: one trace from the
    initial state, given before (value protocol) or after episode E by the named teacher."""

    number: int
    steps: tuple[RecordedStep, ...]
    episode: int | None = None
    teacher: str | None = None
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Recording:
    """A trace file: ``(trace :domain D :problem P)`` and its demonstrations, in order."""

    domain_name: str
    problem_name: str | None
    demonstrations: tuple[Demonstration, ...]
    span: Span | None = field(default=None, compare=False, repr=False)
