"""strips_apprentice: relational planning and apprenticeship learning on stochastic STRIPS.

The planner as a library::

    from strips_apprentice import solve_problem
    report = solve_problem("blocksworld", "p4")      # shipped names or paths
    report.value, report.first_action                # V*(s0) and the best first action

or layer by layer: :func:`load` -> :func:`ground` -> :func:`reachable_mdp` -> :func:`solve` /
:func:`evaluate_policy` / :func:`simulate`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from strips_apprentice.errors import (
    GroundingError,
    InputFileError,
    LanguageWarning,
    ModelError,
    ParseError,
    PlanningError,
    ProtocolError,
    StripsApprenticeError,
)

# name -> the module that defines it, imported on first use (PEP 562): `import strips_apprentice`
# and the command line start without numpy's or scipy's import time where they need neither
_LAZY = {
    **dict.fromkeys(("ArrayMDP", "GroundMDP", "GroundTask", "ground", "reachable_mdp"),
                    "strips_apprentice.grounding"),
    **dict.fromkeys(("load", "load_domain", "load_problem", "write_domain", "write_problem"),
                    "strips_apprentice.language"),
    **dict.fromkeys(("Rollouts", "Solution", "backward_induction", "evaluate_policy",
                     "simulate", "solve", "value_iteration"), "strips_apprentice.planning"),
    **dict.fromkeys(("SolveReport", "planning_settings", "solve_problem"),
                    "strips_apprentice.solving"),
}

if TYPE_CHECKING:
    from strips_apprentice.grounding import (
        ArrayMDP,
        GroundMDP,
        GroundTask,
        ground,
        reachable_mdp,
    )
    from strips_apprentice.language import (
        load,
        load_domain,
        load_problem,
        write_domain,
        write_problem,
    )
    from strips_apprentice.planning import (
        Rollouts,
        Solution,
        backward_induction,
        evaluate_policy,
        simulate,
        solve,
        value_iteration,
    )
    from strips_apprentice.solving import SolveReport, planning_settings, solve_problem


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'strips_apprentice' has no attribute '{name}'")


__version__ = "0.1.0"

__all__ = [
    "ArrayMDP", "GroundMDP", "GroundTask", "GroundingError", "InputFileError", "LanguageWarning",
    "ModelError", "ParseError", "PlanningError", "ProtocolError", "Rollouts", "Solution",
    "SolveReport", "StripsApprenticeError", "backward_induction", "evaluate_policy", "ground",
    "load", "load_domain", "load_problem", "planning_settings", "reachable_mdp", "simulate",
    "solve", "solve_problem", "value_iteration", "write_domain", "write_problem",
]
