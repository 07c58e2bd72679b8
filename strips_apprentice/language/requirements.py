"""The ``:requirements`` keys the language knows, and what each one implies.

Files from the wild often use a feature without declaring it; the checker accepts them with a
:class:`~strips_apprentice.errors.LanguageWarning`. An unknown key is an error.
"""

from __future__ import annotations

IMPLIES: dict[str, tuple[str, ...]] = {
    ":strips": (),
    ":typing": (),
    ":negative-preconditions": (),
    ":disjunctive-preconditions": (),
    ":equality": (),
    ":existential-preconditions": (),
    ":universal-preconditions": (),
    ":quantified-preconditions": (":existential-preconditions", ":universal-preconditions"),
    ":conditional-effects": (":universal-effects",),
    ":universal-effects": (),
    ":probabilistic-effects": (),
    ":rewards": (),
    ":adl": (":strips", ":typing", ":negative-preconditions", ":disjunctive-preconditions",
             ":equality", ":quantified-preconditions", ":conditional-effects"),
    ":mdp": (":probabilistic-effects", ":rewards"),
    ":fluents": (":numeric-fluents", ":object-fluents"),
    ":object-fluents": (),
    ":numeric-fluents": (),
    ":action-costs": (),
    ":non-deterministic": (),
    ":derived-predicates": (),
    ":goal-utilities": (),
    ":step-reward": (),
}

REQUIREMENTS = frozenset(IMPLIES)


def closure(declared: tuple[str, ...]) -> frozenset[str]:
    """Every requirement that the declared ones imply; none declared means ``:strips``."""
    todo = list(declared) or [":strips"]
    seen: set[str] = set()
    while todo:
        key = todo.pop()
        if key in seen:
            continue
        seen.add(key)
        todo.extend(IMPLIES.get(key, ()))
    return frozenset(seen)
