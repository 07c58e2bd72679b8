"""Big files under a real address-space limit: parsing memory stays proportional to the file
(a few tens of bytes per byte, where the parse tree took 200-250), and a file above
``--max-file-size`` is refused before it is parsed.

Each check runs ``check`` in a child process that first sets ``RLIMIT_AS`` to its own address
space after the imports plus a headroom, so that a regression ends that child (out of memory),
not the suite. The outcome asserted is clean: success, or the stated refusal.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MB = 1_000_000

pytestmark = pytest.mark.skipif(not Path("/proc/self/status").is_file(),
                                reason="needs Linux's /proc to read the address space")

# the child: imports, warms the parser, reads its address space (VmSize), limits it to that plus
# the headroom given, then runs the command line
CHILD = textwrap.dedent("""
    import resource, sys
    from strips_apprentice.cli import main
    from strips_apprentice.language import parse_text
    parse_text("(define (domain d) (:predicates (p)))")
    status = open("/proc/self/status").read()
    size = int(status.split("VmSize:")[1].split()[0]) * 1024
    limit = size + int(sys.argv[1])
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    sys.exit(main(sys.argv[2:]))
""")


def run_limited(headroom: int, *argv: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", CHILD, str(headroom), *argv], env=env,
                          capture_output=True, text=True, timeout=120, check=False)


def atoms_domain(size: int) -> str:
    """One `and` of 0-ary atoms, 4 bytes each: the densest file (issue 11: 13 M atoms in 50 MB
    passed 17 GB)."""
    head = ("(define (domain big) (:requirements :strips) (:predicates (a) (b))\n"
            " (:action go :parameters () :precondition (and\n")
    tail = ")\n :effect (b)))\n"
    return head + "(a) " * ((size - len(head) - len(tail)) // 4) + tail


def predicates_domain(size: int) -> str:
    """One predicate declared per line (issue 11: 3.8 M of them in 50 MB took 11 GB)."""
    lines = [f"  (p{i} ?x)\n" for i in range(size // 12)]
    return ("(define (domain big) (:requirements :strips) (:predicates\n" + "".join(lines)
            + " )\n (:action a :parameters (?x) :precondition (p0 ?x) :effect (not (p0 ?x))))\n")


def init_problem(size: int, objects: int = 500) -> str:
    head = ("(define (problem big) (:domain blocks) (:objects "
            + " ".join(f"b{i}" for i in range(objects)) + ")\n (:init\n")
    lines = [f"  (on b{i % objects} b{(i * 7 + 1) % objects})\n" for i in range(size // 14)]
    return head + "".join(lines) + " )\n (:goal (on b0 b1)))\n"


BLOCKS = """(define (domain blocks) (:requirements :strips) (:predicates (on ?x ?y))
 (:action move :parameters (?x ?y) :precondition (on ?x ?y) :effect (not (on ?x ?y))))
"""


def test_a_dense_half_megabyte_and_parses_in_80_bytes_per_byte(tmp_path: Path) -> None:
    # the parse tree grew the address space by 127 MB on this file, three times the headroom
    # (and under the limit it did not fail but spun for minutes: hence the timeout)
    path = tmp_path / "atoms.pddl"
    path.write_text(atoms_domain(MB // 2))
    done = run_limited(80 * MB // 2, "check", str(path))
    assert done.returncode == 0, done.stderr
    assert "1 action: ok" in done.stdout


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["atoms", "predicates", "init"])
def test_two_megabytes_of_each_shape_parse_in_80_bytes_per_byte(tmp_path: Path,
                                                                  kind: str) -> None:
    domain = tmp_path / "domain.pddl"
    if kind == "init":
        domain.write_text(BLOCKS)
        problem = tmp_path / "p.pddl"
        problem.write_text(init_problem(2 * MB))
        argv = ["check", str(domain), str(problem)]
    else:
        domain.write_text(atoms_domain(2 * MB) if kind == "atoms" else predicates_domain(2 * MB))
        argv = ["check", str(domain)]
    done = run_limited(80 * 2 * MB, *argv)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count(": ok") == len(argv) - 1


def test_a_file_above_the_limit_is_refused_before_parsing(tmp_path: Path) -> None:
    # 30 MB of atoms would take a gigabyte or more to parse: 100 MB of headroom is enough to
    # read it and refuse it
    path = tmp_path / "atoms.pddl"
    path.write_text(atoms_domain(30 * MB))
    done = run_limited(100 * MB, "check", "--max-file-size", "10MB", str(path))
    assert done.returncode == 1, done.stderr
    assert "30.0 MB, above the limit of 10 MB" in done.stderr
    assert "--max-file-size" in done.stderr
    assert "Traceback" not in done.stderr


def test_the_limit_can_be_lifted_and_a_bad_size_is_bad_usage(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from strips_apprentice.cli import main

    path = tmp_path / "atoms.pddl"
    path.write_text(atoms_domain(50_000))
    assert main(["check", "--max-file-size", "0", str(path)]) == 0
    assert main(["check", "--max-file-size", "10kB", str(path)]) == 1  # decimal: 10,000 bytes
    assert "above the limit of 0.01 MB" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["check", "--max-file-size", "lots", str(path)])
    assert exit_.value.code == 2 and "usage:" in capsys.readouterr().err


def test_the_library_limit_is_a_context(tmp_path: Path) -> None:
    from strips_apprentice.errors import InputFileError
    from strips_apprentice.language import parse_text
    from strips_apprentice.language.file_size import max_file_size

    text = atoms_domain(20_000)
    with max_file_size(10_000), pytest.raises(InputFileError, match="--max-file-size"):
        parse_text(text, "big.pddl")
    assert parse_text(text, "big.pddl")  # the default limit again outside the block
    with pytest.raises(ValueError, match="positive"):
        with max_file_size(0):
            pass
