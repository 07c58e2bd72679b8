"""One progress bar for every long command (tqdm): on stderr, with a rate and an ETA, and
only on a terminal unless asked for."""

from __future__ import annotations

import sys

from tqdm import tqdm


def progress_bar(total: int, unit: str, description: str | None = None,
                 enabled: bool | None = None) -> tqdm:
    """A bar over ``total`` ``unit``s; ``enabled`` None shows it when stderr is a terminal.
    Use it as a context manager and call ``update(n)``."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    return tqdm(total=total, unit=unit, desc=description, file=sys.stderr,
                disable=not enabled, dynamic_ncols=True, leave=True)
