"""Benchmark: grounding, reachability and value iteration on the stochastic blocks world.

Run from the repository root::

    PYTHONPATH=. python bench/bench_planner.py                  # 4..8 blocks
    PYTHONPATH=. python bench/bench_planner.py --blocks 6 7 --repeat 9
    PYTHONPATH=. python bench/bench_planner.py --profile        # + cProfile of reachable_mdp

Every problem size runs in a fresh interpreter (this script started again with the hidden
``--worker`` flag), so that its peak RSS (``ru_maxrss``, a high-water mark for the whole process)
belongs to that size alone. The worker prints one JSON line; the parent prints the tables. See
``bench/README.md`` for what every column means. A benchmark, not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import math
import pstats
import re
import resource
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

DOMAIN = "blocksworld"
GIB = 1024**3
MIB = 1024**2
RESULT_TAG = "RESULT "

TARGET_SECONDS = 60.0
TARGET_BYTES = 4 * GIB
TARGET_SWEEP_RATIO = 2.0
TARGET_SPEEDUP = 3.0


# ---------------------------------------------------------------------- measuring
def peak_rss_bytes() -> int:
    """The process's peak resident set so far (Linux reports ``ru_maxrss`` in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def best_seconds_per_call(calls: dict[str, Callable[[], object]], repeat: int,
                          min_seconds: float = 0.1) -> dict[str, float]:
    """Best-of-``repeat`` seconds per call of each function.

    Each timing loops a call often enough to last about ``min_seconds``; the functions take
    turns within every repetition, so load from other users of the machine hits all of them
    alike. The minimum is the estimate least disturbed by that load.
    """
    numbers: dict[str, int] = {}
    for name, call in calls.items():
        start = time.perf_counter()
        call()
        elapsed = time.perf_counter() - start
        numbers[name] = max(1, math.ceil(min_seconds / max(elapsed, 1e-9)))
    best = dict.fromkeys(calls, math.inf)
    for _ in range(repeat):
        for name, call in calls.items():
            start = time.perf_counter()
            for _ in range(numbers[name]):
                call()
            best[name] = min(best[name], (time.perf_counter() - start) / numbers[name])
    return best


# ---------------------------------------------------------------------- pymdptoolbox
def inapplicable_penalty(reward: np.ndarray, gamma: float) -> float:
    """Reward of the self-loop standing in for an inapplicable action in pymdptoolbox.

    From ``V_0 = 0`` every value iterate lies in ``[lo, hi]`` with
    ``lo = min(r_min, 0) / (1 - gamma)`` and ``hi = max(r_max, 0) / (1 - gamma)``, and every
    applicable action has ``Q >= r_min + gamma * lo >= lo``. A self-loop with reward
    ``lo - gamma * hi - 1`` has ``Q <= lo - 1``, so it is never the maximum, while staying small
    enough not to swamp the values in floating point (as -1e6 could for small rewards).
    """
    r_min = min(float(reward.min()), 0.0) if len(reward) else 0.0
    r_max = max(float(reward.max()), 0.0) if len(reward) else 0.0
    lo, hi = r_min / (1 - gamma), r_max / (1 - gamma)
    return lo - gamma * hi - 1.0


def to_mdptoolbox(mdp: Any, penalty: float) -> tuple[list[sp.csr_matrix], np.ndarray]:
    """P as one (S x S) CSR matrix per ground action, R as (S x A) expected rewards.

    Where an action is inapplicable, and in every terminal state, the action is a self-loop:
    with reward ``penalty`` in a non-terminal state (never chosen), with reward 0 in a terminal
    one (absorbing, V = 0, as in our planners).
    """
    n_states, n_actions = mdp.n_states, len(mdp.action_names)
    matrix = mdp.transition_matrix
    row_state, row_action = mdp.row_state, mdp.row_action.astype(np.int64)
    applicable = np.zeros((n_actions, n_states), dtype=bool)
    applicable[row_action, row_state] = True
    rewards = np.full((n_states, n_actions), penalty)
    rewards[mdp.terminal, :] = 0.0
    rewards[row_state, row_action] = mdp.expected_reward
    order = np.argsort(row_action, kind="stable")  # rows of each action, by state
    bounds = np.searchsorted(row_action[order], np.arange(n_actions + 1))
    transitions = []
    for action in range(n_actions):
        rows = order[bounds[action]:bounds[action + 1]]
        sub = matrix[rows]
        loops = np.flatnonzero(~applicable[action])
        coo_rows = np.concatenate((np.repeat(row_state[rows], np.diff(sub.indptr)), loops))
        coo_cols = np.concatenate((sub.indices, loops))
        data = np.concatenate((sub.data, np.ones(len(loops))))
        transitions.append(sp.csr_matrix((data, (coo_rows, coo_cols)),
                                         shape=(n_states, n_states)))
    return transitions, rewards


def check_sparse_mdp(transitions: Sequence[sp.csr_matrix], rewards: np.ndarray) -> None:
    """pymdptoolbox's ``util.check`` for CSR matrices, on their stored entries only.

    The library's own check evaluates ``matrix >= 0``, which recent scipy answers with a sparse
    matrix holding all S^2 pairs (6.5 minutes at 6 blocks, out of memory at 7).
    """
    n_states = rewards.shape[0]
    if rewards.shape != (n_states, len(transitions)):
        raise ValueError(f"R has shape {rewards.shape}, not (S, A)")
    for matrix in transitions:
        if matrix.shape != (n_states, n_states):
            raise ValueError(f"a transition matrix has shape {matrix.shape}, not (S, S)")
        if np.any(matrix.data < 0):
            raise ValueError("a transition probability is negative")
        if np.max(np.abs(np.asarray(matrix.sum(axis=1)).ravel() - 1)) > 10 * np.spacing(1.0):
            raise ValueError("a row of a transition matrix does not sum to 1")


