"""``learn`` honours its memory budget (issue 18): a problem whose learning arrays (dense, or
sparse where the dense ones do not fit) would not fit is refused before they are allocated, by
the budget of --max-memory or, by default, of the address space a real RLIMIT_AS leaves; the
process is never killed."""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from strips_apprentice.agent import LearningEnvironment
from strips_apprentice.agent.footprint import bytes_per_pair
from strips_apprentice.errors import GroundingError
from strips_apprentice.language import load

ROOT = Path(__file__).resolve().parents[2]
LIMIT = 800 << 20  # address space: about 650 MiB left after the imports, a budget of half


def learn_under_limit(*args: str) -> subprocess.CompletedProcess[str]:
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (LIMIT, LIMIT))

    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1",
               OMP_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "strips_apprentice", "learn", *args],
                          capture_output=True, text=True, preexec_fn=limit, env=env,
                          cwd=ROOT, timeout=600)


def test_learn_refuses_under_a_real_address_space_limit() -> None:
    refused = learn_under_limit("blocksworld", "p8", "--episodes", "1")
    assert refused.returncode == 1, refused.stderr
    # refused while its states are found (the reachable MDP's own budget or the learning
    # rows'), located at the problem's file as solve's refusals are
    assert re.match(r"\S*p8\.pddl:1:1: error: out of memory budget: ", refused.stderr), \
        refused.stderr
    assert "default --max-memory" in refused.stderr
    assert "Traceback" not in refused.stderr and "MemoryError" not in refused.stderr
    # under the same limit, 6 blocks (7,057 states, 168 ground actions: 1.2 M pairs, whose
    # dense arrays would not fit) runs on the sparse layout
    fits = learn_under_limit("blocksworld", "p6", "--episodes", "1")
    assert fits.returncode == 0, fits.stderr
    assert "1 trace in 1 episode" in fits.stdout or "0 traces in 1 episode" in fits.stdout


def test_the_budget_given_is_the_one_checked() -> None:
    loaded = load("blocksworld", "p5")
    assert loaded.problem is not None
    pairs = 866 * 120
    need = pairs * bytes_per_pair(2, 1, 0, 0, False)
    with pytest.raises(GroundingError,
                       match=r"([\d,]+|866) reachable states times 120 ground actions"):
        LearningEnvironment(loaded.domain, loaded.problem, 1.0, 100.0, max_memory=need // 2,
                            pairs="dense")
    # the default layout fits that budget by going sparse
    sparse = LearningEnvironment(loaded.domain, loaded.problem, 1.0, 100.0,
                                 max_memory=need // 2)
    assert not sparse.dense and sparse.n_rows < pairs // 4
    env = LearningEnvironment(loaded.domain, loaded.problem, 1.0, 100.0,
                              max_memory=2 * need)
    assert len(env.states) == 866 and env.n_actions == 120 and env.dense


def test_a_problem_far_over_the_budget_is_refused_while_its_states_are_found() -> None:
    """blocksworld p7 (65,990 states, 224 ground actions, some 5 GiB of dense learning arrays)
    under 100 MiB: refused after the first chunk of the expansion, not after all of it."""
    loaded = load("blocksworld", "p7")
    assert loaded.problem is not None
    with pytest.raises(GroundingError) as caught:
        LearningEnvironment(loaded.domain, loaded.problem, 1.0, 100.0, max_memory=100 << 20,
                            pairs="dense")
    message = caught.value.message
    assert re.match(r"out of memory budget: at least ([\d,]+) reachable states times 224 "
                    r"ground actions", message), message
    found = int(re.search(r"at least ([\d,]+)", message).group(1).replace(",", ""))  # type: ignore[union-attr]
    assert found < 65_990
    assert "over --max-memory 100.0 MiB" in message


def test_the_sparse_layout_is_refused_over_its_budget_too() -> None:
    loaded = load("blocksworld", "p7")
    assert loaded.problem is not None
    with pytest.raises(GroundingError, match=r"65,990 reachable states have [\d,]+ rows \(a row "
                                             r"per \(state, action\) pair that applies"):
        LearningEnvironment(loaded.domain, loaded.problem, 1.0, 100.0, max_memory=60 << 20)
