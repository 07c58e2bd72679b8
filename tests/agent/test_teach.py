"""A person as the teacher: the student's report, scripted ``teach`` sessions (bad input, end of
input, Ctrl-C), and the recording replayed as a teacher."""

from __future__ import annotations

import io
import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import load
from strips_apprentice.agent import Agent, AgentSettings, LearningEnvironment, run_episode
from strips_apprentice.agent.interactive import TeachingSession, outlook, uncertainty
from strips_apprentice.agent.traces import TraceRecorder
from strips_apprentice.cli import main
from strips_apprentice.language import parse_text
from strips_apprentice.model import Recording

# the optimal plan of blocksworld p4; each action typed six times: once it has worked it no
# longer applies and the repeats are refused (asked again), so the script needs no knowledge of
# which attempts fail
PLAN = ["pickup b1 b4", "putdown b1 table", "pickup b3 b2", "putdown b3 b4", "pickup b2 table",
        "putdown b2 b3", "pickup b1 table", "putdown b1 b2"]
DEMONSTRATION = [name for name in PLAN for _ in range(6)]


class Script(io.StringIO):
    """Standard input from a list of lines; Ctrl-C (KeyboardInterrupt) when they run out, if
    asked, else end of input."""

    def __init__(self, lines: list[str], interrupt: bool = False) -> None:
        super().__init__("".join(f"{line}\n" for line in lines))
        self.interrupt = interrupt

    def readline(self, size: int | None = -1) -> str:  # type: ignore[override]
        line = super().readline()
        if not line and self.interrupt:
            raise KeyboardInterrupt
        return line


def teach(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
          arguments: list[str], lines: list[str], interrupt: bool = False) -> tuple[int, str]:
    monkeypatch.setattr("sys.stdin", Script(lines, interrupt))
    status = main(["teach", *arguments])
    return status, capsys.readouterr().out


def student_episodes(out: str) -> list[tuple[float, int, bool, int, int, int]]:
    """(return, steps, goal, K, M, P) of each of the student's episodes in a session's output."""
    found = re.findall(r"The student's episode: return (\S+) in (\d+) steps, goal (reached|not "
                       r"reached) .*?So far K (\d+), M (\d+), P (\d+)\.", out, flags=re.S)
    return [(float(r), int(s), g == "reached", int(k), int(m), int(p))
            for r, s, g, k, m, p in found]


def demonstrations(path: Path) -> Recording:
    (recording,) = parse_text(path.read_text(encoding="utf-8"), str(path), start="trace_file")
    assert isinstance(recording, Recording)
    return recording


def test_one_demonstration_then_the_student_succeeds_alone_and_the_replay_repeats_it(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        tmp_path: Path) -> None:
    trace = tmp_path / "person.trace"
    status, out = teach(monkeypatch, capsys,
                        ["blocksworld", "p4", "--record", str(trace), "--seed", "0"],
                        ["y", *DEMONSTRATION, "n", "n", "q"])
    assert status == 0
    assert "Session over (quit) after 3 episodes: 1 demonstration" in out
    assert out.count("Demonstration over:") == 1 and "The goal is reached." in out
    episodes = student_episodes(out)
    assert len(episodes) == 3
    assert episodes[1][2] and episodes[2][2]  # alone, the student reaches the goal
    recording = demonstrations(trace)
    (demo,) = recording.demonstrations
    assert (demo.episode, demo.teacher) == (1, "person")
    assert [f"{s.action.predicate} {' '.join(s.action.args)}" for s in demo.steps
            if s.add] == PLAN
    # replayed as a teacher by the command the session prints: the same trace at episode 1,
    # then the same episodes
    (command,) = re.findall(r"^Replay them: (.*)$", out, flags=re.M)
    words = shlex.split(command)
    assert words[:4] == ["python", "-m", "strips_apprentice", "learn"]
    assert main([*words[3:], "--episodes", "3", "--format", "json"]) == 0
    replay = json.loads(capsys.readouterr().out)["episodes"]
    assert [e["trace"] for e in replay[:2]] == [True, False]
    for alone, record in zip(episodes[:2], replay[:2], strict=True):
        assert alone == (record["return"], record["steps"], alone[2], record["dont_knows"],
                         record["mistakes"], record["pessimistic"])


