"""Recorded demonstrations: writing every trace to a trace file, and replaying one as a teacher.

A trace file is flat, one form per line (grammar ``trace_file``; the example wraps a step that
the writer keeps on one line)::

    (trace :domain blocksworld :problem blocksworld-4)
    (demonstration 1 :episode 1 :teacher person)
    (step (pickup b1 b4) :reward -1 :add (clear b4) (holding b1)
          :delete (clear b1) (emptyhand) (on b1 b4))
    (step (pickup b3 b2) :reward -1)

A step is the ground action taken, the fluent atoms it made true (``:add``) and false
(``:delete``), and the reward paid; a step without changes is an attempt that changed nothing.

**Recording** appends each line and flushes it at once (and syncs it to disk at the end of each
demonstration). The file is made with the first demonstration: a run that gives none (a ``teach``
session quit at once) leaves no file, and a folder that cannot take it is an error at the start.
Every line is a whole form, so the file is valid after any line: end of input, Ctrl-C, a closed
terminal or a killed process keep every step completed so far. An atomic write at the end would lose
a whole teaching session to a kill, and rewriting the file atomically after every step would cost
time quadratic in the length of long ``learn`` runs.

**Replaying** gives the recorded transitions themselves, not the recorded actions to a fresh
simulation: each step must be possible (positive probability under the true model, with the
recorded reward) in the state the run has reached, else it is an error naming the step's line.
Every trace starts from s0 and a replay follows the recorded transitions, so the states a replay
reaches are known when the file is loaded: every step of every demonstration is checked then,
not in the middle of a run. So a replayed demonstration has exactly the effect on the learners
that the original had, whatever the seed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from decimal import Decimal
from pathlib import Path
from typing import IO

import numpy as np

from strips_apprentice.agent.environment import LearningEnvironment
from strips_apprentice.agent.protocols import StepObserver
from strips_apprentice.agent.teachers import Chooser, Stepper, Teacher
from strips_apprentice.errors import InputFileError, ModelError
from strips_apprentice.files import display_path
from strips_apprentice.grounding.conditions import mask
from strips_apprentice.grounding.reachability import StateIndex, state_keys
from strips_apprentice.language.loader import load_recording
from strips_apprentice.language.suggest import suggest
from strips_apprentice.model import Atom, RecordedStep, Span, TeacherSpec


def format_number(value: float) -> str:
    """A reward as the language writes numbers: the float's shortest repr, positional (the
    grammar has no exponents), so that reading it back gives the same float."""
    text = format(Decimal(repr(float(value))), "f")
    return text.rstrip("0").rstrip(".") if "." in text else text


def state_changes(env: LearningEnvironment, state: int, next_state: int
                  ) -> tuple[list[Atom], list[Atom]]:
    """The fluent atoms a step made true and made false, in the task's atom order."""
    before = env.states[state]
    after = env.states[next_state]
    return env.task.true_atoms(after & ~before), env.task.true_atoms(before & ~after)


# ---------------------------------------------------------------------- recording
class TraceRecorder:
    """Writes every trace given in a run to a trace file, one flushed line per step."""

    def __init__(self, path: Path, env: LearningEnvironment, teacher: str = "teacher") -> None:
        self.path, self.env, self.teacher = path, env, teacher
        self.demonstrations = 0
        self.steps = 0
        self._file: IO[str] | None = None
        self._closed = False
        shown = display_path(path)
        folder = path.parent if str(path.parent) else Path(".")
        if path.is_dir():
            raise InputFileError(f"{shown}: is a folder, not a file")
        if not folder.is_dir():
            raise InputFileError(f"{shown}: cannot write: No such file or directory")
        if not os.access(folder, os.W_OK | os.X_OK) or (path.exists()
                                                        and not os.access(path, os.W_OK)):
            raise InputFileError(f"{shown}: cannot write: Permission denied")

    def _open(self) -> None:
        """The file and its header, at the first demonstration."""
        if self._file is not None or self._closed:
            return
        try:
            self._file = self.path.open("w", encoding="utf-8")
        except OSError as error:
            raise self._cannot(error) from None
        env = self.env
        self._write(f"; demonstrations recorded by strips_apprentice; replay them with "
                    f"--teacher {self.path.name}\n(trace :domain {env.domain.name} :problem "
                    f"{env.problem.name})\n")

    def _write(self, text: str) -> None:
        if self._file is None:
            return
        try:
            self._file.write(text)
            self._file.flush()
        except OSError as error:
            raise self._cannot(error) from None

    def _sync(self) -> None:
        if self._file is not None:
            try:
                os.fsync(self._file.fileno())
            except OSError as error:
                raise self._cannot(error) from None

    def _cannot(self, error: OSError) -> InputFileError:
        return InputFileError(f"{display_path(self.path)}: cannot write: {error.strerror}")

    def demonstration(self, episode: int | None = None, teacher: str | None = None
                      ) -> StepObserver:
        """Start the next demonstration; returns the observer that records its steps."""
        self._open()
        if self.demonstrations:
            self._sync()
        self.demonstrations += 1
        parts = [f"(demonstration {self.demonstrations}"]
        if episode is not None:
            parts.append(f":episode {episode}")
        parts.append(f":teacher {teacher or self.teacher})")
        self._write(" ".join(parts) + "\n")
        return self.step

    def step(self, state: int, action: int, reward: float, next_state: int) -> None:
        added, deleted = state_changes(self.env, state, next_state)
        line = (f"(step {self.env.task.actions[action].name} :reward "
                f"{format_number(reward)}")
        if added:
            line += " :add " + " ".join(map(str, added))
        if deleted:
            line += " :delete " + " ".join(map(str, deleted))
        self._write(line + ")\n")
        self.steps += 1

    def close(self) -> None:
        self._closed = True
        if self._file is not None:
            self._sync()
            self._file.close()
            self._file = None

    def __enter__(self) -> TraceRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------- replaying
