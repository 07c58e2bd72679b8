"""Results that survive: an SQLite database (WAL) in the output folder.

One transaction per finished trial writes its row in ``trials`` and one row per episode in
``episodes``, so a run killed at any moment (SIGINT or SIGKILL) loses at most the trials in
flight, and the database still opens. Beside the results: every experiment's file text, the
settings it was checked into and the package version, in ``experiments``; ``meta`` holds the
schema version.

Tables (one row per ...):

- ``experiments`` (experiment): ``name``, ``study``, ``path``, ``text`` (the file),
  ``spec`` (JSON of the checked settings, trial count excluded), ``version``, ``registered``.
- ``trials`` (finished trial): ``experiment``, ``agent``, ``problem``, ``trial``, ``seed``
  (the SeedSequence entropy and words), ``seconds``, ``version``, ``finished`` (UTC), and
  ``info`` (JSON: the agent's full settings, m, V_T(s0), states, actions, gamma, horizon,
  the resolved protocol (epsilon a number), the ambiguous observations).
- ``episodes`` (episode of a finished trial): ``experiment``, ``agent``, ``problem``,
  ``trial``, ``episode``, then the :class:`~strips_apprentice.agent.EpisodeRecord` fields
  (``expected_utility`` = U_A(s0), ``agent_value`` = V_A(s0), ``teacher_value`` = V_T(s0),
  ``teacher_in_model`` = U_T(s0), ``trace``, ``trace_steps``, ``return``, ``steps``,
  ``dont_knows`` = K, ``mistakes`` = M, ``pessimistic`` = P, ``replans``,
  ``trace_threshold``, ``undervalued``, ``goal_probability`` = P_A and
  ``teacher_goal_probability`` = P_T (goal-probability protocol), ``told``: what the teacher
  learned of the agent, in numbers), ``theorem_case`` (:mod:`.cases`) and ``seconds``.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from strips_apprentice.errors import ExperimentError
from strips_apprentice.experiments.spec import Experiment
from strips_apprentice.files import display_path

SCHEMA_VERSION = "2"  # 2: the communications' goal_probability, teacher_goal_probability, told
DATABASE = "results.sqlite"
EPISODE_COLUMNS = (
    "experiment", "agent", "problem", "trial", "episode", "expected_utility", "agent_value",
    "teacher_value", "teacher_in_model", "trace", "trace_steps", "return", "steps",
    "dont_knows", "mistakes", "pessimistic", "replans", "trace_threshold", "undervalued",
    "theorem_case", "goal_probability", "teacher_goal_probability", "told", "seconds")

_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS experiments (
    name TEXT PRIMARY KEY, study TEXT, path TEXT NOT NULL, text TEXT NOT NULL,
    spec TEXT NOT NULL, version TEXT NOT NULL, registered TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS trials (
    experiment TEXT NOT NULL REFERENCES experiments(name), agent TEXT NOT NULL,
    problem TEXT NOT NULL, trial INTEGER NOT NULL, seed TEXT NOT NULL, seconds REAL NOT NULL,
    version TEXT NOT NULL, finished TEXT NOT NULL, info TEXT NOT NULL,
    PRIMARY KEY (experiment, agent, problem, trial));
CREATE TABLE IF NOT EXISTS episodes (
    experiment TEXT NOT NULL, agent TEXT NOT NULL, problem TEXT NOT NULL,
    trial INTEGER NOT NULL, episode INTEGER NOT NULL, expected_utility REAL NOT NULL,
    agent_value REAL, teacher_value REAL, teacher_in_model REAL, trace INTEGER NOT NULL,
    trace_steps INTEGER NOT NULL, return REAL NOT NULL, steps INTEGER NOT NULL,
    dont_knows INTEGER NOT NULL, mistakes INTEGER NOT NULL, pessimistic INTEGER NOT NULL,
    replans INTEGER NOT NULL, trace_threshold REAL, undervalued INTEGER NOT NULL,
    theorem_case TEXT, goal_probability REAL, teacher_goal_probability REAL,
    told INTEGER NOT NULL, seconds REAL NOT NULL,
    PRIMARY KEY (experiment, agent, problem, trial, episode),
    FOREIGN KEY (experiment, agent, problem, trial)
        REFERENCES trials(experiment, agent, problem, trial));
INSERT OR IGNORE INTO meta VALUES ('schema', '{SCHEMA_VERSION}');
"""


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