def test_bad_input_is_asked_again_and_end_of_input_keeps_the_steps(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        tmp_path: Path) -> None:
    trace = tmp_path / "bad.trace"
    status, out = teach(monkeypatch, capsys, ["blocksworld", "p3", "--record", str(trace)],
                        ["maybe", "", "y", "99", "0", "foo", "pickup b9 table",
                         "(putdown b1 table)", "?", "", "(PICKUP  b2  Table)"])
    assert status == 0
    assert "Please answer y, n or q." in out
    assert "There is no action 99: pick 1 to" in out and "There is no action 0" in out
    assert "No action (foo). Type a number from the list." in out
    assert "No action (pickup b9 table); did you mean '(pickup b" in out
    assert "(putdown b1 table) does not apply here; pick one of the listed actions." in out
    assert "Session over (end of input) after 0 episodes: 1 demonstration (1 step)" in out
    (demo,) = demonstrations(trace).demonstrations
    assert [str(s.action) for s in demo.steps] == ["(pickup b2 table)"]


def test_ctrl_c_ends_the_session_and_keeps_the_recording(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        tmp_path: Path) -> None:
    trace = tmp_path / "cut.trace"
    status, out = teach(monkeypatch, capsys, ["blocksworld", "p3", "--record", str(trace)],
                        ["y", "1", "1", "1"], interrupt=True)
    assert status == 130
    assert "Session over (interrupt)" in out and "Traceback" not in out
    (demo,) = demonstrations(trace).demonstrations
    assert len(demo.steps) == 3


def test_the_default_recording_never_overwrites(monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str],
                                                tmp_path: Path) -> None:
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        assert teach(monkeypatch, capsys, ["blocksworld", "p3"], ["y", "1", "e", "q"])[0] == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blocksworld-3-2.trace",
                                                          "blocksworld-3.trace"]
    for name in ("blocksworld-3.trace", "blocksworld-3-2.trace"):
        assert len(demonstrations(tmp_path / name).demonstrations) == 1


def test_quitting_at_once_leaves_no_file(monkeypatch: pytest.MonkeyPatch,
                                         capsys: pytest.CaptureFixture[str],
                                         tmp_path: Path) -> None:
    monkeypatch.chdir(tmp_path)
    status, out = teach(monkeypatch, capsys, ["blocksworld", "p3"], ["q"])
    assert status == 0 and list(tmp_path.iterdir()) == []
    assert "Session over (quit) after 0 episodes: nothing recorded (no file written)." in out
    status, out = teach(monkeypatch, capsys, ["blocksworld", "p3", "--record",
                                              str(tmp_path / "none" / "x.trace")], ["q"])
    assert status == 1  # a folder that cannot take the recording: said before any question


def test_the_initial_state_comes_before_the_first_question_and_q_quits_a_demonstration(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        tmp_path: Path) -> None:
    trace = tmp_path / "q.trace"
    status, out = teach(monkeypatch, capsys, ["blocksworld", "p3", "--record", str(trace)],
                        ["y", "(pickup b2 table)", "q", "n"])
    assert status == 0
    initial = out.index("initial state: (clear b1) (clear b2) (clear b3) (clear table) "
                        "(emptyhand) (on b1 table) (on b2 table) (on b3 table)")
    assert initial < out.index("Demonstrate before the student's episode?")
    assert "Session over (quit) after 0 episodes: 1 demonstration (1 step)" in out
    assert "The student's episode" not in out  # 'q' ended the session, not only the trace
    (demo,) = demonstrations(trace).demonstrations
    assert [str(s.action) for s in demo.steps] == ["(pickup b2 table)"]


