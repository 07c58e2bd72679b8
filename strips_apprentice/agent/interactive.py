"""A person as the teacher: the session logic of ``teach``, apart from any terminal.

Before each episode the student reports, in plain words, its :class:`Outlook` (U_A(s0), and the
chance of reaching the goal within the horizon under its own mixed model) and what it does not
know yet (:func:`uncertainty`). The person answers whether to demonstrate; a demonstration is a
trace from s0 whose actions the person picks from a numbered list of the actions that apply in
the current state (or types by name), seeing each outcome; they may end it at any step. Then the
student runs its own episode, as in Algorithm 1 (lines 11-16).

Everything goes through a :class:`Console` (``show`` a text, ``ask`` for a line, ``EOFError`` at
the end of input), so the same session runs in a terminal, under scripted input in tests, or
in another front end. End of input, Ctrl-C and ``q`` end the session cleanly; every
demonstration step is in the :class:`~strips_apprentice.agent.traces.TraceRecorder` as soon as
it is taken.

Randomness: the student's episodes draw from ``default_rng(seed)``, as ``learn --seed`` does, and
the outcomes of the person's actions from a second generator of the same seed, so that replaying
the recording in ``learn --teacher FILE.trace --seed S`` repeats the session exactly while the
protocol asks for traces where the person gave them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np

from strips_apprentice.agent.agents import Agent
from strips_apprentice.agent.protocols import MAX_EPISODE_STEPS, give_trace, run_episode
from strips_apprentice.agent.teachers import Chooser
from strips_apprentice.agent.traces import TraceRecorder, format_number, state_changes
from strips_apprentice.language.suggest import suggest
from strips_apprentice.language.writer import write_condition
from strips_apprentice.learning import KWIKConjunction, MBPConjunction
from strips_apprentice.planning import evaluate_policy

PERSON = "person"


# ---------------------------------------------------------------------- what the student knows
@dataclass(frozen=True)
class Outlook:
    """What the student expects from s0 under its own (mixed) model and its current policy.

    ``goal_probability`` is the exact probability of entering a goal state within the horizon;
    ``unknown_probability`` that of entering the trap S_max first, i.e. of reaching a "don't
    know" (where the model says nothing, so it is neither success nor failure: reported apart,
    not counted as reaching the goal). The two add up to at most 1.
    """

    expected_return: float
    goal_probability: float
    unknown_probability: float
    horizon: int


def outlook(agent: Agent) -> Outlook:
    """Policy evaluation of the agent's policy on its mixed model with goal- and trap-entry
    indicator rewards (undiscounted: they are probabilities). A step of a row planned as its
    best outcome (an unknown outcome distribution) is a "don't know" reached, as a step into the
    trap is: it is sent to the trap here."""
    expected = agent.expected_utility()
    model, solution, env = agent.model, agent.solution, agent.env
    assert model is not None and solution is not None
    horizon = MAX_EPISODE_STEPS if math.isinf(env.horizon) else int(env.horizon)
    trap = env.layout.trap
    entry_state = np.repeat(model.row_state, np.diff(model.row_ptr))
    unknown = np.repeat(agent.optimistic_rows, np.diff(model.row_ptr))
    model = replace(model, next_state=np.where(unknown, trap, model.next_state))
    goal = np.append(env.goal, False)[model.next_state]
    into_trap = (model.next_state == trap) & (entry_state != trap)
    policy = solution.stages if solution.stages is not None else solution.policy
    s0 = env.initial_state

    def chance(indicator: np.ndarray) -> float:
        mdp = replace(model, reward=indicator.astype(np.float64))
        return float(evaluate_policy(mdp, policy, 1.0, horizon)[s0])

    return Outlook(expected, chance(goal), chance(into_trap), horizon)


@dataclass(frozen=True)
class SchemaStatus:
    """What the student knows of one action schema, in plain words."""

    schema: str
    precondition: str
    probabilities: str
    uncertain: bool


def uncertainty(agent: Agent) -> list[SchemaStatus]:
    """Per action schema: its precondition and outcome probabilities as the student knows them,
    ``uncertain`` when either still is (a KWIK "don't know" in some reachable case, an MBP
    precondition never seen to hold, fewer than m samples of the probabilities)."""
    out = []
    for i, name in enumerate(agent.schemas):
        actions = agent.features[name].actions
        if not len(actions):
            continue
        pre, pre_uncertain = _precondition_status(agent, name)
        prob, prob_uncertain = _probability_status(agent, i, int(actions[0]))
        out.append(SchemaStatus(name, pre, prob, pre_uncertain or prob_uncertain))
    return out


def _precondition_status(agent: Agent, name: str) -> tuple[str, bool]:
    learner = agent.precondition_learners.get(name)
    if learner is None:
        return "told", False
    if isinstance(learner, MBPConjunction):
        n = len(learner.hypothesis) // 2
        if np.any(learner.hypothesis[:n] & learner.hypothesis[n:]):
            return "never seen to work (assumed never applicable)", True
        literals = learner.conjunction()
        return (f"believed to be (and {' '.join(literals)})" if literals
                else "believed to apply always"), False
    rows = agent.schema_rows[name]
    unknown = int(np.sum(~agent.pre_known[rows]))
    left = f", {learner.surviving:,} hypotheses left" if isinstance(learner,
                                                                    KWIKConjunction) else ""
    if unknown:
        return f"don't know in {unknown:,} of {len(rows):,} cases{left}", True
    shown = learner.conjunction()
    return ("known" + (f": (and {' '.join(shown)})" if shown else "")), False


def _probability_status(agent: Agent, index: int, action: int) -> tuple[str, bool]:
    env = agent.env
    if not agent.learn_probabilities:
        return "told", False
    parts = env.parts
    schema_parts = np.flatnonzero(parts.part_schema == index)
    if parts.deterministic[schema_parts].all():
        return "one outcome (nothing to learn)", False
    m = agent.samples
    learner = agent.outcome_learner
    assert learner is not None
    if agent.settings.granularity != "tabular":
        learned = [p for p in schema_parts if learner.learned(int(p)) is not None]
        if agent.settings.granularity == "factored":
            return (f"learned in {len(learned):,} of its {len(schema_parts):,} conditional "
                    "probability rows", len(learned) < len(schema_parts))
        seen = int(learner.counts[schema_parts[0]].sum())
        if learned:
            return f"learned from {seen:,} samples", False
        what = "don't know yet" if learner.kind == "kwik" else "assumed to fail"
        return f"{what} ({seen:,} of {m:,} samples)", True
    # per (state, action): count the cases the student thinks may apply
    rows = agent.schema_rows[agent.schemas[index]]
    may_apply = ~(agent.pre_known[rows] & ~agent.pre_holds[rows])
    keys = np.unique(agent.row_keys[rows[may_apply], 0])
    if not len(keys):
        return "no case known to apply yet", True
    known = int(np.sum(learner.totals(keys) >= m))
    return (f"learned in {known:,} of the {len(keys):,} (state, action) cases that may apply",
            known < len(keys))


def describe_outlook(view: Outlook, agent: Agent) -> list[str]:
    """The student's report before an episode, in plain words."""
    gamma = agent.env.gamma
    discount = "" if gamma == 1 else f", discount {gamma:g}"
    horizon = (f"horizon {view.horizon}" if not math.isinf(agent.env.horizon) else
               f"infinite horizon, episodes cut at {view.horizon} steps")
    lines = [
        f"The student expects a return of {view.expected_return:.4g} from the initial state "
        f"({horizon}{discount}).",
        f"Under its own model it reaches the goal within {view.horizon} steps with probability "
        f"{view.goal_probability:.3f}; with probability {view.unknown_probability:.3f} it "
        "runs first into something it does not know (counted apart, not as the goal).",
    ]
    statuses = uncertainty(agent)
    uncertain = [s for s in statuses if s.uncertain]
    if not uncertain:
        lines.append("It believes it knows every operator it may use.")
        return lines
    lines.append("What it does not know yet:")
    width = max(len(s.schema) for s in uncertain)
    for s in uncertain:
        lines.append(f"  {s.schema:<{width}}  precondition: {s.precondition}; "
                     f"probabilities: {s.probabilities}")
    return lines


