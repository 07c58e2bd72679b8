"""Gymnasium beyond one problem: an environment over several problems of a domain, relational
observations as pddlgym gives them, rgb_array frames, and render() without a mode."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from strips_apprentice.errors import ProtocolError  # noqa: E402
from strips_apprentice.gym import AtomSet, StripsEnv, StripsProblemsEnv  # noqa: E402

# check_env on an environment made directly, not through gymnasium.make: it cannot try the other
# render modes, and says so
pytestmark = pytest.mark.filterwarnings("ignore:.*alternative render modes")


def test_several_problems_each_reset_draws_one_seeded() -> None:
    env = StripsProblemsEnv("blocksworld", ["p3", "p4", "p5"])
    check_env(env)
    drawn = [env.reset(seed=seed)[1]["problem"] for seed in range(30)]
    assert set(drawn) == {"p3", "p4", "p5"}
    assert drawn == [env.reset(seed=seed)[1]["problem"] for seed in range(30)]  # seeded
    # the spaces are the largest problem's; the drawn problem's names and mask within them
    assert env.action_space.n == len(env.problems["p5"].action_names)
    obs, info = env.reset(options={"problem": "p3"})
    assert env.problem == "p3" and info["problem"] == "p3"
    small = len(env.problems["p3"].action_names)
    assert env.action_names == env.problems["p3"].action_names
    assert obs.shape == env.observation_space.shape
    assert not info["action_mask"][small:].any() and info["action_mask"][:small].any()
    # an index past the problem's own actions changes nothing and costs the step reward
    after, reward, terminated, truncated, _ = env.step(small)
    assert np.array_equal(after, obs) and reward == -1.0 and not terminated and not truncated
    with pytest.raises(ProtocolError, match=r"no problem 'p9' here \(problems: p3, p4, p5\)"):
        env.reset(options={"problem": "p9"})


def test_one_generator_draws_the_problem_and_the_outcomes() -> None:
    def episode(seed: int) -> list[float]:
        env = StripsProblemsEnv("gridworld")  # every shipped problem of the domain
        obs, info = env.reset(seed=seed)
        rewards = []
        for _ in range(20):
            action = int(np.flatnonzero(info["action_mask"])[0])
            obs, reward, terminated, truncated, info = env.step(action)
            rewards.append(reward)
            if terminated or truncated:
                break
        return [float(len(env.atoms)), *rewards, *obs.tolist()]

    assert episode(3) == episode(3)
    assert sorted(StripsProblemsEnv("gridworld").problems) == ["p3", "p4", "p5"]


def test_relational_observations_are_the_true_atoms_as_tuples() -> None:
    env = StripsEnv("blocksworld", "p4", observation="relational")
    check_env(env)
    bits = StripsEnv("blocksworld", "p4")
    obs, info = env.reset(seed=2)
    bit_obs, _ = bits.reset(seed=2)
    assert isinstance(env.observation_space, AtomSet) and obs in env.observation_space
    fluent = {a for a in obs if f"({' '.join(a)})" in info["atoms"]}
    assert fluent == {tuple(info["atoms"][i].strip("()").split())
                      for i in np.flatnonzero(bit_obs)}
    assert ("on", "b1", "b4") in obs and ("emptyhand",) in obs
    grid = StripsEnv("gridworld", "p3", observation="relational")
    obs, _ = grid.reset(seed=0)
    assert ("north", "c-1-1", "c-2-1") in obs  # static facts too, as pddlgym gives them
    with pytest.raises(ProtocolError, match=r"observation 'pixels' is not one of bits, "
                                            "relational"):
        StripsEnv("gridworld", "p3", observation="pixels")
    check_env(StripsProblemsEnv("gridworld", observation="relational"))


@pytest.mark.parametrize(("domain", "problem"), [("blocksworld", "p4"), ("gridworld", "p3"),
                                                 ("wumpus", "p5")])
def test_rgb_array_frames_follow_the_state(domain: str, problem: str) -> None:
    pytest.importorskip("matplotlib")
    env = StripsEnv(domain, problem, render_mode="rgb_array")
    obs, info = env.reset(seed=0)
    first = env.render()
    assert isinstance(first, np.ndarray) and first.dtype == np.uint8
    assert first.ndim == 3 and first.shape[2] == 3 and len(np.unique(first.reshape(-1, 3),
                                                                       axis=0)) > 2
    for _ in range(30):  # until the state changes
        action = int(np.flatnonzero(info["action_mask"])[0])
        changed, _, _, _, info = env.step(action)
        if not np.array_equal(changed, obs):
            break
    assert not np.array_equal(changed, obs)
    assert not np.array_equal(env.render(), first)


def test_render_without_a_mode_warns_and_a_wrong_mode_is_refused() -> None:
    env = StripsEnv("blocksworld", "p3")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match=r"render\(\) was called without a render mode: make "
                                         r"the environment with render_mode='ansi' or "
                                         r"'rgb_array'"):
        assert env.render() is None
    with pytest.raises(ProtocolError, match=r"render mode 'human' is not one of ansi, "
                                            "rgb_array"):
        StripsEnv("blocksworld", "p3", render_mode="human")
    made = gymnasium.make("strips_apprentice/gridworld-p3-v0", render_mode="rgb_array")
    made.reset(seed=0)
    assert made.render().shape[2] == 3