# ---------------------------------------------------------------------- the student's report
def forward_chances(agent: Agent) -> tuple[float, float]:
    """P(enter a goal) and P(enter the trap) within the horizon, by pushing the state
    distribution forward under the agent's policy (independent of policy evaluation); a row
    planned as its best outcome is a step into the unknown, as the trap is."""
    model, solution, env = agent.model, agent.solution, agent.env
    assert model is not None and solution is not None
    horizon, trap = int(env.horizon), env.layout.trap
    dist = np.zeros(model.n_states)
    dist[env.initial_state] = 1.0
    goal = trap_mass = 0.0
    for t in range(horizon):
        policy = solution.policy_at(horizon - t)
        new = np.zeros_like(dist)
        for s in np.flatnonzero(dist):
            if s != trap and env.goal[s]:
                new[s] += dist[s]
                continue
            row = int(policy[s])
            for e in model.entries_of(row):
                nxt, p = int(model.next_state[e]), dist[s] * model.probability[e]
                nxt = trap if agent.optimistic_rows[row] else nxt
                new[nxt] += p
                if nxt == trap and s != trap:
                    trap_mass += p
                elif nxt != trap and env.goal[nxt]:
                    goal += p
        dist = new
    return goal, trap_mass


def test_the_chances_are_exact_policy_evaluations() -> None:
    loaded = load("gridworld", "p3")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, 1.0, 12, hidden=("probabilities",))
    agent = Agent(env, AgentSettings.preset("kwik-mbp", granularity="tabular", samples=2))
    rng = np.random.default_rng(5)
    first = {u.schema: u for u in uncertainty(agent)}["move-north"]
    assert first.precondition == "told" and first.uncertain
    assert re.fullmatch(r"learned in 0 of the \d+ \(state, action\) cases that may apply",
                        first.probabilities)
    seen = []
    for _ in range(33):  # the best-outcome reading (the default) explores where it goes
        view = outlook(agent)
        goal, trap = forward_chances(agent)
        assert view.goal_probability == pytest.approx(goal, abs=1e-12)
        assert view.unknown_probability == pytest.approx(trap, abs=1e-12)
        assert view.goal_probability + view.unknown_probability <= 1 + 1e-12
        seen.append((round(view.goal_probability, 6), round(view.unknown_probability, 6)))
        run_episode(agent, rng)
    assert seen[0] == (0.0, 1.0)  # at first every move is a "don't know"
    assert seen[-1][0] > 0.9 and seen[-1][1] == 0.0  # in the end it knows its way
    last = {u.schema: u for u in uncertainty(agent)}["move-north"]
    assert not last.probabilities.startswith("learned in 0 of")


def test_what_the_student_does_not_know(tmp_path: Path) -> None:
    loaded = load("blocksworld", "p3")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, 1.0, 100)
    agent = Agent(env, AgentSettings())
    statuses = {s.schema: s for s in uncertainty(agent)}
    assert set(statuses) == {"pickup", "pickup-unreliable", "putdown", "putdown-unreliable"}
    assert all(s.uncertain for s in statuses.values())
    assert statuses["pickup"].precondition == "never seen to work (assumed never applicable)"
    assert statuses["pickup"].probabilities == "don't know yet (0 of 55 samples)"

    class Console:
        def __init__(self, answers: list[str]) -> None:
            self.answers = answers

        def show(self, text: str) -> None:
            pass

        def ask(self, prompt: str) -> str:
            if not self.answers:
                raise EOFError
            return self.answers.pop(0)

    with TraceRecorder(tmp_path / "p3.trace", env, "person") as recorder:
        summary = TeachingSession(agent, Console(["y", "pickup b3 b2", "pickup b3 b2",
                                                  "pickup b3 b2", "e"]), recorder,
                                  episodes=1).run()
    assert summary.ended_by == "episodes" and summary.demonstrations == 1
    pickup = {s.schema: s for s in uncertainty(agent)}["pickup"]
    assert pickup.precondition.startswith("believed to be (and ")
    assert "(emptyhand)" in pickup.precondition


@pytest.mark.parametrize("flag", ["--explore-dead-ends", "--no-explore-dead-ends"])
def test_teach_takes_the_dead_end_option(monkeypatch: pytest.MonkeyPatch,
                                         capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                         flag: str) -> None:
    status, out = teach(monkeypatch, capsys, ["blocksworld", "p3", flag, "--record",
                                              str(tmp_path / "t.trace")], ["q"])
    assert status == 0 and "Session over (quit)" in out