# ---------------------------------------------------------------------- the session
class Console(Protocol):
    def show(self, text: str) -> None: ...

    def ask(self, prompt: str) -> str:
        """One line of input (without its newline); ``EOFError`` at the end of input."""
        ...


@dataclass
class EpisodeSummary:
    episode: int
    expected_utility: float
    goal_probability: float
    unknown_probability: float
    demonstrated: bool
    return_: float
    steps: int
    reached_goal: bool
    dont_knows: int
    mistakes: int
    pessimistic: int


@dataclass
class SessionSummary:
    episodes: list[EpisodeSummary] = field(default_factory=list)
    ended_by: str = "episodes"  # episodes, quit, end of input, interrupt

    @property
    def demonstrations(self) -> int:
        return sum(e.demonstrated for e in self.episodes)

    def __repr__(self) -> str:  # one line, not every episode
        n = len(self.episodes)
        return (f"SessionSummary({n} episode{'s' * (n != 1)}, {self.demonstrations} "
                f"demonstrated, ended by {self.ended_by})")


YES, NO, QUIT = "yes", "no", "quit"
_ANSWERS = {"y": YES, "yes": YES, "n": NO, "no": NO, "q": QUIT, "quit": QUIT}
_END = ("e", "end", ".")
_LIST = ("?", "l", "list", "help")


