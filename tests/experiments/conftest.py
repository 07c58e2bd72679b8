"""A tiny experiment (3 blocks, few episodes) and its uninterrupted results, shared by the
experiment tests."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from strips_apprentice.experiments import ResultStore, process_pool, run_experiments
from strips_apprentice.experiments.spec import load_experiment

TINY = """\
name = "tiny"
domain = "blocksworld"
problems = ["p3"]
teacher = "half-unreliable"
episodes = 4
trials = {trials}
seed = 7

[protocol]
protocol = "value"
epsilon = 1.0
k = 2

[agents.mbp]
[agents.kwik-mbp]
"""


def write_tiny(folder: Path, trials: int = 3) -> Path:
    path = folder / "tiny.toml"
    path.write_text(TINY.format(trials=trials), encoding="utf-8")
    return path


def comparable(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Episode rows without their wall-clock seconds (the only field that may differ)."""
    return [{k: v for k, v in row.items() if k != "seconds"} for row in rows]


@pytest.fixture(scope="session")
def tiny_results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder of the tiny experiment's results, from one uninterrupted run on a pool of 2
    processes (read it, do not write to it)."""
    folder = tmp_path_factory.mktemp("tiny-reference")
    experiment = load_experiment(write_tiny(folder))
    with ResultStore(folder / "out") as store, process_pool(2) as pool:
        run_experiments([experiment], store, pool, show_progress=False)
    return folder / "out"


@pytest.fixture(scope="session")
def tiny_reference(tiny_results: Path) -> list[dict[str, Any]]:
    """The tiny experiment's episodes from :func:`tiny_results`."""
    with ResultStore(tiny_results, create=False) as store:
        return comparable(store.episodes())
