"""The static join of an action schema's parameters: its bindings found by walking the static
atoms of its precondition, parameter by parameter (see :meth:`.grounder._Grounder.bindings`)."""

from __future__ import annotations

from collections.abc import Iterable

from strips_apprentice.grounding.conditions import Key


class Enough(Exception):
    """Raised inside a count that has passed its limit."""


LiftedLiteral = tuple[bool, str | None, tuple[str, ...]]
"""(positive, predicate or None for ``=``, terms): a literal of a precondition."""


class StaticJoin:
    """The static join of one action's parameters (see :meth:`_Grounder.bindings`):
    ``order`` the parameters in the order they are bound; per step, the candidate indices of
    the static atoms that hold its parameter (``steps``) and the literals whose last variable
    it binds (``checks``, which has one more entry first: the literals of no variable)."""

    def __init__(self, order: list[str], domains: dict[str, tuple[str, ...]],
                 steps: list[list[tuple[tuple[str, ...], dict[tuple[str, ...], set[str]]]]],
                 checks: list[list[LiftedLiteral]], init: set[Key], empty: bool,
                 typed: list[frozenset[str]]) -> None:
        self.order = order
        self.domains = domains
        self.steps = steps
        self.checks = checks
        self.init = init
        self.empty = empty
        """A ground static atom of the precondition is false: no binding at all."""
        self.typed = typed
        """Per step, the objects of its parameter's type."""

    def holds(self, binding: dict[str, str], depth: int) -> bool:
        for positive, predicate, terms in self.checks[depth]:
            if predicate is None:
                truth = binding.get(terms[0], terms[0]) == binding.get(terms[1], terms[1])
            else:
                truth = (predicate, tuple([binding.get(t, t) for t in terms])) in self.init
            if truth != positive:
                return False
        return True

    def candidates(self, binding: dict[str, str], depth: int) -> Iterable[str]:
        """The objects of the parameter bound at ``depth`` that agree with every static atom
        (not yet filtered by type)."""
        var = self.order[depth]
        found: set[str] | None = None
        for before, index in self.steps[depth]:
            allowed = index.get(tuple(binding[v] for v in before))
            if not allowed:
                return ()
            found = allowed if found is None else found & allowed
        return self.domains[var] if found is None else found

    def extend(self, binding: dict[str, str], depth: int) -> Iterable[dict[str, str]]:
        """Every binding extending ``binding`` (the same dict, changed in place)."""
        if self.empty or not self.holds(binding, depth):
            return
        if depth == len(self.order):
            yield binding
            return
        var, typed = self.order[depth], self.typed[depth]
        for obj in self.candidates(binding, depth):
            if obj in typed:
                binding[var] = obj
                yield from self.extend(binding, depth + 1)
        binding.pop(var, None)

    def count(self, limit: int, steps: int | None = None) -> int:
        """The bindings, counted up to ``limit + 1``; with ``steps``, -1 past that many
        partial bindings visited."""
        if self.empty:
            return 0
        n = visited = 0
        last, typed = len(self.order) - 1, self.typed

        def walk(binding: dict[str, str], depth: int) -> None:
            nonlocal n, visited
            visited += 1
            if steps is not None and visited > steps:
                raise Enough
            if not self.holds(binding, depth):
                return
            if depth > last:
                n += 1
            elif depth == last and all(p is None for _, p, _ in self.checks[depth + 1]):
                n += self._count_last(binding, typed[depth])
            else:
                var = self.order[depth]
                for obj in self.candidates(binding, depth):
                    if obj in typed[depth]:
                        binding[var] = obj
                        walk(binding, depth + 1)
                binding.pop(var, None)
            if n > limit:
                raise Enough

        try:
            walk({}, 0)
        except Enough:
            return limit + 1 if steps is None or visited <= steps else -1
        return n

    def _count_last(self, binding: dict[str, str], typed: frozenset[str]) -> int:
        """The values of the last parameter that complete ``binding``, counted: its candidates
        of its type, less those its (in)equalities exclude (the only checks left for it)."""
        var = self.order[-1]
        candidates = self.candidates(binding, len(self.order) - 1)
        required: set[str] | None = None
        excluded: set[str] = set()
        for value, _, (first, second) in self.checks[-1]:
            left, right = binding.get(first, first), binding.get(second, second)
            if first == var and second == var:
                if not value:
                    return 0
                continue
            other = right if first == var else left
            if value:
                required = {other} if required is None else required & {other}
            else:
                excluded.add(other)
        if required is not None:
            return sum(1 for o in required - excluded if o in typed and o in set(candidates))
        if candidates is self.domains[var]:
            return len(candidates) - sum(1 for o in excluded if o in typed)
        return sum(1 for o in candidates if o in typed) - sum(
            1 for o in excluded if o in typed and o in candidates)


