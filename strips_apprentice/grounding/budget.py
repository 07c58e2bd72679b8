"""A memory budget for building the reachable MDP: the default share of the machine's memory,
sizes as written on the command line, and the check made before every large allocation.

The default budget is half the memory the kernel reports as available (``MemAvailable`` in
``/proc/meminfo``, else ``os.sysconf`` of the free physical pages), and at most half of what is
left of the address-space limit (``RLIMIT_AS``) where one is set: the arrays of the reachable MDP
are estimated, not measured, and solving it needs about half as much again.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import re
import resource
from functools import cache
from typing import NoReturn

from strips_apprentice.errors import GroundingError

DEFAULT_SHARE = 0.5
"""The share of the available memory (and of the address space left) the default budget takes."""

_UNITS = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}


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


def default_max_memory() -> int:
    """The default budget: :data:`DEFAULT_SHARE` of :func:`available_memory` (1 GiB if unknown)."""
    available = available_memory()
    return int(available * DEFAULT_SHARE) if available else 1 << 30


def parse_size(text: str) -> int:
    """Bytes of a size such as ``800M``, ``4G``, ``2.5GiB`` or ``1000000`` (binary units)."""
    match = re.fullmatch(r"\s*(\d+(?:\.\d*)?|\.\d+)\s*([kKmMgGtT]?)(?:i?[bB])?\s*", text)
    if match is None:
        raise ValueError(f"not a size: {text!r} (write e.g. 800M, 4G or a number of bytes)")
    value = float(match.group(1)) * _UNITS[match.group(2).upper()]
    if not value >= 1:
        raise ValueError(f"a memory budget must be at least 1 byte, not {text!r}")
    return int(value)


def format_size(n_bytes: float) -> str:
    for unit, size in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n_bytes >= size:
            return f"{n_bytes / size:.1f} {unit}"
    return f"{int(n_bytes)} B"


@cache
def _malloc_trim() -> object | None:
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        return libc.malloc_trim
    except (OSError, AttributeError):  # not glibc: nothing to trim
        return None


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
