"""Checks on the Python package's arguments, before anything is flown: each error names the argument
and the values it takes (the native extension would otherwise raise a bare ``OverflowError`` or
round a float silently)."""
import math
from numbers import Integral, Real
from typing import Optional


def integer(name: str, value, lo: int, hi: int) -> Optional[int]:
    """``value`` as an int in ``[lo, hi]`` (``None`` stays ``None``); a float, a bool or a string
    is refused, not rounded."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ValueError(f"{name} must be an integer from {lo} to {hi}, not {value!r}")
    v = int(value)
    if not lo <= v <= hi:
        raise ValueError(f"{name} must be an integer from {lo} to {hi}, not {v}")
    return v


def number(name: str, value, lo: float, *, above: bool = False) -> Optional[float]:
    """``value`` as a finite float at least ``lo`` (greater than ``lo`` with ``above``)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ValueError(f"{name} must be a number, not {value!r}")
    v = float(value)
    ok = math.isfinite(v) and (v > lo if above else v >= lo)
    if not ok:
        bound = f"> {lo}" if above else f">= {lo}"
        raise ValueError(f"{name} must be a finite number {bound}, not {v}")
    return v


def boolean(name: str, value) -> Optional[bool]:
    if value is None or isinstance(value, bool):
        return value
    raise ValueError(f"{name} must be True, False or None, not {value!r}")
