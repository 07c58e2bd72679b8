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
    true (see :func:`extended_states`).
    """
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


def extended_states(task: GroundTask, rows: np.ndarray) -> np.ndarray:
    """(S, n_atoms + 2) bool: each state's fluent bits, then constant false and true."""
    bits = np.unpackbits(np.ascontiguousarray(rows, dtype="<u8").view(np.uint8), axis=1,
                         bitorder="little")[:, : len(task.atoms)].astype(bool)
    constants = np.zeros((len(rows), 2), dtype=bool)
    constants[:, 1] = True
    return np.concatenate([bits, constants], axis=1)
