"""Errors with one-line messages meant for the command line."""

from __future__ import annotations

import dataclasses
import math
import numbers
import types
import typing
from typing import Any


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
    if not is_number(value):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    v = float(value)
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
        ok = is_number(value) and float(value) == int(value)
        v = int(value)
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok or v < low or (high is not None and v > high):
        rng = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ParameterError(f"{name} must be an integer {rng}, got {value!r}")
    return v


def is_number(value: Any) -> bool:
    """A real number as the API takes one: int, float or a numpy number, not a bool (which
    Python counts as an int) and not a string that would parse as one ("20")."""
    return isinstance(value, numbers.Real) and not _is_bool(value)


def _is_bool(value: Any) -> bool:
    """True / False, Python's or numpy's (numpy is not imported here: the CLI's --help
    loads none of it)."""
    kind = type(value)
    return isinstance(value, bool) or (kind.__module__ == "numpy"
                                       and kind.__name__ in ("bool", "bool_"))


def _matches(value: Any, annotation: Any) -> bool:
    """Is value of the annotated type: int (integral numbers, not bool), float (any real
    number, not bool), bool (True / False only), str, X | None, tuple[X, ...] (a tuple or
    list of X) or a class."""
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return any(_matches(value, a) for a in typing.get_args(annotation))
    if annotation is type(None):
        return value is None
    if annotation is Any:
        return True
    if origin is tuple:
        args = typing.get_args(annotation)
        return isinstance(value, tuple | list) and all(_matches(v, args[0]) for v in value)
    if annotation is bool:
        return _is_bool(value)
    if annotation is int:
        return isinstance(value, numbers.Integral) and not _is_bool(value)
    if annotation is float:
        return is_number(value)
    return isinstance(value, annotation)


def _type_words(annotation: Any) -> str:
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_words(a) for a in typing.get_args(annotation))
    if annotation is type(None):
        return "None"
    if origin is tuple:
        return f"a sequence of {_type_words(typing.get_args(annotation)[0])}"
    words = {bool: "True or False", int: "an integer", float: "a number", str: "a string"}
    return words.get(annotation, getattr(annotation, "__name__", str(annotation)))


def check_field_types(obj: Any, where: str, labels: dict[str, str] | None = None) -> None:
    """One-line ParameterError unless every field of the dataclass instance ``obj`` has the
    type its annotation states (:func:`_matches`): the Python API's check of what the CLI's
    flag types and the scene file's key types check. ``labels`` maps a field to the name the
    message uses (default the field's own)."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if not _matches(value, hints[f.name]):
            label = (labels or {}).get(f.name, f.name)
            raise ParameterError(f"{where} {label} must be {_type_words(hints[f.name])}, "
                                 f"got {value!r}")
