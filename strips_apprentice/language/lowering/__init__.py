"""Lowering: the constructs the planner reads through others, each rewritten exactly.

A checked domain and problem go in; out come a domain and problem made only of what the grounder
knows (atoms, ``and``/``or``/``not``/quantifiers, ``probabilistic``, ``when``, ``forall`` and reward
effects). One rewrite per module, each stating its rule once (the README's semantics section
repeats them), chained by :func:`lower` in this order:

- :mod:`~.derived`: **derived predicates** (PDDL 2.2 axioms), inlined where they are
  definitions, kept as stratified axioms where recursive (a program that is not stratifiable is
  refused);
- :mod:`~.oneof`: **oneof** (FOND), planned as if each branch had probability ``1/n``, with a
  warning;
- :mod:`~.metric`: **rewards, action costs and metrics**, as reward effects (an amount over
  static functions one conditional reward per value);
- :mod:`~.fluents`: **numeric fluents** that effects change, as predicates over value objects
  (at most :data:`MAX_FLUENT_VALUES` values each);

the last two, with the comparisons over static functions (:mod:`~.statics`), in one walk over the
problem's conditions and effects (:mod:`~.numeric`).
"""

from __future__ import annotations

from dataclasses import replace

from strips_apprentice.language.lowering.derived import expand_derived
from strips_apprentice.language.lowering.fluents import MAX_FLUENT_VALUES
from strips_apprentice.language.lowering.metric import refuse_accumulator_changes
from strips_apprentice.language.lowering.numeric import lower_numeric
from strips_apprentice.language.lowering.oneof import lower_oneof
from strips_apprentice.language.source import Source
from strips_apprentice.model import Domain, Problem

__all__ = ["MAX_FLUENT_VALUES", "lower"]


def lower(domain: Domain, problem: Problem | None, domain_source: Source,
          problem_source: Source | None = None) -> tuple[Domain, Problem | None]:
    """The domain and problem in the grounder's constructs (see the module docstring). Without a
    problem only the problem-independent rules apply (derived predicates and ``oneof``)."""
    refuse_accumulator_changes(domain, domain_source)
    domain, substitute = expand_derived(domain, domain_source)
    domain = lower_oneof(domain, domain_source)
    if problem is None:
        return domain, None
    problem = replace(problem, goal=substitute(problem.goal))
    return lower_numeric(domain, problem, domain_source, problem_source or domain_source,
                         stacklevel=3)