@dataclass(frozen=True, eq=False, slots=True)
class _Step:
    """A recorded step resolved against the ground task: action index, masks, reward."""

    action: int
    add: np.ndarray
    delete: np.ndarray
    reward: float
    span: Span | None
    text: str


class ReplayTeacher(Teacher):
    """A teacher whose traces are first the demonstrations of a recording, in order, one per
    trace asked for; then its policy's. V_T(s0) is the policy's (``spec``: for a bare
    ``--teacher FILE.trace``, the built-in optimal teacher)."""

    def __init__(self, env: LearningEnvironment, spec: TeacherSpec) -> None:
        super().__init__(env, spec)
        if spec.recording is None:
            raise ModelError(f"teacher '{spec.name}' names no recording")
        recording, self.source = load_recording(spec.recording, env.domain, env.problem)
        self.recording = recording
        names = {a.name: i for i, a in enumerate(env.task.actions)}
        self.demonstrations = [[self._resolve(step, names) for step in d.steps]
                               for d in recording.demonstrations]
        self.replayed = 0
        self._index = StateIndex.of_rows(env.states)
        for steps in self.demonstrations:  # every step possible where the replay will be
            self._check(steps)

    def _check(self, steps: list[_Step]) -> None:
        """Replay ``steps`` from s0, as a trace is given: an impossible step, or one after the
        goal, is an error at its line."""
        state = self.env.initial_state
        for i, recorded in enumerate(steps):
            if self.env.is_terminal(state):
                raise self._error("the demonstration goes on after reaching the goal"
                                  if i else "s0 is terminal: the demonstration cannot start",
                                  recorded.span)
            _, state = self._replay(state, recorded)

    @property
    def remaining(self) -> int:
        """Recorded demonstrations not replayed yet."""
        return len(self.demonstrations) - self.replayed

    def _error(self, message: str, span: Span | None) -> ModelError:
        return ModelError(message, self.source.location(span))

    def _atoms(self, atoms: tuple[Atom, ...]) -> np.ndarray:
        task = self.env.task
        bits = set()
        for atom in atoms:
            if atom not in task.bit_of:
                raise self._error(f"{atom} is no fluent atom of problem '{task.problem.name}'"
                                  f"{suggest(str(atom), [str(a) for a in task.atoms])}",
                                  atom.span)
            bits.add(task.bit_of[atom])
        return mask(bits, task.n_words)

    def _resolve(self, step: RecordedStep, names: dict[str, int]) -> _Step:
        name = f"({' '.join((step.action.predicate, *step.action.args))})"
        if name not in names:
            raise self._error(f"{name} is no ground action of problem "
                              f"'{self.env.problem.name}'{suggest(name, names)}",
                              step.action.span)
        return _Step(names[name], self._atoms(step.add), self._atoms(step.delete),
                     step.reward, step.span, name)

    def demonstrator(self, rng: np.random.Generator) -> tuple[Chooser, Stepper | None]:
        if not self.remaining:
            return super().demonstrator(rng)
        steps = self.demonstrations[self.replayed]
        self.replayed += 1
        at = [-1]  # the step being replayed

        def choose(state: int, steps_to_go: int) -> int | None:
            # a horizon shorter than the recorded run's cuts the demonstration there
            at[0] += 1
            return steps[at[0]].action if at[0] < len(steps) else None

        def step(state: int, action: int) -> tuple[float, int]:
            reward, nxt = self._replay(state, steps[at[0]])
            if self.env.is_terminal(nxt) and at[0] + 1 < len(steps):
                raise self._error("the demonstration goes on after reaching the goal",
                                  steps[at[0] + 1].span)
            return reward, nxt

        return choose, step

    def _replay(self, state: int, recorded: _Step) -> tuple[float, int]:
        """(reward, next state) of a recorded step, checked to be possible in ``state``."""
        env = self.env
        row = env.states[state]
        where = f"{recorded.text} does not apply in the state the run reached"
        if np.any((row & recorded.delete) != recorded.delete):
            missing = env.task.true_atoms(recorded.delete & ~row)
            raise self._error(f"{where}: it deletes {missing[0]}, which is false there",
                              recorded.span)
        if np.any(row & recorded.add):
            present = env.task.true_atoms(recorded.add & row)
            raise self._error(f"{where}: it adds {present[0]}, which is already true there",
                              recorded.span)
        nxt = int(self._index.lookup(state_keys(((row & ~recorded.delete) | recorded.add
                                                 )[None, :]))[0])
        lay, mdp = env.layout, env.true_mdp
        r = int(lay.row_of(np.array([state]), np.array([recorded.action]))[0])
        entries = np.arange(mdp.row_ptr[r], mdp.row_ptr[r + 1])
        possible = (mdp.next_state[entries] == nxt) & (mdp.probability[entries] > 0) & (
            np.abs(mdp.reward[entries] - recorded.reward) <= 1e-9 * max(1.0, abs(
                recorded.reward)))
        if nxt < 0 or not possible.any():
            applies = env.applies(state, recorded.action)
            why = ("its precondition is false there, so nothing can change" if not applies
                   and nxt != state else "no outcome of it makes that change with reward "
                   f"{format_number(recorded.reward)} there")
            raise self._error(f"{where}: {why}", recorded.span)
        return recorded.reward, nxt


def make_teacher(env: LearningEnvironment, spec: TeacherSpec) -> Teacher:
    """The teacher a spec describes: replaying first when it names a recording."""
    return ReplayTeacher(env, spec) if spec.recording is not None else Teacher(env, spec)

