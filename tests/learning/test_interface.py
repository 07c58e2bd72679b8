"""The learners' one interface: the ``DONT_KNOW`` sentinel (the paper's bottom symbol) and the
K / M / P tallies (Definitions 1, 2 and 5)."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from strips_apprentice.learning import DONT_KNOW, KWIKConjunction, MBPConjunction, Tally
from strips_apprentice.learning.interface import _DontKnow


def test_dont_know_is_one_object() -> None:
    assert _DontKnow() is DONT_KNOW
    assert copy.copy(DONT_KNOW) is DONT_KNOW
    assert copy.deepcopy(DONT_KNOW) is DONT_KNOW
    assert pickle.loads(pickle.dumps(DONT_KNOW)) is DONT_KNOW
    assert repr(DONT_KNOW) == "DONT_KNOW"


def test_dont_know_is_neither_none_nor_a_boolean() -> None:
    assert DONT_KNOW is not None
    assert DONT_KNOW != True  # noqa: E712 - the comparison is the point
    assert DONT_KNOW != False  # noqa: E712
    assert DONT_KNOW not in (None, True, False, 0, 1)


def test_dont_know_has_no_truth_value() -> None:
    with pytest.raises(TypeError, match="is DONT_KNOW"):
        bool(DONT_KNOW)
    with pytest.raises(TypeError):
        if DONT_KNOW:  # a learner's answer used as a boolean must fail loudly
            pass
    with pytest.raises(TypeError):
        _ = not DONT_KNOW


def test_predict_one_answers_true_false_or_the_sentinel() -> None:
    names = ["(a)", "(b)", "(not (a))", "(not (b))"]
    x = np.array([True, False, False, True])
    kwik = KWIKConjunction("s", names, min_effect_probability=1.0)
    assert kwik.predict_one(x) is DONT_KNOW  # nothing seen: every hypothesis survives
    kwik.observe(x, True)
    assert kwik.predict_one(x) is True
    mbp = MBPConjunction("s", names)
    assert mbp.predict_one(x) is False  # pessimistic before any positive example
    mbp.observe(x, True)
    assert mbp.predict_one(x) is True


def test_tally_add() -> None:
    total = Tally(1, 2, 3, 4).add(Tally(10, 20, 30, 40))
    assert (total.dont_knows, total.mistakes, total.pessimistic, total.predictions) == (
        11, 22, 33, 44)
