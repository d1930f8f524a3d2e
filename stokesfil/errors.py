"""Errors with one-line messages meant for the command line."""

from __future__ import annotations

import math


class StokesfilError(Exception):
    """Base class: the CLI prints the message on one line and exits with code 2."""


class ParameterError(StokesfilError, ValueError):
    """A parameter is outside its allowed range."""


class IntegrationError(StokesfilError, RuntimeError):
    """An integration stopped: diverged, step size underflow, or too many steps."""


def check_range(
    name: str,
    value: float,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = True,
    high_open: bool = True,
) -> float:
    """Return float(value) if it is finite and in the interval, else raise ParameterError.

    The message names the parameter and the allowed range, e.g.
    ``eps must be in (0, inf), got -1``.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    lo_ok = v > low if low_open else v >= low
    hi_ok = v < high if high_open else v <= high
    if not math.isfinite(v) or not (lo_ok and hi_ok):
        lb = "(" if low_open else "["
        rb = ")" if high_open else "]"
        raise ParameterError(f"{name} must be in {lb}{low:g}, {high:g}{rb}, got {value!r}")
    return v


def check_int(name: str, value: int, low: int, high: int | None = None) -> int:
    """Return int(value) if it is an integer >= low (and <= high), else raise ParameterError."""
    try:
        ok = float(value) == int(value)
        v = int(value)
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok or v < low or (high is not None and v > high):
        rng = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ParameterError(f"{name} must be an integer {rng}, got {value!r}")
    return v