class ResultStore:
    """The database of one output folder (created on first use)."""

    def __init__(self, directory: str | Path, create: bool = True) -> None:
        self.directory = Path(directory)
        self.path = self.directory / DATABASE
        shown = display_path(self.path)
        if not create and not self.path.is_file():
            raise ExperimentError(f"{shown}: no results database (run an experiment with "
                                  f"--out {display_path(self.directory)} first)")
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            self.db = sqlite3.connect(self.path, timeout=30.0)
            self.db.row_factory = sqlite3.Row
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA foreign_keys=ON")
            with self.db:
                self.db.executescript(_SCHEMA)
            schema = self.db.execute("SELECT value FROM meta WHERE key='schema'").fetchone()[0]
        except (OSError, sqlite3.Error) as error:
            raise ExperimentError(f"{shown}: cannot open the results database: {error}") \
                from None
        if schema != SCHEMA_VERSION:
            raise ExperimentError(f"{shown}: results of schema {schema}, this version "
                                  f"reads schema {SCHEMA_VERSION}")

    def close(self) -> None:
        self.db.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ writing
    def register(self, experiment: Experiment, version: str) -> None:
        """Record the experiment, or check that the one already here has the same settings
        (the trial count may differ: more trials extend the results)."""
        spec = experiment.canonical()
        row = self.db.execute("SELECT spec, path FROM experiments WHERE name=?",
                              (experiment.name,)).fetchone()
        if row is not None:
            stored = json.loads(row["spec"])
            if stored != spec:
                changed = sorted(k for k in set(stored) | set(spec)
                                 if stored.get(k) != spec.get(k))
                raise ExperimentError(
                    f"{display_path(self.path)} holds results of experiment "
                    f"'{experiment.name}' with other settings (from {row['path']}; "
                    f"differing: {', '.join(changed)}); use another --out folder, or give "
                    "the experiment another name")
            return
        with self.db:
            self.db.execute("INSERT INTO experiments VALUES (?, ?, ?, ?, ?, ?, ?)",
                            (experiment.name, experiment.study, experiment.path,
                             experiment.text, json.dumps(spec, sort_keys=True), version,
                             _now()))

    def write_trial(self, trial: dict[str, Any], episodes: Iterable[dict[str, Any]]) -> None:
        """One finished trial and its episodes, in one transaction."""
        rows = [tuple(e[c] for c in EPISODE_COLUMNS) for e in episodes]
        marks = ", ".join("?" * len(EPISODE_COLUMNS))
        names = ", ".join(f'"{c}"' for c in EPISODE_COLUMNS)
        with self.db:
            self.db.execute(
                "INSERT INTO trials VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (trial["experiment"], trial["agent"], trial["problem"], trial["trial"],
                 trial["seed"], trial["seconds"], trial["version"], _now(),
                 json.dumps(trial["info"], sort_keys=True)))
            self.db.executemany(f"INSERT INTO episodes ({names}) VALUES ({marks})", rows)

    # ------------------------------------------------------------------ reading
    def finished(self, experiment: str) -> set[tuple[str, str, int]]:
        """(agent, problem, trial) of the finished trials of an experiment."""
        return {(r["agent"], r["problem"], r["trial"]) for r in self.db.execute(
            "SELECT agent, problem, trial FROM trials WHERE experiment=?", (experiment,))}

    def experiments(self) -> list[dict[str, Any]]:
        """The registered experiments, in the order they were registered."""
        return [dict(r) | {"spec": json.loads(r["spec"])} for r in self.db.execute(
            "SELECT * FROM experiments ORDER BY rowid")]

    def trials(self, experiment: str | None = None) -> list[dict[str, Any]]:
        query = "SELECT * FROM trials"
        args: tuple[str, ...] = ()
        if experiment is not None:
            query, args = query + " WHERE experiment=?", (experiment,)
        return [dict(r) | {"info": json.loads(r["info"])} for r in self.db.execute(
            query + " ORDER BY experiment, agent, problem, trial", args)]

    def episodes(self, experiment: str | None = None) -> list[dict[str, Any]]:
        query = "SELECT * FROM episodes"
        args: tuple[str, ...] = ()
        if experiment is not None:
            query, args = query + " WHERE experiment=?", (experiment,)
        return [dict(r) for r in self.db.execute(
            query + " ORDER BY experiment, agent, problem, trial, episode", args)]
