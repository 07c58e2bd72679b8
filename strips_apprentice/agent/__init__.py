"""The apprenticeship protocol: the learning task, the mixed model, agents, teachers."""

from strips_apprentice.agent.agents import AGENTS, Agent, AgentSettings
from strips_apprentice.agent.environment import DEFAULT_HIDDEN, HIDDEN, LearningEnvironment
from strips_apprentice.agent.protocols import (
    PROTOCOLS,
    EpisodeRecord,
    ProtocolSettings,
    give_trace,
    policy_value,
    resolve_protocol,
    run,
    run_episode,
    settings_warnings,
)
from strips_apprentice.agent.teachers import Teacher
from strips_apprentice.model import Rule, TeacherSpec

__all__ = ["AGENTS", "DEFAULT_HIDDEN", "HIDDEN", "PROTOCOLS", "Agent", "AgentSettings",
           "EpisodeRecord", "LearningEnvironment", "ProtocolSettings", "Rule", "Teacher",
           "TeacherSpec", "give_trace", "policy_value", "resolve_protocol", "run",
           "run_episode", "settings_warnings"]
