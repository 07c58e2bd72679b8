"""Exact planners and simulation on array MDPs; knows nothing of learners or of PDDL.

Floors, each importing only those below it: :mod:`.backup` (the Bellman kernel, ``Solution``,
``DeadEnds``); :mod:`.ssp`, :mod:`.fond`, :mod:`.heuristics`, :mod:`.simulation`; :mod:`.solvers`
(``solve``: the one horizon dispatch); :mod:`.search` (ILAO*, LRTDP); :mod:`.planners` (the one
table of planners, heuristics and dead-end rules).
"""

from strips_apprentice.planning.backup import DEFAULT_PENALTY, DeadEnds, StageChanges
from strips_apprentice.planning.fond import UNSOLVED, strong_cyclic_plan
from strips_apprentice.planning.planners import (
    DEAD_END_RULES,
    FOND_PLANNERS,
    HEURISTICS,
    PLANNERS,
)
from strips_apprentice.planning.simulation import Rollouts, Step, simulate
from strips_apprentice.planning.solvers import (
    Solution,
    backward_induction,
    bellman_backup,
    evaluate_policy,
    greedy_policy,
    solve,
    state_max,
    value_iteration,
)

__all__ = ["DEAD_END_RULES", "DEFAULT_PENALTY", "FOND_PLANNERS", "HEURISTICS", "PLANNERS",
           "UNSOLVED", "DeadEnds", "Rollouts", "Solution", "StageChanges", "Step",
           "backward_induction",
           "bellman_backup", "evaluate_policy", "greedy_policy", "simulate", "solve",
           "state_max", "strong_cyclic_plan", "value_iteration"]
