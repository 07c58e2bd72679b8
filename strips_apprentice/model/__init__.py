"""Pure values of the lifted model: terms, atoms, conditions, effects, actions, domains, problems.

No I/O happens here. Every value is a frozen dataclass with structural equality; source spans are
kept for error messages but never take part in equality, so a model parsed from a file equals the
same model parsed from its written-out text.
"""

from strips_apprentice.model.conditions import (
    FALSE,
    TRUE,
    And,
    Atom,
    Comparison,
    Condition,
    Equals,
    Exists,
    Forall,
    Imply,
    Not,
    Or,
    conjuncts,
)
from strips_apprentice.model.effects import (
    AndEffect,
    AtomEffect,
    ConditionalEffect,
    Effect,
    NumericEffect,
    OneOfEffect,
    ProbabilisticEffect,
    RewardEffect,
    UniversalEffect,
    walk_effect,
)
from strips_apprentice.model.numeric import (
    COST_FLUENT,
    REWARD_FLUENT,
    Expression,
    FunctionTerm,
    Number,
    Operation,
)
from strips_apprentice.model.span import Span
from strips_apprentice.model.structure import (
    Action,
    DerivedPredicate,
    Domain,
    FunctionSignature,
    PredicateSignature,
    Problem,
    TypedName,
    is_variable,
)
from strips_apprentice.model.teacher import TEACHER_POLICIES, Rule, TeacherSpec
from strips_apprentice.model.trace import Demonstration, RecordedStep, Recording
from strips_apprentice.model.types import OBJECT_TYPE, Either, TypeRef, is_subtype, type_names

__all__ = [
    "COST_FLUENT",
    "Comparison",
    "DerivedPredicate",
    "Either",
    "Expression",
    "FunctionSignature",
    "FunctionTerm",
    "Number",
    "NumericEffect",
    "OBJECT_TYPE",
    "FALSE",
    "OneOfEffect",
    "Operation",
    "REWARD_FLUENT",
    "TypeRef",
    "type_names",
    "TRUE",
    "Action",
    "And",
    "AndEffect",
    "Atom",
    "AtomEffect",
    "Condition",
    "ConditionalEffect",
    "Demonstration",
    "Domain",
    "Effect",
    "Equals",
    "Exists",
    "Forall",
    "Imply",
    "Not",
    "Or",
    "PredicateSignature",
    "Rule",
    "TEACHER_POLICIES",
    "TeacherSpec",
    "ProbabilisticEffect",
    "Problem",
    "RecordedStep",
    "Recording",
    "RewardEffect",
    "walk_effect",
    "Span",
    "TypedName",
    "UniversalEffect",
    "conjuncts",
    "is_subtype",
    "is_variable",
]