def run_mdptoolbox(mdp: Any, solution: Any, gamma: float, epsilon: float) -> dict[str, Any]:
    from unittest import mock

    import mdptoolbox.mdp
    import mdptoolbox.util

    class UnboundedValueIteration(mdptoolbox.mdp.ValueIteration):  # type: ignore[misc]
        """ValueIteration without its iteration bound (Puterman 6.6.6), which the constructor
        computes with an (A x S) dense array per state: O(A S^2), hours at 7 blocks. Only
        the bound on the number of sweeps is lost; the stopping rule is untouched."""

        def _boundIter(self, epsilon: float) -> None:  # noqa: N802 (the library's name)
            self.max_iter = 1_000_000

    out: dict[str, Any] = {}
    penalty = inapplicable_penalty(mdp.reward, gamma)
    start = time.perf_counter()
    transitions, rewards = to_mdptoolbox(mdp, penalty)
    out["convert_s"] = time.perf_counter() - start
    start = time.perf_counter()
    # pymdptoolbox stops when span(V_k+1 - V_k) < epsilon (1 - gamma) / gamma; ours when
    # max|V_k+1 - V_k| <= epsilon (1 - gamma) / (2 gamma). Half our epsilon makes the
    # thresholds equal.
    with mock.patch.object(mdptoolbox.util, "check", check_sparse_mdp):
        solver = UnboundedValueIteration(transitions, rewards, gamma, epsilon=epsilon / 2)
    out["setup_s"] = time.perf_counter() - start
    start = time.perf_counter()
    solver.run()
    out["run_s"] = time.perf_counter() - start
    values = np.asarray(solver.V)
    policy = np.asarray(solver.policy)
    nonterminal = ~mdp.terminal
    applicable = np.zeros((len(mdp.action_names), mdp.n_states), dtype=bool)
    applicable[mdp.row_action, mdp.row_state] = True
    ours = mdp.row_action[solution.policy[nonterminal]]
    out.update(
        iterations=int(solver.iter),
        threshold=float(solver.thresh),
        penalty=penalty,
        max_value_diff=float(np.max(np.abs(values - solution.values))),
        policy_diff=int(np.count_nonzero(policy[nonterminal] != ours)),
        inapplicable_chosen=int(np.count_nonzero(
            ~applicable[policy[nonterminal], np.flatnonzero(nonterminal)])),
        stored_entries=int(sum(p.nnz for p in transitions)),
    )
    return out


# ---------------------------------------------------------------------- one size (worker)
def load_and_ground(blocks: int) -> Any:
    """The ground task of ``domains/blocksworld/p<blocks>.pddl``."""
    from strips_apprentice.grounding import ground
    from strips_apprentice.language import load

    loaded = load(DOMAIN, f"p{blocks}")
    if loaded.problem is None:
        raise SystemExit(f"{DOMAIN} p{blocks}: no problem loaded")
    return ground(loaded.domain, loaded.problem)


def measure(blocks: int, gamma: float, epsilon: float, repeat: int,
            with_mdptoolbox: bool) -> dict[str, Any]:
    """Everything printed for one problem size; runs in its own process."""
    import strips_apprentice.language  # noqa: F401 (imported before the RSS baseline)
    from strips_apprentice.grounding import reachable_mdp
    from strips_apprentice.planning import value_iteration
    from strips_apprentice.planning.solvers import GroupedBackup

    out: dict[str, Any] = {"blocks": blocks}
    baseline = peak_rss_bytes()
    start = time.perf_counter()
    task = load_and_ground(blocks)
    grounded = time.perf_counter()
    ground_mdp = reachable_mdp(task)
    reached = time.perf_counter()
    mdp = ground_mdp.mdp
    solution = value_iteration(mdp, gamma, epsilon)
    solved = time.perf_counter()
    peak = peak_rss_bytes()
    out.update(
        states=mdp.n_states, rows=mdp.n_rows, entries=mdp.n_entries,
        actions=len(mdp.action_names), depth=ground_mdp.depth,
        ground_s=grounded - start, reach_s=reached - grounded, plan_s=solved - reached,
        total_s=solved - start, iterations=solution.iterations,
        residual=solution.residual, value_s0=solution.value(mdp.initial_state),
        peak_rss=peak, rss_growth=peak - baseline, baseline_rss=baseline,
        mdp_bytes=mdp.nbytes,
    )

    values = solution.values
    matrix = mdp.transition_matrix
    expected = mdp.expected_reward
    starts = mdp.row_starts
    grouping = time.perf_counter()
    sweep = GroupedBackup(mdp)
    out["grouping_s"] = time.perf_counter() - grouping
    sweeps = best_seconds_per_call({
        "ours": lambda: sweep.backup(values, gamma),
        "matvec": lambda: matrix @ values,
        "bare": lambda: np.maximum.reduceat(expected + gamma * (matrix @ values), starts),
    }, repeat)
    out["warm_plan_s"] = best_seconds_per_call(
        {"vi": lambda: value_iteration(mdp, gamma, epsilon)}, min(repeat, 3), 0.0)["vi"]
    out.update(nnz=int(matrix.nnz), sweep_ours_s=sweeps["ours"],
               sweep_matvec_s=sweeps["matvec"], sweep_bare_s=sweeps["bare"])
    # In pymdptoolbox the distance V_k+1 - V_k is a span, ours a sup norm. They agree when
    # V only falls from V_0 = 0 (no positive reward, penalties included) and some state stays
    # at 0 (a terminal one): then span = 0 - min = max |.|.
    out["span_is_sup"] = bool(float(mdp.reward.max(initial=0.0)) <= 0 and mdp.terminal.any())
    n_actions = len(mdp.action_names)
    out["mdptoolbox_estimate_bytes"] = (
        n_actions * mdp.n_states * (8 + 4 + 4 + 8 + 8 + 8)  # P; R given, R kept; Q
        + mdp.n_entries * 12)
    if with_mdptoolbox:
        out["mdptoolbox"] = run_mdptoolbox(mdp, solution, gamma, epsilon)
    return out


