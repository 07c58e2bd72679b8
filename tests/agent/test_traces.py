"""Trace files: what the recorder writes, what the replaying teacher gives, and bad recordings.

Bad recordings live under ``tests/fixtures/bad/traces/``, each stating in its first lines the
error it must produce (``; expect: LINE:COL: message`` and ``; kind: ErrorClass``), for
blocksworld p4 or the problem a ``; problem: NAME`` line names; errors found while replaying (a
step that does not apply) are raised by :func:`give_trace`.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import errors, load
from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    LearningEnvironment,
    Teacher,
    give_trace,
)
from strips_apprentice.agent.traces import ReplayTeacher, TraceRecorder, format_number
from strips_apprentice.language import load_teacher, parse_text
from strips_apprentice.model import Recording, TeacherSpec

BAD = Path(__file__).resolve().parents[1] / "fixtures" / "bad" / "traces"


def environment(problem: str) -> LearningEnvironment:
    loaded = load("blocksworld", problem)
    assert loaded.problem is not None
    return LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=100)


@pytest.fixture(scope="module")
def blocks(blocks_p4: tuple[LearningEnvironment, Teacher]) -> LearningEnvironment:
    return blocks_p4[0]


def learner_state(agent: Agent) -> tuple[object, ...]:
    """Everything the learners hold: precondition hypotheses, outcome counts, the tallies."""
    return (agent.learned_preconditions(), agent.outcome_learner.counts.tolist(),
            agent.outcome_learner.snapshot.tolist(), agent.counts.precondition,
            agent.counts.outcome, agent.counts.steps)


def record(env: LearningEnvironment, path: Path, traces: int, seed: int = 3) -> Agent:
    """The half-unreliable teacher gives ``traces`` traces to a fresh agent, recorded."""
    loaded = load("blocksworld", "p4")
    teacher = Teacher(env, load_teacher(None, loaded))
    agent = Agent(env, AgentSettings())
    rng = np.random.default_rng(seed)
    with TraceRecorder(path, env, teacher.spec.name) as recorder:
        for episode in range(1, traces + 1):
            give_trace(teacher, agent, rng, recorder.demonstration(episode))
    return agent


def replay_teacher(env: LearningEnvironment, path: Path) -> ReplayTeacher:
    return ReplayTeacher(env, TeacherSpec(path.stem, env.domain.name, recording=str(path)))


def test_a_replayed_recording_has_the_same_effect_on_the_learners(
        blocks: LearningEnvironment, tmp_path: Path) -> None:
    path = tmp_path / "half.trace"
    original = record(blocks, path, traces=4)
    teacher = replay_teacher(blocks, path)
    assert teacher.remaining == 4
    replayed = Agent(blocks, AgentSettings())
    rng = np.random.default_rng(12345)  # the replay draws nothing: any seed gives the same
    state = rng.bit_generator.state
    for _ in range(4):
        give_trace(teacher, replayed, rng)
    assert rng.bit_generator.state == state
    assert learner_state(replayed) == learner_state(original)
    assert teacher.remaining == 0


def test_the_recording_holds_one_readable_step_per_line(blocks: LearningEnvironment,
                                                        tmp_path: Path) -> None:
    path = tmp_path / "half.trace"
    agent = record(blocks, path, traces=2)
    lines = path.read_text(encoding="utf-8").splitlines()
    assert lines[1] == "(trace :domain blocksworld :problem blocksworld-4)"
    assert lines[2] == "(demonstration 1 :episode 1 :teacher half-unreliable)"
    steps = [line for line in lines if line.startswith("(step ")]
    assert len(steps) == agent.counts.steps
    # a successful pickup names its changes; a failed attempt only its reward
    assert any(re.fullmatch(r"\(step \(pickup b1 b4\) :reward -1 :add \(clear b4\) "
                            r"\(holding b1\) :delete \(clear b1\) \(emptyhand\) \(on b1 b4\)\)",
                            s) for s in steps)
    assert all(s.endswith(":reward -1)") or ":add" in s for s in steps)
    (recording,) = parse_text(path.read_text(encoding="utf-8"), str(path), start="trace_file")
    assert isinstance(recording, Recording)
    assert [d.number for d in recording.demonstrations] == [1, 2]
    assert sum(len(d.steps) for d in recording.demonstrations) == len(steps)


def test_a_recording_cut_after_any_line_is_still_valid(blocks: LearningEnvironment,
                                                       tmp_path: Path) -> None:
    path = tmp_path / "half.trace"
    record(blocks, path, traces=2)
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    for cut in range(2, len(lines) + 1):
        (recording,) = parse_text("".join(lines[:cut]), "cut.trace", start="trace_file")
        assert isinstance(recording, Recording)
        assert sum(len(d.steps) for d in recording.demonstrations) == sum(
            line.startswith("(step ") for line in lines[:cut])


def test_after_the_recording_the_policy_gives_the_traces(blocks: LearningEnvironment,
                                                         tmp_path: Path) -> None:
    path = tmp_path / "one.trace"
    record(blocks, path, traces=1)
    teacher = replay_teacher(blocks, path)
    assert teacher.value() == pytest.approx(-10.0)  # the built-in optimal teacher's V_T
    agent = Agent(blocks, AgentSettings())
    give_trace(teacher, agent, np.random.default_rng(0))
    before = agent.counts.steps
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    assert give_trace(teacher, agent, rng) > 0  # the optimal policy on the simulator
    assert rng.bit_generator.state != state and agent.counts.steps > before


def test_a_teacher_file_names_its_recording(blocks: LearningEnvironment,
                                            tmp_path: Path) -> None:
    record(blocks, tmp_path / "alice.trace", traces=2)
    (tmp_path / "alice.teacher").write_text(
        "(define (teacher alice) (:domain blocksworld)\n"
        "  (:recording \"alice.trace\")\n  (:policy optimal)\n"
        "  (:noise 0.5 (pickup pickup-unreliable)))\n", encoding="utf-8")
    loaded = load("blocksworld", "p4")
    spec = load_teacher(tmp_path / "alice.teacher", loaded)
    assert spec.recording == str(tmp_path / "alice.trace")
    assert spec.noise == 0.5
    (tmp_path / "bob.teacher").write_text(
        "(define (teacher bob) (:domain blocksworld)\n  (:recording \"nobody.trace\"))\n",
        encoding="utf-8")
    with pytest.raises(errors.InputFileError) as caught:
        load_teacher(tmp_path / "bob.teacher", loaded)
    assert caught.value.location is not None
    assert (caught.value.location.line, caught.value.location.column) == (2, 15)
    assert "names the recording 'nobody.trace', which is no file beside it" in str(caught.value)


@pytest.mark.parametrize("value", [-1.0, 0.1, -0.9, 1e-5, 123456789.25, 2.5e-12, 0.0, 1e22,
                                   -1.2345678901234567e-7, 1 / 3])
def test_rewards_are_written_exactly_in_the_language(value: float) -> None:
    text = format_number(value)
    assert "e" not in text.lower()
    line = ("(trace :domain d)\n(demonstration 1)\n"
            f"(step (a) :reward {text})\n")
    (recording,) = parse_text(line, "r.trace", start="trace_file")
    assert isinstance(recording, Recording)
    assert recording.demonstrations[0].steps[0].reward == value


def _bad_files() -> list[Path]:
    return sorted(BAD.glob("*.trace"))


@pytest.mark.parametrize("path", _bad_files(), ids=lambda p: p.stem)
def test_bad_recordings_fail_with_located_errors(blocks: LearningEnvironment, path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    text = path.read_text(encoding="utf-8")
    expect = re.search(r"^; expect: (\d+):(\d+): (.+)$", text, flags=re.M)
    kind = re.search(r"^; kind: (\w+)$", text, flags=re.M)
    assert expect and kind
    problem = re.search(r"^; problem: (\S+)$", text, flags=re.M)
    env = blocks if problem is None else environment(problem.group(1))
    monkeypatch.chdir(BAD)
    with pytest.raises(getattr(errors, kind.group(1))) as caught:
        teacher = replay_teacher(env, Path(path.name))
        give_trace(teacher, Agent(env, AgentSettings()), np.random.default_rng(0))
    error = caught.value
    assert error.location is not None, str(error)
    assert error.location.path == path.name
    assert (error.location.line, error.location.column) == (int(expect.group(1)),
                                                            int(expect.group(2))), str(error)
    assert expect.group(3) in error.message, str(error)
    assert str(error).startswith(f"{path.name}:{expect.group(1)}:{expect.group(2)}: error: ")


STEP_ERRORS = ("beyond-the-goal", "does-not-apply", "precondition-false", "wrong-reward")


@pytest.mark.parametrize("name", STEP_ERRORS)
def test_a_step_that_cannot_happen_is_found_when_the_file_is_loaded(
        blocks: LearningEnvironment, name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    text = (BAD / f"{name}.trace").read_text(encoding="utf-8")
    problem = re.search(r"^; problem: (\S+)$", text, flags=re.M)
    env = blocks if problem is None else environment(problem.group(1))
    monkeypatch.chdir(BAD)
    with pytest.raises(errors.ModelError, match=r"does not apply|goes on after"):
        replay_teacher(env, Path(f"{name}.trace"))  # no trace asked for yet


def test_a_bad_step_in_a_later_demonstration_is_found_at_once(
        blocks: LearningEnvironment, tmp_path: Path) -> None:
    good = "(step (pickup b1 b4) :reward -1)\n"  # an attempt that changed nothing: possible
    bad = "(step (putdown b1 table) :reward -1 :add (clear b1) :delete (holding b1))\n"
    path = tmp_path / "later.trace"
    path.write_text("(trace :domain blocksworld :problem blocksworld-4)\n"
                    f"(demonstration 1)\n{good}(demonstration 2)\n{good}{good}{bad}",
                    encoding="utf-8")
    with pytest.raises(errors.ModelError) as caught:
        replay_teacher(blocks, path)
    assert caught.value.location is not None and caught.value.location.line == 7


def test_learn_records_its_traces_and_replays_them(capsys: pytest.CaptureFixture[str],
                                                   tmp_path: Path) -> None:
    from strips_apprentice.cli import main

    path = tmp_path / "learn.trace"
    common = ["learn", "blocksworld", "p3", "--episodes", "4", "--format", "json"]
    assert main([*common, "--record-traces", str(path)]) == 0
    captured = capsys.readouterr()
    given = sum(e["trace"] for e in json.loads(captured.out)["episodes"])
    assert given >= 1
    assert f"{given} trace{'' if given == 1 else 's'} (" in captured.err
    recording = parse_text(path.read_text(encoding="utf-8"), str(path), start="trace_file")[0]
    assert isinstance(recording, Recording) and len(recording.demonstrations) == given
    assert main([*common, "--agent", "mbp", "--teacher", str(path)]) == 0
    assert "recorded demonstrations replayed" in capsys.readouterr().err
    assert main([*common, "--record-traces", str(tmp_path / "no" / "such.trace")]) == 1
    captured = capsys.readouterr()
    assert "such.trace: cannot write: No such file or directory" in captured.err
    assert captured.out == ""  # refused before the run starts
    bad = BAD / "unknown-action.trace"
    assert main(["learn", "blocksworld", "p4", "--teacher", str(bad)]) == 1
    err = capsys.readouterr().err
    assert "unknown-action.trace:5:8: error: (pickup b1 b9) is no ground action" in err
