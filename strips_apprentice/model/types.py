"""Types: a type is named by a string, or is ``(either t1 t2 ...)``, the union of named types."""

from __future__ import annotations

from dataclasses import dataclass

OBJECT_TYPE = "object"
"""The root of every type hierarchy."""


@dataclass(frozen=True, slots=True)
class Either:
    """``(either t1 t2 ...)``: an object of any of the types (for parameters and arguments)."""

    types: tuple[str, ...]

    def __str__(self) -> str:
        return f"(either {' '.join(self.types)})"


TypeRef = str | Either


def type_names(type_: TypeRef) -> tuple[str, ...]:
    """The named types a type reference is made of."""
    return type_.types if isinstance(type_, Either) else (type_,)


def is_subtype(parents: dict[str, str], child: TypeRef, ancestor: TypeRef) -> bool:
    """Whether every object of ``child`` is an object of ``ancestor``, given type -> parent
    (cycles end the walk; every type is below ``object``)."""
    if isinstance(child, Either):
        return all(is_subtype(parents, c, ancestor) for c in child.types)
    if isinstance(ancestor, Either):
        return any(is_subtype(parents, child, a) for a in ancestor.types)
    seen: set[str] = set()
    while child not in seen:
        if child == ancestor:
            return True
        seen.add(child)
        child = parents.get(child, OBJECT_TYPE)
    return ancestor == OBJECT_TYPE
