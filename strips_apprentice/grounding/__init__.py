"""Lifted -> ground: ground actions, reachable states, and the MDP as numpy arrays."""

from strips_apprentice.grounding.budget import DEFAULT_SHARE, parse_size
from strips_apprentice.grounding.grounder import MAX_GROUND_ACTIONS, ground
from strips_apprentice.grounding.mdp import ArrayMDP
from strips_apprentice.grounding.reachability import (
    DEFAULT_MAX_STATES,
    GroundMDP,
    reachable_mdp,
)
from strips_apprentice.grounding.task import GroundAction, GroundTask, Outcome

__all__ = ["DEFAULT_MAX_STATES", "DEFAULT_SHARE", "MAX_GROUND_ACTIONS", "ArrayMDP", "GroundAction",
           "GroundMDP", "GroundTask", "Outcome", "ground", "parse_size", "reachable_mdp"]
