"""The one interface of model learners: ``predict`` a value or "don't know", ``observe`` a label.

"Don't know" is the paper's bottom symbol (Definition 1). It has one encoding per shape: a
vectorised prediction is a :class:`Predictions` (values and a ``known`` mask: an entry whose
``known`` is false is a don't-know, whatever its value); a single answer (:meth:`Predictions.at`)
is the value or the named sentinel ``DONT_KNOW``, never ``None``.
Every learner keeps :class:`Tally` counts over the inputs it was asked about online: K (don't-know
answers, Definition 1), M (mistakes, Definition 2) and P (pessimistic mistakes, Definition 5),
the last two when an evaluator holding the true model is attached.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np


class _DontKnow:
    """The bottom symbol: the learner admits it does not know."""

    _instance: _DontKnow | None = None

    def __new__(cls) -> _DontKnow:
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "DONT_KNOW"

    def __bool__(self) -> bool:
        raise TypeError("DONT_KNOW has no truth value: compare with `is DONT_KNOW`")

    def __reduce__(self) -> str:
        return "DONT_KNOW"


DONT_KNOW: Final = _DontKnow()


@dataclass(frozen=True, eq=False)
class Predictions:
    """Predictions for N inputs: ``value[i]`` is meaningful only where ``known[i]``."""

    value: np.ndarray
    known: np.ndarray

    def __len__(self) -> int:
        return len(self.known)

    def at(self, i: int) -> object:
        """Input i's answer: its value, or DONT_KNOW."""
        if not self.known[i]:
            return DONT_KNOW
        value = self.value[i]
        return value.item() if isinstance(value, np.generic) else value


@dataclass
class Tally:
    """Online counts over the predictions made on observed inputs."""

    dont_knows: int = 0
    mistakes: int = 0
    pessimistic: int = 0
    predictions: int = 0

    def add(self, other: Tally) -> Tally:
        return Tally(self.dont_knows + other.dont_knows, self.mistakes + other.mistakes,
                     self.pessimistic + other.pessimistic, self.predictions + other.predictions)
