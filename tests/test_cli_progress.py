"""Progress on long work (issue 11, item 3): the hooks of the grounder and the planners, the
phase line of ``solve`` on a terminal (a pseudo-terminal here) and nowhere else, and ``learn``'s
rows above its bar."""

from __future__ import annotations

import fcntl
import io
import os
import pty
import re
import select
import struct
import subprocess
import sys
import termios
import threading
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import load
from strips_apprentice.cli import main
from strips_apprentice.grounding import ground, reachable_mdp
from strips_apprentice.planning import backward_induction, value_iteration
from strips_apprentice.progress import Phases

ROOT = Path(__file__).resolve().parents[1]


def _p4_mdp():  # type: ignore[no-untyped-def]
    loaded = load("blocksworld", "p4")
    return reachable_mdp(ground(loaded.domain, loaded.require_problem()))


def test_reachable_mdp_reports_the_states_found_layer_by_layer() -> None:
    loaded = load("blocksworld", "p4")
    task = ground(loaded.domain, loaded.require_problem())
    counts: list[int] = []
    found = reachable_mdp(task, progress=counts.append)
    assert len(counts) >= found.depth >= 2  # at least once per layer
    assert counts == sorted(counts) and counts[-1] == found.mdp.n_states


def test_value_iteration_reports_every_sweep_with_its_residual() -> None:
    mdp = _p4_mdp().mdp
    calls: list[tuple[int, float]] = []
    solution = value_iteration(mdp, 0.9, progress=lambda i, r: calls.append((i, r)))
    assert [i for i, _ in calls] == list(range(1, solution.iterations + 1))
    assert calls[-1][1] == solution.residual and calls[0][1] > calls[-1][1]
    # no hook, same values
    assert np.array_equal(value_iteration(mdp, 0.9).values, solution.values)


def test_backward_induction_reports_every_backup_with_its_residual() -> None:
    mdp = _p4_mdp().mdp
    calls: list[tuple[int, float]] = []
    solution = backward_induction(mdp, 100, progress=lambda i, r: calls.append((i, r)))
    assert [i for i, _ in calls] == list(range(1, solution.iterations + 1))
    assert solution.iterations < 100 and calls[-1][1] == 0.0  # stopped: nothing changed
    assert all(r > 0 for _, r in calls[:-1])


def test_phases_show_counts_and_residuals_and_nothing_when_disabled(
        monkeypatch: pytest.MonkeyPatch) -> None:
    screen = io.StringIO()
    monkeypatch.setattr(sys, "stderr", screen)
    with Phases(enabled=True) as phases:
        phases.phase("reachable states", "{n:,} found")
        phases.count(12_345)
        phases._bar.refresh()  # type: ignore[union-attr]  # not waiting the redraw interval
        phases.phase("planning", "backup {n:,}", 100)
        phases.sweep(7, 0.125)
        phases._bar.refresh()  # type: ignore[union-attr]
    shown = screen.getvalue()
    assert "reachable states: 0 found" in shown  # at once, before the first count
    assert "reachable states: 12,345 found" in shown
    assert "planning: backup 7 of 100, residual 0.125" in shown
    screen.seek(0)
    screen.truncate()
    with Phases(enabled=False) as quiet:
        quiet.phase("grounding")
        quiet.count(5)
        quiet.sweep(1, 0.5)
    assert screen.getvalue() == ""


def test_no_progress_without_a_terminal(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["solve", "blocksworld", "p4", "--horizon", "inf", "--gamma", "0.9"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and "sweep" not in out and "\r" not in out
    assert main(["learn", "blocksworld", "p3", "--episodes", "2"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and "\r" not in out


def on_a_terminal(*argv: str) -> str:
    """Run the CLI with stdout and stderr on one pseudo-terminal (120 columns); its raw bytes.
    Every bar redraws at every update (``TQDM_MININTERVAL=0``, tqdm >= 4.66)."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
    process = subprocess.Popen([sys.executable, "-m", "strips_apprentice", *argv], cwd=ROOT,
                               stdin=subprocess.DEVNULL, stdout=slave, stderr=slave,
                               env={**os.environ, "TQDM_MININTERVAL": "0"})
    os.close(slave)
    chunks = []
    while True:
        ready, _, _ = select.select([master], [], [], 60)
        if not ready:
            process.kill()
            raise AssertionError("no output for 60 s")
        try:
            chunk = os.read(master, 65536)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(master)
    assert process.wait(60) == 0
    return b"".join(chunks).decode("utf-8", errors="replace")


def _lines(raw: str) -> list[str]:
    """The terminal's lines (it ends each with CR LF); a CR inside one returns to its start."""
    return [line.removesuffix("\r") for line in raw.split("\n")]


def test_solve_on_a_terminal_shows_the_header_at_once_then_each_phase() -> None:
    raw = on_a_terminal("solve", "blocksworld", "p4")
    header = raw.index("domain blocksworld, problem blocksworld-4")
    assert raw.index("parsing ...") < header < raw.index("grounding ...")
    assert raw.index("grounding ...") < raw.index("reachable states: ") < raw.index(
        "planning: backup ") < raw.index("grounding:    ")  # the report after the phases
    assert re.search(r"planning: backup \d+ of 100", raw)
    # each phase line is cleared: what stays on the screen is the report alone
    visible = [line.rsplit("\r", 1)[-1].rstrip() for line in _lines(raw)]
    assert visible[0] == "domain blocksworld, problem blocksworld-4 " \
        "(domains/blocksworld/p4.pddl)"
    assert visible[1].startswith("grounding:    ")


def test_learn_prints_its_rows_above_the_bar_on_a_terminal() -> None:
    raw = on_a_terminal("learn", "blocksworld", "p3", "--episodes", "12")
    assert "episodes:" in raw and "12/12" in raw  # the bar was there
    # the set-up's phases, each shown until the next (cleared before the header)
    assert raw.index("building the learning environment") < raw.index("planning the teacher")
    visible = [line.rsplit("\r", 1)[-1] for line in _lines(raw)]
    assert visible[0].startswith(  # not the bar's
        "domain blocksworld, problem blocksworld-3 (domains/blocksworld/p3.pddl): ")
    rows = [line for line in visible if re.match(r"^\s+\d+\s+-?[\d.]+\s", line)]
    # every row whole, at the start of its line (before: after the bar's text)
    assert [int(row.split()[0]) for row in rows] == list(range(1, 13))
    assert all(len(row.split()) == 9 for row in rows)


def test_off_a_terminal_a_long_phase_logs_its_count_and_memory() -> None:
    log = io.StringIO()
    with Phases(enabled=False, interval=0.01, stream=log, command="solve") as phases:
        phases.phase("reachable states", "{n:,} found")
        phases.count(12_345)
        for _ in range(500):  # until the logging thread has written a line (it must)
            if "12,345" in log.getvalue():
                break
            threading.Event().wait(0.01)
    lines = log.getvalue().splitlines()
    assert lines and lines[-1].startswith("solve: reachable states: 12,345 found; ")
    assert "MiB held" in lines[-1]
    written = len(lines)
    threading.Event().wait(0.05)
    assert len(log.getvalue().splitlines()) == written  # closed: the thread has stopped


def test_quiet_logs_nothing_and_a_short_run_logs_nothing(
        capsys: pytest.CaptureFixture[str]) -> None:
    quiet = Phases(enabled=False, log=False, interval=0.01)
    quiet.phase("grounding")
    threading.Event().wait(0.05)
    quiet.close()
    assert main(["solve", "blocksworld", "p3", "--quiet"]) == 0
    _, err = capsys.readouterr()
    assert err == ""
