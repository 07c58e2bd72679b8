"""A memory budget for building the reachable MDP: the default share of the machine's memory,
sizes as written on the command line (one rule for every SIZE option, :func:`parse_size`), and
the check made before every large allocation.

The default budget is half the memory the kernel reports as available (``MemAvailable`` in
``/proc/meminfo``, else ``os.sysconf`` of the free physical pages), and at most half of what is
left of the address-space limit (``RLIMIT_AS``) where one is set: the arrays of the reachable MDP
are estimated, not measured, and solving it needs about half as much again.
"""

from __future__ import annotations

import os
import re
import resource
from functools import cache
from typing import NoReturn

from strips_apprentice.errors import GroundingError

DEFAULT_SHARE = 0.5
"""The share of the available memory (and of the address space left) the default budget takes."""

_POWERS = {"": 0, "K": 1, "M": 2, "G": 3, "T": 4}


def _meminfo_bytes(key: str) -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as info:
            for line in info:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def _vm_size_bytes() -> int:
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def available_memory() -> int:
    """Bytes of memory available to a new allocation without swapping (0 where unknown)."""
    available = _meminfo_bytes("MemAvailable")
    if available is None:
        try:
            available = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError):
            available = 0
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        left = max(soft - _vm_size_bytes(), 0)
        available = min(available, left) if available else left
    return available


def address_space_left() -> int | None:
    """Bytes of address space left under ``RLIMIT_AS`` (None where no limit is set). Freed
    heap pages stay mapped (``malloc_trim`` gives back their memory, not their addresses), so
    after a large enumeration this can be far less than the budget left."""
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    return max(soft - _vm_size_bytes(), 0)


def default_max_memory() -> int:
    """The default budget: :data:`DEFAULT_SHARE` of :func:`available_memory` (1 GiB if unknown)."""
    available = available_memory()
    return int(available * DEFAULT_SHARE) if available else 1 << 30


def parse_size(text: str, minimum: int = 1) -> int:
    """Bytes of a size as the command line writes one (``--max-memory``, ``--max-file-size``),
    by one rule: ``K``, ``M``, ``G``, ``T`` and ``KiB``, ``MiB``, ``GiB``, ``TiB`` are binary
    (1024^n), ``kB``, ``MB``, ``GB``, ``TB`` decimal (1000^n), a bare number is bytes (``B``
    too); the letter's case does not matter. ``800M`` is 800 MiB, ``800MB`` 800,000,000 bytes.
    ``ValueError`` below ``minimum`` bytes."""
    match = re.fullmatch(r"\s*(\d+(?:\.\d*)?|\.\d+)\s*(?:([kmgt])(i?b)?|b)?\s*", text,
                         flags=re.I)
    if match is None:
        raise ValueError(f"not a size: {text!r} (write e.g. 800M or 4GiB (binary), 500MB "
                         "(decimal) or a number of bytes)")
    letter, suffix = (match.group(2) or "").upper(), (match.group(3) or "").lower()
    base = 1000 if suffix == "b" else 1024
    value = float(match.group(1)) * base ** _POWERS[letter]
    if not value >= minimum:
        raise ValueError(f"a size of at least {minimum} byte{'s' * (minimum != 1)}, not "
                         f"{text!r}")
    return int(value)


def format_size(n_bytes: float) -> str:
    for unit, size in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n_bytes >= size:
            return f"{n_bytes / size:.1f} {unit}"
    return f"{int(n_bytes)} B"


@cache
def _malloc_trim() -> object | None:
    import ctypes  # here, not with the module (ctypes.util's find_library ran ldconfig)

    for library in ("libc.so.6", None):  # glibc by name, else the process's own symbols
        try:
            return ctypes.CDLL(library).malloc_trim
        except (OSError, AttributeError):
            continue
    return None  # not glibc: nothing to trim


def release_freed_memory() -> None:
    """Give the pages of freed heap blocks back to the system (glibc's ``malloc_trim``).

    Arrays of a few MiB come from the heap, and freeing them leaves the heap as large as it was:
    without this, the chunks of the reachable MDP, freed while they are copied into its final
    arrays, would still be counted in the resident set beside them."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)  # type: ignore[operator]


class MemoryBudget:
    """Bytes the reachable MDP may use; :meth:`check` before allocating ``needed`` more."""

    def __init__(self, max_memory: int | None = None) -> None:
        self.limit = default_max_memory() if max_memory is None else int(max_memory)
        self.default = max_memory is None

    def check(self, held: int, needed: int, n_states: int, depth: int) -> None:
        if held + needed <= self.limit:
            return
        self.refuse(held, needed, f"{n_states:,} reachable state{'s' * (n_states != 1)} found "
                                  f"within {depth + 1} step{'s' * (depth != 0)} of the initial "
                                  "state")

    def check_room(self, held: int, needed: int, found: str, other: str = "") -> None:
        """The budget (:meth:`refuse` past it), then the address space left under
        ``RLIMIT_AS``: a budget given by hand can be larger than what a ``ulimit -v`` leaves."""
        if held + needed > self.limit:
            self.refuse(held, needed, found, other)
        left = address_space_left()
        if left is not None and needed > left:
            soft, _ = resource.getrlimit(resource.RLIMIT_AS)
            raise GroundingError(
                f"out of address space: {found}, about {format_size(held)} held, and the next "
                f"step needs about {format_size(needed)} more, over the {format_size(left)} "
                f"left under the address-space limit (ulimit -v, {format_size(soft)}); raise "
                "the limit or solve a smaller problem")

    def refuse(self, held: int, needed: int, found: str, other: str = "") -> NoReturn:
        """The error of a step that would take more than the budget: ``found`` says how far the
        work got; ``other`` names a remedy besides a larger budget or a smaller problem."""
        which = (f"the default --max-memory {format_size(self.limit)} "
                 f"({DEFAULT_SHARE:.0%} of the available memory)" if self.default
                 else f"--max-memory {format_size(self.limit)}")
        raise GroundingError(
            f"out of memory budget: {found}, about {format_size(held)} held, and the next step "
            f"needs about {format_size(needed)} more, over {which}; raise --max-memory"
            f"{f', {other}' if other else ''} or solve a smaller problem")
