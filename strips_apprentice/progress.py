"""Progress on long work (tqdm), on stderr and only on a terminal unless asked for.

- :func:`progress_bar`: one bar over a known number of steps (episodes, trials).
- :class:`Phases`: one line per phase of a long command (parsing, grounding, reachable states
  with the count so far, planning with the sweep and the residual), each replacing the last and
  cleared at the end, so that only the command's own output stays on the screen. Off a terminal
  (a pipe, a file, a batch job) it logs instead: a line on stderr every :data:`LOG_SECONDS`
  while a phase runs (the phase, its count so far, the memory held), so that no long run is
  silent; nothing for a command that ends sooner.

Text printed while a bar is shown goes through ``write`` (``tqdm.write``): above the bar, never
into it.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from types import TracebackType
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:  # tqdm is imported where a bar is drawn: its import (importlib.metadata, a
    from tqdm import tqdm  # tenth of a second) is no part of a command that shows none


def progress_bar(total: int, unit: str, description: str | None = None,
                 enabled: bool | None = None) -> tqdm:
    """A bar over ``total`` ``unit``s; ``enabled`` None shows it when stderr is a terminal.
    Use it as a context manager and call ``update(n)``; print beside it with ``bar.write``."""
    from tqdm import tqdm

    if enabled is None:
        enabled = sys.stderr.isatty()
    return tqdm(total=total, unit=unit, desc=description, file=sys.stderr,
                disable=not enabled, dynamic_ncols=True, leave=True)


def on_terminal() -> bool:
    """Whether both stdout and stderr are terminals (a pipe or a file sees no progress)."""
    return sys.stdout.isatty() and sys.stderr.isatty()


LOG_SECONDS = 10.0
"""Seconds between the log lines of :class:`Phases` off a terminal."""


def resident_bytes() -> int:
    """The process's resident set now (0 where ``/proc`` is not there)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as statm:
            return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


class _Log:
    """The log lines of :class:`Phases` off a terminal, written by a daemon thread every
    ``interval`` seconds while a phase runs."""

    def __init__(self, stream: TextIO, interval: float, command: str) -> None:
        self.stream, self.interval, self.command = stream, interval, command
        self.started = time.monotonic()
        self.name: str | None = None
        self.counter: str | None = None
        self.n: int | None = None
        self.residual = math.nan
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def line(self) -> str:
        elapsed = time.monotonic() - self.started
        count = "" if self.n is None or self.counter is None else ": " + self.counter.format(
            n=self.n)
        residual = "" if math.isnan(self.residual) else f", residual {self.residual:.3g}"
        return (f"{self.command}: {self.name}{count}{residual}; "
                f"{resident_bytes() / 2**20:,.0f} MiB held, {elapsed:.0f} s")

    def _run(self) -> None:
        while not self._stop.wait(self.interval):
            if self.name is not None:
                print(self.line(), file=self.stream, flush=True)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


class Phases:
    """The progress line of a command made of phases. ``enabled`` None: when :func:`on_terminal`.
    ``log`` (None: when not enabled): off a terminal, a line on ``stream`` (stderr) every
    ``interval`` seconds while a phase runs; ``command`` starts those lines.

    ``phase(name)`` starts a phase (with a counter when asked); :meth:`count` and :meth:`sweep`
    are the progress hooks of :func:`~strips_apprentice.grounding.reachable_mdp`
    (``progress(n_states)``) and of the exact planners (``progress(iteration, residual)``).
    Disabled and not logging, every call costs nothing.
    """

    def __init__(self, enabled: bool | None = None, log: bool | None = None,
                 interval: float = LOG_SECONDS, stream: TextIO | None = None,
                 command: str = "progress") -> None:
        self.enabled = on_terminal() if enabled is None else enabled
        self._bar: tqdm | None = None
        logging = (not self.enabled) if log is None else log
        self._log = _Log(stream or sys.stderr, interval, command) if logging else None

    def phase(self, name: str, counter: str | None = None, total: int | None = None) -> None:
        """Start phase ``name``; ``counter`` shows the count ``n`` (``"{n:,} states"``,
        ``"sweep {n:,}"``), out of ``total`` when given."""
        self._close_bar()
        if self._log is not None:
            log = self._log
            log.name, log.counter, log.n, log.residual = name, counter, None, math.nan
        if not self.enabled:
            return
        from tqdm import tqdm

        # no clock without a counter: tqdm redraws only when the count changes
        form = "{desc} ..." if counter is None else (
            "{desc}: " + counter + (" of {total:,}" if total else "") + "{postfix} ({elapsed})")
        self._bar = tqdm(total=total, desc=name, file=sys.stderr, leave=False,
                         dynamic_ncols=True, bar_format=form, mininterval=0.2)

    def count(self, n: int) -> None:
        """The count so far of the current phase (e.g. the states found)."""
        if self._log is not None:
            self._log.n = n
        if self._bar is not None:
            self._bar.update(n - self._bar.n)

    def sweep(self, iteration: int, residual: float) -> None:
        """A planner's sweep ``iteration`` with its Bellman ``residual`` (NaN: undefined)."""
        if self._log is not None:
            self._log.n, self._log.residual = iteration, residual
        if self._bar is None:
            return
        if not math.isnan(residual):
            self._bar.postfix = f"residual {residual:.3g}"  # tqdm puts a comma before
        self._bar.update(iteration - self._bar.n)

    def write(self, text: str) -> None:
        """Print a line of the command's output (stdout), above the progress line."""
        if self._bar is not None:
            self._bar.write(text, file=sys.stdout)
        else:
            print(text, flush=True)

    def _close_bar(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def close(self) -> None:
        """End the progress line and the log."""
        self._close_bar()
        if self._log is not None:
            self._log.stop()
            self._log = None

    def __enter__(self) -> Phases:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.close()
