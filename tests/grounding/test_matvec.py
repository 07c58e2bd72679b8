"""``MatVec``: T @ x by numpy while the work is small, by scipy.sparse after, bitwise the same
(issue 19's start-up: solving a small problem does without scipy's import)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from strips_apprentice.grounding import mdp as mdp_module
from strips_apprentice.grounding.mdp import ArrayMDP, MatVec, numpy_matvec
from strips_apprentice.planning.backup import GroupedBackup, bellman_backup


def random_mdp(seed: int, n_states: int = 40) -> ArrayMDP:
    """Up to 4 actions a state, of 1-5 outcomes each (some states terminal)."""
    rng = np.random.default_rng(seed)
    table: dict[int, dict[int, list[tuple[float, int, float]]]] = {}
    for s in range(n_states):
        if rng.random() < 0.2:
            continue
        table[s] = {}
        for a in range(int(rng.integers(1, 5))):
            nexts = rng.choice(n_states, size=int(rng.integers(1, 6)), replace=False)
            probs = rng.dirichlet(np.ones(len(nexts)))
            table[s][a] = [(float(p), int(t), float(rng.normal()))
                           for p, t in zip(probs, nexts, strict=True)]
    return ArrayMDP.from_table(table, n_states=n_states)


def csr_arrays(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """A CSR matrix with empty rows, repeated columns, tiny, huge and negative numbers."""
    rng = np.random.default_rng(seed)
    n_rows, n_cols = int(rng.integers(1, 400)), int(rng.integers(1, 400))
    per_row = rng.integers(0, 9, n_rows)
    indptr = np.concatenate(([0], np.cumsum(per_row))).astype(np.int32)
    indices = rng.integers(0, n_cols, int(indptr[-1])).astype(np.int32)
    data = rng.random(len(indices)) * rng.choice([1.0, -1.0, 1e-300, 1e300, 0.0], len(indices))
    return data, indices, indptr, n_cols


def counted_matvec(seed: int) -> tuple[MatVec, sp.csr_matrix, list[int], int]:
    """A MatVec of :func:`csr_arrays`' matrix, that matrix, a list that gains an item each time
    MatVec asks for the matrix, and the column count."""
    data, indices, indptr, n_cols = csr_arrays(seed)
    matrix = sp.csr_matrix((data, indices, indptr), shape=(len(indptr) - 1, n_cols))
    built: list[int] = []

    def build() -> sp.csr_matrix:
        built.append(1)
        return matrix

    return MatVec(data, indices, indptr, build), matrix, built, n_cols


@pytest.fixture
def scipy_not_imported(monkeypatch: pytest.MonkeyPatch) -> None:
    """As in a fresh process that has not imported scipy.sparse (this one has)."""
    monkeypatch.setattr(mdp_module, "scipy_imported", lambda: False)


@pytest.mark.usefixtures("scipy_not_imported")
@pytest.mark.parametrize("seed", range(40))
def test_numpys_product_is_bitwise_scipys(seed: int) -> None:
    matvec, matrix, built, n_cols = counted_matvec(seed)
    rng = np.random.default_rng(1000 + seed)
    with np.errstate(over="ignore", invalid="ignore"):
        for x in (rng.standard_normal(n_cols) * 10.0 ** rng.integers(-30, 30, n_cols),
                  np.where(rng.random(n_cols) < 0.1, -np.inf, rng.random(n_cols)),
                  -np.zeros(n_cols)):
            ours, theirs = matvec(x), matrix @ x
            assert np.array_equal(ours, theirs, equal_nan=True)
            assert np.array_equal(np.signbit(ours), np.signbit(theirs))
    assert built == []  # all numpy's: scipy's matrix was never asked for


@pytest.mark.usefixtures("scipy_not_imported")
@pytest.mark.parametrize("n_rows", [0, 1, 3])
def test_a_matrix_without_entries_gives_float_zeros(n_rows: int) -> None:
    """np.bincount of no items counts (int64) even with weights; the product is 0.0 as
    scipy's (an MDP whose only state is its goal: IPPC-2006 zenotravel p01)."""
    indptr = np.zeros(n_rows + 1, dtype=np.int32)
    data, indices = np.zeros(0), np.zeros(0, dtype=np.int32)
    matrix = sp.csr_matrix((data, indices, indptr), shape=(n_rows, 2))
    ours = MatVec(data, indices, indptr, lambda: matrix)(np.ones(2))
    assert ours.dtype == np.float64 and np.array_equal(ours, matrix @ np.ones(2))
    ours += 0.5  # what the backups do with it


@pytest.mark.usefixtures("scipy_not_imported")
def test_scipy_takes_over_once_the_work_would_have_paid_its_import(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(mdp_module, "MATVEC_WORK", 3 * len(csr_arrays(7)[0]))
    matvec, matrix, built, n_cols = counted_matvec(7)
    x = np.random.default_rng(0).random(n_cols)
    results = [matvec(x) for _ in range(6)]
    assert len(built) == 1  # built once, at the fourth product
    assert all(np.array_equal(r, matrix @ x) for r in results)


@pytest.mark.usefixtures("scipy_not_imported")
def test_a_large_matrix_is_scipys_from_the_start(
        monkeypatch: pytest.MonkeyPatch) -> None:
    entries = len(csr_arrays(3)[0])
    monkeypatch.setattr(mdp_module, "MATVEC_ENTRIES", entries - 1)
    assert not numpy_matvec(entries)
    matvec, matrix, built, n_cols = counted_matvec(3)
    assert built == [1]  # at once, where the caller makes its arrays
    assert np.array_equal(matvec(np.ones(n_cols)), matrix @ np.ones(n_cols))
    assert built == [1]


def test_with_scipy_imported_the_products_are_scipys() -> None:
    matvec, matrix, built, n_cols = counted_matvec(5)
    matvec(np.ones(n_cols))
    assert built == [1]


@pytest.mark.usefixtures("scipy_not_imported")
@pytest.mark.parametrize("seed", range(5))
def test_the_backups_are_bitwise_those_of_the_scipy_matrix(seed: int) -> None:
    mdp = random_mdp(seed)
    values = np.random.default_rng(seed + 50).standard_normal(mdp.n_states)
    q = mdp.expected_reward + 0.9 * (mdp.transition_matrix @ values)
    assert np.array_equal(bellman_backup(mdp, values, 0.9), q)
    assert np.array_equal(GroupedBackup(mdp).q(values, 0.9), q)
