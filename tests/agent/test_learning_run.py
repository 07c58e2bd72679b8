"""The one builder of a learning run (agent/learning_run.py), shared by ``learn``, ``teach`` and
the experiment runner, and the protocol's default k."""

from __future__ import annotations

import json

import numpy as np
import pytest

from strips_apprentice.agent import (
    AgentSettings,
    ProtocolSettings,
    ReplayTeacher,
    Teacher,
    agent_settings,
    learning_environment,
    learning_run,
    run,
)
from strips_apprentice.errors import ProtocolError
from strips_apprentice.language import Loaded, load


@pytest.fixture(scope="module")
def blocks() -> Loaded:
    return load("blocksworld", "p3")  # 13 states: quick


def test_the_default_k_is_the_protocols_least() -> None:
    assert ProtocolSettings("observation").k == 4  # Remark 1 (section 5): k >= 4
    assert ProtocolSettings("value").k == 2
    assert ProtocolSettings("no-communication", k=3).k == 3
    with pytest.raises(ProtocolError, match="k >= 4"):
        ProtocolSettings("observation", k=3)


def test_a_run_resolves_its_protocol_and_builds_its_teacher(blocks: Loaded) -> None:
    setup = learning_run(blocks, "kwik-mbp", ProtocolSettings("observation"))
    assert setup.protocol.epsilon == setup.env.bounds.default_epsilon()
    assert setup.protocol.k == 4
    assert isinstance(setup.teacher, Teacher) and not isinstance(setup.teacher, ReplayTeacher)
    assert setup.settings == AgentSettings.preset("kwik-mbp")
    assert learning_run(blocks, "mbp", ProtocolSettings("autonomous")).teacher is None


def test_overrides_and_the_presets_granularity_reach_the_environment(blocks: Loaded) -> None:
    dbn = learning_run(blocks, "kwik-mbp-dbn", ProtocolSettings("autonomous"))
    assert dbn.env.factored and dbn.settings.granularity == "factored"
    tabular = learning_run(blocks, "kwik-mbp-dbn", ProtocolSettings("autonomous"),
                           granularity="tabular", samples=None, kwik_size=3)
    assert not tabular.env.factored and tabular.settings.kwik_size == 3
    assert tabular.settings.samples is None  # None: the preset's own (Hoeffding's)


def test_the_theory_accuracy_is_section_3_2s(blocks: Loaded) -> None:
    env = learning_environment(blocks, 0.9, None)
    protocol = ProtocolSettings("value").resolved(env.bounds)
    theory = agent_settings("kwik-mbp", env, protocol, "theory", delta=0.1)
    v_max = max(abs(env.bounds.v_max), abs(env.bounds.v_min))
    expected = AgentSettings.theory(protocol.tolerance, 0.1, 0.9, 2.0, v_max, env.max_outcomes)
    assert theory.epsilon_t == expected["epsilon_t"]
    assert theory.samples == int(expected["samples"]) and theory.delta == 0.1
    with pytest.raises(ProtocolError, match="discount below 1"):
        agent_settings("kwik-mbp", learning_environment(blocks, 1.0, 20), protocol, "theory")
    with pytest.raises(ProtocolError, match="unknown accuracy"):
        agent_settings("kwik-mbp", env, protocol, "exact")


def test_the_report_is_json_of_the_run(blocks: Loaded) -> None:
    setup = learning_run(blocks, "kwik-mbp", ProtocolSettings("value"))
    agent = setup.agent()
    assert setup.teacher is not None
    records = run(agent, setup.teacher, setup.protocol, 2, np.random.default_rng(0))
    v_t = setup.teacher.value()
    report = setup.to_json(agent, records, seed=0, episodes=2, teacher_value=v_t, warnings=[])
    assert json.loads(json.dumps(report)) == report
    assert report["settings"]["agent"] == "kwik-mbp"
    assert report["settings"]["trace_threshold"] == setup.protocol.trace_threshold(v_t)
    assert [e["episode"] for e in report["episodes"]] == [r.episode for r in records]
    assert report["settings"]["horizon"] == int(setup.env.horizon)
