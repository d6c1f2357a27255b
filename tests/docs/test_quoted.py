"""``python -m tests.docs.quoted`` writes a stale figure again in the form it had, so that the check of
``test_doc_numbers.py`` then accepts it."""

from __future__ import annotations

import pytest

from .quoted import written
from .test_doc_numbers import matches


@pytest.mark.parametrize(
    "shown, value, want",
    [
        ("1.344", 1.50501, "1.505"),
        ("+84.9", 83.12, "+83.1"),
        ("+84.9", -3.2, "-3.2"),
        ("−20.2", -34.56, "−34.6"),
        ("−20.2", 4.0, "4.0"),
        ("4·10^10", 3.2e12, "3·10^12"),
        ("2.6e+04", 31234.0, "3.1e+04"),
        ("+0.0", -1e-5, "+0.0"),
        ("12", 7.6, "8"),
    ],
)
def test_a_figure_is_written_as_it_was_shown(shown, value, want):
    assert written(shown, value) == want
    assert matches(want, value)
