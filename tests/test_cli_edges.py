"""The command line's rough edges (issue 11, item 4, and item 2's warning before a large file):
each test failed before its fix."""

from __future__ import annotations

import argparse
import io
import json
import os
import re
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import cli
from strips_apprentice.cli import build_parser, main, program_name
from strips_apprentice.files import write_atomically
from strips_apprentice.generators import GENERATORS, STREAMS, estimated_bytes
from tests.conftest import run, run_json, usage_error

ROOT = Path(__file__).resolve().parents[1]
BLOCKS = ROOT / "domains" / "blocksworld"


def python_m(*argv: str, **options: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "strips_apprentice", *argv], cwd=ROOT,
                          capture_output=True, text=True, timeout=120, **options)  # type: ignore


def subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser("python -m strips_apprentice")
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


# ---------------------------------------------------------------------- one rule for bad values
@pytest.mark.parametrize("argv", [
    ["learn", "blocksworld", "p3", "--rmax", "nan"],
    ["learn", "blocksworld", "p3", "--rmax", "inf"],
    ["learn", "blocksworld", "p3", "--epsilon", "nan"],
    ["learn", "blocksworld", "p3", "--epsilon", "inf"],
    ["solve", "blocksworld", "p3", "--epsilon", "nan"],
    ["solve", "blocksworld", "p3", "--dead-end-penalty", "inf"],
    ["learn", "blocksworld", "p3", "--delta", "0"],
    ["learn", "blocksworld", "p3", "--delta", "2"],
    ["learn", "blocksworld", "p3", "--epsilon-t", "0"],
    ["learn", "blocksworld", "p3", "--min-effect-probability", "0"],
    ["learn", "blocksworld", "p3", "--k", "nan"],
    ["learn", "blocksworld", "p3", "--hidden", "foo"],
    ["teach", "blocksworld", "p3", "--rmax", "nan"],
    ["teach", "blocksworld", "p3", "--hidden", "foo"],
], ids=lambda argv: " ".join(argv[0:1] + argv[3:]))
def test_every_bad_option_value_is_a_usage_error_with_the_usage_line(
        capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    err = usage_error(capsys, *argv)
    assert err.startswith(f"usage: python -m strips_apprentice {argv[0]} ")
    assert f"error: argument {argv[3]}: " in err and "Traceback" not in err


def test_settings_refused_after_argparse_show_the_usage_line_too(
        capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "learn", "blocksworld", "p3", "--protocol", "observation",
                       "--k", "2")
    assert code == 2
    assert err.startswith("usage: python -m strips_apprentice learn ")
    assert "python -m strips_apprentice learn: error: the observation protocol needs --k 4" in err


# ---------------------------------------------------------------------- help
def test_debug_is_listed_in_every_subcommands_help() -> None:
    for name, command in subcommands().items():
        assert "--debug" in command.format_help(), name
        assert "show tracebacks" in command.format_help(), name


def test_every_subcommand_has_a_description() -> None:
    for name, command in subcommands().items():
        assert command.description, name
    assert "every problem" in subcommands()["check"].format_help()


def test_every_option_of_learn_and_teach_shows_help_and_default() -> None:
    # issue 22: teach --help had no text for DOMAIN, PROBLEM, --rmax and --seed
    for name in ("learn", "teach"):
        for action in subcommands()[name]._actions:
            if action.dest in ("help", "debug") or action.help == argparse.SUPPRESS:
                continue
            assert action.help, (name, action.dest)
            if action.option_strings and action.metavar != "FILE":  # FILE: written if given
                assert "default" in action.help, (name, action.option_strings)


def test_every_argument_of_every_command_has_help_text() -> None:
    for name, command in subcommands().items():
        assert all(a.help for a in command._actions), (name, [a.dest for a in command._actions
                                                              if not a.help])


def test_the_program_name_follows_how_it_was_invoked() -> None:
    assert program_name("/usr/local/bin/strips-apprentice") == "strips-apprentice"
    assert program_name("/src/strips_apprentice/__main__.py") == "python -m strips_apprentice"
    script = ("import sys; sys.argv[0] = '/opt/venv/bin/strips-apprentice'; "
              "from strips_apprentice.cli import main; sys.exit(main())")
    as_script = subprocess.run([sys.executable, "-c", script, "check", "--help"], cwd=ROOT,
                               capture_output=True, text=True, timeout=60)
    assert as_script.stdout.startswith("usage: strips-apprentice check ")
    as_module = python_m("check", "--help")
    assert as_module.stdout.startswith("usage: python -m strips_apprentice check ")


def test_readme_documents_export_graph() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "--export-graph" in readme


# ---------------------------------------------------------------------- files read
def test_an_unreadable_folder_as_domain_is_a_clean_error(
        capsys: pytest.CaptureFixture[str], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    folder = tmp_path / "locked"
    folder.mkdir()
    real_stat = Path.stat

    def stat_denied(self: Path, **kwargs: object) -> os.stat_result:
        if self == folder / "domain.pddl":  # as for a folder without the x permission
            raise PermissionError(13, "Permission denied", str(self))
        return real_stat(self, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(Path, "stat", stat_denied)
    code, out, err = run(capsys, "check", str(folder))
    assert code == 1 and out == ""
    assert "cannot read: Permission denied" in err and "Traceback" not in err


MULTI = (BLOCKS / "domain.pddl").read_text() + (BLOCKS / "p3.pddl").read_text()


def test_check_reports_every_problem_of_a_file(capsys: pytest.CaptureFixture[str],
                                               tmp_path: Path) -> None:
    second = (BLOCKS / "p4.pddl").read_text().replace("blocksworld-4", "second")
    broken = second.replace("second", "third").replace("(clear b1)", "(clr b1)")
    path = tmp_path / "all.pddl"
    path.write_text(MULTI + second + broken)
    code, out, err = run(capsys, "check", str(path))
    assert code == 1
    assert "problem blocksworld-3" in out and "problem second" in out and "third" not in out
    assert "undeclared predicate 'clr'" in err and "1 of 3 problems failed" in err
    path.write_text(MULTI + second)
    assert run(capsys, "check", str(path))[0] == 0


def test_solve_picks_a_problem_of_the_file_by_name(capsys: pytest.CaptureFixture[str],
                                                   tmp_path: Path) -> None:
    second = (BLOCKS / "p4.pddl").read_text().replace("blocksworld-4", "second")
    path = tmp_path / "both.pddl"
    path.write_text(MULTI + second)
    code, out, err = run(capsys, "solve", str(path), "second", "--format", "json")
    assert code == 0, err
    assert json.loads(out)["problem"] == "second" and json.loads(out)["states"] == 125
    code, _, err = run(capsys, "solve", str(path), "secnd")
    assert code == 1 and "did you mean 'second'?" in err
    assert "problems there: blocksworld-3, second" in err


def test_standard_input_as_problem(capsys: pytest.CaptureFixture[str],
                                   monkeypatch: pytest.MonkeyPatch) -> None:
    text = (BLOCKS / "p3.pddl").read_bytes()
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(text)))
    code, out, err = run(capsys, "check", "blocksworld", "-")
    assert code == 0, err
    assert "<stdin>: problem blocksworld-3" in out
    piped = python_m("solve", "blocksworld", "/dev/stdin", "--format", "json", input=text.decode())
    assert piped.returncode == 0, piped.stderr
    assert json.loads(piped.stdout)["states"] == 22
    both = python_m("check", "-", "-", input="")
    assert both.returncode == 1 and "only one of" in both.stderr
    # teach reads the teacher's answers there
    code, _, err = run(capsys, "teach", "blocksworld", "-")
    assert code == 2 and "teach reads your answers from standard input" in err


def test_a_byte_order_mark_is_accepted_and_a_bad_byte_located(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    bom = tmp_path / "bom.pddl"
    bom.write_bytes(b"\xef\xbb\xbf" + (BLOCKS / "p3.pddl").read_bytes())
    assert run(capsys, "check", "blocksworld", str(bom))[0] == 0
    latin = tmp_path / "latin.pddl"
    latin.write_bytes(b"(define (problem x)\n  (:domain blocksworld) ; caf\xe9\n)")
    code, _, err = run(capsys, "check", "blocksworld", str(latin))
    assert code == 1
    assert err.startswith(f"{latin}:2:30: error: not UTF-8 text: the byte 0xe9")


def test_a_huge_number_is_not_echoed_whole(capsys: pytest.CaptureFixture[str],
                                           tmp_path: Path) -> None:
    digits = "9" * 5000
    path = tmp_path / "big.pddl"
    path.write_text("(define (problem x) (:domain blocksworld) (:objects b1 - block) "
                    f"(:init (clear b1)) (:goal (clear b1)) (:horizon {digits}))\n")
    code, _, err = run(capsys, "check", "blocksworld", str(path))
    assert code == 1 and "(5,000 characters)" in err and "too many digits" in err
    assert len(err) < 600
    err = usage_error(capsys, "solve", "blocksworld", "p3", "--seed", digits)
    assert "(5,000 characters)" in err and len(err) < 1500


def test_a_domain_without_a_problem_lists_the_problems_by_name(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _, err = run(capsys, "solve", "blocksworld")
    assert code == 1
    assert err.strip() == ("error: blocksworld holds a domain but no problem: name one of its "
                           "problems too: p3, p4, p5, p6, p7, p8")
    local = tmp_path / "mine"
    local.mkdir()
    shutil.copy(BLOCKS / "domain.pddl", local / "bw-domain.pddl")
    shutil.copy(BLOCKS / "p3.pddl", local / "first.pddl")
    code, _, err = run(capsys, "solve", str(local / "bw-domain.pddl"))
    assert code == 1 and err.strip().endswith("name one of its problems too: first")


# ---------------------------------------------------------------------- words
def test_counts_are_pluralised_and_the_seed_told(capsys: pytest.CaptureFixture[str],
                                                 tmp_path: Path) -> None:
    code, out, err = run(capsys, "learn", "blocksworld", "p3", "--episodes", "1",
                         "--record-traces", str(tmp_path / "one.trace"))
    assert code == 0
    assert out.splitlines()[-1].startswith("1 trace in 1 episode; ")
    assert re.search(r"^1 trace \(\d+ steps\) recorded in ", err, re.M)
    _, out, _ = run(capsys, "solve", "blocksworld", "p3")
    assert "one simulated run (seed 0, the default)" in out and "--seed" not in out
    _, out, _ = run(capsys, "solve", "blocksworld", "p3", "--seed", "7")
    assert "one simulated run (--seed 7)" in out


def test_backward_induction_says_what_its_iterations_mean(
        capsys: pytest.CaptureFixture[str]) -> None:
    _, out, _ = run(capsys, "solve", "blocksworld", "p3")
    match = re.search(r"horizon 100: (\d+) of 100 backups \(converged: backup \1 changed no "
                      r"value, so the other (\d+) stages repeat it\)", out)
    assert match, out
    n = int(match.group(1))
    assert n + int(match.group(2)) == 100
    # what it claims: a horizon of n - 1 steps already has the values of 100
    short = json.loads(run(capsys, "solve", "blocksworld", "p3", "--horizon", str(n - 1),
                           "--format", "json")[1])
    assert short["value"] == json.loads(run(capsys, "solve", "blocksworld", "p3", "--format",
                                            "json")[1])["value"]
    _, out, _ = run(capsys, "solve", "blocksworld", "p3", "--horizon", "3")
    assert "3 backups, one per step of the horizon" in out


def test_a_teacher_rule_error_points_at_the_argument(capsys: pytest.CaptureFixture[str],
                                                     tmp_path: Path) -> None:
    rule = ":action (putdown table ?x)"
    teacher = tmp_path / "bad.teacher"
    teacher.write_text("(define (teacher t) (:domain blocksworld)\n  (:policy optimal)\n"
                       f"  (:rule :parameters (?x - block) :condition (holding ?x) {rule}))\n")
    code, _, err = run(capsys, "learn", "blocksworld", "p3", "--teacher", str(teacher))
    assert code == 1
    line = teacher.read_text().splitlines()[2]
    column = line.index("table ?x") + 1
    assert f"bad.teacher:3:{column}: error: 'table' is of type 'table'" in err
    caret = err.splitlines()[2]
    assert caret.index("^") - 4 == column - 1


def test_an_empty_teacher_file_says_what_it_may_hold(capsys: pytest.CaptureFixture[str],
                                                     tmp_path: Path) -> None:
    empty = tmp_path / "empty.teacher"
    empty.write_text("; nothing yet\n")
    code, _, err = run(capsys, "learn", "blocksworld", "p3", "--teacher", str(empty))
    assert code == 1
    assert "a teacher file holds '(define (teacher NAME)" in err and ":rule" in err
    assert "domain NAME) ...)' or" not in err  # not the domain-or-problem message


# ---------------------------------------------------------------------- files written
def written_modes(tmp_path: Path, write: object) -> dict[str, int]:
    """The modes ``write(path)`` leaves: a new file under umasks 022 and 027, an existing file of
    mode 0600 and 0755."""
    modes = {}
    old = os.umask(0o022)
    try:
        for mask in (0o022, 0o027):
            os.umask(mask)
            path = tmp_path / f"new-{mask:o}"
            write(path)  # type: ignore[operator]
            modes[f"umask {mask:03o}"] = stat.S_IMODE(path.stat().st_mode)
    finally:
        os.umask(old)
    for mode in (0o600, 0o755):
        path = tmp_path / f"old-{mode:o}"
        path.write_text("old\n")
        path.chmod(mode)
        write(path)  # type: ignore[operator]
        assert path.read_text() != "old\n"
        modes[f"existing {mode:o}"] = stat.S_IMODE(path.stat().st_mode)
    return modes


EXPECTED_MODES = {"umask 022": 0o644, "umask 027": 0o640, "existing 600": 0o600,
                  "existing 755": 0o755}


@pytest.mark.parametrize("command", ["generate", "export-graph", "export-model"])
def test_written_files_follow_the_umask_or_keep_their_mode(
        capsys: pytest.CaptureFixture[str], tmp_path: Path, command: str) -> None:
    argv = {"generate": ["generate", "blocksworld", "--size", "3", "-o"],
            "export-graph": ["solve", "blocksworld", "p3", "--export-graph"],
            "export-model": ["learn", "blocksworld", "p3", "--episodes", "1",
                             "--export-model"]}[command]

    def write(path: Path) -> None:
        assert main([*argv, str(path)]) == 0
        capsys.readouterr()

    assert written_modes(tmp_path, write) == EXPECTED_MODES


def test_writing_goes_through_a_symlink_atomically(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    real = tmp_path / "real"
    real.mkdir()
    target = real / "problem.pddl"
    target.write_text("old\n")
    target.chmod(0o640)
    links = tmp_path / "links"
    links.mkdir()
    link = links / "p.pddl"
    link.symlink_to(target)
    assert main(["generate", "blocksworld", "--size", "3", "-o", str(link)]) == 0
    assert link.is_symlink() and link.resolve() == target.resolve()
    assert target.read_text().startswith("(define (problem blocksworld-3)")
    assert stat.S_IMODE(target.stat().st_mode) == 0o640
    assert sorted(p.name for p in real.iterdir()) == ["problem.pddl"]  # no temporary left
    assert sorted(p.name for p in links.iterdir()) == ["p.pddl"]
    dangling = links / "new.pddl"
    dangling.symlink_to(real / "made.pddl")
    assert write_atomically(dangling, "x\n") == (real / "made.pddl").resolve()
    assert dangling.is_symlink() and (real / "made.pddl").read_text() == "x\n"
    capsys.readouterr()


# ---------------------------------------------------------------------- item 2: large files
@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_the_size_estimate_is_close(name: str) -> None:
    for size in (30, 120):
        written = len(GENERATORS[name](size, np.random.default_rng(1)).encode())
        assert abs(estimated_bytes(name, size) - written) <= 0.1 * written, size


def test_generate_refuses_a_file_over_the_limit_before_writing(
        capsys: pytest.CaptureFixture[str], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    # the estimate of gridworld 2000 (656 MB when written), refused with the flag that raises
    # the limit; the generator is replaced by one that stops the command, so no text was built
    assert 640e6 < estimated_bytes("gridworld", 2000) < 670e6
    code, _, err = run(capsys, "generate", "gridworld", "--size", "20")
    assert code == 0 and err == ""

    def stop(*_: object) -> str:
        raise KeyboardInterrupt

    monkeypatch.setitem(STREAMS, "gridworld", stop)
    code, out, err = run(capsys, "generate", "gridworld", "--size", "2000",
                         "-o", str(tmp_path / "g.pddl"))
    assert code == 1 and out == "" and list(tmp_path.iterdir()) == []
    assert err == ("error: gridworld --size 2000 would write about 656 MB, above the limit of "
                   "100 MB for a file; raise it with --max-file-size, e.g. --max-file-size "
                   "657M, or 0 for no limit\n")
    monkeypatch.undo()
    code, _, err = run(capsys, "generate", "blocksworld", "--size", "10", "--max-file-size",
                       "0.5kB")
    assert code == 1 and "above the limit of 0.0005 MB" in err
    code, out, _ = run(capsys, "generate", "blocksworld", "--size", "10", "--max-file-size",
                       "0")
    assert code == 0 and out.startswith("(define (problem blocksworld-10)")


# ---------------------------------------------------------------------- found trying it as a user
def test_what_a_new_user_met_besides(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    # a size too small for the generator is a bad option value like any other
    code, _, err = run(capsys, "generate", "gridworld", "--size", "1")
    assert code == 2 and err.startswith("usage: ")
    assert "gridworld needs a size of at least 2, not 1" in err
    # a problem name in the wrong case gets its suggestion
    code, _, err = run(capsys, "solve", "blocksworld", "P3")
    assert code == 1 and "did you mean 'p3'?" in err
    # a teacher file where the domain belongs says so
    code, _, err = run(capsys, "check", str(BLOCKS / "half-unreliable.teacher"))
    assert code == 1 and "this is a teacher file: give it to learn --teacher FILE" in err
    # a count written as 1e6 is a count; 1.5 is not
    code, out, _ = run(capsys, "solve", "blocksworld", "p3", "--max-states", "1e6",
                       "--horizon", "0")
    assert code == 0 and "best first action: none (horizon 0)" in out  # s0 is not terminal
    assert "expected a whole number, not '1.5'" in usage_error(
        capsys, "solve", "blocksworld", "p3", "--max-states", "1.5")
    # a folder as the file to write: named as given
    code, _, err = run(capsys, "generate", "blocksworld", "--size", "3", "-o", str(tmp_path))
    assert code == 1 and err.strip() == f"error: {tmp_path}: is a folder, not a file"


def test_options_a_solve_does_not_use_are_warned_about(capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    code, _, err = run(capsys, "solve", "blocksworld", "p3", "--dead-ends", "maxprob")
    assert code == 0 and "--dead-ends and --dead-end-penalty apply to stochastic shortest" in err
    code, _, err = run(capsys, "solve", "blocksworld", "p3", "--heuristic", "blind")
    assert code == 0 and "--heuristic guides lao and lrtdp only" in err
    code, _, err = run(capsys, "solve", "blocksworld", "p3", "--horizon", "inf",
                       "--dead-ends", "maxprob")
    assert code == 0 and err == ""
    code, _, err = run(capsys, "check", "blocksworld", "gridworld")
    assert code == 1 and "'gridworld' is a shipped domain: a problem goes here" in err


@pytest.mark.parametrize(("command", "limits"), [
    ("solve", "--max-memory, --max-states, --max-actions or --max-file-size"),
    ("check", "--max-file-size"),
])
def test_running_out_of_memory_names_the_commands_own_limits(
        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, command: str,
        limits: str) -> None:
    def exhausted(args: object) -> int:
        raise MemoryError

    monkeypatch.setitem(cli.COMMANDS, command, exhausted)
    code, out, err = run(capsys, command, "blocksworld", "p3")
    assert code == 1 and out == ""
    assert err == f"error: out of memory in {command}; lower {limits}, or solve a smaller problem\n"


def test_every_size_option_reads_sizes_by_one_rule() -> None:
    # issue 20: --max-memory took 'M' as 2^20 and --max-file-size as 10^6
    parser = build_parser()
    for written, size in (("10M", 10 << 20), ("10MiB", 10 << 20), ("10MB", 10_000_000),
                          ("3G", 3 << 30), ("3GB", 3 * 10**9), ("500k", 500 << 10),
                          ("500kB", 500_000), ("1234", 1234)):
        args = parser.parse_args(["solve", "blocksworld", "--max-memory", written,
                                  "--max-file-size", written])
        assert args.max_memory == args.max_file_size == size, written
    helps = [" ".join((a.help or "").split()) for name in ("solve", "learn", "check")
             for a in subcommands()[name]._actions if a.dest in ("max_memory", "max_file_size")]
    assert len(helps) == 5 and all("kB, MB, GB decimal" in h for h in helps)


# ---------------------------------------------------------------------- issue 22, the smaller list
ONE_PLURAL = re.compile(r"(?<![\d.,])1 (type|predicate|action|object|initial atom|state|step|round"
                        r"|backup|iteration|stage|transition|trial|episode|worker|problem)(s|es)\b")


def test_one_of_a_thing_is_singular(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    domain = tmp_path / "one.pddl"
    domain.write_text("(define (domain one) (:types cell) (:predicates (at ?c - cell))\n"
                      "  (:action go :parameters (?c - cell) :effect (at ?c)))\n"
                      "(define (problem one-1) (:domain one) (:objects c - cell) (:init)\n"
                      "  (:goal (at c)))\n")
    outputs = []
    for argv in (("check", str(domain)), ("solve", str(domain)),
                 ("solve", str(ROOT / "tests/fixtures/fond/gamble-or-walk.pddl"), "--planner",
                  "strong-cyclic"),
                 ("solve", "blocksworld", "p3", "--horizon", "1", "--simulate", "1")):
        code, out, err = run(capsys, *argv)
        assert code == 0, err
        outputs.append(out + err)
    text = "\n".join(outputs)
    assert "1 type, 1 predicate, 1 action: ok" in text and "1 object, 0 initial atoms" in text
    assert "1 round" in text and "1 simulated episode:" in text and "1 step," in text
    assert ONE_PLURAL.search(text) is None, ONE_PLURAL.search(text)


def test_learn_says_why_it_has_more_ground_actions_than_solve(
        capsys: pytest.CaptureFixture[str]) -> None:
    # p4: 80 typed bindings, of which solve keeps the 64 whose (not (= ?x ?from)) can hold
    solve_out = run(capsys, "solve", "blocksworld", "p4")[1]
    assert "grounding:    64 ground actions" in solve_out
    learn_out = run(capsys, "learn", "blocksworld", "p4", "--episodes", "1")[1]
    assert "80 ground actions (every typed binding: the preconditions are hidden" in learn_out
    told = run(capsys, "learn", "blocksworld", "p4", "--episodes", "1", "--hidden",
               "probabilities")[1]
    assert "64 ground actions; agent" in told  # told the preconditions: solve's count


def test_the_problem_is_named_with_the_file_the_user_gave(
        capsys: pytest.CaptureFixture[str]) -> None:
    shown = re.compile(r"domain blocksworld, problem blocksworld-3 \(\S*p3\.pddl\)")
    for argv in (("solve", "blocksworld", "p3"), ("learn", "blocksworld", "p3", "--episodes",
                                                  "1")):
        code, out, err = run(capsys, *argv)
        assert code == 0 and shown.match(out), out.splitlines()[0]


def test_strong_cyclic_is_not_told_to_use_strong_cyclic(
        capsys: pytest.CaptureFixture[str]) -> None:
    fond = str(ROOT / "tests/fixtures/fond/gamble-or-walk.pddl")
    code, _, err = run(capsys, "solve", fond, "--planner", "strong-cyclic")
    assert code == 0 and "oneof" not in err
    code, _, err = run(capsys, "solve", fond)  # planned as 1/n: the warning stays
    assert code == 0 and "solve --planner strong-cyclic plans for any branch" in err


def test_solve_json_times_its_parsing(capsys: pytest.CaptureFixture[str],
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    # the command line parses before solve_problem, which timed no parsing (1e-05 s) and left
    # it out of total; a parse made to take 0.3 s at least must show in both
    import time

    from strips_apprentice.cli import solve as solve_command

    real_load = solve_command.load

    def slow_load(*args: object) -> object:
        time.sleep(0.3)
        return real_load(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(solve_command, "load", slow_load)
    timings = run_json(capsys, "solve", "blocksworld", "p3")["timings"]
    assert timings["parse"] >= 0.3
    assert timings["total"] >= sum(v for k, v in timings.items() if k != "total")


def test_the_max_actions_refusal_is_located(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "solve", "blocksworld", "p4", "--max-actions", "10")
    assert code == 1
    assert re.match(r"\S*domains/blocksworld/p4\.pddl:1:1: error: problem 'blocksworld-4' has "
                    r"more than 10 ground actions", err), err


GOAL_ONLY = ("(define (domain walk) (:requirements :probabilistic-effects)\n"
             "  (:predicates (at-end))\n"
             "  (:action try :effect (probabilistic 0.5 (at-end))))\n"
             "(define (problem walk-1) (:domain walk) (:init) (:goal (at-end))\n"
             "  (:goal-reward 1) (:metric maximize (reward)))\n")


def test_a_goal_only_file_at_the_default_horizon_is_told_of_horizon_inf(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    # issue 22 item 4: IPPC-2008 blocksworld p05 ran for 15 minutes at the default horizon 100
    path = tmp_path / "walk.pddl"
    path.write_text(GOAL_ONLY)
    code, out, err = run(capsys, "solve", str(path))
    assert code == 0, err
    lines = out.splitlines()
    notes = [line for line in lines if line.startswith("note:")]
    assert len(notes) == 1 and lines[1] == notes[0]  # once, in the header
    assert "the goal is the only reward" in notes[0] and "--horizon inf" in notes[0]
    (warning,) = run_json(capsys, "solve", str(path))["warnings"]
    assert "--horizon inf" in warning
    for given in (("--horizon", "100"), ("--horizon", "inf"), ("--gamma", "0.9")):
        code, out, err = run(capsys, "solve", str(path), *given)
        assert code == 0 and "note:" not in out and "--horizon inf" not in err, given
    # a step reward is more than the goal: no note
    code, out, _ = run(capsys, "solve", "blocksworld", "p3")
    assert code == 0 and "note:" not in out
    assert run_json(capsys, "solve", "blocksworld", "p3")["warnings"] == []
