"""Ground conditions compiled for evaluation on many states at once.

A state is a row of ``W`` 64-bit words, bit ``i`` telling whether fluent atom ``i`` is true. A
compiled condition is in negation normal form: a conjunction of literals (two bit masks) and of
disjunctions of further compiled conditions. Quantifiers are expanded over the objects of their
types; atoms that no action changes are evaluated against the initial state when compiling.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from strips_apprentice.model import (
    And,
    Atom,
    Condition,
    Equals,
    Exists,
    Forall,
    Imply,
    Not,
    Or,
    TypeRef,
)

WORD = 64
_WORDS = np.dtype(np.uint64).newbyteorder("<")  # little-endian words: == np.uint64 on x86/arm


def typed_bindings(parameters: Iterable[tuple[str, TypeRef]],
                   objects_of: Callable[[TypeRef], Iterable[str]]) -> list[dict[str, str]]:
    """Every binding of the (variable, type) parameters to objects of their types."""
    out: list[dict[str, str]] = [{}]
    for name, type_ in parameters:
        out = [{**inst, name: obj} for inst in out for obj in objects_of(type_)]
    return out


def words_for(n_bits: int) -> int:
    return max(1, -(-n_bits // WORD))


def mask(bits: Iterable[int], n_words: int) -> np.ndarray:
    """A new row of ``n_words`` words with exactly ``bits`` set."""
    return _row(bits, n_words).astype(np.uint64)


def _row(bits: Iterable[int], n_words: int) -> np.ndarray:
    """The row of ``bits``, read-only over the bytes of one Python integer (a numpy operation
    per bit costs far more)."""
    value = 0
    for bit in bits:
        value |= 1 << bit
    return np.frombuffer(value.to_bytes(8 * n_words, "little"), dtype=_WORDS)


@dataclass(slots=True, eq=False)
class GroundCondition:
    """``all(pos) and not any(neg) and every disjunction has a true member``.

    ``pos_bits``/``neg_bits`` are fluent-atom indices; the masks are the same as words.
    """

    pos_bits: frozenset[int]
    neg_bits: frozenset[int]
    disjunctions: tuple[tuple[GroundCondition, ...], ...]
    pos: np.ndarray
    neg: np.ndarray

    @property
    def is_conjunction(self) -> bool:
        """A plain conjunction of literals: the STRIPS case."""
        return not self.disjunctions

    def holds(self, states: np.ndarray) -> np.ndarray:
        """Boolean array over the rows of ``states`` (shape ``(N, W)``)."""
        result = np.ones(len(states), dtype=bool)
        # word by word on 1-d columns, skipping words the masks do not touch: far cheaper than
        # an (N, W) comparison reduced along its short axis
        for w in range(states.shape[1]):
            pos, neg = self.pos[w], self.neg[w]
            if pos or neg:
                column = states[:, w]
                if pos:
                    result &= (column & pos) == pos
                if neg:
                    result &= (column & neg) == 0
        for disjunction in self.disjunctions:
            any_true = np.zeros(len(states), dtype=bool)
            for member in disjunction:
                any_true |= member.holds(states)
            result &= any_true
        return result

    def literals(self) -> tuple[frozenset[int], frozenset[int]]:
        return self.pos_bits, self.neg_bits


Compiled = GroundCondition | bool

Key = tuple[str, tuple[str, ...]]
"""A ground atom as (predicate, objects): cheaper to build and hash than an :class:`Atom`."""


class ConditionCompiler:
    """Compiles lifted conditions under a binding into :class:`GroundCondition` or a constant.

    ``bit_of`` maps fluent atoms to bits; any other atom is true iff it is in ``static_true``.
    ``objects_of`` gives the objects of a type (for quantifiers).
    """

    def __init__(self, bit_of: Mapping[Atom, int], static_true: frozenset[Atom],
                 objects_of: Callable[[TypeRef], tuple[str, ...]], n_words: int) -> None:
        self.bit_of = bit_of
        self.static_true = static_true
        self.objects_of = objects_of
        self.n_words = n_words
        # atoms as (predicate, args) keys: cheaper to build and hash than Atom values
        self.bit_of_key: dict[Key, int] = {(a.predicate, a.args): i for a, i in bit_of.items()}
        """The fluents' bits by (predicate, args) key."""
        self._static = {(a.predicate, a.args) for a in static_true}
        self._masks: dict[frozenset[int], np.ndarray] = {frozenset(): _row((), n_words)}
        # the masks of one bit, rows of one array built at once
        bits = np.arange(len(bit_of), dtype=np.uint64)
        if n_words == 1:
            self._unit = np.left_shift(np.uint64(1), bits).reshape(-1, 1)
        else:
            self._unit = np.zeros((len(bit_of), n_words), dtype=np.uint64)
            self._unit[bits.astype(np.intp), bits // np.uint64(WORD)] = np.left_shift(
                np.uint64(1), bits % np.uint64(WORD))
        self._unit.flags.writeable = False
        self._plans: dict[int, tuple[Condition, Literals | None]] = {}

    def mask(self, bits: frozenset[int]) -> np.ndarray:
        """The mask of ``bits``, shared by every caller that asks for the same bits (read-only)."""
        out = self._masks.get(bits)
        if out is None:
            if len(bits) == 1:
                (bit,) = bits
                out = self._unit[bit]
            else:
                out = _row(bits, self.n_words)
            self._masks[bits] = out
        return out

    def compile(self, cond: Condition, binding: Mapping[str, str]) -> Compiled:
        """``cond`` under ``binding``. A conjunction of literals (the STRIPS case) is taken
        apart once per lifted condition and then only looked up per binding."""
        entry = self._plans.get(id(cond))
        if entry is None:  # keyed by id, the condition kept alive beside its plan
            entry = self._plans[id(cond)] = (cond, literals_of(cond))
        plan = entry[1]
        if plan is None:
            return self._compile(cond, dict(binding), True)
        literals: list[tuple[bool, Key]] = []
        for positive, predicate, args in plan:
            if predicate is None:  # (= left right)
                if (binding.get(args[0], args[0]) == binding.get(args[1], args[1])) != positive:
                    return False
                continue
            literals.append((positive, (predicate, tuple([binding.get(a, a) for a in args]))))
        return self.conjunction(literals)

    def conjunction(self, literals: Iterable[tuple[bool, Key]]) -> Compiled:
        """The conjunction of ground literals given as (positive, atom key): the static ones
        decided against the initial state, the fluents' bits collected."""
        pos: set[int] = set()
        neg: set[int] = set()
        bit_of = self.bit_of_key
        for positive, key in literals:
            bit = bit_of.get(key)
            if bit is None:
                if (key in self._static) != positive:
                    return False
            elif positive:
                pos.add(bit)
            else:
                neg.add(bit)
        if pos & neg:
            return False
        if not pos and not neg:
            return True
        return self.make(pos, neg, [])

    def make(self, pos: set[int], neg: set[int],
             disjunctions: list[tuple[GroundCondition, ...]]) -> GroundCondition:
        pos_bits, neg_bits = frozenset(pos), frozenset(neg)
        return GroundCondition(pos_bits, neg_bits, tuple(disjunctions), self.mask(pos_bits),
                               self.mask(neg_bits))

    def _compile(self, cond: Condition, binding: dict[str, str], positive: bool) -> Compiled:
        if isinstance(cond, Atom):
            key = (cond.predicate, tuple([binding.get(a, a) for a in cond.args]))
            bit = self.bit_of_key.get(key)
            if bit is None:
                return (key in self._static) == positive
            return self.make({bit}, set(), []) if positive else self.make(set(), {bit}, [])
        if isinstance(cond, Equals):
            same = binding.get(cond.left, cond.left) == binding.get(cond.right, cond.right)
            return same == positive
        if isinstance(cond, Not):
            return self._compile(cond.body, binding, not positive)
        if isinstance(cond, Imply):
            return self._compile(Or((Not(cond.antecedent), cond.consequent)), binding, positive)
        if isinstance(cond, And | Or):
            parts = [self._compile(p, binding, positive) for p in cond.parts]
            conjunctive = isinstance(cond, And) == positive
            return self.conjoin(parts) if conjunctive else self._disjoin(parts)
        if isinstance(cond, Exists | Forall):
            parts = [self._compile(cond.body, {**binding, **inst}, positive)
                     for inst in typed_bindings(cond.parameters, self.objects_of)]
            conjunctive = isinstance(cond, Forall) == positive
            return self.conjoin(parts) if conjunctive else self._disjoin(parts)
        raise TypeError(f"not a condition: {cond!r}")

    def conjoin(self, parts: list[Compiled]) -> Compiled:
        pos: set[int] = set()
        neg: set[int] = set()
        disjunctions: list[tuple[GroundCondition, ...]] = []
        for part in parts:
            if part is False:
                return False
            if part is True:
                continue
            assert isinstance(part, GroundCondition)
            pos |= part.pos_bits
            neg |= part.neg_bits
            disjunctions.extend(part.disjunctions)
        if pos & neg:
            return False
        if not pos and not neg and not disjunctions:
            return True
        return self.make(pos, neg, disjunctions)

    def _disjoin(self, parts: list[Compiled]) -> Compiled:
        members: list[GroundCondition] = []
        for part in parts:
            if part is True:
                return True
            if part is False:
                continue
            assert isinstance(part, GroundCondition)
            members.append(part)
        if not members:
            return False
        if len(members) == 1:
            return members[0]
        return self.make(set(), set(), [tuple(members)])


Literals = tuple[tuple[bool, str | None, tuple[str, ...]], ...]
"""A conjunction of literals: (positive, predicate or None for ``=``, terms) each."""


def literals_of(cond: Condition, partial: bool = False) -> Literals | None:
    """``cond`` as a conjunction of literals, or None where it is not one; with ``partial``,
    the literals among its top-level conjuncts (the others left out)."""
    out: list[tuple[bool, str | None, tuple[str, ...]]] = []
    stack = [cond]
    while stack:
        part = stack.pop()
        if isinstance(part, And):
            stack.extend(reversed(part.parts))
            continue
        positive = True
        if isinstance(part, Not):
            positive, part = False, part.body
        if isinstance(part, Atom):
            out.append((positive, part.predicate, part.args))
        elif isinstance(part, Equals):
            out.append((positive, None, (part.left, part.right)))
        elif not partial:
            return None
    return tuple(out)
