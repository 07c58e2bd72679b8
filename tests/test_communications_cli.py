"""The communications from the command line and experiment files: ``learn --protocol
goal-probability|equivalence-query``, ``--observe-episodes auto``, and the communications
study's table and figure. The rows are checked against the library run with the same settings
and seed."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from strips_apprentice import load
from strips_apprentice.agent import ProtocolSettings, learning_run, run
from strips_apprentice.cli import main
from strips_apprentice.experiments import (
    ResultStore,
    load_experiment,
    process_pool,
    run_experiments,
)
from strips_apprentice.experiments.communications import (
    communication_rows,
    format_communications,
    plot_communications,
)
from strips_apprentice.experiments.spec import study_files


def learn_json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict[str, Any]:
    code = main(["learn", *argv, "--format", "json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


@pytest.mark.parametrize("protocol", ["goal-probability", "equivalence-query"])
def test_learn_runs_the_new_protocols_as_the_library_does(
        capsys: pytest.CaptureFixture[str], protocol: str) -> None:
    report = learn_json(capsys, "ferry", "p5", "--protocol", protocol, "--episodes", "6",
                        "--seed", "3")
    setup = learning_run(load("ferry", "p5"), "kwik-mbp", ProtocolSettings(protocol))
    records = run(setup.agent(), setup.teacher, setup.protocol, 6, np.random.default_rng(3))
    assert report["settings"]["protocol"] == protocol
    assert [e["trace"] for e in report["episodes"]] == [r.trace for r in records]
    assert [e["told"] for e in report["episodes"]] == [r.told for r in records]
    if protocol == "goal-probability":
        assert [e["goal_probability"] for e in report["episodes"]] == pytest.approx(
            [r.goal_probability for r in records])


def test_learn_prints_the_goal_threshold_and_the_observation_length(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["learn", "ferry", "p5", "--protocol", "goal-probability", "--episodes",
                 "2"]) == 0
    out = capsys.readouterr().out
    assert "epsilon_G 0.1 (10% of a probability's range)" in out
    assert "the trap counted as the goal" in out
    assert main(["learn", "combination-lock", "p8", "--protocol", "observation",
                 "--observe-episodes", "auto", "--episodes", "2"]) == 0
    out = capsys.readouterr().out
    assert "m = A_1 + A_2" in out and "using the practical 5" in out


@pytest.mark.parametrize("argv", [["--observe-episodes", "often"], ["--goal-epsilon", "2"]],
                         ids=["observe-episodes", "goal-epsilon"])
def test_bad_communication_options_exit_2(capsys: pytest.CaptureFixture[str],
                                          argv: list[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["learn", "ferry", "p5", *argv])
    assert exit_info.value.code == 2


def test_an_experiment_file_takes_auto_and_a_misspelt_one_is_located(tmp_path: Path) -> None:
    good = tmp_path / "good.toml"
    good.write_text('domain = "ferry"\nproblems = ["p5"]\nepisodes = 2\ntrials = 1\n'
                    '[protocol]\nprotocol = "observation"\nobserve_episodes = "auto"\n'
                    '[agents.mbp]\n', encoding="utf-8")
    assert load_experiment(good).protocol_settings().observe_episodes == "auto"
    bad = tmp_path / "bad.toml"
    bad.write_text(good.read_text(encoding="utf-8").replace('"auto"', '"often"'),
                   encoding="utf-8")
    from strips_apprentice.errors import ExperimentError
    with pytest.raises(ExperimentError, match=r"bad.toml:5:2: .*'auto'"):
        load_experiment(bad)


def test_the_study_runs_and_tabulates(tmp_path: Path) -> None:
    """Two trials of the shipped study's ferry files: every protocol, a row per agent, the
    per-episode rules checked on the stored episodes (no violations), and the figure."""
    files = [f for f in study_files("communications") if "ferry" in f.parent.parent.name]
    assert len(files) == 6
    experiments = [load_experiment(f).with_trials(2) for f in files]
    with ResultStore(tmp_path) as store, process_pool(2) as pool:
        run_experiments(experiments, store, pool, show_progress=False)
        rows = communication_rows(store)
        from strips_apprentice.experiments import summarize
        assert all(not s.violations for s in summarize(store, "communications"))
        figure = plot_communications(store, tmp_path / "c.png")
    assert {r.protocol for r in rows} == {"value", "no-communication", "observation",
                                         "goal-probability", "equivalence-query",
                                         "autonomous"}
    assert len(rows) == 12 and all(r.trials == 2 for r in rows)
    by = {(r.protocol, r.agent): r for r in rows}
    assert by[("autonomous", "mbp")].told == 0 and by[("autonomous", "mbp")].traces == 0
    assert by[("value", "kwik-mbp")].told == 20  # one number per episode
    assert by[("equivalence-query", "kwik-mbp")].told > 20 * 6  # the whole model
    table = format_communications(rows)
    assert table.count("\n") == 13 and "| ferry | equivalence-query |" in table
    assert figure.stat().st_size > 10_000


def test_stored_episodes_that_break_the_rules_are_found() -> None:
    from strips_apprentice.experiments import theorem_violations
    base = {"agent": "mbp", "problem": "p5", "trial": 0, "episode": 1, "teacher_value": -6.0,
            "expected_utility": -24.0, "theorem_case": None, "goal_probability": None,
            "teacher_goal_probability": None, "trace_threshold": None}
    # U_T = V_T: the model does not undervalue the teacher, so no trace may come
    eq = base | {"teacher_in_model": -6.0, "agent_value": -24.0}
    assert theorem_violations([eq | {"trace": 0}], "equivalence-query", 2.0, 2.0) == []
    assert theorem_violations([eq | {"trace": 1}], "equivalence-query", 2.0, 2.0)
    # undervalued and a poor plan: a trace must come
    poor = base | {"teacher_in_model": -24.0, "agent_value": -24.0}
    assert theorem_violations([poor | {"trace": 0}], "equivalence-query", 2.0, 2.0)
    goal = base | {"goal_probability": 0.5, "teacher_goal_probability": 1.0,
                   "trace_threshold": 0.95, "teacher_in_model": None, "agent_value": None}
    assert theorem_violations([goal | {"trace": 1}], "goal-probability", 2.0, 2.0) == []
    assert theorem_violations([goal | {"trace": 0}], "goal-probability", 2.0, 2.0)
    assert theorem_violations([goal | {"trace": 1, "goal_probability": 1.2}],
                              "goal-probability", 2.0, 2.0)
