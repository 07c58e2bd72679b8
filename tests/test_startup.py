"""Start-up (issue 19): ``solve`` imports only the layers it uses, and the program's parser built
for one command reads and helps exactly as the whole one."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from strips_apprentice.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]

NOT_FOR_SOLVE = ("strips_apprentice.agent", "strips_apprentice.learning",
                 "strips_apprentice.experiments", "strips_apprentice.gym", "matplotlib",
                 "networkx", "dask", "gymnasium", "tomllib", "sqlite3", "tqdm", "lark",
                 "logging", "difflib", "tempfile")
"""Modules ``solve`` does without: the layers above planning, what only they need, tqdm off a
terminal (no bar is drawn), lark itself (the parser is lark's stand-alone one, generated into
``language/ppddl_parser.py``, its logger one that imports no logging), difflib where no name is
misspelt and tempfile where no file is written."""

NOT_DRAWN = ("numpy.ma", "numpy.random")
"""What a solve that draws nothing does without: ``numpy.random`` (10 ms; JSON with no
``--simulate``) and ``numpy.ma`` (13 ms, which ``np.unique``'s first call imports)."""


def imported_by(script: str, *argv: str) -> dict[str, object]:
    """Run ``script`` in a fresh interpreter (with ``argv`` as its arguments); it prints one
    JSON line last."""
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(script), *argv], cwd=ROOT,
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    result: dict[str, object] = json.loads(done.stdout.splitlines()[-1])
    return result


SOLVE_IN_PROCESS = """
    import contextlib, io, json, sys
    from strips_apprentice.cli import main
    argv = sys.argv[1:]
    with contextlib.redirect_stdout(io.StringIO()) as out:
        if argv[0] == "--as-script":  # the installed script: main() reads sys.argv
            sys.argv = ["strips-apprentice", *argv[1:]]
            status = main()
        else:
            status = main(argv)
    print(json.dumps({"status": status, "report": json.loads(out.getvalue()),
                      "modules": sorted(sys.modules)}))
"""


@pytest.mark.parametrize(("argv", "without"), [
    (("solve", "blocksworld", "p3", "--format", "json"), ("scipy", *NOT_DRAWN)),
    (("--as-script", "solve", "blocksworld", "p3", "--format", "json"), ("scipy", *NOT_DRAWN)),
    (("solve", "blocksworld", "p3", "--horizon", "inf", "--gamma", "0.9", "--planner", "lrtdp",
      "--format", "json"), ("scipy", "numpy.ma")),  # LRTDP's trials draw
    (("solve", "blocksworld", "p3", "--horizon", "inf", "--gamma", "0.9", "--planner", "lao",
      "--format", "json"), ("scipy", *NOT_DRAWN)),
], ids=("main(argv)", "main() as the script", "lrtdp", "lao"))
def test_solve_does_not_import_the_agent_learning_or_experiments_layers(
        argv: tuple[str, ...], without: tuple[str, ...]) -> None:
    result = imported_by(SOLVE_IN_PROCESS, *argv)
    report = result["report"]
    assert result["status"] == 0 and isinstance(report, dict)
    assert report["problem"] == "blocksworld-3" and report["first_action"]
    modules = result["modules"]
    assert isinstance(modules, list)
    unwanted = [m for m in modules if any(m == u or m.startswith(u + ".")
                                          for u in NOT_FOR_SOLVE + without)]
    assert unwanted == []
    assert "strips_apprentice.cli.solve" in modules  # it did run solve
    assert "strips_apprentice.cli.learn" not in modules


def test_solve_in_a_fresh_process_where_the_initial_state_is_the_goal() -> None:
    """No state-action pair at all: the backups' products are numpy's (no scipy imported),
    where np.bincount of nothing gave int64 (a crash in ``q += reward``, found by solving
    every corpus file with no options)."""
    zeno = ROOT / "tests" / "fixtures" / "ippc" / "ippc2006" / "zenotravel"
    result = imported_by(SOLVE_IN_PROCESS, "solve", str(zeno / "domain.pddl"),
                         str(zeno / "p01.pddl"), "--format", "json")
    report = result["report"]
    assert result["status"] == 0 and isinstance(report, dict)
    assert report["value"] == 0 and report["first_action"] is None
    assert "scipy.sparse" not in result["modules"]  # type: ignore[operator]


def test_learn_still_imports_what_it_needs() -> None:
    script = """
        import json, sys
        from strips_apprentice.cli import build_parser
        build_parser(only="learn").parse_args(["learn", "blocksworld", "p3", "--agent", "mbp"])
        print(json.dumps({"modules": sorted(sys.modules)}))
    """
    modules = imported_by(script)["modules"]
    assert isinstance(modules, list) and "strips_apprentice.agent" in modules


@pytest.mark.parametrize("command", ["solve", "learn", "teach", "check", "generate",
                                     "experiment", "plot"])
def test_the_parser_of_one_command_helps_and_reads_as_the_whole_one(command: str) -> None:
    whole = build_parser("prog")
    alone = build_parser("prog", only=command)
    assert alone.format_help() == whole.format_help()  # the program's help lists every command

    def sub(parser: object) -> object:
        (action,) = [a for a in parser._actions  # type: ignore[attr-defined]
                     if a.__class__.__name__ == "_SubParsersAction"]
        return action.choices[command]

    assert sub(alone).format_help() == sub(whole).format_help()  # type: ignore[attr-defined]


BLAS_AT_NUMPY_IMPORT = """
    import contextlib, io, json, os, runpy, sys
    seen = []

    class Finder:  # the environment as numpy's import finds it
        def find_spec(self, name, path=None, target=None):
            if name == "numpy" and not seen:
                seen.append(os.environ.get("OPENBLAS_NUM_THREADS"))

    sys.meta_path.insert(0, Finder())
    sys.argv = ["strips-apprentice", "solve", "blocksworld", "p3", "--format", "json"]
    with contextlib.redirect_stdout(io.StringIO()):
        if os.environ.get("AS_LIBRARY"):
            from strips_apprentice.cli import main
            status = main(sys.argv[1:])
        else:
            try:
                runpy.run_module("strips_apprentice", run_name="__main__", alter_sys=True)
            except SystemExit as stop:
                status = stop.code
    print(json.dumps({"status": status, "blas": seen[0]}))
"""


@pytest.mark.parametrize(("given", "as_library", "expected"), [
    (None, False, "1"), ("2", False, "2"), (None, True, None)],
    ids=("the program", "the environment's count kept", "a library call"))
def test_the_program_starts_numpy_with_one_blas_thread_unless_told(
        given: str | None, as_library: bool, expected: str | None,
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    if given is not None:
        monkeypatch.setenv("OPENBLAS_NUM_THREADS", given)
    if as_library:
        monkeypatch.setenv("AS_LIBRARY", "1")
    result = imported_by(BLAS_AT_NUMPY_IMPORT)
    assert result == {"status": 0, "blas": expected}
