"""Learning with default settings on competition files no one here wrote (issue 12).

The IPPC-2008 triangle tireworld, and pddlgym's probabilistic domains (tireworld, exploding
blocks, river, navigation), run as `learn DOMAIN PROBLEM` runs them: the optimistic bound for
the trap, epsilon 10% of the value range, the built-in optimal teacher. For each agent and file:

- every episode follows the value protocol's trace rule, with traces <= P <= M (Theorem 2);
- the agent's final plan, valued exactly on the true model, is within epsilon of V_T, and the
  returns of its last episodes agree (within epsilon and three standard errors);
- KWIK never makes a pessimistic mistake, and KWIK-MBP's don't-knows stop: its last episodes
  meet none.

How many episodes each agent needs is what the paper says it should be: KWIK-MBP one trace and a
few dozen episodes of its own (m = 55 samples per stochastic schema, from its own steps); MBP a
trace per episode until the teacher's paths have shown m samples of every outcome distribution
on them; KWIK, with no teacher, the longest, exploring every precondition.

Left out, and why: the IPPC-2006 blocks world (103,120 states: with the 335 typed bindings of its
schemas, 34.5 million (state, action) rows in the slot layout, gigabytes before the first step)
and zenotravel p02 (1.6 million states) are too large to learn on the slot layout; zenotravel
p01 starts in its goal (V = 0 for every policy, nothing to learn); pddlgym's navigation1 gives
KWIK preconditions over 42 features, beyond the 32 of the enumeration learner (KWIK-MBP and MBP
are checked on it).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import load, reachable_mdp
from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    EpisodeRecord,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    policy_value,
    run,
    settings_warnings,
)
from strips_apprentice.cli import main
from strips_apprentice.errors import ProtocolError
from strips_apprentice.grounding import ground
from strips_apprentice.language import load_teacher
from strips_apprentice.solving import planning_settings

from .conftest import learn
from .trace_rule import assert_trace_rule, traces

FIXTURES = Path(__file__).parent.parent / "fixtures"
PDDLGYM = FIXTURES / "pddlgym"
IPPC = FIXTURES / "ippc"
# files from the wild: a repeated initial atom, a requirement used but not declared (expected)
pytestmark = pytest.mark.filterwarnings("ignore::strips_apprentice.errors.LanguageWarning")


@dataclass(frozen=True)
class World:
    env: LearningEnvironment
    teacher: Teacher
    settings: ProtocolSettings  # the defaults, resolved

    @property
    def v_t(self) -> float:
        return self.teacher.value()


def world(domain: Path, problem: Path | None = None) -> World:
    loaded = load(domain, problem)
    assert loaded.problem is not None
    gamma, horizon = planning_settings(loaded.problem)
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma, horizon)
    return World(env, Teacher(env, load_teacher(None, loaded)),
                 ProtocolSettings("value").resolved(env.bounds))


def pddlgym(name: str, problem: str) -> World:
    return world(PDDLGYM / name / "domain.pddl", PDDLGYM / name / f"{problem}.pddl")


def learn_value(w: World, agent: str, episodes: int, seed: int, theorem_2: bool = True
                ) -> tuple[Agent, list[EpisodeRecord]]:
    """The value protocol with the defaults the `learn` command uses, checked against them
    resolved."""
    return learn(w.env, w.teacher, AgentSettings.preset(agent), ProtocolSettings("value"),
                 episodes, seed, checked=w.settings, theorem_2=theorem_2)


def assert_learned(w: World, agent: str, episodes: int, seeds: range, last: int = 20,
                   theorem_2: bool = True) -> None:
    eps = w.settings.tolerance
    returns = []
    for seed in seeds:
        learner, records = learn_value(w, agent, episodes, seed, theorem_2)
        assert policy_value(learner) >= w.v_t - eps - 1e-9, (agent, seed)
        returns.extend(r.return_ for r in records[-last:])
        if agent == "kwik":
            assert records[-1].pessimistic == 0  # a don't-know is never pessimistic
        if agent == "kwik-mbp":
            # KWIK outcomes: "don't know" until m samples; every don't-know on the agent's
            # own step is a sample (it attempts only what MBP holds applicable), a teacher's
            # step may not be (MBP may not hold its action applicable yet)
            teacher_steps = learner.counts.steps - sum(r.steps for r in records)
            assert learner.counts.outcome.dont_knows <= learner.samples * stochastic_schemas(
                w.env) + teacher_steps, (agent, seed)
            assert learner.counts.precondition.dont_knows == 0  # MBP never says it
    error = float(np.std(returns)) / math.sqrt(len(returns))
    assert np.mean(returns) >= w.v_t - eps - 3 * error, (agent, np.mean(returns), w.v_t)


def stochastic_schemas(env: LearningEnvironment) -> int:
    """Schemas with more than one outcome: the KWIK outcome learner's parameters."""
    return len({a.schema for a in env.task.actions if len(a.outcomes) > 1})