def run_worker(blocks: int, args: argparse.Namespace) -> dict[str, Any]:
    """Measure one size in a fresh interpreter and return its JSON result."""
    command = [sys.executable, __file__, "--worker", str(blocks), "--gamma", repr(args.gamma),
               "--epsilon", repr(args.epsilon), "--repeat", str(args.repeat),
               "--mdptoolbox-max-blocks", str(args.mdptoolbox_max_blocks)]
    done = subprocess.run(command, stdout=subprocess.PIPE, text=True, check=False)
    for line in done.stdout.splitlines():
        if line.startswith(RESULT_TAG):
            result: dict[str, Any] = json.loads(line[len(RESULT_TAG):])
            return result
    return {"blocks": blocks, "error": f"worker exited with status {done.returncode} "
                                       "(its stderr is above)"}


# ---------------------------------------------------------------------- printing
def table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h)
              for i, h in enumerate(headers)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(headers, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(lines)


def fmt_s(seconds: float) -> str:
    return f"{seconds:.4f}" if seconds < 1 else f"{seconds:.2f}"


def fmt_ms(seconds: float) -> str:
    return f"{seconds * 1e3:.3f}"


def print_report(results: list[dict[str, Any]], args: argparse.Namespace) -> None:
    ok = [r for r in results if "error" not in r]
    threshold = args.epsilon * (1 - args.gamma) / (2 * args.gamma)
    print(f"blocksworld (Walsh et al. 4.2), gamma = {args.gamma}, epsilon = {args.epsilon}: "
          f"value iteration stops at max|V_k+1 - V_k| <= eps(1-gamma)/(2 gamma) = "
          f"{threshold:.4g}")
    print()
    print("Table 1: build and solve (each size in a fresh process; "
          "peak RSS = ru_maxrss through load+ground+reach+solve, "
          "dRSS = its growth over the RSS after imports)")
    rows1 = []
    for r in results:
        if "error" in r:
            rows1.append([str(r["blocks"]), "failed: " + r["error"]] + [""] * 10)
            continue
        throughput = r["entries"] * r["iterations"] / r["plan_s"]
        rows1.append([
            str(r["blocks"]), f"{r['states']:,}", f"{r['entries']:,}", f"{r['rows']:,}",
            str(r["actions"]), fmt_s(r["ground_s"]), fmt_s(r["reach_s"]), fmt_s(r["plan_s"]),
            str(r["iterations"]), f"{throughput / 1e6:.1f}",
            f"{r['peak_rss'] / MIB:.0f}", f"{r['rss_growth'] / MIB:.0f}",
        ])
    print(table(["blocks", "states", "entries", "rows", "actions", "ground s", "reach s",
                 "plan s", "iters", "VI Mentries/s", "peak RSS MiB", "dRSS MiB"], rows1))
    print("  ground = load + ground; reach = reachable_mdp; plan = value_iteration (first call, "
          "builds the CSR matrix);\n  VI Mentries/s = entries x iters / plan s "
          "(millions of stored transition entries processed per second)")
    print()
    print(f"Table 2a: milliseconds per Bellman sweep at the converged V, best of {args.repeat}")
    rows2 = []
    for r in ok:
        rows2.append([
            str(r["blocks"]), f"{r['nnz']:,}", fmt_ms(r["sweep_ours_s"]),
            fmt_ms(r["sweep_matvec_s"]), f"{r['sweep_ours_s'] / r['sweep_matvec_s']:.2f}",
            fmt_ms(r["sweep_bare_s"]), f"{r['sweep_bare_s'] / r['sweep_matvec_s']:.2f}",
        ])
    print(table(["blocks", "CSR nnz", "ours ms", "T@V ms", "ours/T@V", "bare ms",
                 "bare/T@V"], rows2))
    print("  ours = GroupedBackup(m).backup(V, gamma), the sweep value_iteration and "
          "backward_induction run (its one-off regrouping is part of 'plan s'); T@V = "
          "m.transition_matrix @ V alone;\n  bare = np.maximum.reduceat(r + gamma * (T @ V), "
          "row_starts) (no scatter into the terminal states)")
    print()
    print("Table 2b: pymdptoolbox ValueIteration on the same MDP, same tolerance")
    rows3 = []
    notes: set[str] = set()
    skipped = []
    for r in ok:
        t = r.get("mdptoolbox")
        if t is None:
            rows3.append([str(r["blocks"]), fmt_s(r["warm_plan_s"]), str(r["iterations"])]
                         + ["skipped"] + [""] * 8)
            skipped.append(f"  {r['blocks']} blocks skipped: more than --mdptoolbox-max-blocks "
                           f"{args.mdptoolbox_max_blocks}; P (one S x S matrix per action, "
                           f"self-loop padded), R and the dense (A x S) Q would need about "
                           f"{r['mdptoolbox_estimate_bytes'] / GIB:.1f} GiB "
                           f"(A = {r['actions']}, S = {r['states']:,})")
            continue
        notes.add(f"self-loop reward {t['penalty']:g}")
        rows3.append([
            str(r["blocks"]), fmt_s(r["warm_plan_s"]), str(r["iterations"]),
            fmt_s(t["convert_s"]), fmt_s(t["setup_s"]), fmt_s(t["run_s"]), str(t["iterations"]),
            f"{t['max_value_diff']:.1e}", str(t["policy_diff"]), str(t["inapplicable_chosen"]),
            f"{t['run_s'] / r['warm_plan_s']:.1f}", f"{t['run_s'] / r['plan_s']:.1f}",
        ])
    print(table(["blocks", "ours VI s", "iters", "convert s", "setup s", "run s", "iters",
                 "max|dV|", "policy diff", "inapplicable", "run/ours", "run/ours cold"],
                rows3))
    for line in skipped:
        print(line)
    print("  ours VI s = value_iteration again, CSR matrix already built, best of up to 3 "
          "(cold = Table 1 plan s);"
          "\n  convert = our arrays -> P (one S x S CSR per ground action) and R (S x A); "
          "setup = the ValueIteration constructor\n  (input checks by check_sparse_mdp in "
          "place of util.check, whose sparse >= 0 is O(S^2); its O(A S^2) iteration bound\n"
          "  bypassed, see UnboundedValueIteration); only run() is compared."
          "\n  Inapplicable actions are self-loops with a reward that can never be the "
          f"maximum ({', '.join(sorted(notes)) or 'none run'}), terminal states self-loops "
          "with reward 0;\n  'inapplicable' counts states whose pymdptoolbox policy picked "
          "one (must be 0), 'policy diff' states whose action differs from ours.")
    spans = {r["span_is_sup"] for r in ok if "mdptoolbox" in r}
    print(f"  Tolerance: pymdptoolbox stops at span(V_k+1 - V_k) < eps'(1-gamma)/gamma; it "
          f"was given eps' = eps/2, so its threshold is {threshold:.4g}, the same as ours.")
    if spans == {True}:
        print("  With no positive reward V only falls from 0 and terminal states stay at 0, so "
              "the span equals our max norm: the same stopping rule.")
    elif spans:
        print("  Some MDP has a positive reward or no terminal state: span and max norm differ,"
              " so the iteration counts may too.")
    print()
    print_targets(ok, args)


def print_targets(ok: list[dict[str, Any]], args: argparse.Namespace) -> None:
    if not ok:
        return
    largest = max(ok, key=lambda r: r["blocks"])
    b = largest["blocks"]
    note = "" if b == 8 else " (8 blocks not measured: largest size shown)"
    print(f"Targets, {b} blocks{note}:")
    ratio = largest["sweep_ours_s"] / largest["sweep_matvec_s"]
    checks = [
        (f"end to end load+ground+reach+solve  {largest['total_s']:.1f} s",
         f"<= {TARGET_SECONDS:.0f} s", largest["total_s"] <= TARGET_SECONDS),
        (f"peak RSS (build+solve process)      {largest['peak_rss'] / GIB:.2f} GiB",
         f"<= {TARGET_BYTES / GIB:.0f} GiB", largest["peak_rss"] <= TARGET_BYTES),
        (f"Bellman sweep / bare CSR T@V        {ratio:.2f}x",
         f"<= {TARGET_SWEEP_RATIO:.0f}x", ratio <= TARGET_SWEEP_RATIO),
    ]
    compared = [r for r in ok if "mdptoolbox" in r]
    if compared:
        c = max(compared, key=lambda r: r["blocks"])
        speedup = c["mdptoolbox"]["run_s"] / c["warm_plan_s"]
        cold = c["mdptoolbox"]["run_s"] / c["plan_s"]
        checks.append((f"pymdptoolbox run / ours ({c['blocks']} blocks)  {speedup:.1f}x "
                       f"(cold {cold:.1f}x)", f">= {TARGET_SPEEDUP:.0f}x",
                       speedup >= TARGET_SPEEDUP))
    else:
        checks.append(("pymdptoolbox run / ours             not measured", "", None))
    for label, target, met in checks:
        verdict = "n/a" if met is None else ("met" if met else "MISSED")
        print(f"  {label:<56} {target:<9} {verdict}")


def profile_reachability(blocks: int, top: int) -> None:
    """cProfile of ``reachable_mdp`` alone (grounding done beforehand), by own time."""
    from strips_apprentice.grounding import reachable_mdp

    task = load_and_ground(blocks)
    profiler = cProfile.Profile()
    profiler.enable()
    reachable_mdp(task)
    profiler.disable()
    text = io.StringIO()
    stats = pstats.Stats(profiler, stream=text)
    stats.sort_stats("tottime").print_stats(top)
    print(f"cProfile of reachable_mdp, {blocks} blocks (top {top} by own time):")
    print("\n".join(line for line in text.getvalue().splitlines()
                    if line.strip() and not line.startswith("   Ordered by")))


# ---------------------------------------------------------------------- planner table
DEFAULT_CORPUS = Path(__file__).resolve().parents[2] / "shared" / "corpus" / "ippc"
"""The IPPC files: ``../shared/corpus/ippc`` beside the repository, unless ``--corpus``."""

PLANNER_CASES = {
    "ippc06-bw-p01": ("ippc2006/blocksworld/domain.pddl", "ippc2006/blocksworld/p01.pddl"),
    "ippc06-bw-p02": ("ippc2006/blocksworld/domain.pddl", "ippc2006/blocksworld/p02.pddl"),
    "ippc06-bw-p03": ("ippc2006/blocksworld/domain.pddl", "ippc2006/blocksworld/p03.pddl"),
    "ippc08-tire-p03": ("ippc2008/triangle-tireworld/p03.pddl", None),
    "ippc08-tire-p04": ("ippc2008/triangle-tireworld/p04.pddl", None),
    "ippc08-bw-p03": ("ippc2008/blocksworld/p03.pddl", None),
    "ippc08-bw-p04": ("ippc2008/blocksworld/p04.pddl", None),
    "ippc08-bw-p05": ("ippc2008/blocksworld/p05.pddl", None),
    "shipped-bw-p6": ("shipped", "p6"),
    "shipped-bw-p7": ("shipped", "p7"),
    "shipped-bw-p8": ("shipped", "p8"),
    "shipped-bw-p9": ("generated", "9"),
    "generated-bw-30": ("generated", "30"),
}
"""Every case is solved as an SSP (gamma 1, horizon inf, dead-end penalty 500) with a cost of 1
per step: the IPPC-2006 blocksworld and triangle-tireworld files get ``(:step-reward -1)`` added
to their domain (mdp-lib's unit cost per action), the shipped blocksworld has it already, and the
IPPC-2008 blocksworld files charge it themselves, as ``(decrease reward 1)`` in every action:
that form (``reward`` without parentheses) is not in the toolkit's grammar, so it is rewritten
``(decrease (reward) 1)``."""

OWN_COSTS = ("ippc08-bw-p03", "ippc08-bw-p04", "ippc08-bw-p05")

DEFAULT_PLANNER_CASES = [c for c in PLANNER_CASES if c not in ("ippc08-bw-p05",
                                                                 "shipped-bw-p9",
                                                                 "generated-bw-30")]


def with_step_cost(text: str) -> str:
    """The file with ``(:step-reward -1)`` before the domain's first action."""
    at = text.lower().index("(:action")
    return text[:at] + "(:step-reward -1)\n  " + text[at:]


def case_files(case: str, folder: Path, corpus: Path,
               defaults: bool = False) -> tuple[str, str | None]:
    """Paths (or shipped names) of a case, modified copies written into ``folder`` (with
    ``defaults``, the IPPC files as they are: no step cost added)."""
    domain, problem = PLANNER_CASES[case]
    if domain == "shipped":
        return DOMAIN, problem
    if domain == "generated":
        from strips_apprentice.generators import GENERATORS

        path = folder / f"bw{problem}.pddl"
        text = GENERATORS["blocksworld"](int(problem), np.random.default_rng(0))
        path.write_text(text)
        loaded_domain = Path(__file__).resolve().parents[1] / "domains" / DOMAIN / "domain.pddl"
        return str(loaded_domain), str(path)
    out = folder / Path(domain).name
    text = (corpus / domain).read_text()
    if defaults:
        out.write_text(text)
    elif case in OWN_COSTS:
        out.write_text(re.sub(r"\((increase|decrease)\s+reward\b", r"(\1 (reward)", text))
    else:
        out.write_text(with_step_cost(text))
    if problem is None:
        return str(out), None
    target = folder / Path(problem).name
    target.write_text((corpus / problem).read_text())
    return str(out), str(target)


def measure_planner(case: str, planner: str, epsilon: float, max_states: int,
                    corpus: Path, defaults: bool = False) -> dict[str, Any]:
    import tempfile
    import warnings

    from strips_apprentice.solving import solve_problem

    out: dict[str, Any] = {"case": case, "planner": planner}
    with tempfile.TemporaryDirectory() as folder, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        domain, problem = case_files(case, Path(folder), corpus, defaults)
        start = time.perf_counter()
        settings: dict[str, float] = {} if defaults else {"gamma": 1.0, "horizon": math.inf}
        report = solve_problem(domain, problem, planner=planner, epsilon=epsilon,
                               max_states=max_states, **settings)
        seconds = time.perf_counter() - start
    stats = report.search
    mdp = report.ground_mdp.mdp
    out.update(
        value=report.value, seconds=seconds, peak_rss=peak_rss_bytes(),
        solve_s=report.seconds.get("search", report.seconds.get("planning", 0.0))
        + report.seconds.get("reachability", 0.0),
        expanded=stats.states_expanded if stats else mdp.n_states,
        generated=stats.states_generated if stats else mdp.n_states,
        reachable=None if stats else mdp.n_states,
        iterations=report.solution.iterations, residual=report.solution.residual,
        chosen=report.planner, horizon=report.horizon,
        bounds=stats.bounds if stats is not None else None)
    return out


def run_planner_worker(case: str, planner: str, args: argparse.Namespace) -> dict[str, Any]:
    command = [sys.executable, __file__, "--planner-worker", case, planner,
               "--epsilon", repr(args.epsilon), "--max-states", str(args.max_states),
               "--corpus", str(args.corpus)] + (["--defaults"] if args.defaults else [])
    try:
        done = subprocess.run(command, capture_output=True, text=True, check=False,
                              timeout=args.timeout)
    except subprocess.TimeoutExpired:
        return {"case": case, "planner": planner, "error": f"over {args.timeout:g} s"}
    for line in done.stdout.splitlines():
        if line.startswith(RESULT_TAG):
            result: dict[str, Any] = json.loads(line[len(RESULT_TAG):])
            return result
    lines = done.stderr.strip().splitlines() or ["?"]
    last = next((line for line in reversed(lines) if "error: " in line), lines[-1])
    last = re.sub(r"^[\w.]+Error: ", "", last)  # the message, not the class
    last = re.sub(r"^(\S+:\d+:\d+: )?error: ", "", last)  # nor its place
    return {"case": case, "planner": planner, "error": last[:100]}


def print_planner_table(results: list[dict[str, Any]], args: argparse.Namespace) -> None:
    if args.defaults:
        print(f"Planner table: each file's own settings (its horizon, else 100; no cost added), "
              f"epsilon {args.epsilon:g}; each run in a fresh process")
    else:
        print(f"Planner table: SSP (gamma 1, horizon inf, cost 1 per step, dead-end penalty "
              f"500), epsilon {args.epsilon:g}; each run in a fresh process")
    rows = []
    for r in results:
        name = r["planner"] if r["planner"] != "auto" or "chosen" not in r else \
            f"auto ({r['chosen']})"
        if "error" in r:
            rows.append([r["case"], name, "failed: " + r["error"], "", "", "", ""])
            continue
        expanded = f"{r['expanded']:,}"
        reach = f"{r['reachable']:,}" if r["reachable"] is not None else \
            f"{r['generated']:,} gen."
        value = f"{r['value']:.8f}"
        if r.get("bounds") and r["bounds"][1] - r["bounds"][0] > args.epsilon:
            value = f">= {value} (<= {r['bounds'][1]:g})"
        rows.append([r["case"], name, expanded, reach, fmt_s(r["seconds"]),
                     f"{r['peak_rss'] / MIB:.0f}", value])
    print(table(["problem", "planner", "expanded", "reachable", "seconds", "peak RSS MiB",
                 "V(s0)"], rows))
    print("  expanded = states whose successors were generated (vi: every reachable state); "
          "reachable = the reachable\n  states (vi) or the states the search generated; "
          "seconds = solve_problem end to end in-process\n  (load, ground, reach or search, "
          "solve); peak RSS = ru_maxrss of the worker process.")


# ---------------------------------------------------------------------- memory by phase
def vm_kib(key: str) -> int:
    """A ``/proc/self/status`` field in KiB (VmHWM: peak resident set, VmRSS: current)."""
    with open("/proc/self/status", encoding="ascii") as status:
        for line in status:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    return 0


def memory_phases(blocks: int, horizon: float) -> None:
    """Bytes per reachable state by phase: tracemalloc's live and peak bytes (numpy arrays
    included) and the process's resident set (HWM, RSS), after reachability and after solving
    (SSP value iteration for ``horizon`` inf, else backward induction)."""
    import tracemalloc

    import strips_apprentice.grounding.reachability as reachability
    from strips_apprentice.planning import solve

    task = load_and_ground(blocks)
    marks: dict[str, tuple[int, int]] = {}
    assemble = reachability._assemble

    def timed_assemble(*args: Any) -> Any:  # the layer loop ends where _assemble starts
        marks["layer loop"] = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        return assemble(*args)

    reachability._assemble = timed_assemble  # type: ignore[assignment]
    tracemalloc.start()
    try:
        ground_mdp = reachability.reachable_mdp(task, max_states=10**8)
    finally:
        reachability._assemble = assemble  # type: ignore[assignment]
    marks["_assemble"] = tracemalloc.get_traced_memory()
    after_reach = (vm_kib("VmHWM"), vm_kib("VmRSS"))
    tracemalloc.reset_peak()
    mdp = ground_mdp.mdp
    solve(mdp, 1.0, horizon)
    marks["solve"] = tracemalloc.get_traced_memory()
    after_solve = (vm_kib("VmHWM"), vm_kib("VmRSS"))
    tracemalloc.stop()
    n = mdp.n_states
    print(f"blocksworld p{blocks}: {n:,} states, {mdp.n_entries:,} entries, {mdp.n_rows:,} rows; "
          f"the ArrayMDP's arrays {mdp.nbytes / n:.0f} B/state, the state rows "
          f"{ground_mdp.states.nbytes / n:.0f} B/state")
    rows = [[phase, f"{live / n:.0f}", f"{peak / n:.0f}"] for phase, (live, peak) in marks.items()]
    print(table(["phase", "live B/state at end", "traced peak B/state"], rows))
    print(f"  resident set: after reachability HWM {after_reach[0] * 1024 / n:.0f}, RSS "
          f"{after_reach[1] * 1024 / n:.0f} B/state; after solving HWM "
          f"{after_solve[0] * 1024 / n:.0f}, RSS {after_solve[1] * 1024 / n:.0f} B/state")


# ---------------------------------------------------------------------- memory of a search
def search_memory(blocks: int, horizon: float, planner: str, max_memory: int | None) -> None:
    """Bytes per generated state of a search's explicit graph on ``generate blocksworld --size
    <blocks>`` (seed 0): the budget's estimate (``Memory.held``, what ``--max-memory`` is
    checked against) and the process's peak resident set, at the end or where the budget
    stopped it; and the capacity of each of the graph's arrays (the attributes of its
    ``Search``, found by walking it: the same code measures any version of the layout)."""
    import tempfile

    import strips_apprentice.planning.search.graph as graph
    from strips_apprentice.errors import GroundingError
    from strips_apprentice.grounding import ground
    from strips_apprentice.grounding.successors import Successors
    from strips_apprentice.language import load
    from strips_apprentice.planning.search import TaskModel, ilao, lrtdp

    with tempfile.TemporaryDirectory() as folder:
        domain, problem = phase_problem(blocks, Path(folder)) if blocks > 8 else (
            str(Path(__file__).resolve().parents[1] / "domains" / DOMAIN / "domain.pddl"),
            str(Path(folder) / f"bw{blocks}.pddl"))
        if blocks <= 8:
            from strips_apprentice.generators import GENERATORS

            Path(problem).write_text(GENERATORS["blocksworld"](blocks, np.random.default_rng(0)))
        loaded = load(domain, problem)
    task = ground(loaded.domain, loaded.require_problem())
    searches: list[Any] = []
    init = graph.Search.__init__

    def keep(self: Any, *args: Any, **kwargs: Any) -> None:
        searches.append(self)
        init(self, *args, **kwargs)

    graph.Search.__init__ = keep  # type: ignore[method-assign]
    baseline = peak_rss_bytes()
    start, cpu = time.perf_counter(), time.process_time()
    stop = "finished"
    value = math.nan
    try:
        search = ilao if planner == "lao" else lrtdp
        result = search(TaskModel(Successors(task)), 1.0, horizon, 1e-6, max_memory=max_memory)
        value = result.solution.value(0)
    except GroundingError as error:
        stop = str(error).split(";")[0]
    finally:
        graph.Search.__init__ = init  # type: ignore[method-assign]
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    s = searches[0]
    n = s.rows.n
    nodes = getattr(s, "n_nodes", None) or s.value.n
    parts: dict[str, int] = {}

    def walk(prefix: str, obj: Any, depth: int = 0) -> None:
        for name, item in vars(obj).items():
            if isinstance(item, np.ndarray):
                parts[prefix + name] = parts.get(prefix + name, 0) + item.nbytes
            elif hasattr(item, "data") and isinstance(item.data, np.ndarray):
                parts[prefix + name] = parts.get(prefix + name, 0) + item.data.nbytes
            elif depth < 1 and hasattr(item, "__dict__") and name not in ("model", "memory",
                                                                          "heuristic"):
                walk(prefix + name + ".", item, depth + 1)

    walk("", s)
    print(f"{planner} on generate blocksworld --size {blocks}, horizon {horizon:g}: {stop} "
          f"after {seconds:.1f} s ({cpu:.1f} s CPU); V(s0) {value:.6f}")
    print(f"  {n:,} states generated, {s.expanded_states:,} expanded, {nodes:,} nodes "
          f"({nodes / n:.1f} per generated state)")
    print(f"  held (the budget's estimate) {s.memory.held / MIB:,.0f} MiB = "
          f"{s.memory.held / n:,.0f} B per generated state; peak RSS {peak_rss_bytes() / MIB:,.0f}"
          f" MiB (after imports and grounding {baseline / MIB:,.0f}) = "
          f"{(peak_rss_bytes() - baseline) / n:,.0f} B per generated state above that")
    rows = [[name, f"{size / MIB:,.1f}", f"{size / n:,.0f}"]
            for name, size in sorted(parts.items(), key=lambda kv: -kv[1]) if size >= n]
    print(table(["array (capacity)", "MiB", "B per generated state"], rows))


# ---------------------------------------------------------------------- phases of one solve
PHASE_SOLVERS = ("ssp", "bi")
"""``ssp``: value iteration for the SSP (gamma 1, horizon inf, dead-end penalty 500), the
``vi`` planner of the planner table; ``bi``: backward induction for the problem's own horizon
(100), what ``solve blocksworld pN`` runs by default."""


def phase_problem(blocks: int, folder: Path) -> tuple[str, str]:
    """The shipped ``p<blocks>`` (3..8), or for 9 and more the file ``generate blocksworld
    --size <blocks>`` writes (seed 0)."""
    from strips_apprentice.generators import GENERATORS

    if blocks <= 8:
        return DOMAIN, f"p{blocks}"

    path = folder / f"bw{blocks}.pddl"
    path.write_text(GENERATORS["blocksworld"](blocks, np.random.default_rng(0)))
    return str(Path(__file__).resolve().parents[1] / "domains" / DOMAIN / "domain.pddl"), \
        str(path)


def measure_phases(blocks: int, solver: str) -> dict[str, Any]:
    """Seconds per phase and the peak resident set of one full solve, in this process."""
    import tempfile

    from strips_apprentice.grounding import ground, reachable_mdp
    from strips_apprentice.language import load
    from strips_apprentice.planning import solve
    from strips_apprentice.planning.ssp import DeadEnds

    baseline = peak_rss_bytes()
    with tempfile.TemporaryDirectory() as folder:
        domain, problem = phase_problem(blocks, Path(folder))
        start = time.perf_counter()
        loaded = load(domain, problem)
    task = ground(loaded.domain, loaded.require_problem())
    grounded = time.perf_counter()
    cpu_grounded = time.process_time()
    ground_mdp = reachable_mdp(task, max_states=10**9)
    reached = time.perf_counter()
    cpu_reached = time.process_time()
    reach_peak = peak_rss_bytes()
    mdp = ground_mdp.mdp
    if solver == "ssp":
        solution = solve(mdp, 1.0, math.inf, 1e-6, dead_ends=DeadEnds())
    else:
        solution = solve(mdp, 1.0, 100)
    solved = time.perf_counter()
    cpu_solved = time.process_time()
    return {"blocks": blocks, "solver": solver, "states": mdp.n_states,
            "reach_cpu_s": cpu_reached - cpu_grounded, "solve_cpu_s": cpu_solved - cpu_reached,
            "entries": mdp.n_entries, "ground_s": grounded - start,
            "reach_s": reached - grounded, "solve_s": solved - reached,
            "iterations": solution.iterations, "value": solution.value(mdp.initial_state),
            "baseline_rss": baseline, "reach_peak_rss": reach_peak,
            "peak_rss": peak_rss_bytes(), "mdp_bytes": mdp.nbytes}


def run_phases_worker(blocks: int, solver: str) -> dict[str, Any]:
    command = [sys.executable, __file__, "--phases-worker", str(blocks), solver]
    done = subprocess.run(command, stdout=subprocess.PIPE, text=True, check=False)
    for line in done.stdout.splitlines():
        if line.startswith(RESULT_TAG):
            result: dict[str, Any] = json.loads(line[len(RESULT_TAG):])
            return result
    return {"blocks": blocks, "solver": solver,
            "error": f"worker exited with status {done.returncode}"}


def print_phases_table(results: list[dict[str, Any]]) -> None:
    print("Phases of one full solve (each in a fresh process): ssp = value iteration for the SSP "
          "(gamma 1, eps 1e-6,\n  dead-end penalty 500), bi = backward induction, horizon 100")
    rows = []
    for r in results:
        if "error" in r:
            rows.append([str(r["blocks"]), r["solver"], "failed: " + r["error"]] + [""] * 11)
            continue
        n = r["states"]
        rows.append([
            str(r["blocks"]), r["solver"], f"{n:,}", fmt_s(r["ground_s"]), fmt_s(r["reach_s"]),
            fmt_s(r["solve_s"]), fmt_s(r.get("reach_cpu_s", math.nan)),
            fmt_s(r.get("solve_cpu_s", math.nan)), str(r["iterations"]),
            f"{r['reach_peak_rss'] / MIB:.0f}", f"{r['peak_rss'] / MIB:.0f}",
            f"{r['peak_rss'] / n:.0f}", f"{(r['peak_rss'] - r['baseline_rss']) / n:.0f}",
            f"{r['value']:.6f}"])
    print(table(["blocks", "solver", "states", "ground s", "reach s", "solve s", "reach cpu",
                 "solve cpu", "iters",
                 "reach peak MiB", "peak RSS MiB", "B/state", "dB/state", "V(s0)"], rows))
    print("  seconds are wall clock; reach cpu, solve cpu = the process's CPU seconds "
          "(time.process_time) of the same phases.\n  peak RSS = ru_maxrss of the worker after "
          "solving; B/state = peak RSS / states; "
          "dB/state = (peak RSS - RSS after imports) / states.\n  Target: peak <= 500 B/state "
          "on the shipped blocksworld; 9 blocks (generated, seed 0) by full VI <= 4 GiB, "
          "<= 120 s.")


# ---------------------------------------------------------------------- entry point
def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--blocks", type=int, nargs="+", default=[4, 5, 6, 7, 8],
                        choices=range(3, 9), metavar="N",
                        help="problem sizes (domains/blocksworld/pN.pddl, 3..8)")
    parser.add_argument("--gamma", type=float, default=0.95)
    parser.add_argument("--epsilon", type=float, default=1e-3)
    parser.add_argument("--repeat", type=int, default=5,
                        help="repetitions of each sweep timing (the best is shown)")
    parser.add_argument("--mdptoolbox-max-blocks", type=int, default=7, metavar="N",
                        help="run pymdptoolbox only up to this many blocks (memory, time)")
    parser.add_argument("--profile", action="store_true",
                        help="also cProfile reachable_mdp on the largest size")
    parser.add_argument("--profile-top", type=int, default=15, metavar="N")
    parser.add_argument("--worker", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--planners", nargs="*", metavar="CASE",
                        help="print the planner table instead (auto, vi, lao, lrtdp on these "
                             "cases; "
                             f"none given: {' '.join(DEFAULT_PLANNER_CASES)}; also "
                             "ippc08-bw-p05, shipped-bw-p9 and generated-bw-30)")
    parser.add_argument("--defaults", action="store_true",
                        help="planner table: each file's own horizon and discount (else 100 "
                             "and 1) and no step cost added, as `solve FILE` runs it")
    parser.add_argument("--planner-list", nargs="+", default=["auto", "vi", "lao", "lrtdp"],
                        metavar="PLANNER", help="planners of the planner table")
    parser.add_argument("--timeout", type=float, default=600.0,
                        help="seconds per planner-table run (default 600)")
    parser.add_argument("--max-states", type=int, default=2_000_000,
                        help="--max-states of the planner-table runs")
    parser.add_argument("--corpus", type=Path, default=DEFAULT_CORPUS,
                        help=f"folder of the IPPC files (default {DEFAULT_CORPUS})")
    parser.add_argument("--memory-phases", type=int, metavar="N",
                        help="print bytes per state by phase for N blocks instead")
    parser.add_argument("--memory-horizon", type=float, default=math.inf, metavar="H",
                        help="horizon of --memory-phases (default inf: SSP value iteration)")
    parser.add_argument("--search-memory", type=int, metavar="N",
                        help="print the bytes per generated state of a search on "
                             "`generate blocksworld --size N` instead")
    parser.add_argument("--search-horizon", type=float, default=100.0, metavar="H",
                        help="horizon of --search-memory (default 100, the file's)")
    parser.add_argument("--search-planner", choices=("lao", "lrtdp"), default="lao")
    parser.add_argument("--search-max-memory", metavar="SIZE",
                        help="--max-memory of --search-memory (default: the default budget)")
    parser.add_argument("--planner-worker", nargs=2, help=argparse.SUPPRESS)
    parser.add_argument("--phases", type=int, nargs="+", metavar="N",
                        help="print seconds per phase and peak RSS of a full solve of N blocks "
                             "instead (9 and more: generated with seed 0)")
    parser.add_argument("--phase-solvers", nargs="+", default=list(PHASE_SOLVERS),
                        choices=PHASE_SOLVERS, help="solvers of --phases")
    parser.add_argument("--phases-worker", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.planners is not None or args.planner_worker is not None:
        args.epsilon = args.epsilon if "--epsilon" in (argv or sys.argv) else 1e-6
    if not 0 < args.gamma < 1 or args.epsilon <= 0 or args.repeat < 1:
        parser.error("need 0 < gamma < 1, epsilon > 0 and repeat >= 1")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    if args.planner_worker is not None:
        case, planner = args.planner_worker
        result = measure_planner(case, planner, args.epsilon, args.max_states, args.corpus,
                                 args.defaults)
        print(RESULT_TAG + json.dumps(result), flush=True)
        return 0
    if args.phases_worker is not None:
        blocks, solver = args.phases_worker
        print(RESULT_TAG + json.dumps(measure_phases(int(blocks), solver)), flush=True)
        return 0
    if args.phases is not None:
        results = []
        for blocks in args.phases:
            for solver in args.phase_solvers:
                print(f"{blocks} blocks {solver} ...", file=sys.stderr, flush=True)
                results.append(run_phases_worker(blocks, solver))
        print_phases_table(results)
        return 0
    if args.memory_phases is not None:
        memory_phases(args.memory_phases, args.memory_horizon)
        return 0
    if args.search_memory is not None:
        from strips_apprentice.grounding.budget import parse_size

        search_memory(args.search_memory, args.search_horizon, args.search_planner,
                      None if args.search_max_memory is None else
                      parse_size(args.search_max_memory))
        return 0
    if args.planners is not None:
        unknown = [c for c in args.planners if c not in PLANNER_CASES]
        if unknown:
            raise SystemExit(f"unknown case {unknown[0]}; choose from {', '.join(PLANNER_CASES)}")
        results = []
        for case in args.planners or DEFAULT_PLANNER_CASES:  # one at a time
            for planner in args.planner_list:
                print(f"{case} {planner} ...", file=sys.stderr, flush=True)
                results.append(run_planner_worker(case, planner, args))
        print_planner_table(results, args)
        return 0
    if args.worker is not None:
        result = measure(args.worker, args.gamma, args.epsilon, args.repeat,
                         args.worker <= args.mdptoolbox_max_blocks)
        print(RESULT_TAG + json.dumps(result), flush=True)
        return 0
    results = []
    for blocks in args.blocks:  # one at a time: the machine has few cores
        print(f"measuring {blocks} blocks ...", file=sys.stderr, flush=True)
        results.append(run_worker(blocks, args))
    print_report(results, args)
    if args.profile:
        print()
        profile_reachability(max(args.blocks), args.profile_top)
    return 0


if __name__ == "__main__":
    sys.exit(main())
