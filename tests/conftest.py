"""Expensive fixtures shared across test modules, built once per session, and the helpers that
run the command line in-process (``from tests.conftest import run, run_json, usage_error``).

The fixtures are read-only by contract: environments and teachers hold the true model, which no
test may change (agents keep their own state). A test that needs a modified world builds its own.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from strips_apprentice.agent.environment import LearningEnvironment
from strips_apprentice.agent.teachers import Teacher
from strips_apprentice.cli import main
from strips_apprentice.language.loader import Loaded, load, load_teacher


@pytest.fixture(scope="session")
def blocks_p4_loaded() -> Loaded:
    """The shipped 4-block blocks world, parsed."""
    return load("blocksworld", "p4")


@pytest.fixture(scope="session")
def blocks_p4(blocks_p4_loaded: Loaded) -> tuple[LearningEnvironment, Teacher]:
    """Its learning environment (undiscounted, H = 100, default hidden parts) and default
    teacher."""
    loaded = blocks_p4_loaded
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=100)
    return env, Teacher(env, load_teacher(None, loaded))


LEARNING_FIXTURES = Path(__file__).resolve().parent / "fixtures" / "learning"


@pytest.fixture(scope="session")
def lift_loaded() -> Loaded:
    """The IPPC-form lift of issue 17 (costs as reward effects, rushed twins at 0.3)."""
    return load(LEARNING_FIXTURES / "lift" / "domain.pddl", LEARNING_FIXTURES / "lift" / "p3.pddl")


@pytest.fixture(scope="session")
def twins_env() -> LearningEnvironment:
    """Two told outcomes that give the same next state in s0 (ambiguous observations)."""
    loaded = load(LEARNING_FIXTURES / "twins" / "domain.pddl",
                  LEARNING_FIXTURES / "twins" / "p1.pddl")
    assert loaded.problem is not None
    return LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=5)


@pytest.fixture(scope="session")
def lift_p5() -> tuple[LearningEnvironment, Teacher]:
    """The lift on 5 floors, goal reward 20 (free failures, V_T small beside the value range),
    with its half-rushed teacher."""
    folder = LEARNING_FIXTURES / "lift"
    loaded = load(folder / "domain.pddl", folder / "p5.pddl")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=60)
    return env, Teacher(env, load_teacher(folder / "rushed-half.teacher", loaded))


@pytest.fixture(scope="session")
def gripper_p2() -> tuple[LearningEnvironment, Teacher]:
    """The IPPC-form gripper (costs as reward effects, risky twins at 0.3), two balls, with its
    half-risky teacher."""
    folder = LEARNING_FIXTURES / "gripper"
    loaded = load(folder / "domain.pddl", folder / "p2.pddl")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=40)
    return env, Teacher(env, load_teacher(folder / "risky-half.teacher", loaded))


# ---------------------------------------------------------------------- the command line
def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """``main(argv)`` in-process: its exit status, stdout and stderr."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict[str, Any]:
    """The JSON document of ``argv --format json``, which must succeed."""
    code, out, err = run(capsys, *argv, "--format", "json")
    assert code == 0, err
    return json.loads(out)


def usage_error(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    """The stderr of ``argv``, which argparse must refuse as bad usage (exit status 2)."""
    with pytest.raises(SystemExit) as exit_info:
        main(list(argv))
    assert exit_info.value.code == 2
    return capsys.readouterr().err
