"""Run kinds: what one point of a sweep is, declared once and used by every part of the engine.

A :class:`RunKind` names its parameters (:class:`Param`: type, allowed range, default, whether
a list or range may be swept), the module-level function that runs one point, the result
columns it adds, the version of its model (which keys the store rows) and, optionally, the
parameter drawn by ``--mc`` and a warm-up that compiles its kernels. Grid expansion, Monte
Carlo draws, the store, the executors, progress, resume and ``sweep show|plot`` only go through
this declaration, so a new kind needs no change to any of them.

Kinds register themselves when their module is imported; :data:`KIND_MODULES` lists the
modules :func:`get_kind` imports on first use (add one line there for a new kind).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ..errors import ParameterError
from ..jsonio import canonical_float

__all__ = ["canonical_float"]  # re-exported: the kinds round their parameters with it

#: modules whose import registers a run kind
KIND_MODULES: list[str] = ["stokesfil.sweep.pair", "stokesfil.sweep.row",
                            "stokesfil.oscillator.sweep_kind", "stokesfil.studies.converge.kind"]

_TYPES = {float: "float", int: "int", str: "str", bool: "bool"}


@dataclass(frozen=True)
class Param:
    """One parameter of a run kind.

    name : the key in a point's parameters and in the store; the CLI flag is ``--name``
        with ``_`` written ``-``
    type : float, int, str or bool (bool parameters are flags: given means True)
    default : value when not given; None means "resolved by the kind" (e.g. eps = ds)
    low, high, low_open, high_open : allowed range of a number
    choices : allowed values of a str
    sweepable : a comma list / ``start:stop:step`` range may be given
    """

    name: str
    type: type
    default: Any
    help: str
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = True
    high_open: bool = True
    choices: tuple[str, ...] | None = None
    sweepable: bool = True

    def __post_init__(self) -> None:
        if self.type not in _TYPES:
            raise TypeError(f"Param {self.name}: type must be one of {list(_TYPES)}")

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    def range_text(self) -> str:
        lb = "(" if self.low_open else "["
        rb = ")" if self.high_open else "]"
        return f"{lb}{self.low:g}, {self.high:g}{rb}"

    def check(self, value: Any) -> Any:
        """The value in canonical form, or a one-line ParameterError naming the flag."""
        if value is None:
            return None
        if self.type is bool:
            if isinstance(value, bool):
                return value
            raise ParameterError(f"{self.flag} is a flag (true or false), got {value!r}")
        if self.type is str:
            value = str(value)
            if self.choices is not None and value not in self.choices:
                raise ParameterError(f"{self.flag} must be one of {', '.join(self.choices)}, "
                                     f"got {value!r}")
            return value
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise ParameterError(f"{self.flag} must be a number, got {value!r}") from None
        if self.type is int:
            if not math.isfinite(number) or number != int(number):
                raise ParameterError(f"{self.flag} must be an integer, got {value!r}")
            number = int(number)
        lo_ok = number > self.low if self.low_open else number >= self.low
        hi_ok = number < self.high if self.high_open else number <= self.high
        if not math.isfinite(number) or not (lo_ok and hi_ok):
            raise ParameterError(f"{self.flag} must be in {self.range_text()}, got {value!r}")
        return number if self.type is int else canonical_float(number)


@dataclass(frozen=True)
class Column:
    """A result column a kind adds: the key in its results dict, a help line, a format."""

    name: str
    help: str
    fmt: str = ".6g"


@dataclass(frozen=True)
class MonteCarlo:
    """``--mc K`` draws K values of ``param`` ~ U(low, high) per combination of the others."""

    param: str
    low: float
    high: float


@dataclass(frozen=True)
class RunKind:
    """A kind of run the sweep engine can map.

    run : ``run(params) -> dict`` at module level (it is pickled by reference to the
        workers), given the resolved parameters; returns the results (JSON types, the keys of
        ``columns`` among them); raising an exception records the run as failed with the
        exception's message
    resolve : ``resolve(params) -> params`` fills the defaults that depend on other
        parameters and checks combinations (T* < T, ...); the result is what keys a run,
        so two spellings of the same computation share one row
    model_version : a string changed whenever the same parameters would give different
        results (a fix in the model or in an observable); it is part of every row's key
    model_version_of : ``model_version_of(params) -> str``, for a fix that changes some
        runs only (the 3D problem's, say): each run's own version (:meth:`version_of`), so
        the runs the fix leaves alone keep their keys and their rows are reused
    warm : ``warm(params)`` loads (or compiles) the kernels a run of these parameters needs
        (a tiny run); every worker calls it once as it starts, before its first run
    figures : ``figures(rows, out_dir) -> list of paths`` draws this kind's figures for
        ``sweep plot`` from the rows of a store (all kinds' rows, so a figure may combine)
    """

    name: str
    summary: str
    params: tuple[Param, ...]
    run: Callable[[dict[str, Any]], dict[str, Any]]
    columns: tuple[Column, ...]
    model_version: str
    resolve: Callable[[dict[str, Any]], dict[str, Any]] = field(default=lambda p: dict(p))
    mc: MonteCarlo | None = None
    warm: Callable[[dict[str, Any]], None] | None = None
    figures: Callable[[list[dict[str, Any]], Any], list[Any]] | None = None
    model_version_of: Callable[[dict[str, Any]], str] | None = None

    def version_of(self, params: dict[str, Any]) -> str:
        """The model version of a run of these resolved parameters (part of its key)."""
        if self.model_version_of is None:
            return self.model_version
        return self.model_version_of(params)

    def param(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise ParameterError(f"kind {self.name} has no parameter {name!r}; its parameters: "
                             f"{', '.join(p.name for p in self.params)}")

    def defaults(self) -> dict[str, Any]:
        return {p.name: p.default for p in self.params}


KINDS: dict[str, RunKind] = {}
_loaded = False


def register_kind(kind: RunKind) -> RunKind:
    """Add a kind (re-registering a name replaces it: a module imported twice)."""
    names = [p.name for p in kind.params]
    if len(set(names)) != len(names):
        raise ValueError(f"kind {kind.name}: duplicate parameter names")
    if kind.mc is not None and kind.mc.param not in names:
        raise ValueError(f"kind {kind.name}: Monte Carlo parameter {kind.mc.param} undeclared")
    KINDS[kind.name] = kind
    return kind


def load_kinds() -> dict[str, RunKind]:
    """Every registered kind, after importing :data:`KIND_MODULES`."""
    global _loaded
    if not _loaded:
        for module in KIND_MODULES:
            importlib.import_module(module)
        _loaded = True
    return KINDS


def get_kind(name: str) -> RunKind:
    """The kind registered as ``name`` (one-line ParameterError listing the kinds)."""
    kinds = load_kinds()
    try:
        return kinds[name]
    except KeyError:
        raise ParameterError(f"--kind must be one of {', '.join(kinds)}, got {name!r}") from None
