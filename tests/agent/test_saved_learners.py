"""Saved learners (issue 18): a file that starts an agent where another one stopped, on the same
problem (the same decisions) or on a bigger problem of the same domain (what was learned holds
there: no trace), and that refuses, located, what it cannot be."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    EpisodeRecord,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    run,
)
from strips_apprentice.agent.saved import FORMAT, VERSION, learners_data, read_learners
from strips_apprentice.cli import main
from strips_apprentice.errors import InputFileError, ProtocolError
from strips_apprentice.language import load, load_teacher

RELAY = Path(__file__).parent.parent / "fixtures" / "learning" / "relay"
VALUE = ProtocolSettings("value", epsilon=1.0, k=2)


def relay_world(problem: str, hidden: tuple[str, ...] = ("preconditions", "probabilities"),
                factored: bool = False) -> tuple[LearningEnvironment, Teacher]:
    loaded = load(str(RELAY / "domain.pddl"), str(RELAY / f"{problem}.pddl"))
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, 1.0,
                              float(loaded.problem.horizon or 20), hidden, factored=factored)
    return env, Teacher(env, load_teacher(None, loaded))


@pytest.fixture(scope="module")
def small() -> tuple[LearningEnvironment, Teacher]:
    return relay_world("small")


@pytest.fixture(scope="module")
def big() -> tuple[LearningEnvironment, Teacher]:
    return relay_world("big")


class Steps:
    """Every step the agent observes: (state, action, reward, next state)."""

    def __init__(self, agent: Agent) -> None:
        self.seen: list[tuple[int, int, float, int]] = []
        observe = agent.observe

        def spy(state: int, action: int, next_state: int, reward: float = 0.0) -> None:
            self.seen.append((state, action, reward, next_state))
            observe(state, action, next_state, reward)

        agent.observe = spy  # type: ignore[method-assign]


def decisions(records: list[EpisodeRecord], base: EpisodeRecord | None
              ) -> list[tuple[object, ...]]:
    """The records with the cumulative counts made per run (they restart on loading). The
    replans are left out: the loaded agent plans once on loading, where the saving one may
    still hold a plan of the same model."""
    k0, m0, p0 = (0, 0, 0) if base is None else (base.dont_knows, base.mistakes,
                                                 base.pessimistic)
    return [(r.expected_utility, r.teacher_value, r.trace, r.return_, r.steps, r.trace_steps,
             r.teacher_in_model, r.undervalued, r.agent_value, r.dont_knows - k0,
             r.mistakes - m0, r.pessimistic - p0) for r in records]


def continue_both(world: tuple[LearningEnvironment, Teacher], settings: AgentSettings,
                  path: Path, before: int = 6, after: int = 6, seed: int = 0
                  ) -> tuple[Agent, Agent, list[tuple[object, ...]], list[tuple[object, ...]],
                             Steps, Steps]:
    """Agent A learns ``before`` episodes and saves; then A goes on for ``after`` episodes and
    so does a fresh agent B loaded from the file, both with the same generator."""
    env, teacher = world
    a = Agent(env, settings)
    first = run(a, teacher, VALUE, before, np.random.default_rng(seed))
    a.save_learners(path)
    # the file holds the learners' answers, not the plan: KWIK regression's answers move by
    # less than their accuracy between replans, so A plans on its answers as they are now
    a._dirty = True
    b = Agent(env, settings)
    b.load_learners(path)
    steps_a, steps_b = Steps(a), Steps(b)
    later_a = run(a, teacher, VALUE, after, np.random.default_rng(seed + 100))
    later_b = run(b, teacher, VALUE, after, np.random.default_rng(seed + 100))
    return a, b, decisions(later_a, first[-1]), decisions(later_b, None), steps_a, steps_b


@pytest.mark.parametrize("agent", ["kwik-mbp", "mbp", "kwik"])
def test_a_loaded_agent_decides_as_the_one_that_saved(
        blocks_p4: tuple[LearningEnvironment, Teacher], agent: str, tmp_path: Path) -> None:
    a, b, records_a, records_b, steps_a, steps_b = continue_both(
        blocks_p4, AgentSettings.preset(agent), tmp_path / "l.json", before=8, after=5)
    assert steps_a.seen == steps_b.seen  # the same actions in the same states, bitwise
    assert records_a == records_b
    assert len(steps_a.seen) > 20


@pytest.mark.parametrize("settings", [
    {"preconditions": "kwik-mb", "min_effect_probability": 0.5},
    {"preconditions": "kwik", "outcomes": "mbp"},
    {"granularity": "tabular", "samples": 3},
    {"samples": 4},
], ids=["kwik-mb", "kwik-conjunction", "tabular", "mbp-outcomes"])
def test_every_learner_round_trips(small: tuple[LearningEnvironment, Teacher],
                                   settings: dict[str, object], tmp_path: Path) -> None:
    preset = AgentSettings.preset("kwik-mbp", **settings)
    a, b, records_a, records_b, steps_a, steps_b = continue_both(
        small, preset, tmp_path / "l.json")
    assert records_a == records_b
    assert steps_a.seen == steps_b.seen
    # loaded, then saved again: the same learners
    fresh = Agent(small[0], preset)
    fresh.load_learners(tmp_path / "l.json")
    assert learners_data(fresh)["learners"] == json.loads(
        (tmp_path / "l.json").read_text())["learners"]


def test_hidden_rewards_round_trip(tmp_path: Path) -> None:
    world = relay_world("small", ("preconditions", "probabilities", "rewards"))
    for rewards in ("kwik", "mbp"):
        preset = AgentSettings.preset("kwik-mbp", rewards=rewards, samples=4)
        _, b, records_a, records_b, steps_a, steps_b = continue_both(
            world, preset, tmp_path / f"{rewards}.json")
        assert records_a == records_b and steps_a.seen == steps_b.seen
        assert b.learned_reward_weights()["step"] == pytest.approx(-1.0, abs=0.1)


def test_factored_learners_round_trip(tmp_path: Path) -> None:
    world = relay_world("small", factored=True)
    preset = AgentSettings.preset("kwik-mbp", granularity="factored", samples=4)
    _, _, records_a, records_b, steps_a, steps_b = continue_both(world, preset,
                                                                 tmp_path / "l.json")
    assert records_a == records_b and steps_a.seen == steps_b.seen


@pytest.mark.parametrize("agent", ["kwik-mbp", "mbp"])
def test_learn_small_act_big(small: tuple[LearningEnvironment, Teacher],
                             big: tuple[LearningEnvironment, Teacher], agent: str,
                             tmp_path: Path) -> None:
    """Learned with one package on three places, the learners hold with two on five: no trace
    on the bigger problem, and its returns within epsilon of the teacher's, over 5 seeds;
    fresh agents on the bigger problem get traces. (epsilon: the default, 10% of the value
    range.)"""
    settings = AgentSettings.preset(agent, samples=10)
    env, teacher = big
    protocol = ProtocolSettings("value").resolved(env.bounds)
    v_t = teacher.value()
    for seed in range(5):
        learner = Agent(small[0], settings)
        run(learner, small[1], protocol, 25, np.random.default_rng(seed))
        learner.save_learners(tmp_path / f"{seed}.json")
        carried = Agent(env, settings)
        carried.load_learners(tmp_path / f"{seed}.json")
        records = run(carried, teacher, protocol, 10, np.random.default_rng(seed))
        assert not any(r.trace for r in records), (seed, [r.trace for r in records])
        assert np.mean([r.return_ for r in records]) >= v_t - protocol.tolerance
        fresh = run(Agent(env, settings), teacher, protocol, 10, np.random.default_rng(seed))
        assert any(r.trace for r in fresh)


# ---------------------------------------------------------------------- refusals
@pytest.fixture(scope="module")
def saved_file(small: tuple[LearningEnvironment, Teacher], tmp_path_factory: pytest.TempPathFactory
               ) -> Path:
    agent = Agent(small[0], AgentSettings.preset("kwik-mbp", samples=5))
    run(agent, small[1], VALUE, 5, np.random.default_rng(0))
    return agent.save_learners(tmp_path_factory.mktemp("saved") / "relay.json")


def refusal(world: tuple[LearningEnvironment, Teacher], path: Path,
            settings: AgentSettings | None = None) -> str:
    agent = Agent(world[0], settings or AgentSettings.preset("kwik-mbp", samples=5))
    with pytest.raises((InputFileError, ProtocolError)) as caught:
        agent.load_learners(path)
    return str(caught.value)


def test_a_truncated_file_is_located(small: tuple[LearningEnvironment, Teacher],
                                     saved_file: Path, tmp_path: Path) -> None:
    text = saved_file.read_text()
    for cut in (len(text) // 2, len(text) - 3, 0):
        bad = tmp_path / "cut.json"
        bad.write_text(text[:cut])
        message = refusal(small, bad)
        line = text[:cut].count("\n") + 1
        assert message.startswith(f"{bad}:{line}:"), message
        assert "not a learners file" in message


def test_wrong_version_and_format(small: tuple[LearningEnvironment, Teacher],
                                  saved_file: Path, tmp_path: Path) -> None:
    data = json.loads(saved_file.read_text())
    bad = tmp_path / "v.json"
    bad.write_text(json.dumps(data | {"version": VERSION + 1}, indent=1))
    message = refusal(small, bad)
    assert f"version {VERSION + 1}" in message and f"reads version {VERSION}" in message
    assert message.startswith(f"{bad}:")
    bad.write_text(json.dumps({"format": "something else"}))
    assert FORMAT in refusal(small, bad)
    bad.write_text("[1, 2]")
    assert "not a learners file" in refusal(small, bad)
    assert "no such learners file" in refusal(small, tmp_path / "missing.json")


def test_a_bad_value_is_located_at_its_key(small: tuple[LearningEnvironment, Teacher],
                                           saved_file: Path, tmp_path: Path) -> None:
    data = json.loads(saved_file.read_text())
    data["learners"]["outcomes"][0]["counts"][0] = "many"
    bad = tmp_path / "value.json"
    text = json.dumps(data, indent=1)
    bad.write_text(text)
    message = refusal(small, bad)
    line = text[:text.index('"counts"')].count("\n") + 1
    assert message.startswith(f"{bad}:{line}:"), message
    assert "learners.outcomes.0.counts: expected an integer" in message
    data["learners"]["outcomes"][0]["counts"][0] = 0
    del data["learners"]["outcomes"][0]["snapshot"]
    bad.write_text(json.dumps(data, indent=1))
    assert 'missing "snapshot"' in refusal(small, bad)


def test_another_domain_is_refused(blocks_p4: tuple[LearningEnvironment, Teacher],
                                   saved_file: Path) -> None:
    message = refusal(blocks_p4, saved_file, AgentSettings.preset("kwik-mbp", samples=5))
    assert "they are for domain 'relay', not 'blocksworld'" in message


def test_a_changed_schema_is_refused_naming_the_difference(saved_file: Path,
                                                           tmp_path: Path) -> None:
    text = (RELAY / "domain.pddl").read_text()
    changes = {
        "(probabilistic 0.9 (sealed ?p))": ("(probabilistic 0.9 (and (sealed ?p) (depot ?c)))",
                                            "schema 'seal': the effect is"),
        "(depot ?c - place))": ("(depot ?c - place) (busy ?c - place))",
                                "schema 'carry': literal "),
        ":parameters (?p - package ?c - place)": (":parameters (?c - place ?p - package)",
                                                  "schema 'seal': parameter 1 is ?p - package"),
    }
    for old, (new, expected) in changes.items():
        (tmp_path / "domain.pddl").write_text(text.replace(old, new))
        loaded = load(str(tmp_path / "domain.pddl"), str(RELAY / "small.pddl"))
        assert loaded.problem is not None
        env = LearningEnvironment(loaded.domain, loaded.problem, 1.0, 20.0)
        message = refusal((env, None), saved_file)  # type: ignore[arg-type]
        assert expected in message, message


def test_other_learners_are_refused(small: tuple[LearningEnvironment, Teacher],
                                    saved_file: Path) -> None:
    assert "their preconditions 'mbp' is not this agent's 'kwik'" in refusal(
        small, saved_file, AgentSettings.preset("kwik", samples=5))
    assert "their samples 5 is not this agent's 9" in refusal(
        small, saved_file, AgentSettings.preset("kwik-mbp", samples=9))


def test_tabular_learners_stay_on_their_problem(small: tuple[LearningEnvironment, Teacher],
                                                big: tuple[LearningEnvironment, Teacher],
                                                tmp_path: Path) -> None:
    settings = AgentSettings.preset("kwik-mbp", granularity="tabular", samples=3)
    agent = Agent(small[0], settings)
    run(agent, small[1], VALUE, 3, np.random.default_rng(0))
    agent.save_learners(tmp_path / "t.json")
    assert "tabular outcome learners are per state and ground action of one problem" in \
        refusal(big, tmp_path / "t.json", settings)


def test_only_a_fresh_agent_loads(small: tuple[LearningEnvironment, Teacher],
                                  saved_file: Path) -> None:
    agent = Agent(small[0], AgentSettings.preset("kwik-mbp", samples=5))
    run(agent, small[1], VALUE, 1, np.random.default_rng(0))
    with pytest.raises(ProtocolError, match="fresh agent"):
        agent.load_learners(saved_file)
    assert read_learners(saved_file).learned_on[0]["problem"] == "relay-small"


# ---------------------------------------------------------------------- the command line
def test_learn_saves_after_every_episode_and_loads(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "l.json"
    domain, small_file, big_file = (str(RELAY / f) for f in ("domain.pddl", "small.pddl",
                                                              "big.pddl"))
    assert main(["learn", domain, small_file, "--episodes", "12", "--samples", "5",
                 "--save-learners", str(path), "--format", "json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["settings"]["learners_from"] is None
    saved = read_learners(path)
    steps = sum(r["steps"] + r["trace_steps"] for r in out["episodes"])
    assert saved.learned_on == [{"problem": "relay-small", "observed_steps": steps}]
    assert main(["learn", domain, big_file, "--episodes", "4", "--samples", "5",
                 "--load-learners", str(path), "--format", "json",
                 "--save-learners", str(tmp_path / "again.json")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["settings"]["learners_from"] == {"file": str(path),
                                                "learned_on": saved.learned_on}
    assert not any(r["trace"] for r in out["episodes"])
    history = read_learners(tmp_path / "again.json").learned_on
    assert [h["problem"] for h in history] == ["relay-small", "relay-big"]
    assert main(["learn", "blocksworld", "p3", "--episodes", "1",
                 "--load-learners", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.strip() == (f"error: {path}: cannot start from these saved learners: they are "
                           "for domain 'relay', not 'blocksworld'")


def test_a_killed_run_keeps_its_last_complete_episode(tmp_path: Path) -> None:
    """The file is replaced in one step after each episode: a run stopped in its third
    episode leaves the learners of two."""
    from strips_apprentice.agent import protocols

    path = tmp_path / "l.json"
    calls = {"n": 0}
    original = protocols.run_episode

    def stopping(agent: Agent, rng: np.random.Generator, observer: object = None
                 ) -> tuple[float, int]:
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return original(agent, rng)

    protocols.run_episode = stopping  # type: ignore[assignment]
    try:
        assert main(["learn", str(RELAY / "domain.pddl"), str(RELAY / "small.pddl"),
                     "--episodes", "5", "--samples", "5", "--save-learners", str(path)]) == 130
    finally:
        protocols.run_episode = original
    saved = read_learners(path)
    assert saved.learned_on[0]["observed_steps"] > 0
    assert not list(tmp_path.glob(".l.json.*"))  # no temporary file left


def test_teach_starts_the_student_from_saved_learners(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        saved_file: Path, tmp_path: Path) -> None:
    from .test_teach import student_episodes, teach

    words = [str(RELAY / "domain.pddl"), str(RELAY / "big.pddl"), "--samples", "5",
             "--record", str(tmp_path / "a.trace"), "--seed", "0"]
    status, out = teach(monkeypatch, capsys, [*words, "--load-learners", str(saved_file)],
                        ["n", "q"])
    assert status == 0
    ((_, _, carried_goal, *_),) = student_episodes(out)
    status, out = teach(monkeypatch, capsys, [*words[:-4], "--record", str(tmp_path / "b.trace"),
                                              "--seed", "0"], ["n", "q"])
    ((_, _, fresh_goal, *_),) = student_episodes(out)
    assert carried_goal and not fresh_goal


def _paths(value: object, prefix: tuple[object, ...] = ()) -> list[tuple[object, ...]]:
    out = [prefix] if prefix else []
    if isinstance(value, dict):
        for key, item in value.items():
            out += _paths(item, (*prefix, key))
    elif isinstance(value, list):
        for i, item in enumerate(value[:3]):
            out += _paths(item, (*prefix, i))
    return out


def test_no_mutation_of_a_file_gives_anything_but_a_located_or_named_error(
        small: tuple[LearningEnvironment, Teacher], saved_file: Path, tmp_path: Path) -> None:
    """Every value of the file replaced by one of another kind, or removed: the load either
    works or raises the toolkit's errors, never a KeyError, TypeError or IndexError."""
    from strips_apprentice.errors import StripsApprenticeError

    original = json.loads(saved_file.read_text())
    settings = AgentSettings.preset("kwik-mbp", samples=5)
    tried = 0
    for path in _paths(original):
        for replacement in ("x", -1, 2.5, [], {}, None, [[1, 2]], "DELETE"):
            data = json.loads(json.dumps(original))
            parent = data
            for key in path[:-1]:
                parent = parent[key]  # type: ignore[index]
            if replacement == "DELETE":
                if isinstance(parent, dict):
                    del parent[path[-1]]
                else:
                    parent.pop(path[-1])  # type: ignore[union-attr]
            else:
                parent[path[-1]] = replacement  # type: ignore[index]
            bad = tmp_path / "m.json"
            bad.write_text(json.dumps(data, indent=1))
            try:
                Agent(small[0], settings).load_learners(bad)
            except StripsApprenticeError:
                pass
            tried += 1
    assert tried > 500
