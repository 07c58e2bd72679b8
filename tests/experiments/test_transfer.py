"""Experiment agents that start from saved learners (issue 18): a learners file, or a problem
learned on first; checked keys, and trials that say where their learners came from."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from strips_apprentice.agent import Agent, ProtocolSettings, run
from strips_apprentice.errors import ExperimentError
from strips_apprentice.experiments import load_experiment
from strips_apprentice.experiments.runner import run_trial
from strips_apprentice.experiments.spec import TrialKey

from .conftest import TINY

CARRIED = TINY.format(trials=2).replace('problems = ["p3"]', 'problems = ["p4"]') + """
[agents.kwik-mbp-from-p3]
preset = "kwik-mbp"
pretrain_problem = "p3"
pretrain_episodes = 6
"""


def write(folder: Path, text: str) -> Path:
    path = folder / "exp.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_pretrained_agent_starts_from_what_it_learned_first(tmp_path: Path) -> None:
    experiment = load_experiment(write(tmp_path, CARRIED))
    spec = experiment.agent("kwik-mbp-from-p3")
    assert spec.start == {"pretrain_problem": "p3", "pretrain_episodes": 6}
    carried = run_trial(experiment, TrialKey("tiny", "kwik-mbp-from-p3", "p4", 0), "test")
    fresh = run_trial(experiment, TrialKey("tiny", "kwik-mbp", "p4", 0), "test")
    start = carried.trial["info"]["learners_from"]
    assert start["pretrain_problem"] == "p3" and start["pretrain_episodes"] == 6
    assert [h["problem"] for h in start["learned_on"]] == ["blocksworld-3"]
    assert fresh.trial["info"]["learners_from"] is None
    # the outcome probabilities came with it: KWIK's don't-knows of the first episode are
    # fewer (3 blocks teach MBP too specific a pickup for 4, so both get a trace)
    assert carried.episodes[0]["dont_knows"] < fresh.episodes[0]["dont_knows"], (
        carried.episodes[0], fresh.episodes[0])
    # the same pretraining for every trial's repetition: a pure function of the trial
    again = run_trial(experiment, TrialKey("tiny", "kwik-mbp-from-p3", "p4", 0), "test")
    assert [r["return"] for r in again.episodes] == [r["return"] for r in carried.episodes]


def test_a_learners_file_is_read_beside_the_experiment(tmp_path: Path) -> None:
    from strips_apprentice.agent import AgentSettings, LearningEnvironment, Teacher
    from strips_apprentice.language import load, load_teacher

    loaded = load("blocksworld", "p3")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, 1.0, 100.0)
    agent = Agent(env, AgentSettings.preset("mbp"))
    run(agent, Teacher(env, load_teacher("half-unreliable", loaded)),
        ProtocolSettings("value", 1.0, 2), 4, np.random.default_rng(0))
    agent.save_learners(tmp_path / "p3.json")
    text = TINY.format(trials=1).replace('[agents.mbp]', '[agents.mbp]\nload_learners = "p3.json"')
    experiment = load_experiment(write(tmp_path, text))
    result = run_trial(experiment, TrialKey("tiny", "mbp", "p3", 0), "test")
    start = result.trial["info"]["learners_from"]
    assert start["file"] == str((tmp_path / "p3.json").resolve())
    assert start["learned_on"][0]["observed_steps"] == agent.counts.steps


@pytest.mark.parametrize(("extra", "expected"), [
    ('load_learners = "none.json"', "key 'agents.kwik-mbp.load_learners': no learners file"),
    ('pretrain_problem = "p3"', "pretrain_problem and pretrain_episodes go together"),
    ('pretrain_problem = "p3"\npretrain_episodes = 0',
     "key 'agents.kwik-mbp.pretrain_episodes': expected a positive number"),
    ('pretrain_episodes = "many"', "expected an integer, not a string"),
    ('pretrain_problem = "p3"\npretrain_episodes = 2\nload_learners = "x"', "not both"),
    ('pretrain_problm = "p3"', "did you mean 'pretrain_problem'?"),
])
def test_transfer_keys_are_checked(tmp_path: Path, extra: str, expected: str) -> None:
    text = TINY.format(trials=1).replace("[agents.kwik-mbp]", f"[agents.kwik-mbp]\n{extra}")
    with pytest.raises(ExperimentError) as caught:
        load_experiment(write(tmp_path, text))
    assert expected in str(caught.value)


def test_agents_without_transfer_keep_the_canonical_form_of_before(tmp_path: Path) -> None:
    """Results databases written before these keys existed still resume."""
    experiment = load_experiment(write(tmp_path, TINY.format(trials=1)))
    assert all("transfer" not in a for a in experiment.canonical()["agents"])
    carried = load_experiment(write(tmp_path, CARRIED))
    assert any("transfer" in a for a in carried.canonical()["agents"])


def test_the_shipped_transfer_study_is_what_docs_transfer_describes() -> None:
    from strips_apprentice.experiments import study_files

    (path,) = study_files("transfer")
    experiment = load_experiment(path)
    assert experiment.problem_ids == ("p5", "p6") and experiment.episodes == 30
    assert experiment.protocol_settings() == ProtocolSettings("value", 1.0, 2.0)
    carried = {a.label: a.start for a in experiment.agents if a.start}
    assert carried == {f"{name}-from-p4": {"pretrain_problem": "p4", "pretrain_episodes": 30}
                       for name in ("kwik-mbp", "mbp", "kwik")}
    assert {a.label for a in experiment.agents} - set(carried) == {"kwik-mbp", "mbp", "kwik"}
