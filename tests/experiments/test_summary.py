"""The summary judges each trial with the settings its run resolved (issue 17, item 4): a file
that omits epsilon runs with 10% of the value range, and the summary must use that, not a
default of its own."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

from strips_apprentice.experiments import ResultStore, load_experiment, run_experiments
from strips_apprentice.experiments.summary import summarize, trial_settings

NO_EPSILON = """\
name = "no-epsilon"
domain = "blocksworld"
problems = ["p3"]
teacher = "half-unreliable"
episodes = 20
trials = 2
seed = 11

[protocol]
protocol = "value"

[agents.kwik-mbp]
explore_dead_ends = true
"""


class _Inline:
    """A sequential executor: the trials run here, in order."""

    def submit(self, fn, *args):  # type: ignore[no-untyped-def]
        import concurrent.futures as cf

        future: cf.Future[object] = cf.Future()
        future.set_result(fn(*args))
        return future


def test_a_file_without_epsilon_is_summarized_with_the_resolved_one(tmp_path: Path) -> None:
    path = tmp_path / "no-epsilon.toml"
    path.write_text(NO_EPSILON, encoding="utf-8")
    experiment = load_experiment(path)
    out = tmp_path / "out"
    with ResultStore(out) as store:
        run_experiments([experiment], store, _Inline(), show_progress=False)  # type: ignore
        trials = store.trials()
        rows = store.episodes()
        (summary,) = summarize(store)
    epsilon = trials[0]["info"]["protocol"]["epsilon"]
    assert epsilon > 1.5  # 10% of the value range, far from the old default 1.0
    assert trials[0]["info"]["ambiguous"] == {"outcomes": 0, "rewards": 0}
    assert summary.violations == ()  # the traces were decided with that epsilon
    below = [sum(1 for r in rows if r["trial"] == t["trial"]
                 and r["agent_value"] < r["teacher_value"] - epsilon) for t in trials]
    assert list(summary.below) == below
    assert any(r["trace"] for r in rows)

    # a database whose trials lack the resolved protocol: recovered from the thresholds
    db = sqlite3.connect(out / "results.sqlite")
    for t in trials:
        info = dict(t["info"])
        info.pop("protocol")
        db.execute("UPDATE trials SET info=? WHERE trial=?", (json.dumps(info), t["trial"]))
    db.commit()
    db.close()
    with ResultStore(out) as store:
        (again,) = summarize(store)
        recovered = trial_settings(store.trials()[0], [r for r in rows if r["trial"] ==
                                                       trials[0]["trial"]])
    assert abs(recovered.epsilon - epsilon) < 1e-9 and recovered.k == 2.0
    assert again.below == summary.below and again.violations == ()
