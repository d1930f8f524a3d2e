"""Grids: parameter values (lists and ranges), their product and the Monte Carlo draws.

A :class:`Grid` holds, for one run kind, the values given for some of its parameters (the
others keep their defaults), a Monte Carlo count and a seed. :meth:`Grid.points` expands it
into :class:`Point` s: the product of the value lists, in the kind's parameter order, plus
``mc`` draws of the kind's Monte Carlo parameter for every combination of the other values.

Draws depend only on the seed, the combination's resolved parameters and the draw index, not
on the rest of the grid: growing a grid (more M_b values, more draws) keeps every earlier
draw, so the store reuses them.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ParameterError
from .kinds import Param, RunKind, canonical_float, get_kind

#: largest number of values one range may expand to (a typo such as step 1e-9 is refused)
MAX_RANGE_VALUES = 100_000
#: how far (in steps, relative) a range's stop may lie off its grid and still count as on it
RANGE_ROUNDOFF = 1e-9
#: largest grid :meth:`Grid.points` expands unless told otherwise (``--max-runs``): counted
#: before anything is expanded; at ~1 s a pair run it is a week of one core
DEFAULT_MAX_RUNS = 100_000


def parse_values(param: Param, text: str) -> tuple[Any, ...]:
    """Values of ``param`` from a comma list whose items are values or ``start:stop:step``
    ranges (the stop included; a step that does not divide stop - start is refused).

    Refuses an empty list or item, a zero step, a step of the wrong sign and values out of
    the parameter's range, each with a one-line ParameterError naming the flag.
    """
    if param.type is str and not param.sweepable:
        return (param.check(str(text).strip()),)  # one value, commas and colons its own (JSON)
    items = [s.strip() for s in str(text).split(",")]
    if not any(items) or not all(items):
        raise ParameterError(f"{param.flag}: empty value in {text!r}")
    if len(items) > 1 and not param.sweepable:
        raise ParameterError(f"{param.flag} takes one value, got {text!r}")
    values: list[Any] = []
    for item in items:
        if ":" in item:
            values.extend(_expand_range(param, item))
        else:
            values.append(param.check(item))
    return tuple(dict.fromkeys(values))  # drop repeats, keep order


def _expand_range(param: Param, item: str) -> list[Any]:
    if not param.sweepable or param.type not in (float, int):
        raise ParameterError(f"{param.flag} takes no range, got {item!r}")
    parts = item.split(":")
    if len(parts) != 3:
        raise ParameterError(f"{param.flag}: a range is start:stop:step, got {item!r}")
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise ParameterError(f"{param.flag}: a range is start:stop:step of numbers, "
                             f"got {item!r}") from None
    if not all(math.isfinite(v) for v in (start, stop, step)):
        raise ParameterError(f"{param.flag}: range {item!r} must be finite")
    if step == 0:
        raise ParameterError(f"{param.flag}: range {item!r} has step 0")
    if (stop - start) * step < 0:
        raise ParameterError(f"{param.flag}: range {item!r} is empty (step {step:g} has the "
                             f"wrong sign for {start:g} -> {stop:g})")
    span = (stop - start) / step
    count = int(math.floor(span + 1e-9)) + 1
    if abs(span - round(span)) > RANGE_ROUNDOFF * max(1.0, abs(span)):
        below = start + (count - 1) * step
        raise ParameterError(
            f"{param.flag}: range {item!r} does not reach its stop: the step {step:g} does "
            f"not divide {stop:g} - {start:g} ({span:.4g} steps), so {stop:g} would be "
            f"left out; give a stop on the grid ({canonical_float(below):g} or "
            f"{canonical_float(below + step):g}) or a list")
    if count > MAX_RANGE_VALUES:
        raise ParameterError(f"{param.flag}: range {item!r} has {count} values "
                             f"(at most {MAX_RANGE_VALUES})")
    return [param.check(canonical_float(start + i * step)) for i in range(count)]


@dataclass(frozen=True)
class Point:
    """One run: its kind, resolved parameters, key and (for a Monte Carlo draw) seed and
    draw index."""

    kind: str
    params: dict[str, Any]
    key: str
    mc_seed: int | None = None
    mc_index: int | None = None


def run_key(kind: RunKind, params: dict[str, Any]) -> str:
    """SHA-256 (32 hex digits) of the kind, the run's model version and the resolved
    parameters."""
    return key_of(kind.name, kind.version_of(params), params)


def key_of(kind: str, model_version: str, params: dict[str, Any]) -> str:
    """The key of a run of kind ``kind`` at ``model_version`` with ``params`` (the store
    checks each row's key with it: :func:`stokesfil.sweep.store.check_row`)."""
    text = json.dumps({"kind": kind, "model_version": model_version, "params": params},
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:32]


@dataclass(frozen=True)
class Grid:
    """Values of some parameters of one kind, plus ``mc`` Monte Carlo draws from ``seed``.

    values : {parameter name: tuple of values}; parameters not named keep their default
    """

    kind: str
    values: dict[str, tuple[Any, ...]] = field(default_factory=dict)
    mc: int = 0
    seed: int = 0

    @classmethod
    def from_strings(cls, kind: str, texts: dict[str, str], mc: int = 0,
                     seed: int = 0) -> Grid:
        """A grid from command-line strings {name: "0.6:3:0.2" or "0,0.5"}."""
        k = get_kind(kind)
        values = {}
        for name, text in texts.items():
            p = k.param(name)
            values[name] = (True,) if p.type is bool and text is True else parse_values(p, text)
        return cls(kind, values, mc, seed)

    def size(self) -> int:
        """The number of runs the grid describes (before repeats are merged), counted from
        the value lists without expanding them: the product of their lengths, plus ``mc``
        draws per combination of the values of the other parameters."""
        kind = get_kind(self.kind)
        counts = {p.name: len(self.values.get(p.name) or (None,)) for p in kind.params}
        total = math.prod(counts.values())
        if self.mc and kind.mc is not None:
            total += int(self.mc) * math.prod(n for name, n in counts.items()
                                              if name != kind.mc.param)
        return total

    def axis_lines(self) -> list[str]:
        """One line per parameter: its values (all of them) or its default, then the draws;
        what ``--dry-run`` prints, so a range's expansion can be read before anything runs."""
        kind = get_kind(self.kind)
        lines = []
        for p in kind.params:
            vals = self.values.get(p.name)
            if vals is None:
                shown = "resolved" if p.default is None else _show(p.default)
                lines.append(f"{p.name}: default ({shown})")
            else:
                count = f" ({len(vals)} values)" if len(vals) > 1 else ""
                lines.append(f"{p.name}: {', '.join(_show(v) for v in vals)}{count}")
        if self.mc and kind.mc is not None:
            lines.append(f"{kind.mc.param}: + {self.mc} draws ~ U({kind.mc.low:g}, "
                         f"{kind.mc.high:g}) per combination of the others, seed {self.seed}")
        return lines

    def check_size(self, max_runs: int = DEFAULT_MAX_RUNS) -> int:
        """:meth:`size`, or a one-line ParameterError when it exceeds ``max_runs``."""
        total = self.size()
        if total > max_runs:
            axes = ", ".join(f"{name} {len(vals)}" for name, vals in self.values.items()
                             if len(vals) > 1)
            draws = f", --mc {self.mc}" if self.mc else ""
            raise ParameterError(
                f"the grid has {total:,} runs ({axes or 'one combination'}{draws}), more "
                f"than --max-runs {max_runs:,}: coarsen it, or raise --max-runs if you mean it")
        return total

    def points(self, max_runs: int = DEFAULT_MAX_RUNS) -> list[Point]:
        """The runs of this grid, without repeats (same key), deterministic order; a grid of
        more than ``max_runs`` runs is refused before anything is expanded."""
        kind = get_kind(self.kind)
        if self.mc < 0 or int(self.mc) != self.mc:
            raise ParameterError(f"--mc must be an integer >= 0, got {self.mc!r}")
        if int(self.seed) != self.seed or self.seed < 0:
            raise ParameterError(f"--seed must be an integer >= 0, got {self.seed!r}")
        if self.mc and kind.mc is None:
            raise ParameterError(f"kind {kind.name} has no Monte Carlo parameter; drop --mc")
        self.check_size(max_runs)
        lists = []
        for p in kind.params:
            vals = self.values.get(p.name)
            if vals is None:
                vals = (p.default,)
            elif len(vals) == 0:
                raise ParameterError(f"{p.flag}: empty value list")
            lists.append([p.check(v) for v in vals])
        names = [p.name for p in kind.params]
        points: dict[str, Point] = {}
        for combo in itertools.product(*lists):
            params = kind.resolve(dict(zip(names, combo, strict=True)))
            key = run_key(kind, params)
            points.setdefault(key, Point(kind.name, params, key))
        if self.mc:
            mc = kind.mc
            others = [(n, v) for n, v in zip(names, lists, strict=True) if n != mc.param]
            mc_param = kind.param(mc.param)
            for combo in itertools.product(*(v for _, v in others)):
                base = dict(zip((n for n, _ in others), combo, strict=True))
                base[mc.param] = mc_param.default
                anchor = kind.resolve(dict(base))
                anchor.pop(mc.param, None)
                for j, value in enumerate(mc_draws(self.seed, anchor, self.mc, mc.low, mc.high)):
                    params = kind.resolve({**base, mc.param: mc_param.check(value)})
                    key = run_key(kind, params)
                    points.setdefault(key, Point(kind.name, params, key, int(self.seed), j))
        return list(points.values())


def _show(value: Any, width: int = 60) -> str:
    """A value as the dry run prints it (a long string, a scene's JSON, cut to ``width``)."""
    text = f"{value:.12g}" if isinstance(value, float) else str(value)
    return text if len(text) <= width else f"{text[:width]}... ({len(text)} characters)"


def mc_draws(seed: int, anchor: dict[str, Any], count: int, low: float, high: float) -> list:
    """``count`` draws ~ U(low, high) from a generator seeded by the seed and the other
    parameters (``anchor``): the first k draws of a combination never change with count."""
    digest = hashlib.sha256(json.dumps(anchor, sort_keys=True).encode()).digest()
    entropy = [int(seed)] + [int.from_bytes(digest[i:i + 4], "little") for i in range(0, 16, 4)]
    rng = np.random.default_rng(np.random.SeedSequence(entropy))
    return [canonical_float(v) for v in rng.uniform(low, high, size=count)]
