"""Progress on long work (tqdm), on stderr and only on a terminal unless asked for.

- :func:`progress_bar`: one bar over a known number of steps (episodes, trials).
- :class:`Phases`: one line per phase of a long command (parsing, grounding, reachable states
  with the count so far, planning with the sweep and the residual), each replacing the last and
  cleared at the end, so that only the command's own output stays on the screen.

Text printed while a bar is shown goes through ``write`` (``tqdm.write``): above the bar, never
into it.
"""

from __future__ import annotations

import math
import sys
from types import TracebackType

from tqdm import tqdm


def progress_bar(total: int, unit: str, description: str | None = None,
                 enabled: bool | None = None) -> tqdm:
    """A bar over ``total`` ``unit``s; ``enabled`` None shows it when stderr is a terminal.
    Use it as a context manager and call ``update(n)``; print beside it with ``bar.write``."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    return tqdm(total=total, unit=unit, desc=description, file=sys.stderr,
                disable=not enabled, dynamic_ncols=True, leave=True)


def on_terminal() -> bool:
    """Whether both stdout and stderr are terminals (a pipe or a file sees no progress)."""
    return sys.stdout.isatty() and sys.stderr.isatty()


class Phases:
    """The progress line of a command made of phases. ``enabled`` None: when :func:`on_terminal`.

    ``phase(name)`` starts a phase (with a counter when asked); :meth:`count` and :meth:`sweep`
    are the progress hooks of :func:`~strips_apprentice.grounding.reachable_mdp`
    (``progress(n_states)``) and of the exact planners (``progress(iteration, residual)``).
    Disabled, every call costs nothing.
    """

    def __init__(self, enabled: bool | None = None) -> None:
        self.enabled = on_terminal() if enabled is None else enabled
        self._bar: tqdm | None = None

    def phase(self, name: str, counter: str | None = None, total: int | None = None) -> None:
        """Start phase ``name``; ``counter`` shows the count ``n`` (``"{n:,} states"``,
        ``"sweep {n:,}"``), out of ``total`` when given."""
        self.close()
        if not self.enabled:
            return
        # no clock without a counter: tqdm redraws only when the count changes
        form = "{desc} ..." if counter is None else (
            "{desc}: " + counter + (" of {total:,}" if total else "") + "{postfix} ({elapsed})")
        self._bar = tqdm(total=total, desc=name, file=sys.stderr, leave=False,
                         dynamic_ncols=True, bar_format=form, mininterval=0.2)

    def count(self, n: int) -> None:
        """The count so far of the current phase (e.g. the states found)."""
        if self._bar is not None:
            self._bar.update(n - self._bar.n)

    def sweep(self, iteration: int, residual: float) -> None:
        """A planner's sweep ``iteration`` with its Bellman ``residual`` (NaN: undefined)."""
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

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Phases:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.close()