# ---------------------------------------------------------------------- quick
def test_the_defaults_on_a_goal_probability_file() -> None:
    w = pddlgym("tireworld", "problem2")
    assert (w.env.bounds.v_min, w.env.bounds.v_max) == (0.0, 1.0)  # the goal reward, once
    assert w.settings.epsilon == pytest.approx(0.1) and w.v_t == pytest.approx(1.0)
    assert settings_warnings(w.env, ProtocolSettings("value"), AgentSettings(), w.v_t) == []
    # the goal is one move away: one sample of the move's outcomes per episode, m = 55
    assert_learned(w, "kwik-mbp", 70, range(2))
    assert_learned(w, "mbp", 70, range(1))  # a trace per episode until then
    assert_learned(w, "kwik", 90, range(1))


def test_the_ippc_2008_triangle_tireworld() -> None:
    w = world(IPPC / "ippc2008" / "triangle-tireworld" / "p01.pddl")
    assert w.env.bounds.v_max == 100.0 == w.v_t  # the bound is attained: a safe path exists
    assert w.settings.epsilon == pytest.approx(10.0)
    assert_learned(w, "kwik-mbp", 50, range(2))
    assert_learned(w, "mbp", 30, range(1))


def test_an_agent_that_sees_nothing_apply_gets_a_trace() -> None:
    """Issue 12, item 3: failed attempts are free and MBP's preconditions say nothing applies,
    so the plan is to do nothing and U_A(s0) = 0. With the default epsilon the teacher steps in
    (0 < V_T - epsilon/2); with an epsilon beyond the value range it never can, a warning says
    so, and the agent is left to itself (its "wait" is an attempt of the first action it holds
    inapplicable; here that one applies, so it may learn by accident)."""
    w = pddlgym("river", "problem1")
    for agent in ("mbp", "kwik-mbp"):
        _, records = learn_value(w, agent, 3, 0)
        assert records[0].expected_utility == 0.0 and records[0].trace
    silent = ProtocolSettings("value", epsilon=2.0)
    notes = settings_warnings(w.env, silent, AgentSettings(), w.v_t)
    assert len(notes) == 1 and "can never step in" in notes[0]
    records = run(Agent(w.env, AgentSettings.preset("mbp")), w.teacher, silent, 5,
                  np.random.default_rng(0))
    assert_trace_rule(records, silent, w.v_t)
    assert not traces(records)
    assert records[0].expected_utility == 0.0
    assert_learned(w, "kwik-mbp", 100, range(3))  # m samples of each of three schemas