class TeachingSession:
    """The ``teach`` loop: report, ask, demonstrate (recorded), let the student run alone."""

    def __init__(self, agent: Agent, console: Console, recorder: TraceRecorder | None,
                 seed: int = 0, episodes: int | None = None) -> None:
        self.agent, self.console, self.recorder = agent, console, recorder
        self.env = agent.env
        self.episodes = episodes
        self.world_rng = np.random.default_rng(seed)
        self.teacher_rng = np.random.default_rng([seed, 1])
        self.summary = SessionSummary()
        self._episode = 0
        self._demo_steps = 0
        self._demo_return = 0.0
        self._names = {a.name: i for i, a in enumerate(self.env.task.actions)}

    # ------------------------------------------------------------------ the loop
    def run(self) -> SessionSummary:
        """Run until the episodes are done, the person quits (at either prompt), the input
        ends or Ctrl-C."""
        self.console.show(f"initial state: {self.env.describe(self.env.initial_state)}")
        try:
            episode = 1
            while self.episodes is None or episode <= self.episodes:
                if not self._episode_round(episode):
                    self.summary.ended_by = "quit"
                    break
                episode += 1
        except _Quit:
            self.summary.ended_by = "quit"
        except EOFError:
            self.summary.ended_by = "end of input"
        except KeyboardInterrupt:
            self.summary.ended_by = "interrupt"
        return self.summary

    def _episode_round(self, episode: int) -> bool:
        self._episode = episode
        view = outlook(self.agent)
        show = self.console.show
        show(f"\n=== episode {episode} ===")
        for line in describe_outlook(view, self.agent):
            show(line)
        answer = self._ask_choice("Demonstrate before the student's episode? "
                                  "[y]es / [n]o / [q]uit: ")
        if answer == QUIT:
            return False
        if answer == YES:
            self._demonstrate()
        ret, steps, goal = self._student_episode()
        total = self.agent.counts.total
        self.summary.episodes.append(EpisodeSummary(
            episode, view.expected_return, view.goal_probability, view.unknown_probability,
            answer == YES, ret, steps, goal, total.dont_knows, total.mistakes,
            total.pessimistic))
        return True

    def _ask_choice(self, prompt: str) -> str:
        while True:
            text = self.console.ask(prompt).strip().lower()
            if text in _ANSWERS:
                return _ANSWERS[text]
            self.console.show("Please answer y, n or q.")

    # ------------------------------------------------------------------ the person's trace
    def _demonstrate(self) -> int:
        env = self.env
        self._demo_steps, self._demo_return = 0, 0.0
        self.console.show(f"Demonstration from the initial state (at most "
                          f"{_horizon(env.horizon)} steps), towards the goal "
                          f"{write_condition(env.problem.goal)}. Pick an action by its number "
                          "or name; 'e' ends the demonstration, 'q' the session, '?' lists the "
                          "actions again.")
        record = (self.recorder.demonstration(self._episode, PERSON)
                  if self.recorder is not None else None)

        def observe(state: int, action: int, reward: float, next_state: int) -> None:
            if record is not None:
                record(state, action, reward, next_state)
            self._demo_steps += 1
            self._demo_return += reward * env.gamma ** (self._demo_steps - 1)
            self._show_outcome(state, action, reward, next_state)

        steps = give_trace(_Person(self), self.agent, self.teacher_rng, observe)
        self.console.show(f"Demonstration over: {steps} steps, return "
                          f"{self._demo_return:.4g}.")
        return steps

    def _show_outcome(self, state: int, action: int, reward: float, next_state: int) -> None:
        added, deleted = state_changes(self.env, state, next_state)
        change = "; ".join([*([f"now true: {' '.join(map(str, added))}"] if added else []),
                            *([f"now false: {' '.join(map(str, deleted))}"] if deleted else [])])
        self.console.show(f"  -> {change or 'nothing changed'}; reward {format_number(reward)}")
        if self.env.is_terminal(next_state):
            self.console.show("  The goal is reached.")

    def choose(self, state: int, steps_to_go: int) -> int | None:
        """The person's action in ``state`` (None: they end the demonstration)."""
        env = self.env
        applicable = [int(a) for a in env.applicable_actions(state)]
        show = self.console.show
        show(f"\nstep {self._demo_steps + 1}, {steps_to_go} to go; state: "
             f"{env.describe(state)}")
        if not applicable:
            show("No action applies here: the demonstration ends.")
            return None
        student = self.agent.act(state, steps_to_go)
        self._list(applicable)
        show(f"(the student would take {env.task.actions[student].name})")
        by_name = {env.task.actions[a].name: a for a in applicable}
        while True:
            text = self.console.ask("action> ").strip()
            word = text.lower()
            if word in _END:
                return None
            if _ANSWERS.get(word) == QUIT:
                raise _Quit  # the steps taken so far are recorded already
            if not word:
                continue
            if word in _LIST:
                self._list(applicable)
                continue
            if word.isdigit():
                number = int(word)
                if 1 <= number <= len(applicable):
                    return applicable[number - 1]
                show(f"There is no action {number}: pick 1 to {len(applicable)}.")
                continue
            name = "(" + " ".join(word.strip("()").split()) + ")"
            if name in by_name:
                return by_name[name]
            if name in self._names:
                show(f"{name} does not apply here; pick one of the listed actions.")
            else:
                hint = suggest(name, by_name)
                show(f"No action {name}{hint or '.'} Type a number from the list.")

    def _list(self, applicable: list[int]) -> None:
        names = [self.env.task.actions[a].name for a in applicable]
        for number, name in enumerate(names, 1):
            self.console.show(f"  {number:>3}  {name}")

    # ------------------------------------------------------------------ the student alone
    def _student_episode(self) -> tuple[float, int, bool]:
        env = self.env
        taken: list[str] = []
        last = [env.initial_state]

        def observe(state: int, action: int, reward: float, next_state: int) -> None:
            taken.append(env.task.actions[action].name)
            last[0] = next_state

        ret, steps = run_episode(self.agent, self.world_rng, observe)
        goal = bool(env.goal[last[0]])
        shown = " ".join(taken[:8]) + (" ..." if len(taken) > 8 else "")
        total = self.agent.counts.total
        self.console.show(
            f"The student's episode: return {ret:.4g} in {steps} steps, goal "
            f"{'reached' if goal else 'not reached'} ({shown or 'no action'}). "
            f"So far K {total.dont_knows}, M {total.mistakes}, P {total.pessimistic}.")
        return ret, steps, goal


class _Quit(Exception):
    """'q' at the action prompt: the session ends there."""


def _horizon(horizon: float) -> int:
    return MAX_EPISODE_STEPS if math.isinf(horizon) else int(horizon)


class _Person:
    """The person as a trace giver for :func:`give_trace`."""

    def __init__(self, session: TeachingSession) -> None:
        self.session = session

    def demonstrator(self, rng: np.random.Generator) -> tuple[Chooser, None]:
        return self.session.choose, None
