"""The outcome merge of the reachability layer loop equals the pairwise merge it replaced, bit for
bit (entry order and probability sums), on random outcome tables with many repeats."""

from __future__ import annotations

import numpy as np
import pytest

from strips_apprentice.grounding.reachability import _merge_outcomes


def _pairwise_merge(src: np.ndarray, action_id: int, ids: np.ndarray, probs: np.ndarray,
                    rewards: np.ndarray) -> tuple[np.ndarray, ...]:
    probs = probs.copy()
    k = probs.shape[1]
    for later in range(1, k):
        for earlier in range(later):
            same = ((ids[:, later] == ids[:, earlier]) & (rewards[:, later] == rewards[:, earlier])
                    & (probs[:, earlier] > 0) & (probs[:, later] > 0))
            probs[same, earlier] += probs[same, later]
            probs[same, later] = 0.0
    keep = probs > 0
    return (src, np.full(len(src), action_id, dtype=np.int32), keep.sum(axis=1),
            ids[keep].astype(np.int32), probs[keep], rewards[keep])


@pytest.mark.parametrize("seed", range(20))
def test_merge_equals_the_pairwise_merge(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, k = int(rng.integers(0, 12)), int(rng.integers(1, 40))
    ids = rng.integers(0, 4, size=(n, k))
    rewards = rng.choice([0.0, -1.0, 0.5], size=(n, k))
    probs = rng.random((n, k)) * (rng.random((n, k)) < 0.8)  # some padding zeros
    probs /= np.maximum(probs.sum(axis=1, keepdims=True), 1e-12)
    src = np.arange(n) + 7
    got = _merge_outcomes(src, 3, ids, probs, rewards)
    want = _pairwise_merge(src, 3, ids, probs, rewards)
    for a, b in zip(got, want, strict=True):
        assert a.dtype.kind == b.dtype.kind
        np.testing.assert_array_equal(a, b)
