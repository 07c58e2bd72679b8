"""The generators: the same bytes as before they streamed, and memory that does not grow with
the text (they write piece by piece)."""

from __future__ import annotations

import hashlib
import os
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice.errors import StripsApprenticeError
from strips_apprentice.generators import (
    GENERATORS,
    STREAMS,
    blocksworld,
    combination_lock,
    estimated_bytes,
    generate_problem,
    gridworld,
    wumpus,
)

# sha256 prefixes of the text the generators wrote when they built it whole (commit cc15c95)
WRITTEN = {
    ("blocksworld", 1, 0): "bed7f91205c4e9ea",
    ("blocksworld", 2, 3): "0da0a0f50d2f0bab",
    ("blocksworld", 7, 1): "e68a9c05a0584647",
    ("blocksworld", 40, 2): "aee40a0731650f47",
    ("blocksworld", 333, 9): "8e04b8e3063ee6fd",
    ("blocksworld", 40000, 3): "0fd5b051da3774de",  # past one batch of random draws
    ("combination-lock", 1, 0): "4cc6c18aede3b388",
    ("combination-lock", 5, 4): "107f3dfa482ee84a",
    ("combination-lock", 64, 1): "fa64ffe6e5c5a3c0",
    ("gridworld", 2, 0): "7234164ccbeb8716",
    ("gridworld", 3, 1): "9eb912f50856ee8f",
    ("gridworld", 17, 2): "ba4bd4964e0dec49",
    ("wumpus", 3, 0): "037a7cddad209c9c",
    ("wumpus", 5, 1): "38bc9ea051c5effb",
    ("wumpus", 12, 2): "cda83286525c3a09",
    ("wumpus", 400, 3): "436a5bc8cfec6393",
}


def digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@pytest.mark.parametrize(("name", "size", "seed"), sorted(WRITTEN),
                         ids=[f"{n}-{s}-seed{r}" for n, s, r in sorted(WRITTEN)])
def test_the_text_is_the_one_written_before(name: str, size: int, seed: int) -> None:
    text = GENERATORS[name](size, np.random.default_rng(seed))
    assert digest(text) == WRITTEN[name, size, seed]
    assert "".join(STREAMS[name](size, np.random.default_rng(seed))) == text


def test_the_options_write_what_they_wrote_before() -> None:
    rng = np.random.default_rng
    assert digest(blocksworld(9, rng(0), horizon=None, layout="table")) == "b56c46f9ed4ec34d"
    assert digest(combination_lock(6, rng(0), horizon=7)) == "9838378044f53db3"
    assert digest(gridworld(4, rng(0), horizon=9, success=0.5)) == "ec247db63af4e395"
    assert digest(wumpus(4, rng(0), horizon=None)) == "113f763c5e5e01a8"


@pytest.mark.parametrize(("name", "size"), [("blocksworld", 60_000), ("gridworld", 160)])
def test_streaming_holds_a_fraction_of_the_text(name: str, size: int) -> None:
    "".join(STREAMS[name](3, np.random.default_rng(0)))  # imports done before measuring
    tracemalloc.start()
    try:
        written = sum(len(chunk) for chunk in STREAMS[name](size, np.random.default_rng(0)))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert written > 2_500_000  # a text that, built whole, would hold more than 2.5 MB
    # built whole, the text alone is more than `written`; blocksworld holds its permutation (8
    # bytes a block, 0.5 MB here), gridworld a chunk of text
    assert peak < written / 3, (peak, written)


def test_write_problem_refuses_over_the_limit_and_writes_in_place(tmp_path: Path) -> None:
    target = tmp_path / "p.pddl"
    with pytest.raises(StripsApprenticeError, match=r"blocksworld --size 100 would write about "
                                                    r"0\.0051 MB, above the limit of 0\.001 MB"
                                                    r" for a file; raise it with "
                                                    r"--max-file-size"):
        generate_problem("blocksworld", 100, np.random.default_rng(0), target, limit=1000)
    assert not target.exists()
    assert estimated_bytes("blocksworld", 100) > 1000
    generate_problem("blocksworld", 100, np.random.default_rng(0), target, limit=None)
    assert target.read_text() == blocksworld(100, np.random.default_rng(0))
    before = os.stat(os.devnull)
    generate_problem("gridworld", 30, np.random.default_rng(0), os.devnull)
    assert os.stat(os.devnull).st_ino == before.st_ino
