"""The Gymnasium environments: the API checker on every shipped problem, the semantics of
rewards, termination, truncation and masks, and the optimal policy's return through the env."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from strips_apprentice.errors import ProtocolError  # noqa: E402
from strips_apprentice.grounding.reachability import StateIndex, state_keys  # noqa: E402
from strips_apprentice.gym import StripsEnv, shipped_ids  # noqa: E402
from strips_apprentice.resources import shipped_domains  # noqa: E402
from strips_apprentice.solving import solve_problem  # noqa: E402


def test_every_shipped_problem_is_registered() -> None:
    ids = shipped_ids()
    assert "strips_apprentice/blocksworld-p4-v0" in ids
    assert {domain for domain, _ in ids.values()} == set(shipped_domains())
    for id_ in ids:
        assert id_ in gymnasium.registry


@pytest.mark.parametrize("id_", sorted(shipped_ids()), ids=lambda i: i.split("/")[1])
def test_check_env_passes(id_: str) -> None:
    env = gymnasium.make(id_)
    check_env(env.unwrapped)
    obs, info = env.reset(seed=1)
    assert obs.shape == (len(info["atoms"]),) and obs.dtype == np.int8
    assert info["action_mask"].shape == (env.action_space.n,)


def test_observation_mask_and_reward_follow_the_task() -> None:
    env = StripsEnv("blocksworld", "p4")
    obs, info = env.reset(seed=0)
    atoms = info["atoms"]
    true = {atoms[i] for i in np.flatnonzero(obs)}
    assert "(on b1 b4)" in true and "(emptyhand)" in true and "(holding b1)" not in true
    applicable = {env.action_names[i] for i in np.flatnonzero(info["action_mask"])}
    assert np.array_equal(env.action_masks(), info["action_mask"].astype(bool))
    # every pickup of a clear block from where it sits, in both versions
    assert applicable == {"(pickup b1 b4)", "(pickup b3 b2)", "(pickup-unreliable b1 b4)",
                          "(pickup-unreliable b3 b2)"}
    # an inapplicable action changes nothing and costs the step reward
    blocked = env.action_names.index("(putdown b1 table)")
    obs2, reward, terminated, truncated, _ = env.step(blocked)
    assert np.array_equal(obs, obs2) and reward == -1.0 and not terminated and not truncated
    # the reliable pickup works about 80% of the time
    pickup = env.action_names.index("(pickup b1 b4)")
    worked = 0
    for seed in range(400):
        env.reset(seed=seed)
        obs3, reward, *_ = env.step(pickup)
        worked += int(obs3[atoms.index("(holding b1)")])
        assert reward == -1.0
    assert abs(worked / 400 - 0.8) < 0.06


def test_seeded_resets_repeat_the_same_episode() -> None:
    env = StripsEnv("gridworld", "p3")
    runs = []
    for _ in range(2):
        env.reset(seed=7)
        env.action_space.seed(7)
        runs.append([env.step(env.action_space.sample())[0].tobytes() for _ in range(20)])
    assert runs[0] == runs[1]


def test_truncation_at_the_horizon() -> None:
    env = StripsEnv("blocksworld", "p3", horizon=5)
    env.reset(seed=0)
    blocked = env.action_names.index("(putdown b1 table)")
    flags = [env.step(blocked)[2:4] for _ in range(5)]
    assert flags == [(False, False)] * 4 + [(False, True)]


def test_bad_actions_are_refused() -> None:
    env = StripsEnv("blocksworld", "p3")
    env.reset(seed=0)
    with pytest.raises(ProtocolError, match="not in Discrete"):
        env.step(env.action_space.n)


def optimal_returns(domain: str, problem: str | None, episodes: int, seed: int
                    ) -> tuple[np.ndarray, float, float]:
    """Discounted returns of the optimal (non-stationary) policy of ``solve`` run through the
    env, V*(s0), and the mean return of ``solve``'s own simulation of as many episodes."""
    report = solve_problem(domain, problem)
    g = report.ground_mdp
    index = StateIndex.of_rows(g.states)
    env = StripsEnv(domain, problem)
    assert env.action_names == tuple(a.name for a in g.task.actions)
    returns = np.zeros(episodes)
    for e in range(episodes):
        env.reset(seed=seed + e)
        total, discount, t, done = 0.0, 1.0, 0, False
        while not done:
            s = int(index.lookup(state_keys(env.state[None, :]))[0])
            row = int(report.solution.policy_at(int(report.horizon) - t)[s])
            action = int(g.mdp.row_action[row]) if row >= 0 else 0
            if action >= env.action_space.n:  # the dead-end pseudo-action: any action will do
                action = 0
            _, reward, terminated, truncated, _ = env.step(action)
            total += discount * reward
            discount *= report.gamma
            t += 1
            done = terminated or truncated
        returns[e] = total
    simulated = report.simulate(episodes, np.random.default_rng(seed)).mean_return
    return returns, report.value, simulated


