"""Teachers: the teacher files, their errors, and V_T(s0) checked against simulation.

V_T(s0) is computed exactly (policy evaluation on the true model); every teacher is also run
with ``Teacher.act`` and ``LearningEnvironment.step``, as ``give_trace`` does, and the mean return
of the simulations must match within 4 standard errors.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import load, solve_problem
from strips_apprentice.agent import LearningEnvironment, Rule, Teacher, TeacherSpec
from strips_apprentice.errors import InputFileError, ProtocolError, StripsApprenticeError
from strips_apprentice.language import Loaded, load_teacher
from strips_apprentice.model import Atom, TypedName
from strips_apprentice.resources import shipped_domains

BLOCKS = shipped_domains()["blocksworld"]

TEACHERS = {
    "optimal": "(define (teacher best)\n  (:domain blocksworld)\n  (:policy optimal))\n",
    "noisy": ("(define (teacher noisy)\n  (:domain blocksworld)\n  (:policy optimal)\n"
              "  (:noise 0.5 (pickup pickup-unreliable) (putdown putdown-unreliable)))\n"),
    "reliable-only": ("(define (teacher reliable)\n  (:domain blocksworld)\n"
                      "  (:actions pickup putdown))\n"),
    "unreliable-only": ("(define (teacher unreliable)\n  (:domain blocksworld)\n"
                        "  (:actions pickup-unreliable putdown-unreliable))\n"),
    "ignore-step": ("(define (teacher lazy)\n  (:domain blocksworld)\n"
                    "  (:ignore-rewards step))\n"),
    "rules": ("(define (teacher tidy)\n  (:domain blocksworld)\n"
              "  (:rule :parameters (?x - block) :condition (holding ?x)\n"
              "         :action (putdown ?x table)))\n"),
    "upper-case": ("(DEFINE (TEACHER Loud)\n  (:DOMAIN BlocksWorld)\n  (:POLICY Optimal)\n"
                   "  (:NOISE 0.25 (PickUp PickUp-Unreliable)))\n"),
}


@pytest.fixture(scope="module")
def loaded(blocks_p4_loaded: Loaded) -> Loaded:
    return blocks_p4_loaded


@pytest.fixture(scope="module")
def env(blocks_p4: tuple[LearningEnvironment, Teacher]) -> LearningEnvironment:
    return blocks_p4[0]


def teacher_file(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / f"{name}.teacher"
    path.write_text(text)
    return path


def spec_of(tmp_path: Path, loaded: Loaded, name: str) -> TeacherSpec:
    return load_teacher(teacher_file(tmp_path, name, TEACHERS[name]), loaded)


def test_teacher_files_parse(tmp_path: Path, loaded: Loaded) -> None:
    best = spec_of(tmp_path, loaded, "optimal")
    assert (best.name, best.domain_name, best.policy, best.noise, best.twins, best.actions,
            best.ignore_rewards, best.rules) == ("best", "blocksworld", "optimal", 0.0, (), None,
                                                 (), ())
    noisy = spec_of(tmp_path, loaded, "noisy")
    assert noisy.noise == 0.5
    assert noisy.twins == (("pickup", "pickup-unreliable"), ("putdown", "putdown-unreliable"))
    assert spec_of(tmp_path, loaded, "reliable-only").actions == ("pickup", "putdown")
    assert spec_of(tmp_path, loaded, "ignore-step").ignore_rewards == ("step",)
    tidy = spec_of(tmp_path, loaded, "rules")
    assert tidy.policy == "rules"  # rules without a :policy make a rules teacher
    assert tidy.rules == (Rule((TypedName("?x", "block"),), Atom("holding", ("?x",)),
                               Atom("putdown", ("?x", "table"))),)
    loud = spec_of(tmp_path, loaded, "upper-case")
    assert (loud.name, loud.domain_name, loud.noise, loud.twins) == (
        "loud", "blocksworld", 0.25, (("pickup", "pickup-unreliable"),))


def test_the_shipped_teacher_by_name_and_by_default(loaded: Loaded) -> None:
    by_default = load_teacher(None, loaded)
    assert by_default == load_teacher("half-unreliable", loaded)
    assert by_default == load_teacher(BLOCKS / "half-unreliable.teacher", loaded)
    assert (by_default.name, by_default.noise) == ("half-unreliable", 0.5)


def test_no_default_when_a_domain_has_several_teachers(tmp_path: Path) -> None:
    for name in ("domain.pddl", "p4.pddl", "half-unreliable.teacher"):
        shutil.copy(BLOCKS / name, tmp_path / name)
    teacher_file(tmp_path, "optimal", TEACHERS["optimal"])
    copied = load(tmp_path / "domain.pddl", tmp_path / "p4.pddl")
    with pytest.raises(InputFileError, match="half-unreliable, optimal"):
        load_teacher(None, copied)
    assert load_teacher("optimal", copied).name == "best"


BAD = [
    ("unknown-schema",
     "(define (teacher t)\n  (:domain blocksworld)\n  (:actions pickp putdown))\n",
     ":3:13: error: no action schema 'pickp'; did you mean 'pickup'?"),
    ("unknown-twin", "(define (teacher t)\n  (:domain blocksworld)\n"
     "  (:noise 0.5 (pickup pickup-unreliabl)))\n",
     ":3:23: error: no action schema 'pickup-unreliabl'; did you mean 'pickup-unreliable'?"),
    ("wrong-domain", "(define (teacher t)\n  (:domain gridworld))\n",
     ":2:12: error: teacher 't' is for domain 'gridworld', but the domain is 'blocksworld'"),
    ("bad-noise", "(define (teacher t)\n  (:domain blocksworld)\n"
     "  (:noise 1.5 (pickup pickup-unreliable)))\n",
     ":3:11: error: the noise must be a probability in [0, 1], not 1.5"),
    ("bad-policy", "(define (teacher t)\n  (:domain blocksworld)\n  (:policy optimul))\n",
     ":3:12: error: unknown teacher policy 'optimul'; did you mean 'optimal'?"),
    ("rule-arity", "(define (teacher t)\n  (:domain blocksworld)\n"
     "  (:rule :parameters (?x - block) :condition (holding ?x) :action (putdown ?x)))\n",
     ":3:68: error: action 'putdown' takes 2 arguments, given 1"),
    ("rule-predicate", "(define (teacher t)\n  (:domain blocksworld)\n"
     "  (:rule :parameters (?x - block) :condition (holdin ?x) :action (putdown ?x table)))\n",
     ":3:47: error: undeclared predicate 'holdin'; did you mean 'holding'?"),
    ("no-domain", "(define (teacher t)\n  (:policy optimal))\n",
     "error: teacher 't' names no domain"),
    ("rules-without-rules", "(define (teacher t)\n  (:domain blocksworld)\n  (:policy rules))\n",
     "error: teacher 't' has the rules policy but no (:rule ...)"),
    ("unclosed", "(define (teacher t)\n  (:domain blocksworld)\n", "error: "),
]


@pytest.mark.parametrize(("name", "text", "message"), BAD, ids=[b[0] for b in BAD])
def test_bad_teacher_files_give_located_errors(tmp_path: Path, loaded: Loaded, name: str,
                                               text: str, message: str) -> None:
    path = teacher_file(tmp_path, name, text)
    with pytest.raises(StripsApprenticeError) as caught:
        load_teacher(path, loaded)
    rendered = str(caught.value)
    first = rendered.splitlines()[0]
    assert first.startswith(str(path)), rendered  # file:line:col: error: ...
    assert message in first, rendered
    assert "^" in rendered  # the source line and a caret under the place


def test_a_misspelt_teacher_name_suggests_the_right_one(loaded: Loaded) -> None:
    with pytest.raises(InputFileError, match="did you mean 'half-unreliable'"):
        load_teacher("half-unreliabel", loaded)


def test_teachers_built_in_code_are_checked(env: LearningEnvironment) -> None:
    with pytest.raises(ProtocolError, match="noise"):
        Teacher(env, TeacherSpec("t", "blocksworld", noise=1.5))
    with pytest.raises(ProtocolError, match="no action schema 'pickp'"):
        Teacher(env, TeacherSpec("t", "blocksworld", actions=("pickp",)))
    with pytest.raises(ProtocolError, match="unknown teacher policy"):
        Teacher(env, TeacherSpec("t", "blocksworld", policy="random"))
    with pytest.raises(ProtocolError, match="no ground action"):
        Teacher(env, TeacherSpec("t", "blocksworld", policy="rules", rules=(
            Rule((), Atom("emptyhand"), Atom("pickup", ("b1", "b9"))),)))


def simulate_teacher(env: LearningEnvironment, teacher: Teacher, episodes: int,
                     rng: np.random.Generator, cut: int = 1000) -> np.ndarray:
    """Returns of the teacher from s0, step by step as ``give_trace`` runs it."""
    horizon = cut if math.isinf(env.horizon) else int(env.horizon)
    returns = np.zeros(episodes)
    for i in range(episodes):
        state, total, discount = env.initial_state, 0.0, 1.0
        for t in range(horizon):
            if env.is_terminal(state):
                break
            reward, state = env.step(state, teacher.act(state, horizon - t, rng), rng)
            total += discount * reward
            discount *= env.gamma
        returns[i] = total
    return returns


def assert_matches_simulation(env: LearningEnvironment, teacher: Teacher, episodes: int,
                              seed: int) -> None:
    returns = simulate_teacher(env, teacher, episodes, np.random.default_rng(seed))
    standard_error = returns.std(ddof=1) / math.sqrt(episodes)
    assert abs(returns.mean() - teacher.value()) <= 4 * standard_error + 1e-9, (
        teacher.spec.name, returns.mean(), teacher.value(), standard_error)


@pytest.mark.parametrize("name", ["optimal", "noisy", "reliable-only", "unreliable-only",
                                  "rules", "upper-case"])
def test_teacher_value_matches_simulation(tmp_path: Path, loaded: Loaded,
                                          env: LearningEnvironment, name: str) -> None:
    teacher = Teacher(env, spec_of(tmp_path, loaded, name))
    assert_matches_simulation(env, teacher, 2000, seed=len(name))


def test_ignoring_the_step_reward_matches_simulation(tmp_path: Path, loaded: Loaded,
                                                     env: LearningEnvironment) -> None:
    teacher = Teacher(env, spec_of(tmp_path, loaded, "ignore-step"))
    assert_matches_simulation(env, teacher, 300, seed=1)


def test_teacher_values_against_the_optimum(tmp_path: Path, loaded: Loaded,
                                            env: LearningEnvironment) -> None:
    def value(name: str) -> float:
        return Teacher(env, spec_of(tmp_path, loaded, name)).value()

    optimum = solve_problem("blocksworld", "p4").value
    assert optimum == pytest.approx(-10.0)  # 8 reliable actions at 1/0.8 attempts
    assert value("optimal") == pytest.approx(optimum)
    assert value("reliable-only") == pytest.approx(optimum)
    # the paper's teacher: optimal, but half of its actions are the 0.2 twins (2.5 x slower)
    noisy = Teacher(env, load_teacher(None, loaded)).value()
    assert noisy == pytest.approx(-16.0) and noisy < optimum
    assert value("noisy") == pytest.approx(noisy)
    # only pickup has a twin, used a quarter of the time: a pickup attempt succeeds with
    # 0.75 * 0.8 + 0.25 * 0.2 = 0.65; four pickups and four reliable putdowns
    assert value("upper-case") == pytest.approx(-(4 / 0.65 + 4 / 0.8), abs=1e-6)
    assert value("unreliable-only") < noisy
    for name in TEACHERS:
        assert value(name) <= optimum + 1e-9  # nobody beats the optimal policy


def test_a_rules_teacher_follows_its_rule_where_it_fires(tmp_path: Path, loaded: Loaded,
                                                         env: LearningEnvironment) -> None:
    teacher = Teacher(env, spec_of(tmp_path, loaded, "rules"))
    optimal = Teacher(env, spec_of(tmp_path, loaded, "optimal"))
    rng = np.random.default_rng(0)
    names = [a.name for a in env.task.actions]
    fired = 0
    for state in range(len(env.states)):
        if env.is_terminal(state):
            continue
        atoms = {str(a) for a in env.task.true_atoms(env.states[state])}
        holding = [a for a in atoms if a.startswith("(holding ")]
        chosen = names[teacher.act(state, 50, rng)]
        if holding:
            block = holding[0][len("(holding "):-1]
            assert chosen == f"(putdown {block} table)"
            fired += 1
        else:
            assert chosen == names[optimal.act(state, 50, rng)]
    assert fired > 0


@pytest.mark.slow  # over 10 s
def test_discounted_infinite_horizon_teacher_matches_simulation() -> None:
    loaded = load("gridworld", "p3")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=0.9, horizon=math.inf)
    teacher = Teacher(env, load_teacher(None, loaded))
    # four moves at 0.8 with discount 0.9: V = -sum_t 0.9^t until the goal, finite
    assert -10 < teacher.value() < -4
    assert_matches_simulation(env, teacher, 2000, seed=3)
