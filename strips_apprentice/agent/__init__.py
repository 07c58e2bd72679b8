"""The apprenticeship protocol: the learning task, the mixed model, agents, teachers."""

from strips_apprentice.agent.agents import (
    AGENTS,
    COMMAND_LINE_EXPLORE_DEAD_ENDS,
    PRECONDITION_LEARNERS,
    UNKNOWN_OUTCOMES,
    Agent,
    AgentSettings,
)
from strips_apprentice.agent.communications import (
    EquivalenceQuery,
    ObservationLength,
    goal_probability,
    observation_length,
    teacher_goal_probability,
)
from strips_apprentice.agent.environment import DEFAULT_HIDDEN, HIDDEN, LearningEnvironment
from strips_apprentice.agent.export import export_text
from strips_apprentice.agent.interactive import PERSON, TeachingSession
from strips_apprentice.agent.learning_run import (
    ACCURACIES,
    LearningRun,
    agent_settings,
    learning_environment,
    learning_run,
    run_teacher,
)
from strips_apprentice.agent.protocols import (
    PROTOCOL_TABLE,
    PROTOCOLS,
    EpisodeRecord,
    ProtocolSettings,
    give_trace,
    observation_phase,
    policy_value,
    resolve_protocol,
    resolved_for,
    run,
    run_episode,
    settings_warnings,
)
from strips_apprentice.agent.saved import SavedLearners
from strips_apprentice.agent.saved import describe as describe_saved
from strips_apprentice.agent.teachers import Teacher
from strips_apprentice.agent.traces import ReplayTeacher, TraceRecorder, make_teacher
from strips_apprentice.model import Rule, TeacherSpec

__all__ = ["ACCURACIES", "AGENTS", "COMMAND_LINE_EXPLORE_DEAD_ENDS", "DEFAULT_HIDDEN", "HIDDEN",
           "PERSON", "PRECONDITION_LEARNERS", "PROTOCOLS", "PROTOCOL_TABLE", "UNKNOWN_OUTCOMES",
           "Agent", "AgentSettings", "EpisodeRecord", "EquivalenceQuery", "LearningEnvironment",
           "LearningRun", "ObservationLength", "ProtocolSettings", "ReplayTeacher", "Rule",
           "SavedLearners", "Teacher", "TeacherSpec", "TeachingSession", "TraceRecorder",
           "agent_settings", "describe_saved", "export_text", "give_trace", "goal_probability",
           "learning_environment", "learning_run", "make_teacher", "observation_length",
           "observation_phase", "policy_value", "resolve_protocol", "resolved_for", "run",
           "run_episode", "run_teacher", "settings_warnings", "teacher_goal_probability"]