def assert_same_mean_return(domain: str, problem: str | None, episodes: int) -> None:
    returns, value, simulated = optimal_returns(domain, problem, episodes, seed=11)
    # two independent means of one distribution (and its exact mean V*): 4 standard errors
    tolerance = 4 * max(returns.std(ddof=1), 0.05) * math.sqrt(2 / episodes)
    assert abs(returns.mean() - simulated) < tolerance
    assert abs(returns.mean() - value) < tolerance


@pytest.mark.parametrize(("name", "problem"), [("blocksworld", "p4"), ("gridworld", "p3"),
                                               ("combination-lock", "p8")])
def test_the_optimal_policy_earns_the_same_return_as_solve_simulate(name: str,
                                                                    problem: str) -> None:
    assert_same_mean_return(name, problem, episodes=300)


FIXTURES = Path(__file__).resolve().parent / "fixtures" / "ippc"


def ippc(path: str) -> str:
    return str(FIXTURES / path)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::strips_apprentice.errors.LanguageWarning")
@pytest.mark.parametrize(("name", "problem", "episodes"), [
    ("blocksworld", "p5", 1000), ("blocksworld", "p6", 1000), ("gridworld", "p4", 1000),
    ("gridworld", "p5", 1000),
    (ippc("ippc2006/blocksworld/domain.pddl"), ippc("ippc2006/blocksworld/p01.pddl"), 400),
    (ippc("ippc2006/zenotravel/domain.pddl"), ippc("ippc2006/zenotravel/p01.pddl"), 1000),
    (ippc("ippc2008/ex-blocksworld-fixed/p01.pddl"), None, 400),
    (ippc("ippc2008/triangle-tireworld/p02.pddl"), None, 1000),
], ids=["blocksworld-p5", "blocksworld-p6", "gridworld-p4", "gridworld-p5",
        "ippc2006-blocksworld-p01", "ippc2006-zenotravel-p01", "ex-blocksworld-fixed-p01",
        "triangle-tireworld-p02"])
def test_the_optimal_policy_through_the_env_on_more_problems(name: str, problem: str | None,
                                                            episodes: int) -> None:
    """Reward effects, conditional effects, dead ends, a goal reward of 1, s0 a goal."""
    assert_same_mean_return(name, problem, episodes)


@pytest.mark.filterwarnings("ignore::strips_apprentice.errors.LanguageWarning",
                            "ignore:.*alternative render modes")
@pytest.mark.parametrize("path", sorted(p for p in FIXTURES.rglob("p*.pddl")),
                         ids=lambda p: f"{p.parent.name}-{p.stem}")
def test_check_env_passes_on_the_ippc_files(path: Path) -> None:
    domain = path.parent / "domain.pddl"
    env = StripsEnv(domain, path) if domain.is_file() else StripsEnv(path)
    check_env(env)


IPPC = "tests/fixtures/ippc/ippc2008/triangle-tireworld/p01.pddl"


@pytest.mark.filterwarnings("ignore::strips_apprentice.errors.LanguageWarning",
                            "ignore:.*alternative render modes")
def test_dead_ends_without_a_step_reward_terminate() -> None:
    """Triangle tireworld declares no step reward: a flat tyre with no spare is a dead end, a
    terminal state of value 0. Random applicable actions run into one now and then."""
    env = StripsEnv(IPPC)
    check_env(env)
    rng = np.random.default_rng(0)
    dead = goal = 0
    for seed in range(200):
        _, info = env.reset(seed=seed)
        while True:
            action = int(rng.choice(np.flatnonzero(info["action_mask"])))
            _, reward, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        assert terminated and not truncated
        if info["goal"]:
            goal += 1
            assert reward == 100.0
        else:
            dead += 1
            assert reward == 0.0 and not info["action_mask"].any()
    assert dead > 10 and goal > 10


def test_the_readme_example_runs(capsys: pytest.CaptureFixture[str]) -> None:
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    gym_section = readme.split("\n## Gymnasium\n", 1)[1].split("\n## ", 1)[0]
    (code,) = re.findall(r"^```python\n(.*?)^```", gym_section, flags=re.M | re.S)
    exec(compile(code, "README.md:Gymnasium", "exec"), {"__name__": "readme_gym"})  # noqa: S102
    name, reward = capsys.readouterr().out.split(")")
    assert name.startswith("(pickup") and float(reward) == -1.0
