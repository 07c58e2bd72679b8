"""The ``learn`` command: one row per episode (text) or a JSON document, the learned model as a
domain file, and errors with the right exit status. The rows are checked against the library run
with the same settings and seed, not against stored output."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import load
from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    EpisodeRecord,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
)
from strips_apprentice.agent import run as run_protocol
from strips_apprentice.cli import main
from strips_apprentice.language import load_teacher
from strips_apprentice.resources import shipped_domains
from tests.conftest import run, run_json

BLOCKS = shipped_domains()["blocksworld"]
EPISODE_FIELDS = {"episode", "expected_utility", "teacher_value", "trace", "return", "steps",
                  "dont_knows", "mistakes"}


def library_records(agent: str, episodes: int, seed: int) -> list[EpisodeRecord]:
    loaded = load("blocksworld", "p4")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=100)
    teacher = Teacher(env, load_teacher(None, loaded))
    return run_protocol(Agent(env, AgentSettings.preset(agent)), teacher,
                        ProtocolSettings("value"), episodes, np.random.default_rng(seed))


def test_text_rows(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "learn", "blocksworld", "p4", "--episodes", "4", "--seed", "3")
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("domain blocksworld, problem blocksworld-4 (")
    assert "p4.pddl): 125 states, 80 ground actions (every typed binding: the preconditions are "\
        "hidden; solve counts only those that static facts allow); agent kwik-mbp" in lines[0]
    assert lines[1] == "teacher half-unreliable: V_T(s0) = -16"
    # -1 a step and no goal reward: nothing is worth more than -1 nor less than -100
    assert lines[2].startswith("optimistic bound: a don't-know is worth at most -1 from s0")
    assert lines[2].endswith("values lie in [-100, -1]; an unknown outcome distribution: its "
                             "best outcome (beyond the paper)")
    # epsilon 10% of 99; the threshold V_T - epsilon/2
    assert lines[3] == ("epsilon 9.9 (10% of the value range), epsilon_T 0.2; "
                        "trace threshold -20.95")
    assert lines[4].split() == ["episode", "U_A(s0)", "V_T(s0)", "trace", "return", "steps",
                                "K", "M", "P"]
    rows = [line.split() for line in lines[5:9]]
    records = library_records("kwik-mbp", 4, 3)
    for row, record in zip(rows, records, strict=True):
        assert len(row) == 9
        assert int(row[0]) == record.episode
        assert float(row[1]) == pytest.approx(record.expected_utility, rel=1e-3, abs=1e-3)
        assert float(row[2]) == -16
        assert row[3] == ("yes" if record.trace else "no")
        assert float(row[4]) == pytest.approx(record.return_, rel=1e-3)
        assert [int(v) for v in row[5:]] == [record.steps, record.dont_knows, record.mistakes,
                                             record.pessimistic]
    traces = sum(r.trace for r in records)
    assert lines[9].startswith(f"{traces} trace{'' if traces == 1 else 's'} in 4 episodes;")
    assert len(lines) == 10


def test_json_document(capsys: pytest.CaptureFixture[str]) -> None:
    data = run_json(capsys, "learn", "blocksworld", "p4", "--agent", "mbp", "--episodes", "3",
                      "--seed", "5")
    assert {"settings", "episodes", "teacher_value", "domain", "problem"} <= set(data)
    settings = data["settings"]
    assert (settings["agent"], settings["preconditions"], settings["outcomes"],
            settings["protocol"], settings["teacher"], settings["seed"],
            settings["episodes"], settings["samples"], settings["horizon"]) == (
        "mbp", "mbp", "mbp", "value", "half-unreliable", 5, 3, 55, 100)
    assert settings["hidden"] == ["preconditions", "probabilities"]
    assert data["teacher_value"] == -16.0
    episodes = data["episodes"]
    assert len(episodes) == 3
    for entry, record in zip(episodes, library_records("mbp", 3, 5), strict=True):
        assert EPISODE_FIELDS <= set(entry)
        assert entry == record.as_json()
    assert [e["trace"] for e in episodes] == [True, True, True]  # MBP keeps asking


@pytest.mark.slow  # over 10 s
def test_json_for_other_settings(capsys: pytest.CaptureFixture[str]) -> None:
    data = run_json(capsys, "learn", "gridworld", "p3", "--hidden", "probabilities",
                    "--granularity", "tabular", "--samples", "5", "--episodes", "5",
                    "--protocol", "no-communication", "--epsilon", "0.5")
    s = data["settings"]
    assert (s["hidden"], s["granularity"], s["samples"], s["protocol"], s["epsilon"]) == (
        ["probabilities"], "tabular", 5, "no-communication", 0.5)
    v_t = data["teacher_value"]
    for e in data["episodes"]:
        assert e["trace"] == (e["return"] < v_t - 0.5)
    alone = run_json(capsys, "learn", "gridworld", "p3", "--protocol", "autonomous",
                     "--episodes", "2")
    assert alone["teacher_value"] is None and alone["settings"]["teacher"] is None
    assert not any(e["trace"] for e in alone["episodes"])
    observed = run_json(capsys, "learn", "blocksworld", "p4", "--protocol", "observation",
                          "--episodes", "4", "--observe-episodes", "2")
    assert observed["settings"]["k"] == 4.0  # the observation protocol's default
    assert [e["trace"] for e in observed["episodes"]][0::2] == [False, False]


def test_same_seed_same_output(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ("blocksworld", "p4", "--episodes", "3", "--seed", "11", "--format", "json")
    first = run(capsys, "learn", *argv)
    assert first == run(capsys, "learn", *argv)


def test_export_model_writes_a_domain_that_solve_loads(capsys: pytest.CaptureFixture[str],
                                                       tmp_path: Path) -> None:
    model = tmp_path / "learned.pddl"
    code, _, err = run(capsys, "learn", "blocksworld", "p4", "--agent", "mbp", "--episodes",
                       "20", "--export-model", str(model))
    assert code == 0, err
    text = model.read_text()
    assert text.startswith("; learned by strips_apprentice (mbp preconditions, mbp schema "
                           "probabilities, mbp rewards; hidden: preconditions, probabilities)")
    assert load(model, BLOCKS / "p4.pddl").domain.name == "blocksworld"
    code = main(["solve", str(model), str(BLOCKS / "p4.pddl"), "--format", "json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert json.loads(out)["value"] == pytest.approx(-10.0, abs=1.5)
    assert not list(tmp_path.glob(".learned.pddl.*"))  # no temporary file left behind


def test_unknown_teacher_name(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "learn", "blocksworld", "p4", "--teacher",
                         "half-unreliabel", "--episodes", "1")
    assert code == 1
    assert "did you mean 'half-unreliable'?" in err
    assert "Traceback" not in err and out == ""


@pytest.mark.parametrize("argv", [
    ["--protocol", "valu"], ["--agent", "kwk"], ["--episodes", "0"], ["--epsilon", "-1"],
    ["--granularity", "lifted"], ["--preconditions", "perceptron"]],
    ids=["protocol", "agent", "episodes", "epsilon", "granularity", "preconditions"])
def test_bad_usage_exits_2(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["learn", "blocksworld", "p4", *argv])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "error: argument" in err


def test_a_protocol_the_settings_cannot_run_is_an_error(capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    # settings that contradict each other are bad usage: exit status 2
    code, _, err = run(capsys, "learn", "blocksworld", "p4", "--protocol", "observation",
                       "--k", "2")
    assert code == 2
    assert "needs --k 4 or more" in err and "Traceback" not in err
    # a bad option value is found by argparse: exit 2 with the usage line
    with pytest.raises(SystemExit) as exit_info:
        main(["learn", "blocksworld", "p4", "--hidden", "rewards,costs"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: ")
    assert "--hidden: takes preconditions, probabilities, rewards, comma separated, not 'costs'" \
        in err


def test_explore_dead_ends_is_on_for_learn_and_can_be_turned_off(
        capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 17 item 3: the option beyond the paper, on by default on the command line (the
    library and the experiment files keep the paper's agent)."""
    assert not AgentSettings().explore_dead_ends
    common = (str(BLOCKS / "domain.pddl"), str(BLOCKS / "p3.pddl"), "--episodes", "1")
    assert run_json(capsys, "learn", *common)["settings"]["explore_dead_ends"] is True
    off = run_json(capsys, "learn", *common, "--no-explore-dead-ends")
    assert off["settings"]["explore_dead_ends"] is False
    on = run_json(capsys, "learn", *common, "--explore-dead-ends")
    assert on["settings"]["explore_dead_ends"]
    assert off["ambiguous"] == {"outcomes": 0, "rewards": 0}
