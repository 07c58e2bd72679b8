"""The README's promises: its library example runs, its set-up commands are the ones CI runs, and
the JSON keys it lists are the ones the CLI prints."""

from __future__ import annotations

import contextlib
import io
import json
import re
import shlex
from pathlib import Path

import pytest

from strips_apprentice.cli import main
from strips_apprentice.resources import shipped_domains

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def section(title: str) -> str:
    """The text of the ``## title`` section, up to the next heading of the same level."""
    match = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", README, flags=re.M | re.S)
    assert match, f"README has no '## {title}' section"
    return match.group(1)


def code_blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", text, flags=re.M | re.S)


def run_block(code: str, where: str) -> list[str]:
    """The lines a README code block prints (run in a namespace of its own)."""
    out = io.StringIO()
    namespace: dict[str, object] = {"__name__": "readme_example"}
    with contextlib.redirect_stdout(out):
        exec(compile(code, where, "exec"), namespace)  # noqa: S102
    return out.getvalue().splitlines()


def test_every_library_block_runs(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    blocks = code_blocks(section("Library"), "python")
    assert len(blocks) == 3  # a new block needs its own checks below
    monkeypatch.chdir(tmp_path)  # shipped names must work from any directory
    first, solved, experiments = (run_block(code, f"README.md:Library block {i}")
                                  for i, code in enumerate(blocks, start=1))
    check_the_layered_example(first)
    # the report's repr is the one line the comment shows, not its arrays
    (line,) = solved
    shown = re.search(r"print\(report\)  # (.*)\.\.\.$", blocks[1], flags=re.M)
    assert shown and line.startswith(shown.group(1))
    # the experiment ran, was summarised and drawn in the format of the suffix
    assert any(re.search(r"\bkwik-mbp\b", line) for line in experiments)
    assert (tmp_path / "results/small/small.svg").read_bytes().startswith(b"<?xml")


def check_the_layered_example(lines: list[str]) -> None:
    assert len(lines) == 2
    # V*(s0) of blocksworld p4 is -10 (8 moves of success 0.8) and its best first action
    value, action = lines[0].split(" ", 1)
    assert float(value) == pytest.approx(-10.0)
    assert action == "(pickup b1 b4)"
    mean_return, goal_rate = map(float, lines[1].split())
    assert -12 < mean_return < -8 and goal_rate == 1.0


def shell_commands() -> list[str]:
    return [block.strip() for block in code_blocks(README, "sh")]


def test_the_first_two_shell_commands() -> None:
    commands = shell_commands()
    assert len(commands) >= 2
    install_and_solve, install_and_test = commands[:2]
    # the first installs the package and solves a shipped problem that exists
    words = shlex.split(install_and_solve.replace("&&", " && "))
    assert "install" in words and "." in words
    tail = words[words.index("strips_apprentice") + 1:]
    assert tail[0] == "solve"
    domain, problem = tail[1], tail[2]
    assert domain in shipped_domains()
    assert (shipped_domains()[domain] / f"{problem}.pddl").is_file()
    # the second installs the test extra and runs pytest
    assert '".[test]"' in install_and_test and "-m pytest" in install_and_test


def test_the_test_command_is_what_ci_runs_verbatim() -> None:
    install_and_test = shell_commands()[1]
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert install_and_test in ci.splitlines()


def test_the_json_keys_the_readme_lists_are_printed(capsys: pytest.CaptureFixture[str]) -> None:
    bullet = next(line for line in section("Command line").split("\n- ")
                  if "--format json" in line)
    listed = set(re.findall(r"`([a-z_]+)`", bullet.split("--format json", 1)[1]))
    assert {"states", "value", "first_action", "mean_return"} <= listed
    assert main(["solve", "gridworld", "p3", "--simulate", "10", "--format", "json"]) == 0
    printed = set(json.loads(capsys.readouterr().out))
    assert listed <= printed, listed - printed


def test_the_shipped_domains_table_matches_the_folders() -> None:
    table = section("Shipped domains")
    named = set(re.findall(r"^\| `([a-z-]+)` \|", table, flags=re.M))
    assert named == set(shipped_domains())


@pytest.mark.parametrize("command", ["experiment", "plot", "generate"])
def test_the_usage_lines_name_every_option(command: str) -> None:
    from strips_apprentice.cli import build_parser

    (usage,) = code_blocks(section("Command line"), "")
    start = usage.index(f"python -m strips_apprentice {command} ")
    end = usage.find("python -m strips_apprentice ", start + 1)
    shown = usage[start:end if end >= 0 else None]
    parser = build_parser("python -m strips_apprentice")
    sub = next(a for a in parser._subparsers._actions  # type: ignore[union-attr]
               if a.choices and command in a.choices).choices[command]
    options = {max(a.option_strings, key=len) for a in sub._actions if a.option_strings}
    missing = {o for o in options - {"--help", "--debug"}
               if not re.search(rf"(?<![\w-]){re.escape(o)}(?![\w-])", shown)
               and not any(re.search(rf"(?<![\w-]){re.escape(s)}(?![\w-])", shown)
                           for a in sub._actions if o in a.option_strings
                           for s in a.option_strings)}
    assert not missing, missing