def test_learn_with_no_options_on_a_competition_file(capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    domain, problem = PDDLGYM / "river" / "domain.pddl", PDDLGYM / "river" / "problem1.pddl"
    assert main(["learn", str(domain), str(problem), "--episodes", "30"]) == 0
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert lines[1] == "teacher optimal: V_T(s0) = 0.65"
    assert lines[2].startswith("optimistic bound: a don't-know is worth at most 1 from s0")
    assert lines[3] == ("epsilon 0.1 (10% of the value range), epsilon_T 0.2; "
                        "trace threshold 0.6")
    assert "warning" not in err
    rows = [line.split() for line in lines[5:35]]
    assert rows[0][3] == "yes" and np.mean([float(r[4]) for r in rows[10:]]) > 0.4
    # told a useless epsilon, it says so on stderr; the JSON names the bound and the threshold
    assert main(["learn", str(domain), str(problem), "--episodes", "2", "--epsilon", "3",
                 "--format", "json"]) == 0
    out, err = capsys.readouterr()
    assert "warning: the trace threshold" in err and "can never step in" in err
    data = json.loads(out)
    assert data["settings"]["epsilon"] == 3.0
    assert data["settings"]["trace_threshold"] == pytest.approx(0.65 - 1.5)
    assert data["settings"]["bound"] == {"v_max": 1.0, "v_min": 0.0, "trap_entry": 1.0,
                                         "trap_reward": 0.0, "source": "bound"}
    assert len(data["warnings"]) == 1
    # --rmax restores the paper's trap
    assert main(["learn", str(domain), str(problem), "--episodes", "1", "--rmax", "1",
                 "--format", "json"]) == 0
    bound = json.loads(capsys.readouterr().out)["settings"]["bound"]
    assert bound["source"] == "rmax" and bound["v_max"] == 100.0


# ---------------------------------------------------------------------- slow
@pytest.mark.slow
@pytest.mark.parametrize("problem", ["problem1", "problem6"])
def test_pddlgym_tireworld(problem: str) -> None:
    w = pddlgym("tireworld", problem)
    assert_learned(w, "kwik-mbp", 60, range(2))
    assert_learned(w, "mbp", 30, range(1))
    assert_learned(w, "kwik", 90, range(1))


@pytest.mark.slow
def test_pddlgym_exploding_blocks() -> None:
    w = pddlgym("explodingblocks", "problem1")
    assert w.v_t == pytest.approx(1.0)
    assert_learned(w, "kwik-mbp", 40, range(2))
    assert_learned(w, "mbp", 40, range(1))
    assert_learned(w, "kwik", 130, range(1))  # measured: first near V_T around episode 95


@pytest.mark.slow
def test_pddlgym_river() -> None:
    """MBP needs m = 55 samples of swim-island from the teacher alone, who reaches the island
    in half of its traces: about 110 traces. So traces outnumber the pessimistic mistakes
    counted: a trace that does not reach the island scores none, though the model still holds
    one (every trace episode is still undervalued, U_T < V_T - epsilon/k, Definition 5). KWIK
    explores its three preconditions alone."""
    w = pddlgym("river", "problem1")
    assert_learned(w, "mbp", 150, range(2), theorem_2=False)
    assert_learned(w, "kwik", 150, range(2))


@pytest.mark.slow
def test_pddlgym_navigation() -> None:
    """2,880 ground actions on 13 states. KWIK's enumeration learner cannot take its 42
    features (it says so); KWIK-MBP and MBP learn."""
    w = pddlgym("navigation1", "problem1")
    with pytest.raises(ProtocolError, match="at most 32"):
        Agent(w.env, AgentSettings.preset("kwik"))
    assert_learned(w, "kwik-mbp", 40, range(2))
    assert_learned(w, "mbp", 70, range(1))


@pytest.mark.slow
def test_the_larger_triangle_tireworld() -> None:
    w = world(IPPC / "ippc2008" / "triangle-tireworld" / "p02.pddl")  # 2,038 x 651 rows
    assert_learned(w, "kwik-mbp", 40, range(1))


@pytest.mark.slow
def test_what_is_left_out_and_why() -> None:
    """The sizes the module docstring gives for leaving the IPPC-2006 files out."""
    corpus = IPPC / "ippc2006"
    blocks = load(corpus / "blocksworld" / "domain.pddl", corpus / "blocksworld" / "p01.pddl")
    assert blocks.problem is not None
    assert reachable_mdp(ground(blocks.domain, blocks.problem)).mdp.n_states == 103_120
    bindings = ground(blocks.domain, blocks.problem, keep_inapplicable=True)
    assert len(bindings.actions) == 335
    zeno = world(corpus / "zenotravel" / "domain.pddl", corpus / "zenotravel" / "p01.pddl")
    assert len(zeno.env.states) == 1 and zeno.v_t == 0.0  # s0 is a goal state
    notes = settings_warnings(zeno.env, ProtocolSettings("value"), AgentSettings(), zeno.v_t)
    assert "nothing to learn" in notes[0] and "0.04" in notes[1]  # complete-flying: 1/25
    records = run(Agent(zeno.env, AgentSettings()), zeno.teacher, ProtocolSettings("value"), 2,
                  np.random.default_rng(0))
    assert [(r.trace, r.return_, r.steps) for r in records] == [(False, 0.0, 0)] * 2
