"""Sweep file mistakes worded by spallkit.validation: one line, the place, what is allowed."""

from __future__ import annotations

import pytest

from spallkit.sweep import SweepError, parse_sweep

X = "defect.extent_deg"
AXIS = {X: [10.0, 20.0]}
BASE = "paper.toml"  # never read: these mistakes are found before the base case is


def axis(**table):
    return {"base": BASE, "axes": {X: table}}


MISTAKES = [
    ({"base": BASE, "cage_steps": 4, "axes": AXIS},
     "cage_steps = 4: input should be greater than or equal to 8; allowed range [8, 100000]"),
    # a misspelt key is also a missing one: the unknown key is the one that explains it
    ({"bse": BASE, "axes": AXIS}, "unknown key 'bse' (did you mean 'base'?)"),
    ({"base": BASE, "axs": AXIS}, "unknown table [axs] (did you mean [axes]?)"),
    ({"base": BASE, X: [1.0], "axes": AXIS}, "axes go in the [axes] table"),
    (axis(random="uniform", lo=1.0, high=2.0, num=3),
     f"axis '{X}': unknown key 'lo' (did you mean 'low'?); allowed keys: random, num, seed, "
     "low, high, mean, std; or make the axis a grid"),
    (axis(start=1.0, num=3), f"axis '{X}': missing key 'stop'"),
    (axis(random="normal", mean=1.0, std=-1.0, num=3), f"axis '{X}': std = -1.0 must be > 0"),
    ({"base": BASE, "axes": 3}, "axes = 3: input should be a table"),
    ({"base": BASE, "axes": {X: [1.0, "x"]}},
     f"axis '{X}' values = 'x': input should be a valid number"),
]


@pytest.mark.parametrize("data,needle", MISTAKES)
def test_sweep_spec_mistakes(data, needle):
    with pytest.raises(SweepError) as info:
        parse_sweep(data, source="s.toml")
    message = str(info.value)
    assert message.startswith("s.toml: ") and needle in message, message
    assert len(message.splitlines()) == 1


def test_line_breaks_in_user_keys_stay_on_one_line():
    with pytest.raises(SweepError) as info:
        parse_sweep({"base": BASE, "axes": AXIS, "a\nb\u2028c": 1}, source="s.toml")
    assert "unknown key 'a\\nb\\u2028c'" in str(info.value)
    assert len(str(info.value).splitlines()) == 1
