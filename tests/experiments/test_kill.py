"""A real SIGKILL of ``experiment`` midway, then the same command again: the records of an
uninterrupted run, and a database that opened all along."""

from __future__ import annotations

import contextlib
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from strips_apprentice.experiments import (
    ResultStore,
    load_experiment,
    process_pool,
    run_experiments,
)

from .conftest import comparable, write_tiny

psutil = pytest.importorskip("psutil")  # installed with distributed (the test extra)
ROOT = Path(__file__).resolve().parents[2]
TRIALS = 30  # 60 trials of about 30 ms: long enough to be killed midway


def _interruptible() -> None:
    """In the child before it runs: Ctrl-C at its default. A suite started in the background
    by a shell without job control (``nohup cmd &``, a CI runner) inherits SIGINT ignored,
    and a Python started so keeps ignoring it, as a background job should; the test is of the
    program's answer to Ctrl-C, so it gives the program a terminal's disposition."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def command(path: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "strips_apprentice", "experiment", str(path), "--out",
            str(out), "--workers", "2", "--no-plot"]


def finished(database: Path) -> int:
    if not database.exists():
        return 0
    try:
        with sqlite3.connect(database, timeout=5) as db:
            return int(db.execute("SELECT count(*) FROM trials").fetchone()[0])
    except sqlite3.OperationalError:  # the tables are not there yet
        return 0


@pytest.mark.slow
def test_sigkill_midway_then_the_same_command_ends_with_the_uninterrupted_records(
        tmp_path: Path) -> None:
    path = write_tiny(tmp_path, TRIALS)
    out = tmp_path / "killed"
    database = out / "results.sqlite"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    # the runner gets SIGKILL (as from the OOM killer or `kill -9`); its workers, left
    # without a parent, must end by themselves
    process = subprocess.Popen(command(path, out), cwd=tmp_path, env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while finished(database) < 3 and time.monotonic() < deadline and \
                process.poll() is None:
            time.sleep(0.005)
        assert process.poll() is None, "the run ended before it could be killed"
        workers = psutil.Process(process.pid).children()
        os.kill(process.pid, signal.SIGKILL)
        process.wait()
        done = finished(database)
        assert process.returncode == -signal.SIGKILL
        assert 3 <= done < 2 * TRIALS, done  # killed midway
        assert len(workers) == 2
        _, alive = psutil.wait_procs(workers, timeout=20)
        assert not alive  # no orphaned worker is left behind
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
    # the database opens and holds whole trials only
    with ResultStore(out) as store:
        trials = store.trials()
        episodes = store.episodes()
    assert len(trials) == done and len(episodes) == 4 * done
    again = subprocess.run(command(path, out), cwd=tmp_path, env=env, capture_output=True,
                           text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    ran = 2 * TRIALS - done
    assert f"{ran} trial{'s' * (ran != 1)} run, {done} already there" in again.stderr
    reference = reference_records(path, tmp_path / "reference")
    with ResultStore(out) as store:
        assert comparable(store.episodes()) == reference


def reference_records(path: Path, out: Path) -> list[dict[str, Any]]:
    with ResultStore(out) as store, process_pool(2) as pool:
        run_experiments([load_experiment(path)], store, pool, show_progress=False)
        return comparable(store.episodes())


@pytest.mark.slow
def test_sigint_stops_with_a_message_and_exit_130_and_the_run_resumes(tmp_path: Path) -> None:
    path = write_tiny(tmp_path, TRIALS)
    out = tmp_path / "interrupted"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    process = subprocess.Popen(command(path, out), cwd=tmp_path, env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               start_new_session=True, preexec_fn=_interruptible)
    try:
        deadline = time.monotonic() + 60
        while finished(out / "results.sqlite") < 3 and time.monotonic() < deadline and \
                process.poll() is None:
            time.sleep(0.005)
        assert process.poll() is None, "the run ended before it could be interrupted"
        process.send_signal(signal.SIGINT)  # Ctrl-C, to the runner alone
        _, stderr = process.communicate(timeout=60)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 130, stderr
    done = finished(out / "results.sqlite")
    assert f"interrupted: {done} of {2 * TRIALS} trials are in" in stderr
    assert "Traceback" not in stderr
    again = subprocess.run(command(path, out), cwd=tmp_path, env=env, capture_output=True,
                           text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    ran = 2 * TRIALS - done
    assert f"{ran} trial{'s' * (ran != 1)} run, {done} already there" in again.stderr
