"""``sorted_unique``: ``np.unique(values)`` without importing ``numpy.ma`` (issue 19's start-up),
the same values, dtype and bits."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from strips_apprentice.planning.backup import sorted_unique

ROOT = Path(__file__).resolve().parents[2]
DTYPES = st.sampled_from([np.int64, np.int32, np.uint64, np.uint8, np.float64, np.bool_])


@given(hnp.arrays(DTYPES, hnp.array_shapes(min_dims=1, max_dims=2, min_side=0, max_side=40)))
def test_it_is_np_unique_bit_for_bit(values: np.ndarray) -> None:
    ours, numpys = sorted_unique(values), np.unique(values)
    assert ours.dtype == numpys.dtype and ours.shape == numpys.shape
    assert ours.tobytes() == numpys.tobytes()  # -0.0 against 0.0, NaNs: the same bits


def test_floats_with_signed_zeros_nans_and_infinities() -> None:
    values = np.array([0.0, -0.0, np.nan, -np.inf, 1.5, np.nan, -0.0, np.inf, 1.5])
    assert sorted_unique(values).tobytes() == np.unique(values).tobytes()
    assert sorted_unique(values[:0]).tobytes() == np.unique(values[:0]).tobytes()


def test_it_does_not_import_numpy_ma() -> None:
    script = ("import sys, numpy as np\n"
              "from strips_apprentice.planning.backup import sorted_unique\n"
              "sorted_unique(np.array([3, 1, 3]))\n"
              "sorted_unique(np.array([0.5, -1.0, 0.5]))\n"
              "print('numpy.ma' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                          text=True, check=True, timeout=60)
    assert done.stdout.split() == ["False"]
