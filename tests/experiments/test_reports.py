"""The experiment reports print as one short line, not their per-trial tuples or rows."""

from __future__ import annotations

from pathlib import Path

from strips_apprentice.experiments import ResultStore, load_experiment, run_trial, summarize
from strips_apprentice.experiments.spec import TrialKey

from .conftest import write_tiny


def test_agent_summaries_print_as_one_line(tiny_results: Path) -> None:
    with ResultStore(tiny_results, create=False) as store:
        summaries = summarize(store)
    assert {s.agent for s in summaries} == {"mbp", "kwik-mbp"}
    for summary in summaries:
        text = repr(summary)
        assert "\n" not in text and len(text) < 200, text
        assert text.startswith(f"AgentSummary(tiny p3 {summary.agent}: 3 trials of 4 episodes, "
                               f"{sum(summary.traces)} traces")


def test_a_trial_result_prints_as_one_line(tmp_path: Path) -> None:
    experiment = load_experiment(write_tiny(tmp_path, trials=1))
    result = run_trial(experiment, TrialKey("tiny", "mbp", "p3", 0), "test")
    assert repr(result).startswith("TrialResult(tiny p3 mbp trial 0: 4 episodes, ")
    assert "\n" not in repr(result) and len(repr(result)) < 120
