"""One check that a value is a finite number in range, for every input a user writes: an
option, a key of a file, a field of a configuration. The message names the setting and shows
the value exactly as given (15.0000001 stays 15.0000001; never rounded to the bound it passes).
"""

from __future__ import annotations

import math


def as_given(value) -> str:
    """A value as the user wrote it: floats by repr (all their digits, so 15.0000001 is never
    shown as 15), a whole float without its ".0" (80, not 80.0), the rest by str."""
    if isinstance(value, float):
        text = repr(float(value))  # a numpy float as a plain one
        return text[:-2] if text.endswith(".0") and "e" not in text else text
    return str(value)


def _bound(x: float) -> str:
    return as_given(float(x)) if not float(x).is_integer() else str(int(x))


def check_number(name: str, value, *, low: float | None = None, high: float | None = None,
                 low_open: bool = False, high_open: bool = False,
                 integer: bool = False) -> float | int:
    """`value` if it is a finite number (an integer where `integer`) within [low, high] (open
    at an end where asked); otherwise ValueError: `name must be ..., got <value as given>`."""
    what = "a whole number" if integer else "a finite number"
    lo = "" if low is None else f"{'>' if low_open else '>='} {_bound(low)}"
    hi = "" if high is None else f"{'<' if high_open else '<='} {_bound(high)}"
    wanted = what + (f" {lo}" if lo else "") + (" and" if lo and hi else "") + (
        f" {hi}" if hi else "")
    ok_type = isinstance(value, int) if integer else isinstance(value, int | float)
    if isinstance(value, bool) or not ok_type or not math.isfinite(value):
        raise ValueError(f"{name} must be {wanted}, got {as_given(value)}")
    too_low = low is not None and (value <= low if low_open else value < low)
    too_high = high is not None and (value >= high if high_open else value > high)
    if too_low or too_high:
        raise ValueError(f"{name} must be {wanted}, got {as_given(value)}")
    return value
