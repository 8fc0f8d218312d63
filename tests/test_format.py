"""``format_uncertain``: a value shown to the digits its σ supports (issue 18, item 3)."""

import math

import pytest

from sysid.core import format_uncertain


@pytest.mark.parametrize("value, std, text", [
    (1.27013, 0.00211, "1.2701 ± 0.0021"),
    (11.38, 4.7, "11.4 ± 4.7"),
    (123.4, 47.0, "123 ± 47"),
    (1234.0, 470.0, "1230 ± 470"),
    (0.005011, 0.0000163, "0.005011 ± 0.000016"),
    (10.29999990, 2.5e-7, "10.29999990 ± 0.00000025"),     # a clean GVT: plain decimals
    (0.007906, 4.3e-8, "(7.906000 ± 0.000043)e-3"),       # small and very precise
    (2.5e7, 3.1e5, "(2.500 ± 0.031)e7"),
    (1.0, None, "1"),
    (0.1234567, float("nan"), "0.1235"),
    (None, 0.1, "n/a"),
])
def test_value_rounded_to_two_digits_of_its_sigma(value, std, text):
    assert format_uncertain(value, std) == text


def test_unit_and_rounding_of_sigma_first():
    assert format_uncertain(1.2345, 0.0996, "Hz") == "1.23 ± 0.10 Hz"  # σ 0.0996 -> 0.10
    assert not math.isnan(float(format_uncertain(2.0, 0.5).split(" ± ")[0]))
