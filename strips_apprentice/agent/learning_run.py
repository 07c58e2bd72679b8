"""A learning run set up once: from loaded files and settings to the learning environment, the
teacher, the agent's settings and the protocol. The command line's ``learn`` and ``teach`` and
the experiment runner build their runs here."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

from strips_apprentice.agent.agents import AGENTS, Agent, AgentSettings
from strips_apprentice.agent.environment import DEFAULT_HIDDEN, LearningEnvironment
from strips_apprentice.agent.protocols import EpisodeRecord, ProtocolSettings, resolve_protocol
from strips_apprentice.agent.teachers import Teacher
from strips_apprentice.agent.traces import make_teacher
from strips_apprentice.errors import ProtocolError
from strips_apprentice.language import Loaded, load_teacher
from strips_apprentice.solving import located, planning_settings

ACCURACIES = ("practical", "theory")


def learning_environment(loaded: Loaded, gamma: float | None = None,
                         horizon: float | None = None, *,
                         hidden: tuple[str, ...] = DEFAULT_HIDDEN, factored: bool = False,
                         **options: Any) -> LearningEnvironment:
    """The learning environment of a loaded problem; gamma and horizon None take the problem's
    (:func:`~strips_apprentice.solving.planning_settings`); ``options`` go to
    :class:`LearningEnvironment` (max_states, rmax, max_memory). A limit it meets (states,
    memory) is located at the problem's file, as ``solve``'s are."""
    problem = loaded.require_problem()
    gamma, horizon = planning_settings(problem, gamma, horizon)
    with located(loaded):
        return LearningEnvironment(loaded.domain, problem, gamma, horizon, hidden,
                                   factored=factored, **options)


def run_teacher(env: LearningEnvironment, loaded: Loaded, protocol: ProtocolSettings,
                teacher: str | None = None) -> Teacher | None:
    """The teacher of a run (a file, a name beside the domain, the domain's only teacher when
    None, or a recording to replay); None for the autonomous protocol."""
    if protocol.protocol == "autonomous":
        return None
    return make_teacher(env, load_teacher(teacher, loaded))


def agent_settings(agent: str, env: LearningEnvironment, protocol: ProtocolSettings,
                   accuracy: str = "practical", **overrides: Any) -> AgentSettings:
    """The preset ``agent`` with ``overrides``; ``accuracy`` "theory" replaces epsilon_T and m
    by section 3.2's, from the resolved epsilon (``protocol`` resolved), delta, gamma (< 1), k
    and V_max."""
    if accuracy not in ACCURACIES:
        raise ProtocolError(f"unknown accuracy '{accuracy}' (one of {', '.join(ACCURACIES)})")
    settings = AgentSettings.preset(
        agent, **{name: value for name, value in overrides.items() if value is not None})
    if accuracy == "theory":
        if not 0 < env.gamma < 1:
            raise ProtocolError("the theory accuracy needs a discount below 1")
        v_max = max(abs(env.bounds.v_max), abs(env.bounds.v_min))
        theory = AgentSettings.theory(protocol.tolerance, settings.delta,
                                      env.gamma, protocol.k, v_max, env.max_outcomes)
        settings = replace(settings, epsilon_t=theory["epsilon_t"],
                           samples=int(theory["samples"]))
    return settings


def factored(agent: str, granularity: str | None = None) -> bool:
    """Whether the agent's granularity (given, or the preset's own) needs a factored
    environment."""
    return (granularity or AGENTS[agent].get("granularity", "schema")) == "factored"


@dataclass(frozen=True)
class LearningRun:
    """What a run needs before its first episode: ``protocol`` is resolved (epsilon a number,
    from the bounds, V_T(s0) and the value of waiting: :func:`resolve_protocol`);
    ``teacher_value`` is V_T(s0) (None without a teacher)."""

    env: LearningEnvironment
    settings: AgentSettings
    protocol: ProtocolSettings
    teacher: Teacher | None
    teacher_value: float | None = None
    name: str = "kwik-mbp"
    """The agent's preset."""

    def agent(self) -> Agent:
        return Agent(self.env, self.settings)

    def to_json(self, agent: Agent, records: Sequence[EpisodeRecord], *, seed: int,
                episodes: int, teacher_value: float | None,
                warnings: Sequence[str],
                learners_from: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The report of a finished run (``learn --format json``): its settings (with the saved
        learners it started from, if any), V_T(s0), the warnings and every episode's record."""
        env, settings, protocol, bounds = self.env, self.settings, self.protocol, self.env.bounds
        return {
            "domain": env.domain.name, "problem": env.problem.name,
            "settings": {"agent": self.name, "preconditions": settings.preconditions,
                         "outcomes": settings.outcomes, "granularity": settings.granularity,
                         "rewards": settings.rewards,
                         "hidden": list(env.hidden), "protocol": protocol.protocol,
                         "teacher": self.teacher.spec.name if self.teacher else None,
                         "epsilon": protocol.epsilon, "k": protocol.k, "samples": agent.samples,
                         "observe_episodes": protocol.observe_episodes,
                         "goal_epsilon": protocol.goal_epsilon,
                         "trace_threshold": protocol.trace_threshold(teacher_value),
                         "bound": {"v_max": bounds.v_max, "v_min": bounds.v_min,
                                   "trap_entry": bounds.trap_entry,
                                   "trap_reward": bounds.trap_reward, "source": bounds.source},
                         "epsilon_t": settings.epsilon_t, "delta": settings.delta,
                         "explore_dead_ends": settings.explore_dead_ends,
                         "unknown_outcomes": settings.unknown_outcomes,
                         "gamma": env.gamma,
                         "horizon": None if math.isinf(env.horizon) else int(env.horizon),
                         "seed": seed, "episodes": episodes,
                         "learners_from": None if learners_from is None else dict(learners_from)},
            "teacher_value": teacher_value,
            "warnings": list(warnings),
            "replans": agent.counts.replans,
            "ambiguous": {"outcomes": agent.counts.ambiguous_outcomes,
                          "rewards": agent.counts.ambiguous_rewards},
            "episodes": [r.as_json() for r in records],
        }


def learning_run(loaded: Loaded, agent: str = "kwik-mbp",
                 protocol: ProtocolSettings | None = None, *, teacher: str | None = None,
                 gamma: float | None = None, horizon: float | None = None,
                 hidden: tuple[str, ...] = DEFAULT_HIDDEN, accuracy: str = "practical",
                 environment: Mapping[str, Any] | None = None,
                 phase: Callable[[str], None] | None = None,
                 **overrides: Any) -> LearningRun:
    """A run of ``agent`` on a loaded problem: ``environment`` goes to
    :func:`learning_environment`, ``overrides`` (None values ignored) to the agent's settings;
    ``phase`` is told each step of the set-up (the teacher's value takes seconds on larger
    problems)."""
    protocol = protocol or ProtocolSettings()
    env = learning_environment(loaded, gamma, horizon, hidden=hidden,
                               factored=factored(agent, overrides.get("granularity")),
                               **(environment or {}))
    the_teacher = run_teacher(env, loaded, protocol, teacher)
    v_t = None
    if the_teacher is not None:
        if phase is not None:
            phase("planning the teacher's value")
        v_t = the_teacher.value()
    protocol = resolve_protocol(protocol, env, v_t)
    settings = agent_settings(agent, env, protocol, accuracy, **overrides)
    return LearningRun(env, settings, protocol, the_teacher, teacher_value=v_t, name=agent)
