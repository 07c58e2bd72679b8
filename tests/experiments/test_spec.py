"""Experiment files: the shipped ones load; errors name the file, the line, the key and a close
name; settings pass through to the library's dataclasses generically; seeds are stable."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice.agent import AgentSettings, ProtocolSettings
from strips_apprentice.errors import ExperimentError, StripsApprenticeError
from strips_apprentice.experiments import (
    TrialKey,
    load_experiment,
    shipped_experiments,
    study_files,
)
from strips_apprentice.experiments.spec import name_key

from .conftest import TINY

SHIPPED = shipped_experiments()


@pytest.mark.parametrize("path", SHIPPED, ids=[f"{p.parent.parent.name}/{p.name}"
                                               for p in SHIPPED])
def test_shipped_experiments_load(path: Path) -> None:
    experiment = load_experiment(path)
    assert experiment.trials >= 1 and experiment.agents
    for agent in experiment.agents:
        assert isinstance(agent.settings(), AgentSettings)
    assert isinstance(experiment.protocol_settings(), ProtocolSettings)


def test_figure2_is_kwik_mbp_and_kwik_mbp_with_30_trials_at_4_and_5_blocks() -> None:
    files = study_files("figure2")
    experiments = [load_experiment(f) for f in files]
    blocks = [e for e in experiments if "blocksworld" in e.name]
    assert sorted(p for e in blocks for p in e.problem_ids) == ["p4", "p5"]
    for e in blocks:
        assert [a.label for a in e.agents] == ["kwik", "mbp", "kwik-mbp"]
        assert e.trials == 30
        assert e.protocol_settings() == ProtocolSettings("value", 1.0, 2.0)
        assert e.teacher == "half-unreliable"


def load_text(tmp_path: Path, text: str) -> object:
    path = tmp_path / "exp.toml"
    path.write_text(text, encoding="utf-8")
    return load_experiment(path)


def error_of(tmp_path: Path, text: str) -> str:
    with pytest.raises(ExperimentError) as caught:
        load_text(tmp_path, text)
    return str(caught.value)


def tiny(**replace: str) -> str:
    text = TINY.format(trials=3)
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


def test_agent_settings_and_environment_keys_pass_through(tmp_path: Path) -> None:
    text = tiny(**{"[agents.kwik-mbp]": "[agents.fast]\npreset = \"kwik-mbp\"\nsamples = 9\n"
                   "replan_every_step = true\nepsilon_t = 1\nepisodes = 2\n\n[environment]\n"
                   "rmax = 0.5"})
    experiment = load_text(tmp_path, text)
    fast = experiment.agent("fast")  # type: ignore[attr-defined]
    settings = fast.settings()
    assert (settings.preconditions, settings.outcomes) == ("mbp", "kwik")  # the preset's
    assert settings.samples == 9 and settings.replan_every_step
    assert settings.epsilon_t == 1.0 and isinstance(settings.epsilon_t, float)
    assert fast.episodes == 2 and experiment.agent("mbp").episodes == 4  # type: ignore
    assert dict(experiment.environment) == {"rmax": 0.5}  # type: ignore[attr-defined]


def test_every_agent_settings_field_is_accepted(tmp_path: Path) -> None:
    # what the library adds to AgentSettings is accepted without a change here
    for f in dataclasses.fields(AgentSettings):
        value = getattr(AgentSettings(), f.name)
        if value is None or isinstance(value, str):
            continue
        literal = str(value).lower() if isinstance(value, bool) else repr(value)
        load_text(tmp_path, tiny(**{"[agents.mbp]": f"[agents.mbp]\n{f.name} = {literal}"}))


@pytest.mark.parametrize(("replace", "expected"), [
    ({"episodes = 4": "episode = 4"},
     ["exp.toml:5:1: error: key 'episode': unknown key 'episode'", "did you mean 'episodes'?"]),
    ({"[agents.mbp]": "[agents.mbp]\nkwik_sise = 3"},
     ["exp.toml:15:1: error: key 'agents.mbp.kwik_sise'", "did you mean 'kwik_size'?"]),
    ({"[agents.kwik-mbp]": "[agents.kwik-mpb]"},
     ["exp.toml:15:9: error: key 'agents.kwik-mpb': unknown agent preset 'kwik-mpb'",
      "did you mean 'kwik-mbp'?"]),
    ({"[agents.mbp]": "[agents.mbp]\npreset = \"kwk\""},
     ["key 'agents.mbp.preset'", "did you mean 'kwik'?"]),
    ({"[agents.mbp]": "[agents.mbp]\nsamples = \"many\""},
     ["key 'agents.mbp.samples': expected an integer, not a string"]),
    ({"[agents.mbp]": "[agents.mbp]\ngranularity = \"schemas\""},
     ["key 'agents.mbp'", "unknown granularity 'schemas'"]),
    ({"epsilon = 1.0": "epsilon = 1.0\nkk = 2"},
     ["key 'protocol.kk'", "did you mean 'k'?"]),
    ({"k = 2": "k = 1"}, ["exp.toml:9:2: error: key 'protocol'", "needs k >= 2"]),
    ({"protocol = \"value\"": "protocol = \"valeu\""},
     ["key 'protocol'", "unknown protocol 'valeu'"]),
    ({"seed = 7": "seed = 7\nhidden = [\"preconditons\"]"},
     ["key 'hidden'", "did you mean 'preconditions'?"]),
    ({"trials = 3": "trials = 0"}, ["key 'trials': expected a positive number"]),
    ({"trials = 3": "trials = \"3\""}, ["key 'trials': expected an integer, not a string"]),
    ({"seed = 7": "seed = 7\n[environment]\nrmx = 1"},
     ["key 'environment.rmx'", "did you mean 'rmax'?"]),
    ({"teacher = \"half-unreliable\"": "teacher = \"half-reliable\""},
     ["key 'teacher'", "half-reliable"]),
    ({"episodes = 4\n": ""}, ["exp.toml: the key 'episodes' is missing"]),
    ({"episodes = 4": "episodes = = 4"}, ["exp.toml:5:12: error: Invalid value"]),
    # a problem or domain that matches no file: at its name in the file
    ({'problems = ["p3"]': 'problems = ["p3", "p33"]'},
     ["exp.toml:3:19: error: p33: no such file", "did you mean 'p3'?"]),
    ({'problems = ["p3"]': 'problems = [\n  "p3",\n  "p9",\n]'},
     ["exp.toml:5:3: error: p9: no such file"]),
    ({'domain = "blocksworld"': 'domain = "blockworld"'},
     ["exp.toml:2:10: error: blockworld: no such file", "did you mean 'blocksworld'?"]),
    # an unclosed array: at its '[', whether the file goes on or ends there
    ({'problems = ["p3"]': 'problems = ["p3"'},
     ["exp.toml:3:12: error: unclosed array: no ']' closes this '['"]),
])
def test_errors_name_the_file_the_key_and_a_close_name(tmp_path: Path, replace: dict[str, str],
                                                        expected: list[str]) -> None:
    message = error_of(tmp_path, tiny(**replace))
    for part in expected:
        assert part in message, message


def test_an_array_unclosed_at_the_end_of_the_file_is_located(tmp_path: Path) -> None:
    text = tiny().rstrip("\n") + '\nhidden = ["preconditions", # [ in a comment\n  "probabilities"'
    message = error_of(tmp_path, text)
    line = len(text.splitlines()) - 1
    assert f"exp.toml:{line}:10: error: unclosed array" in message, message


def test_a_located_error_shows_the_line_with_a_caret(tmp_path: Path) -> None:
    message = error_of(tmp_path, tiny(**{"[agents.mbp]": "[agents.mbp]\nkwik_sise = 3"}))
    assert message.splitlines()[1:] == ["    kwik_sise = 3", "    ^~~~~~~~~"]


def test_language_errors_of_the_named_files_keep_their_own_location(tmp_path: Path) -> None:
    (tmp_path / "broken.pddl").write_text("(define (problem x) (:domain blocksworld)\n"
                                          "  (:objects a - block)\n  (:init (on a tabel)))\n")
    with pytest.raises(StripsApprenticeError) as caught:
        load_text(tmp_path, tiny(**{'problems = ["p3"]': 'problems = ["broken.pddl"]'}))
    assert "broken.pddl:3:" in str(caught.value)


def test_a_missing_file_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(StripsApprenticeError, match="no such experiment file"):
        load_experiment(tmp_path / "nope.toml")


def test_seeds_are_stable_and_differ_by_agent_problem_and_trial(tmp_path: Path) -> None:
    experiment = load_text(tmp_path, tiny())
    # sha256, not hash(): the same in every process and every run
    assert name_key("kwik-mbp") == 0x7E0CCEC808016B20
    keys = [TrialKey("tiny", a, p, t) for a in ("mbp", "kwik-mbp") for p in ("p3", "p4")
            for t in range(3)]
    draws = {k: np.random.default_rng(experiment.seed_sequence(k)).integers(2**62)  # type: ignore
             for k in keys}
    assert len(set(draws.values())) == len(keys)
    again = load_text(tmp_path, tiny())
    assert all(np.random.default_rng(again.seed_sequence(k)).integers(2**62) == v  # type: ignore
               for k, v in draws.items())
    # the experiment's name is not part of the seed: a renamed copy repeats the same trials
    renamed = load_text(tmp_path, tiny(**{'name = "tiny"': 'name = "other"'}))
    key = keys[0]
    assert renamed.seed_sequence(key).entropy == experiment.seed_sequence(key).entropy  # type: ignore
