"""The command line: ``strips_apprentice.cli.main([...])`` in-process, and a few real subprocesses.

Exit status: 0 success, 1 bad input, 2 bad usage; errors on stderr without a traceback unless
``--debug`` comes first.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from strips_apprentice import InputFileError, ParseError, load, solve_problem
from strips_apprentice.cli import main
from strips_apprentice.generators import blocksworld as generate_blocksworld
from tests.conftest import run, run_json, usage_error
from tests.reference_planner import ReferenceModel, explore
from tests.reference_planner import backward_induction as reference_induction

ROOT = Path(__file__).resolve().parents[1]
JSON_KEYS = {"states", "ground_actions", "transitions", "state_action_pairs", "iterations",
             "residual", "value", "first_action", "seconds", "timings"}
SIMULATION_KEYS = {"mean_return", "return_std", "goal_rate"}


def attempts_exceed(t: int, moves: int, p: float = 0.8) -> float:
    """P(fewer than ``moves`` successes in t attempts of probability p)."""
    return sum(math.comb(t, k) * p**k * (1 - p) ** (t - k) for k in range(min(t, moves - 1) + 1))


# ---------------------------------------------------------------------- solve
def test_solve_text_output(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "solve", "blocksworld", "p4")
    assert code == 0, err
    report = solve_problem("blocksworld", "p4")
    g = report.ground_mdp
    assert "domain blocksworld, problem blocksworld-4" in out
    assert f"{len(g.task.actions):,} ground actions" in out
    assert f"{g.mdp.n_states:,} states, {g.mdp.n_rows:,} state-action pairs, " \
           f"{g.mdp.n_entries:,} transitions" in out
    assert "125 states" in out
    assert "backward induction, gamma 1, horizon 100" in out
    # b1 must leave b4, then b3 goes on b4, b2 on b3, b1 on b2: 8 moves of success 0.8,
    # 1.25 attempts each on average
    assert "V*(s0) = -10\n" in out
    assert "best first action: (pickup b1 b4)" in out
    match = re.search(r"one simulated run .*: return (-?[\d.]+), (\d+) steps, goal reached", out)
    assert match, out
    assert float(match.group(1)) == -int(match.group(2))  # -1 per step
    assert len(re.findall(r"^\s+\d+\s+\(\S+", out, flags=re.M)) == int(match.group(2))


def test_solve_text_output_with_simulations(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "solve", "gridworld", "p3", "--simulate", "200", "--seed", "4")
    assert code == 0
    assert re.search(r"^200 simulated episodes: mean return -?[\d.]+ \(std [\d.e-]+, "
                     r"standard error [\d.e-]+\), goal rate [01]\.\d{3}$", out, flags=re.M), out


def test_solve_json_keys_and_values(capsys: pytest.CaptureFixture[str]) -> None:
    data = run_json(capsys, "solve", "blocksworld", "p4")
    assert JSON_KEYS <= set(data)
    assert not SIMULATION_KEYS & set(data)
    report = solve_problem("blocksworld", "p4")
    g = report.ground_mdp
    assert data["states"] == 125 == g.mdp.n_states
    assert data["ground_actions"] == len(g.task.actions)
    assert data["transitions"] == g.mdp.n_entries
    assert data["state_action_pairs"] == g.mdp.n_rows
    assert data["iterations"] == report.solution.iterations >= 1
    assert data["residual"] == 0.0  # backward induction
    assert data["value"] == pytest.approx(-10.0, abs=1e-9)
    assert data["first_action"] == "(pickup b1 b4)"
    assert data["gamma"] == 1.0 and data["horizon"] == 100
    assert isinstance(data["seconds"], float) and data["seconds"] >= 0
    assert data["seconds"] == data["timings"]["total"]


def test_solve_json_with_simulations(capsys: pytest.CaptureFixture[str]) -> None:
    n = 2000
    data = run_json(capsys, "solve", "blocksworld", "p3", "--simulate", str(n), "--seed", "1")
    assert JSON_KEYS | SIMULATION_KEYS <= set(data)
    assert data["value"] == pytest.approx(-5.0)
    # the runs' mean return is within four standard errors of V*(s0)
    assert abs(data["mean_return"] - data["value"]) <= 4 * data["return_std"] / math.sqrt(n)
    assert data["return_std"] > 0
    assert data["goal_rate"] == 1.0  # 100 steps are plenty for 4 moves


def test_solve_json_value_iteration(capsys: pytest.CaptureFixture[str]) -> None:
    epsilon = 1e-4
    data = run_json(capsys, "solve", "blocksworld", "p3", "--gamma", "0.9", "--horizon", "inf",
                    "--epsilon", str(epsilon))
    assert data["horizon"] is None and data["gamma"] == 0.9
    # four moves, each retried until it succeeds (see tests/planning/test_blocksworld_values.py)
    d = 0.8 * 0.9 / (1 - 0.2 * 0.9)
    infinite = -(1 / (1 - 0.2 * 0.9)) * (1 + d + d**2 + d**3)
    assert 0 < data["residual"] <= epsilon * (1 - 0.9) / (2 * 0.9)
    assert abs(data["value"] - infinite) <= epsilon / 2


def test_a_discount_without_any_horizon_means_infinite(capsys: pytest.CaptureFixture[str],
                                                        tmp_path: Path) -> None:
    path = tmp_path / "p.pddl"
    path.write_text(generate_blocksworld(3, np.random.default_rng(0), horizon=None,
                                         layout="table"))
    data = run_json(capsys, "solve", "blocksworld", str(path), "--gamma", "0.9")
    assert data["horizon"] is None and data["residual"] > 0
    # p3 itself names (:horizon 100): the same discount is then solved over 100 steps
    finite = run_json(capsys, "solve", "blocksworld", "p3", "--gamma", "0.9")
    assert finite["horizon"] == 100 and finite["residual"] == 0.0
    assert finite["value"] == pytest.approx(data["value"], abs=1e-3)


def test_solve_horizon_option(capsys: pytest.CaptureFixture[str]) -> None:
    # H = 5: -(4 * 0.8^4 + 5 * (1 - 0.8^4)) = -4.5904 (see tests/planning)
    data = run_json(capsys, "solve", "blocksworld", "p3", "--horizon", "5")
    assert data["horizon"] == 5
    assert data["value"] == pytest.approx(-4.5904)


def test_same_seed_same_json(capsys: pytest.CaptureFixture[str]) -> None:
    def without_times(data: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in data.items() if k not in ("seconds", "timings")}

    args = ("solve", "gridworld", "p4", "--simulate", "300", "--seed", "17")
    first = without_times(run_json(capsys, *args))
    assert first == without_times(run_json(capsys, *args))
    assert json.dumps(first, sort_keys=True) == json.dumps(without_times(run_json(capsys, *args)),
                                                           sort_keys=True)


def test_same_seed_same_text_run(capsys: pytest.CaptureFixture[str]) -> None:
    def without_times(text: str) -> str:
        return re.sub(r"\([\d.]+ s\)", "", text)

    args = ("solve", "gridworld", "p4", "--seed", "5", "--simulate", "50")
    assert without_times(run(capsys, *args)[1]) == without_times(run(capsys, *args)[1])


def test_solve_a_file_holding_domain_and_problem(capsys: pytest.CaptureFixture[str],
                                                 tmp_path: Path) -> None:
    path = tmp_path / "lock.pddl"
    code, _, err = run(capsys, "generate", "combination-lock", "--size", "5", "--seed", "3",
                       "-o", str(path))
    assert code == 0, err
    text = path.read_text()
    setting = re.search(r":precondition \(and (.*)\)\s*:effect \(open\)", text)
    assert setting, text
    ones = setting.group(1).count("(set b") - setting.group(1).count("(not (set b")
    assert 1 <= ones <= 5
    data = run_json(capsys, "solve", str(path))
    # flip each right bit on (all start off), then open: ones + 1 deterministic steps at -1
    assert data["value"] == -(ones + 1)
    assert data["states"] == 2**5 + 1
    assert data["first_action"].startswith("(flip-on b")
    code, out, _ = run(capsys, "check", str(path))
    assert code == 0 and "domain combination-lock" in out and "problem combination-lock-5" in out


# ---------------------------------------------------------------------- check
def test_check(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "check", "blocksworld", "p3")
    assert code == 0, err
    lines = out.splitlines()
    assert len(lines) == 2
    assert "domain blocksworld" in lines[0] and "4 actions" in lines[0]
    assert lines[0].endswith(": ok")
    assert "problem blocksworld-3: 3 objects" in lines[1] and lines[1].endswith(": ok")
    code, out, _ = run(capsys, "check", "gridworld")
    assert code == 0 and len(out.splitlines()) == 1


def test_check_a_broken_file(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    Path("broken.pddl").write_text("(define (domain broken)\n  (:predicates (p)\n")
    code, out, err = run(capsys, "check", "broken.pddl")
    assert code == 1
    assert out == ""
    assert re.match(r"broken\.pddl:\d+:\d+: error: ", err), err
    assert "Traceback" not in err


# ---------------------------------------------------------------------- generate
@pytest.mark.parametrize("size", [2, 3])
def test_generate_gridworld_loads_and_solves(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                             size: int) -> None:
    code, out, _ = run(capsys, "generate", "gridworld", "--size", str(size))
    assert code == 0
    path = tmp_path / "grid.pddl"
    path.write_text(out)
    data = run_json(capsys, "solve", "gridworld", str(path))
    assert data["states"] == size * size
    # the value of the independent reference planner (tests/reference_planner.py)
    horizon = 4 * size
    assert data["horizon"] == horizon
    loaded = load("gridworld", path)
    assert loaded.problem is not None
    model = ReferenceModel(loaded.domain, loaded.problem)
    expected = reference_induction(explore(model), horizon, 1.0)[model.initial_state]
    assert data["value"] == pytest.approx(expected, abs=1e-9)


def test_generate_blocksworld_loads_and_solves(capsys: pytest.CaptureFixture[str],
                                               tmp_path: Path) -> None:
    path = tmp_path / "bw.pddl"
    code, out, err = run(capsys, "generate", "blocksworld", "--size", "4", "--seed", "9",
                         "-o", str(path))
    assert code == 0 and out == "" and f"wrote {path}" in err
    loaded = load("blocksworld", path)
    assert loaded.problem is not None and len(loaded.problem.objects) == 4
    data = run_json(capsys, "solve", "blocksworld", str(path))
    assert data["states"] == 125
    assert -30 < data["value"] <= 0
    # the same seed writes the same file; stdout and -o agree
    code, again, _ = run(capsys, "generate", "blocksworld", "--size", "4", "--seed", "9")
    assert again == path.read_text()


def test_generate_combination_lock_to_stdout(capsys: pytest.CaptureFixture[str],
                                             tmp_path: Path) -> None:
    code, out, _ = run(capsys, "generate", "combination-lock", "--size", "3", "--seed", "0")
    assert code == 0
    path = tmp_path / "lock.pddl"
    path.write_text(out)
    assert run_json(capsys, "solve", str(path))["states"] == 9


def test_generate_into_a_missing_folder_leaves_nothing(capsys: pytest.CaptureFixture[str],
                                                       tmp_path: Path) -> None:
    target = tmp_path / "missing" / "p.pddl"
    code, out, err = run(capsys, "generate", "blocksworld", "--size", "3", "-o", str(target))
    assert code == 1
    assert "does not exist" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_a_failed_write_leaves_no_temporary_file(capsys: pytest.CaptureFixture[str],
                                                 tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    def fail(*_: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", fail)
    target = tmp_path / "p.pddl"
    try:
        main(["generate", "blocksworld", "--size", "3", "-o", str(target)])
    except OSError:
        pass
    capsys.readouterr()
    assert list(tmp_path.iterdir()) == []


# Regression: an OSError from the final rename (here IsADirectoryError) once escaped as a traceback
def test_generate_onto_a_folder_is_bad_input(capsys: pytest.CaptureFixture[str],
                                             tmp_path: Path) -> None:
    folder = tmp_path / "out"
    folder.mkdir()
    code, _, err = run(capsys, "generate", "blocksworld", "--size", "3", "-o", str(folder))
    assert code == 1 and "error" in err
    assert list(folder.iterdir()) == [] and [p.name for p in tmp_path.iterdir()] == ["out"]


# ---------------------------------------------------------------------- bad input: exit 1
def test_missing_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, err = run(capsys, "solve", str(tmp_path / "nope.pddl"))
    assert code == 1 and out == ""
    assert "no such file" in err and err.startswith("error: ")


def test_unknown_domain_name_suggests_the_right_one(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "solve", "blockworld", "p3")
    assert code == 1
    assert "did you mean 'blocksworld'?" in err


def test_unknown_problem_name_suggests_the_right_one(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "solve", "blocksworld", "p33")
    assert code == 1
    assert "did you mean 'p3'?" in err


def test_broken_problem_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "p.pddl"
    path.write_text("(define (problem x) (:domain blocksworld)\n  (:objects b1 - block)\n"
                    "  (:init (holding b9))\n  (:goal (emptyhand)))\n")
    code, _, err = run(capsys, "solve", "blocksworld", str(path))
    assert code == 1
    assert re.search(r"p\.pddl:3:\d+: error: .*b9", err), err
    assert "Traceback" not in err


def test_a_domain_without_a_problem_cannot_be_solved(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "solve", "blocksworld")
    assert code == 1 and "no problem" in err


def test_max_states_stops_with_an_error(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "solve", "blocksworld", "p3", "--max-states", "10")
    assert code == 1 and out.startswith("domain blocksworld") and len(out.splitlines()) == 1
    assert "more than 10 reachable states" in err and "--max-states" in err


# ---------------------------------------------------------------------- bad usage: exit 2
@pytest.mark.parametrize("argv, message", [
    (["solve", "blocksworld", "p3", "--no-such-option"], "unrecognized arguments"),
    (["solve", "blocksworld", "p3", "--horizon", "x"], "--horizon"),
    (["solve", "blocksworld", "p3", "--horizon", "-3"], "--horizon"),
    (["solve", "blocksworld", "p3", "--horizon", "2.5"], "--horizon"),
    (["solve", "blocksworld", "p3", "--gamma", "1.5"], "--gamma"),
    (["solve", "blocksworld", "p3", "--simulate", "0"], "--simulate"),
    (["solve", "blocksworld", "p3", "--epsilon", "0"], "--epsilon"),
    (["solve", "blocksworld", "p3", "--format", "yaml"], "--format"),
    (["generate", "sokoban", "--size", "3"], "invalid choice"),
    (["generate", "gridworld"], "--size"),
    (["frobnicate"], "invalid choice"),
    ([], "required"),
], ids=["unknown-option", "horizon-word", "horizon-negative", "horizon-fraction", "gamma>1",
        "simulate-0", "epsilon-0", "format", "generator", "size-missing", "command", "nothing"])
def test_bad_usage_exits_2(capsys: pytest.CaptureFixture[str], argv: list[str],
                           message: str) -> None:
    err = usage_error(capsys, *argv)
    assert message in err
    assert "Traceback" not in err


def test_an_infinite_undiscounted_horizon_is_the_ssp(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "solve", "blocksworld", "p3", "--gamma", "1", "--horizon", "inf")
    assert code == 0, err
    assert "value iteration, gamma 1, horizon inf (stochastic shortest path)" in out
    assert "dead ends:    dead-end penalty 500 (give up at cost D, fSSPUDE)" in out
    assert "V*(s0) = -5\n" in out  # 4 moves of 1.25 attempts
    code, out, err = run(capsys, "solve", "blocksworld", "p3", "--horizon", "inf",
                         "--dead-ends", "maxprob")
    assert code == 0, err
    assert "dead ends:    MAXPROB, then the best reward given the goal is reached" in out
    assert "P(goal) = 1 (the maximum)" in out


@pytest.mark.parametrize("planner", ["lao", "lrtdp"])
def test_solve_with_heuristic_search(capsys: pytest.CaptureFixture[str], planner: str) -> None:
    code, out, err = run(capsys, "solve", "blocksworld", "p4", "--planner", planner,
                         "--horizon", "20")
    assert code == 0, err
    match = re.search(r"search: +([\d,]+) states expanded of ([\d,]+) generated, [\d,]+ \(state, "
                      r"steps\) nodes", out)
    assert match, out
    expanded, generated = (int(g.replace(",", "")) for g in match.groups())
    assert expanded <= generated < 125  # fewer than the reachable space
    assert "horizon 20:" in out and "V*(s0) = -9.99998\n" in out
    data = run_json(capsys, "solve", "blocksworld", "p4", "--planner", planner,
                    "--horizon", "inf", "--heuristic", "blind")
    assert data["planner"] == planner and data["heuristic"] == "blind"
    assert data["dead_ends"] == "penalty" and data["dead_end_penalty"] == 500
    assert data["value"] == pytest.approx(-10.0, abs=1e-5)
    assert data["states_expanded"] <= data["states_generated"] <= 125


def test_maxprob_needs_value_iteration(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "solve", "blocksworld", "p3", "--horizon", "inf",
                         "--planner", "lao", "--dead-ends", "maxprob")
    assert code == 1 and out.startswith("domain blocksworld") and "--planner vi" in err


# ---------------------------------------------------------------------- --debug
def test_debug_before_the_command_shows_the_exception(tmp_path: Path) -> None:
    with pytest.raises(InputFileError):
        main(["--debug", "solve", str(tmp_path / "nope.pddl")])


def test_debug_after_the_command_too(tmp_path: Path) -> None:
    path = tmp_path / "broken.pddl"
    path.write_text("(define (domain broken)")
    with pytest.raises(ParseError):
        main(["check", str(path), "--debug"])


# ---------------------------------------------------------------------- real processes
def python_m(*argv: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "strips_apprentice", *argv], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def test_subprocess_solve(tmp_path: Path) -> None:
    done = python_m("solve", "blocksworld", "p3", "--format", "json", "--simulate", "100",
                    cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    assert data["states"] == 22 and data["value"] == pytest.approx(-5.0)
    assert done.stderr == ""


def test_subprocess_errors(tmp_path: Path) -> None:
    missing = python_m("solve", "nope.pddl", cwd=tmp_path)
    assert missing.returncode == 1
    assert missing.stderr.startswith("error: nope.pddl: no such file")
    assert "Traceback" not in missing.stderr and missing.stdout == ""
    debug = python_m("--debug", "solve", "nope.pddl", cwd=tmp_path)
    assert debug.returncode == 1 and "Traceback" in debug.stderr
    assert "InputFileError" in debug.stderr
    usage = python_m("solve", "blocksworld", "p3", "--horizon", "soon", cwd=tmp_path)
    assert usage.returncode == 2 and "usage:" in usage.stderr
    assert "Traceback" not in usage.stderr


@pytest.mark.parametrize("argv", [["solve", "blocksworld", "p3", "--seed", "-1"],
                                  ["learn", "blocksworld", "p3", "--seed", "-1"],
                                  ["generate", "blocksworld", "--size", "3", "--seed", "-1"]])
def test_a_negative_seed_is_bad_usage(argv: list[str], capsys: pytest.CaptureFixture[str]
                                      ) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "usage:" in err and "a seed is a whole number >= 0, not -1" in err
    assert "Traceback" not in err


def test_version_is_printed(capsys: pytest.CaptureFixture[str]) -> None:
    from strips_apprentice import __version__

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip().endswith(__version__)


def test_the_json_document_is_the_reports_own(capsys: pytest.CaptureFixture[str]) -> None:
    # issue 20: SolveReport.to_json, not the command line, writes it (FOND plans included)
    for argv, kwargs in ((("blocksworld", "p4"), {}),
                         ((str(ROOT / "tests/fixtures/fond/gamble-or-walk.pddl"),),
                          {"planner": "strong-cyclic"})):
        planner = ("--planner", kwargs["planner"]) if kwargs else ()
        printed = run_json(capsys, "solve", *argv, *planner, "--simulate", "3")
        report = solve_problem(*argv, **kwargs)
        own = report.to_json(report.simulate(3, np.random.default_rng(0)))
        for document in (printed, own):
            document.pop("seconds"), document.pop("timings", None)
        assert printed == own
