"""Lifted literals of an action schema and their values in ground states.

For a schema with parameters ``?p1 .. ?pk``, the candidate literals (the learners' features) are
every predicate applied to a tuple of terms from the parameters and the domain's constants that
is well typed (each term's type a subtype of its slot's, so that the literal can be written back
into a domain file), and the equalities between a parameter and another parameter or a constant
whose types can meet; each positive and negated. A ground action of the
schema gives each feature a truth value in each state: fluent atoms are read off the state row,
other atoms are constant (true iff in the initial state), ill-typed atoms are false.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from strips_apprentice.grounding.task import GroundTask
from strips_apprentice.model import Action, Atom, Domain, Equals, TypeRef

# a feature is an atom template or an equality template over the schema's terms
Template = Atom | Equals


@dataclass(frozen=True, eq=False)
class SchemaFeatures:
    """The features of one schema and, per ground action of it, where each feature's value is."""

    schema: str
    templates: tuple[Template, ...]
    actions: np.ndarray  # ids (in the task) of the schema's ground actions
    source: np.ndarray  # (len(actions), len(templates)): index into the extended state vector

    @property
    def n_features(self) -> int:
        return len(self.templates)

    def literal_names(self) -> list[str]:
        """Names of the 2n literals: the positive ones, then their negations."""
        positive = [_show(t) for t in self.templates]
        return positive + [f"(not {p})" for p in positive]

    def literals(self, extended_states: np.ndarray, local_actions: np.ndarray,
                 states: np.ndarray) -> np.ndarray:
        """(N, 2n) bool: the literal values for pairs (states[i], actions[local_actions[i]])."""
        values = extended_states[states[:, None], self.source[local_actions]]
        return np.concatenate([values, ~values], axis=1)


def _show(template: Template) -> str:
    if isinstance(template, Equals):
        return f"(= {template.left} {template.right})"
    return str(template)


def _compatible(domain: Domain, a: TypeRef, b: TypeRef) -> bool:
    return domain.is_subtype(a, b) or domain.is_subtype(b, a)


def schema_templates(domain: Domain, action: Action) -> tuple[Template, ...]:
    terms = [(p.name, p.type) for p in action.parameters] + [(c.name, c.type)
                                                            for c in domain.constants]
    out: list[Template] = []
    for predicate in domain.predicates:
        slots = [[t for t, ty in terms if domain.is_subtype(ty, p.type)]
                 for p in predicate.parameters]
        for args in itertools.product(*slots):
            out.append(Atom(predicate.name, tuple(args)))
    params = [(p.name, p.type) for p in action.parameters]
    for i, (a, ta) in enumerate(params):
        for b, tb in params[i + 1:] + [(c.name, c.type) for c in domain.constants]:
            if _compatible(domain, ta, tb):
                out.append(Equals(a, b))
    return tuple(out)


def schema_features(task: GroundTask) -> dict[str, SchemaFeatures]:
    """The features of every schema of ``task`` (grounded with ``keep_inapplicable``).

    Extended state vector layout: the fluent atoms' bits, then a constant false, then a constant
    true (see :func:`extended_states`). Each template's column is computed for all the schema's
    ground actions at once, from integer codes of their atoms (:class:`_AtomCodes`); where the
    codes would not fit 63 bits, atom by atom (:func:`schema_features_by_atoms`, the same
    arrays)."""
    codes = _AtomCodes.of(task)
    if codes is None:
        return schema_features_by_atoms(task)
    n_atoms = len(task.atoms)
    false_index, true_index = n_atoms, n_atoms + 1
    ids_of: dict[str, list[int]] = {}
    for i, g in enumerate(task.actions):
        ids_of.setdefault(g.schema, []).append(i)
    result: dict[str, SchemaFeatures] = {}
    for action in task.domain.actions:
        templates = schema_templates(task.domain, action)
        ids = ids_of.get(action.name, [])
        args = np.array([[codes.name(a) for a in task.actions[i].args] for i in ids],
                        dtype=np.int64).reshape(len(ids), len(action.parameters))
        source = _sources(codes, templates, [p.name for p in action.parameters], args,
                          false_index, true_index)
        result[action.name] = SchemaFeatures(action.name, templates, np.asarray(ids), source)
    return result


def _sources(codes: _AtomCodes, templates: tuple[Template, ...], params: list[str],
             args: np.ndarray, false_index: int, true_index: int) -> np.ndarray:
    """(ground actions, templates): each template's index into the extended state vector, for
    ground actions whose arguments' numbers are the rows of ``args``."""
    position = {name: k for k, name in enumerate(params)}

    def column(term: str) -> np.ndarray:  # a parameter's arguments, or a constant throughout
        k = position.get(term)
        return args[:, k] if k is not None else np.full(len(args), codes.name(term))

    source = np.full((len(args), len(templates)), false_index, dtype=np.int64)
    for col, template in enumerate(templates):
        if isinstance(template, Equals):
            same = column(template.left) == column(template.right)
            source[:, col] = np.where(same, true_index, false_index)
        else:
            source[:, col] = codes.source(template.predicate, [column(a) for a in template.args],
                                          false_index, len(args))
    return source


