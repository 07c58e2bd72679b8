"""The lean full solve keeps its answers exact: the grouped backup over the reachable MDP's own
(int32-pointer) arrays is bitwise the plain backup, the stages kept as changes are the stages,
and the progress hooks report every sweep."""

from __future__ import annotations

import math

import numpy as np
import pytest

from strips_apprentice.grounding import ground, reachable_mdp
from strips_apprentice.language import load
from strips_apprentice.planning.solvers import (
    GroupedBackup,
    StageChanges,
    backward_induction,
    bellman_backup,
    greedy_policy,
    state_max,
    value_iteration,
)


@pytest.fixture(scope="module")
def blocks5():  # type: ignore[no-untyped-def]
    loaded = load("blocksworld", "p5")
    assert loaded.problem is not None
    return reachable_mdp(ground(loaded.domain, loaded.problem)).mdp


@pytest.mark.parametrize("seed", range(3))
def test_grouped_backup_on_a_reachable_mdp_is_bitwise_the_plain_backup(blocks5, seed: int
                                                                       ) -> None:
    mdp = blocks5
    assert mdp.row_ptr.dtype == np.int32  # shared with the CSR matrix, not copied
    sweep = GroupedBackup(mdp)
    assert np.shares_memory(sweep.matrix.data, mdp.probability)
    assert np.shares_memory(sweep.matrix.indices, mdp.next_state)
    # values on a coarse grid: many ties, so the first best row must be found
    values = np.random.default_rng(seed).integers(-3, 1, size=mdp.n_states).astype(float)
    plain_q = bellman_backup(mdp, values, 0.9)
    policy = np.full(mdp.n_states, -1, dtype=np.int32)
    assert np.array_equal(sweep.backup(values, 0.9, policy), state_max(mdp, plain_q))
    assert np.array_equal(policy, greedy_policy(mdp, plain_q))
    q, greedy = sweep.greedy(values, 0.9)
    assert np.array_equal(q, plain_q) and np.array_equal(greedy, policy)


def test_stages_kept_as_changes_are_the_stages(blocks5) -> None:
    mdp = blocks5
    solution = backward_induction(mdp, 40, 1.0)
    changes = solution.stage_changes
    assert isinstance(changes, StageChanges) and len(changes) == solution.iterations
    stages = solution.stages
    assert stages is not None and stages.shape == (solution.iterations, mdp.n_states)
    assert changes.nbytes < stages.nbytes / 4  # few states change from one stage to the next
    # each stage is the greedy policy of the values with one step fewer to go
    values = np.zeros(mdp.n_states)
    for t in range(len(stages)):
        q = bellman_backup(mdp, values, 1.0)
        assert np.array_equal(stages[t], greedy_policy(mdp, q)), t
        values = state_max(mdp, q)
    assert np.array_equal(solution.policy, stages[-1])
    assert solution.stages is stages  # built once; changes made to it stay


def test_progress_is_called_once_per_sweep(blocks5) -> None:
    calls: list[tuple[int, float]] = []
    solution = value_iteration(blocks5, 0.9, progress=lambda i, r: calls.append((i, r)))
    assert [i for i, _ in calls] == list(range(1, solution.iterations + 1))
    assert calls[-1][1] == solution.residual and all(r >= 0 for _, r in calls)
    calls.clear()
    solution = backward_induction(blocks5, 30, progress=lambda i, r: calls.append((i, r)))
    assert [i for i, _ in calls] == list(range(1, solution.iterations + 1))
    assert math.isclose(calls[0][1], 1.0)  # V_1 = -1 everywhere but the goal


@pytest.mark.parametrize("rule", ["penalty", "maxprob"])
def test_ssp_progress_counts_every_sweep_of_either_rule(blocks5, rule: str) -> None:
    from strips_apprentice.planning.ssp import DeadEnds, ssp_value_iteration

    calls: list[tuple[int, float]] = []
    solution = ssp_value_iteration(blocks5, 1e-6, DeadEnds(rule),
                                   progress=lambda i, r: calls.append((i, r)))
    # MAXPROB's two passes (goal probability, then the conditioned SSP) are counted on
    assert [i for i, _ in calls] == list(range(1, solution.iterations + 1))
    assert calls[-1][1] == solution.residual <= 1e-6


def test_expected_rewards_widen_to_float64_mid_way_without_reading_unwritten_rows(
        blocks5, monkeypatch: pytest.MonkeyPatch) -> None:
    """Blocks of rows summed in float32 while exact; a later block that is not widens the
    answer to float64, copying only the rows already written (the rest of the float32 buffer
    is uninitialised memory: casting it warned of invalid values when it held NaN patterns)."""
    from dataclasses import replace

    from strips_apprentice.grounding import mdp as mdp_module
    reward = blocks5.reward.copy()
    first = int(blocks5.row_ptr[len(blocks5.row_ptr) // 2])
    reward[first:] += 0.1  # exact in float32 before, not after
    mdp = replace(blocks5, reward=reward)
    monkeypatch.setattr(mdp_module, "_REWARD_BLOCK", 97)
    expected = np.add.reduceat(mdp.probability * mdp.reward, mdp.row_ptr[:-1])
    empty = mdp.row_ptr[:-1] == mdp.row_ptr[1:]
    expected[empty] = 0.0
    real_empty = np.empty
    with monkeypatch.context() as patch, np.errstate(all="raise"):
        # uninitialised memory, made to hold a signalling NaN pattern everywhere
        patch.setattr(np, "empty", lambda shape, dtype: np.full(
            shape, 0x7F800001, np.uint32).view(np.float32).astype(dtype, copy=False)
            if np.dtype(dtype) == np.float32 else real_empty(shape, dtype))
        got = mdp_module.row_expected_reward(mdp, compact=True)
    assert np.empty is real_empty
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got[~empty], expected[~empty])
