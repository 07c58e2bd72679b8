"""The memory bound of the reachable MDP: --max-states counted inside a layer, and --max-memory,
checked against an estimate before every large allocation. The CLI runs in a subprocess under a
real address-space limit (``RLIMIT_AS``), so a failure cannot take the suite down."""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice.errors import GroundingError
from strips_apprentice.generators import GENERATORS
from strips_apprentice.grounding import ground, reachable_mdp
from strips_apprentice.grounding.budget import MemoryBudget, default_max_memory, parse_size
from strips_apprentice.language import load
from strips_apprentice.planning import backward_induction, solve
from strips_apprentice.planning.solvers import solver_bytes

ROOT = Path(__file__).resolve().parents[2]
MIB = 1 << 20


def blocks_file(tmp_path: Path, size: int) -> Path:
    """What ``generate blocksworld --size N -o FILE`` writes (seed 0)."""
    path = tmp_path / f"b{size}.pddl"
    path.write_text(GENERATORS["blocksworld"](size, np.random.default_rng(0)))
    return path


def solve_limited(problem: Path, address_space: int, *flags: str) -> subprocess.CompletedProcess:
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (address_space, address_space))

    return subprocess.run(
        [sys.executable, "-m", "strips_apprentice", "solve", "blocksworld", str(problem),
         "--planner", "vi", *flags],
        cwd=ROOT, capture_output=True, text=True, timeout=300, preexec_fn=limit, check=False)


def assert_clean_stop(done: subprocess.CompletedProcess, problem: Path, flag: str) -> None:
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr
    # the error's line (progress lines may come first where the stop takes over 10 s)
    first = next((line for line in done.stderr.splitlines() if " error: " in line), "")
    assert first.startswith(f"{problem}:1:1: error: "), done.stderr  # located as the file
    assert flag in first
    assert " reachable states " in first or " reachable states (" in first


def test_max_memory_stops_blocksworld_30_in_its_first_layers(tmp_path: Path) -> None:
    # before: one breadth-first layer of 30 blocks outgrew a 24 GB machine
    problem = blocks_file(tmp_path, 30)
    done = solve_limited(problem, 1 << 30, "--max-memory", "40M")
    assert_clean_stop(done, problem, "--max-memory 40.0 MiB")
    assert "raise --max-memory" in done.stderr


def test_max_memory_stops_the_search_too(tmp_path: Path) -> None:
    # before: --planner lao and lrtdp accepted --max-memory and ignored it
    done = subprocess.run(
        [sys.executable, "-m", "strips_apprentice", "solve", "blocksworld", "p6", "--planner",
         "lao", "--max-memory", "1M"], cwd=ROOT, capture_output=True, text=True, timeout=300,
        check=False)
    assert done.returncode == 1, done.stderr
    # the error line, after any progress line (one per 10 s off a terminal: a loaded machine)
    first = next(line for line in done.stderr.splitlines() if " error: " in line)
    assert re.fullmatch(r".*p6\.pddl:1:1: error: out of memory budget: the search generated "
                        r"[\d,]+ states, about [\d.]+ [KM]iB held, and the next step needs "
                        r"about [\d.]+ (B|KiB|MiB) more, over --max-memory 1\.0 MiB; raise "
                        r"--max-memory, try another heuristic or solve a smaller problem; lao "
                        r"stopped there; backward induction \(--planner vi\) takes fewer bytes a "
                        r"state than the search's graph \(each reachable state once, in flat "
                        r"arrays\) and may fit", first), first


def test_max_states_is_counted_inside_a_layer(tmp_path: Path) -> None:
    # before: the limit was checked after a whole layer (170,941 states here; at 2,000,000 one
    # layer of 30 blocks outgrew the address space)
    problem = blocks_file(tmp_path, 30)
    done = solve_limited(problem, 1 << 30, "--max-states", "20000")
    assert_clean_stop(done, problem, "raise --max-states")
    found = int(done.stderr.split("(found ")[1].split()[0].replace(",", ""))
    assert 20_000 < found < 60_000  # stopped within a chunk or so, not a layer later


@pytest.mark.slow
@pytest.mark.parametrize("size", [14, 30])
def test_the_default_budget_follows_the_address_space_limit(tmp_path: Path, size: int) -> None:
    # before: "error: out of memory; lower --max-states", naming neither the count nor the flag
    problem = blocks_file(tmp_path, size)
    done = solve_limited(problem, 450 * MIB)
    assert_clean_stop(done, problem, "the default --max-memory")


def test_reachable_mdp_checks_the_budget_before_allocating() -> None:
    loaded = load("blocksworld", "p7")
    assert loaded.problem is not None
    task = ground(loaded.domain, loaded.problem)
    counts: list[int] = []
    with pytest.raises(GroundingError, match=r"out of memory budget: [\d,]+ reachable states"):
        reachable_mdp(task, max_memory=4 * MIB, progress=counts.append)
    assert counts and counts == sorted(counts)
    full = reachable_mdp(task, progress=counts.append)
    assert counts[-1] == full.mdp.n_states == 65_990


