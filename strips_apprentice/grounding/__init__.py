"""Lifted -> ground: ground actions, reachable states, and the MDP as numpy arrays."""

from strips_apprentice.grounding.grounder import ground
from strips_apprentice.grounding.mdp import ArrayMDP
from strips_apprentice.grounding.reachability import (
    DEFAULT_MAX_STATES,
    GroundMDP,
    reachable_mdp,
)
from strips_apprentice.grounding.task import GroundAction, GroundTask, Outcome

__all__ = ["DEFAULT_MAX_STATES", "ArrayMDP", "GroundAction", "GroundMDP", "GroundTask", "Outcome",
           "ground", "reachable_mdp"]
