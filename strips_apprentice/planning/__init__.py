"""Exact planners and simulation on array MDPs; knows nothing of learners or of PDDL."""

from strips_apprentice.planning.fond import FOND_PLANNERS, UNSOLVED, strong_cyclic_plan
from strips_apprentice.planning.search import HEURISTICS
from strips_apprentice.planning.simulation import Rollouts, Step, simulate
from strips_apprentice.planning.solvers import (
    Solution,
    backward_induction,
    bellman_backup,
    evaluate_policy,
    greedy_policy,
    q_values,
    solve,
    state_max,
    value_iteration,
)
from strips_apprentice.planning.ssp import DEAD_END_RULES, DEFAULT_PENALTY, DeadEnds

__all__ = ["DEAD_END_RULES", "DEFAULT_PENALTY", "FOND_PLANNERS", "HEURISTICS", "UNSOLVED",
           "DeadEnds", "Rollouts", "Solution", "Step", "backward_induction", "bellman_backup",
           "evaluate_policy", "greedy_policy", "q_values", "simulate", "solve", "state_max",
           "strong_cyclic_plan", "value_iteration"]
