"""Running: the same records whatever executor and however many workers; finished trials are
skipped; a database of other settings is refused; every episode gets its case of Theorem 2."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

from strips_apprentice.errors import ExperimentError
from strips_apprentice.experiments import (
    CASES,
    ResultStore,
    dask_executor,
    load_experiment,
    process_pool,
    run_experiments,
    theorem_violations,
)
from strips_apprentice.experiments.runner import worker_memory_budget
from strips_apprentice.grounding.budget import DEFAULT_SHARE, default_max_memory

from .conftest import comparable, write_tiny


def total_memory() -> int:
    return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def run_into(folder: Path, executor: Any, trials: int = 3) -> list[dict[str, Any]]:
    experiment = load_experiment(write_tiny(folder, trials))
    with ResultStore(folder / "out") as store:
        run_experiments([experiment], store, executor, show_progress=False)
        return comparable(store.episodes())


def test_a_local_dask_cluster_gives_the_records_of_a_process_pool(
        tmp_path: Path, tiny_reference: list[dict[str, Any]]) -> None:
    with dask_executor(local_workers=2) as executor:
        assert run_into(tmp_path, executor) == tiny_reference
        # each worker's memory budget: the default share of its own limit (a local
        # cluster divides the machine's memory between its workers)
        budget = executor.submit(worker_memory_budget).result()
        assert budget is not None and 0 < budget <= DEFAULT_SHARE * total_memory() / 2 * 1.01


def test_process_pool_workers_share_the_default_memory_budget() -> None:
    """Side by side, the workers of a pool divide the default budget rather than each taking
    it whole; the calling process keeps the default (None)."""
    assert worker_memory_budget() is None
    whole = default_max_memory()
    with process_pool(2) as pool:
        budgets = {pool.submit(worker_memory_budget).result() for _ in range(4)}
    assert all(b is not None and 0.8 * whole / 2 <= b <= 1.2 * whole / 2 for b in budgets)


def test_one_worker_gives_the_records_of_two(tmp_path: Path,
                                             tiny_reference: list[dict[str, Any]]) -> None:
    with process_pool(1) as pool:
        assert run_into(tmp_path, pool) == tiny_reference


def test_the_records_are_whole_and_differ_between_trials(
        tiny_reference: list[dict[str, Any]]) -> None:
    assert len(tiny_reference) == 2 * 3 * 4  # agents x trials x episodes
    by_trial: dict[tuple[str, int], list[tuple[Any, ...]]] = {}
    for row in tiny_reference:
        by_trial.setdefault((row["agent"], row["trial"]), []).append(
            (row["trace_steps"], row["dont_knows"], row["mistakes"], row["expected_utility"]))
        assert row["theorem_case"] in CASES
        assert row["agent_value"] is not None and row["teacher_value"] == pytest.approx(-8.0)
        assert (row["trace_steps"] > 0) == bool(row["trace"])
    assert all(len(v) == 4 for v in by_trial.values())
    # seeded per trial: not every trial of an agent is the same
    for agent in ("mbp", "kwik-mbp"):
        assert len({tuple(by_trial[(agent, t)]) for t in range(3)}) > 1
    assert theorem_violations(tiny_reference, "value", 1.0, 2.0) == []


def test_a_second_run_skips_finished_trials_and_more_trials_extend(
        tmp_path: Path, tiny_reference: list[dict[str, Any]]) -> None:
    with process_pool(2) as pool:
        first = run_into(tmp_path, pool, trials=2)
        assert first == [r for r in tiny_reference if r["trial"] < 2]
        experiment = load_experiment(write_tiny(tmp_path, 3))
        with ResultStore(tmp_path / "out") as store:
            summary = run_experiments([experiment], store, pool, show_progress=False)
            assert (summary.total, summary.skipped, summary.ran) == (6, 4, 2)
            assert comparable(store.episodes()) == tiny_reference
            again = run_experiments([experiment], store, pool, show_progress=False)
            assert (again.skipped, again.ran) == (6, 0)


def test_a_database_of_other_settings_is_refused(tmp_path: Path) -> None:
    path = write_tiny(tmp_path, 1)
    with ResultStore(tmp_path / "out") as store, process_pool(1) as pool:
        run_experiments([load_experiment(path)], store, pool, show_progress=False)
        path.write_text(path.read_text().replace("episodes = 4", "episodes = 5"))
        with pytest.raises(ExperimentError, match="other settings.*differing: .*episodes"):
            run_experiments([load_experiment(path)], store, pool, show_progress=False)


def test_theorem_violations_are_found() -> None:
    row = {"agent": "a", "problem": "p", "trial": 0, "episode": 1, "expected_utility": -20.0,
           "agent_value": -20.0, "teacher_value": -16.0, "teacher_in_model": -20.0,
           "trace": 0, "theorem_case": "explain-no-trace"}
    found = theorem_violations([row], "value", 1.0, 2.0)
    assert any("line-8" in v for v in found) and any("explain" in v for v in found)
    traced = row | {"trace": 1, "teacher_in_model": -15.9, "theorem_case": "explain-trace"}
    assert [v for v in theorem_violations([traced], "value", 1.0, 2.0)
            if "Definition 5" in v]
