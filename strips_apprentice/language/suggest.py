"""'did you mean ...?' for misspelt names."""

from __future__ import annotations

from collections.abc import Iterable


def suggest(name: str, candidates: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the closest candidate, or ``""`` when none is close."""
    import difflib  # here, where a name is misspelt: difflib and heapq take 2-3 ms to import

    by_lower = {c.lower(): c for c in candidates}  # 'P3' is close to 'p3'
    close = difflib.get_close_matches(name.lower(), list(by_lower), n=1, cutoff=0.6)
    return f"; did you mean '{by_lower[close[0]]}'?" if close else ""
