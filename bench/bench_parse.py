"""Parsing big generated files: seconds, peak memory, and memory per byte of input.

    python bench/bench_parse.py                          # 1, 5 and 20 MB of each kind
    python bench/bench_parse.py --sizes 1 5 --kinds atoms
    python bench/bench_parse.py --source /work/main      # the same files through another checkout

Kinds (the shapes of issue 11's files):

- ``predicates``: a domain declaring one predicate per line, ``(p123 ?x)`` (13 bytes each);
- ``atoms``: one action whose precondition is one ``and`` of 0-ary atoms, ``(a) (a) ...`` (4 bytes
  each, the densest a file gets);
- ``init``: a problem whose ``:init`` lists ``(on b12 b7)`` atoms over 1,000 objects.

Each file is loaded as ``check`` does (parse, check, lower) in a fresh interpreter, so that one
row's peak RSS (``ru_maxrss``, a high-water mark) is not a leftover of another; wall and CPU
seconds are printed (the CPU time is less inflated by a busy machine). ``B/B`` is the peak RSS
above the interpreter's after its imports, divided by the file's size. Run it under the
heavy lock: the 20 MB rows of an old checkout take gigabytes.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MB = 1_000_000


def _filled(head: str, line: Callable[[int], str], tail: str, size: int) -> str:
    """``head``, then lines ``line(0)``, ``line(1)``, ... until ``size`` characters, then
    ``tail``."""
    parts, total, i = [head], len(head), 0
    while total < size:
        parts.append(line(i))
        total += len(parts[-1])
        i += 1
    parts.append(tail)
    return "".join(parts)


def predicates(size: int) -> str:
    return _filled("(define (domain big)\n (:requirements :strips)\n (:predicates\n",
                   lambda i: f"  (p{i} ?x)\n",
                   " )\n (:action a :parameters (?x) :precondition (p0 ?x)"
                   " :effect (not (p0 ?x))))\n", size)


def atoms(size: int) -> str:
    head = ("(define (domain big)\n (:requirements :strips)\n (:predicates (a) (b))\n"
            " (:action go :parameters () :precondition (and\n")
    tail = ")\n :effect (b)))\n"
    return head + "(a) " * max(1, (size - len(head) - len(tail)) // 4) + tail


def init(size: int) -> str:
    objects = 1000
    head = ("(define (problem big) (:domain blocks)\n (:objects "
            + " ".join(f"b{i}" for i in range(objects)) + ")\n (:init\n")
    return _filled(head, lambda i: f"  (on b{i % objects} b{(i * 7 + 1) % objects})\n",
                   " )\n (:goal (on b0 b1)))\n", size)


BLOCKS_DOMAIN = """(define (domain blocks) (:requirements :strips)
 (:predicates (on ?x ?y))
 (:action move :parameters (?x ?y) :precondition (on ?x ?y) :effect (not (on ?x ?y))))
"""

KINDS = {"predicates": predicates, "atoms": atoms, "init": init}


def worker(kind: str, path: str, domain: str | None) -> None:
    """One load in this process; prints one JSON line."""
    import warnings

    from strips_apprentice.language import load

    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    start, cpu = time.perf_counter(), time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the init files list some atoms twice
        try:
            if domain is None:
                load(path)
            else:
                load(domain, path)
            outcome = "ok"
        except Exception as error:  # noqa: BLE001 - a refusal is a row of the table
            outcome = f"{type(error).__name__}: {str(error).splitlines()[0][:60]}"
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(json.dumps({"seconds": seconds, "cpu": cpu, "peak": peak, "base": base,
                      "outcome": outcome}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=float, nargs="+", default=[1, 5, 20], help="MB")
    parser.add_argument("--kinds", nargs="+", choices=list(KINDS), default=list(KINDS))
    parser.add_argument("--source", type=Path, default=ROOT,
                        help="the checkout whose strips_apprentice is measured (default: this one)")
    parser.add_argument("--worker", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        kind, path, domain = args.worker
        worker(kind, path, None if domain == "-" else domain)
        return
    folder = Path(tempfile.mkdtemp(prefix="bench-parse-"))
    domain = folder / "blocks-domain.pddl"
    domain.write_text(BLOCKS_DOMAIN)
    env = {**os.environ, "PYTHONPATH": str(args.source.resolve())}
    load_average = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"source: {args.source.resolve()}; load average {load_average}")
    print(f"{'kind':<11} {'MB':>5} {'seconds':>8} {'cpu s':>7} {'cpu s/MB':>8} "
          f"{'peak RSS MB':>12} {'B/B':>6}  outcome")
    for kind in args.kinds:
        for size in args.sizes:
            path = folder / f"{kind}-{size:g}.pddl"
            path.write_text(KINDS[kind](int(size * MB)))
            n_bytes = path.stat().st_size
            run = subprocess.run(
                [sys.executable, __file__, "--worker", kind, str(path),
                 str(domain) if kind == "init" else "-"],
                env=env, capture_output=True, text=True, check=False)
            path.unlink()
            if run.returncode != 0:
                tail = (run.stderr.strip().splitlines() or ["?"])[-1]
                print(f"{kind:<11} {n_bytes / MB:>5.1f} {'-':>8} {'-':>7} {'-':>8} {'-':>12} "
                      f"{'-':>6}  died ({run.returncode}): {tail[:60]}")
                continue
            row = json.loads(run.stdout.strip().splitlines()[-1])
            per_byte = (row["peak"] - row["base"]) / n_bytes
            print(f"{kind:<11} {n_bytes / MB:>5.1f} {row['seconds']:>8.1f} {row['cpu']:>7.1f} "
                  f"{row['cpu'] / (n_bytes / MB):>8.2f} {row['peak'] / MB:>12.0f} "
                  f"{per_byte:>6.0f}  {row['outcome']}", flush=True)
    domain.unlink()
    folder.rmdir()


if __name__ == "__main__":
    main()