def schema_features_by_atoms(task: GroundTask) -> dict[str, SchemaFeatures]:
    """:func:`schema_features` one ground atom at a time (each template substituted with each
    ground action's arguments and looked up)."""
    n_atoms = len(task.atoms)
    false_index, true_index = n_atoms, n_atoms + 1
    result: dict[str, SchemaFeatures] = {}
    for action in task.domain.actions:
        templates = schema_templates(task.domain, action)
        ids = [i for i, g in enumerate(task.actions) if g.schema == action.name]
        source = np.full((len(ids), len(templates)), false_index, dtype=np.int64)
        params = [p.name for p in action.parameters]
        for row, action_id in enumerate(ids):
            binding = dict(zip(params, task.actions[action_id].args, strict=True))
            for col, template in enumerate(templates):
                if isinstance(template, Equals):
                    same = binding.get(template.left, template.left) == binding.get(
                        template.right, template.right)
                    source[row, col] = true_index if same else false_index
                    continue
                atom = template.substitute(binding)
                bit = task.bit_of.get(atom)
                if bit is not None:
                    source[row, col] = bit
                elif atom in task.static_true:
                    source[row, col] = true_index
        result[action.name] = SchemaFeatures(action.name, templates, np.asarray(ids), source)
    return result


class _AtomCodes:
    """Ground atoms as integers: ``(p a1 .. ak)`` is ``((p B + a1) B + ..) B + aA`` with p the
    predicate's number, the ai the names' numbers and A the largest arity, the slots past k
    filled with a number no name has (so that atoms of different arities never share a code;
    B: two more than the names known), and a sorted table of the codes of the fluent atoms
    (their bits) and the static true ones (the extended vector's constant true)."""

    def __init__(self, names: dict[str, int], predicates: dict[str, int], arity: int,
                 atoms: list[tuple[Atom, int]]) -> None:
        self._names, self._predicates, self._arity = names, predicates, arity
        self._base, self._filler = len(names) + 2, len(names) + 1
        keys = np.array([self._encode(a.predicate, [names[t] for t in a.args]) for a, _ in atoms],
                        dtype=np.int64)
        order = np.argsort(keys, kind="stable")
        self._keys = keys[order]
        self._values = np.array([v for _, v in atoms], dtype=np.int64)[order]

    @classmethod
    def of(cls, task: GroundTask) -> _AtomCodes | None:
        """The codes of the task's atoms, or None where they would not fit 63 bits."""
        names: dict[str, int] = {}
        predicates: dict[str, int] = {}
        atoms = [(atom, bit) for atom, bit in task.bit_of.items()] + [
            (atom, len(task.atoms) + 1) for atom in task.static_true
            if atom not in task.bit_of]
        arity = 0
        for atom, _ in atoms:
            predicates.setdefault(atom.predicate, len(predicates))
            arity = max(arity, len(atom.args))
            for a in atom.args:
                names.setdefault(a, len(names))
        for g in task.actions:
            for a in g.args:
                names.setdefault(a, len(names))
        for c in task.domain.constants:
            names.setdefault(c.name, len(names))
        for predicate in task.domain.predicates:
            predicates.setdefault(predicate.name, len(predicates))
            arity = max(arity, len(predicate.parameters))
        if (len(predicates) + 1) * (len(names) + 2) ** arity >= 1 << 62:
            return None
        return cls(names, predicates, arity, atoms)

    def _encode(self, predicate: str, args: list[Any]) -> Any:
        """The code of ``(predicate args...)``: of one atom where the args are numbers, of a
        column of atoms where they are arrays (the same arithmetic)."""
        code: Any = self._predicates[predicate]
        for a in [*args, *[self._filler] * (self._arity - len(args))]:
            code = code * self._base + a
        return code

    def name(self, term: str) -> int:
        """A name's number. Every argument of a ground action and every constant has its own;
        another term (none reaches here) would get the one number no name has."""
        return self._names.get(term, len(self._names))

    def source(self, predicate: str, columns: list[np.ndarray], missing: int,
               n: int) -> np.ndarray:
        """For the n rows of the argument columns, the atom's bit, the constant true's index
        where it is static and true, else ``missing``."""
        if not len(self._keys):
            return np.full(n, missing, dtype=np.int64)
        code = np.broadcast_to(np.asarray(self._encode(predicate, columns), dtype=np.int64), n)
        at = np.minimum(np.searchsorted(self._keys, code), len(self._keys) - 1)
        return np.where(self._keys[at] == code, self._values[at], missing)


def extended_states(task: GroundTask, rows: np.ndarray) -> np.ndarray:
    """(S, n_atoms + 2) bool: each state's fluent bits, then constant false and true."""
    bits = np.unpackbits(np.ascontiguousarray(rows, dtype="<u8").view(np.uint8), axis=1,
                         bitorder="little")[:, : len(task.atoms)].astype(bool)
    constants = np.zeros((len(rows), 2), dtype=bool)
    constants[:, 1] = True
    return np.concatenate([bits, constants], axis=1)
