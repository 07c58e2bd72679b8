"""What a teacher file says (see :mod:`strips_apprentice.agent.teachers` for what it does)."""

from __future__ import annotations

from dataclasses import dataclass, field

from strips_apprentice.model.conditions import Atom, Condition
from strips_apprentice.model.span import Span
from strips_apprentice.model.structure import TypedName

TEACHER_POLICIES = ("optimal", "rules")


@dataclass(frozen=True, slots=True)
class Rule:
    """``(:rule :parameters (?x - t) :condition C :action (name args...))``: in a state where C
    holds for some binding, take that ground action (rules are tried in order)."""

    parameters: tuple[TypedName, ...]
    condition: Condition
    action: Atom
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class TeacherSpec:
    """A teacher: ``policy`` is ``optimal`` (on the true model, under the reward without the
    ``ignore_rewards`` terms, over the ``actions`` schemas only) or ``rules`` (the first rule that
    fires, else the optimal action); ``noise`` is the probability of replacing the chosen action
    by its twin (``twins`` pairs schema names). ``recording`` names a trace file (relative to the
    teacher file) whose demonstrations are replayed first, one per trace asked for; the policy
    gives V_T(s0) and the traces after the recording is used up."""

    name: str
    domain_name: str
    policy: str = "optimal"
    ignore_rewards: tuple[str, ...] = ()
    actions: tuple[str, ...] | None = None
    noise: float = 0.0
    twins: tuple[tuple[str, str], ...] = ()
    rules: tuple[Rule, ...] = ()
    recording: str | None = None
    span: Span | None = field(default=None, compare=False, repr=False)