def test_the_budget_and_sizes() -> None:
    assert parse_size("800M") == 800 * MIB
    assert parse_size("2.5GiB") == int(2.5 * (1 << 30))
    assert parse_size("1000") == 1000
    # one rule for every SIZE: a letter or letter-iB binary, letter-B decimal, any case
    assert parse_size("800MiB") == parse_size("800m") == 800 * MIB
    assert parse_size("800MB") == parse_size("800mb") == 800_000_000
    assert (parse_size("2k"), parse_size("2kB"), parse_size("2KB"), parse_size("3B")) == (
        2048, 2000, 2000, 3)
    assert parse_size("0", minimum=0) == 0
    for bad in ("", "4X", "-1G", "0", "4Gi", "4 iB"):
        with pytest.raises(ValueError):
            parse_size(bad)
    assert 0 < default_max_memory()
    MemoryBudget(100).check(40, 60, 10, 0)
    with pytest.raises(GroundingError, match="10 reachable states found within 1 step of"):
        MemoryBudget(100).check(40, 61, 10, 0)


def test_value_iteration_checks_the_budget_for_its_own_arrays() -> None:
    # before: past the enumeration, the planner's arrays were not counted: under this address
    # space the MAXPROB rule's auxiliary MDPs (5x the MDP) raised MemoryError, "error: out of
    # memory in solve", neither located nor saying where it stopped
    done = subprocess.run(
        [sys.executable, "-m", "strips_apprentice", "solve", "blocksworld", "p7", "--horizon",
         "inf", "--planner", "vi", "--dead-ends", "maxprob", "--max-memory", "60M"],
        cwd=ROOT, capture_output=True, text=True, timeout=300, check=False,
        preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30)))
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr
    first = done.stderr.splitlines()[0]
    assert re.fullmatch(r".*p7\.pddl:1:1: error: out of memory budget: SSP value iteration "
                        r"stopped before its first backup, with the reachable MDP of 65,990 "
                        r"states and 746,308 transitions built, about [\d.]+ MiB held, and the "
                        r"next step needs about [\d.]+ MiB more, over --max-memory 60\.0 MiB; "
                        r"raise --max-memory or solve a smaller problem", first), first


@pytest.mark.parametrize(("flags", "refusal"), [
    ((), "out of memory budget: SSP value iteration stopped before its first backup"),
    (("--max-memory", "2G"), "out of address space: SSP value iteration stopped before its "
                             "first backup"),
], ids=["default budget", "budget over the address space"])
def test_the_planners_arrays_are_checked_against_the_address_space(
        flags: tuple[str, ...], refusal: str) -> None:
    # under 300 MiB of address space the enumeration fits (about 35 MiB), the planner's arrays
    # then do not (about 100 MiB more): within the default budget (half of what is left), and
    # within what is left where --max-memory is larger than that
    done = subprocess.run(
        [sys.executable, "-m", "strips_apprentice", "solve", "blocksworld", "p7", "--horizon",
         "inf", "--planner", "vi", "--dead-ends", "maxprob", *flags],
        cwd=ROOT, capture_output=True, text=True, timeout=300, check=False,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1"},  # its threads' address space
        preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_AS, (300 * MIB, 300 * MIB)))
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr and "out of memory in" not in done.stderr
    first = done.stderr.splitlines()[0]
    assert first.startswith(f"domains/blocksworld/p7.pddl:1:1: error: {refusal}"), first
    assert ("the default --max-memory" in first) == (not flags)


def test_backward_induction_says_after_how_many_backups_it_stopped() -> None:
    loaded = load("blocksworld", "p6")
    task = ground(loaded.domain, loaded.require_problem())
    mdp = reachable_mdp(task).mdp
    full = backward_induction(mdp, 100)
    assert full.stages is not None and full.iterations > 10
    # room for the first stage's policy (4 bytes a state) and a little of the next ones'
    budget = MemoryBudget(4 * mdp.n_states + 4 * mdp.n_states + 1)
    with pytest.raises(GroundingError, match=(
            r"out of memory budget: backward induction stopped after (\d+) of 100 backups on "
            r"the reachable MDP of 7,057 states, its stage policies holding [\d.]+ KiB, .*; "
            "raise --max-memory, try a shorter horizon or solve a smaller problem")) as caught:
        backward_induction(mdp, 100, budget=budget)
    after = re.search(r"after (\d+) of", caught.value.message)
    assert after is not None and 1 <= int(after.group(1)) < full.iterations
    # the same through solve(), which counts its arrays first
    with pytest.raises(GroundingError, match="backward induction stopped before its first"):
        solve(mdp, 1.0, 100, budget=MemoryBudget(solver_bytes(mdp, 100) - 1))
    fits = solve(mdp, 1.0, 100, budget=MemoryBudget(solver_bytes(mdp, 100) + (1 << 20)))
    assert np.array_equal(fits.values, full.values)
