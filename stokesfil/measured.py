"""How an observable that was not measured is represented, everywhere (runs, sweeps,
studies, summaries): its value is None (NaN in memory, null in JSON) and a note beside it
says why; printed, it reads "not measured". Never a default such as 0, 1 or +-1 that reads
like a result."""

from __future__ import annotations

import math
import numbers
from typing import Any

NOT_MEASURED = "not measured"


def is_measured(value: Any) -> bool:
    """A finite number (None and NaN are not measured)."""
    return (isinstance(value, numbers.Real) and not isinstance(value, bool)
            and math.isfinite(value))


def format_measured(value: float | None, fmt: str) -> str:
    """A number as a run line prints it; "not measured" for None or NaN (the notes after
    the line say why)."""
    return format(value, fmt) if is_measured(value) else NOT_MEASURED


#: a run line lists the values of at most this many filaments one by one
MAX_LISTED = 4


def format_measured_values(values: list[float | None], fmt: str) -> str:
    """The values of every filament as a run line prints them: one by one for at most
    :data:`MAX_LISTED` filaments, else their range and how many were not measured
    (e.g. "0.71 .. 3.61 over 16 filaments, 2 not measured")."""
    if len(values) <= MAX_LISTED:
        return ", ".join(format_measured(v, fmt) for v in values)
    measured = [float(v) for v in values if is_measured(v)]
    missing = len(values) - len(measured)
    if not measured:
        return f"{NOT_MEASURED} (for all {len(values)} filaments)"
    text = (f"{format(min(measured), fmt)} .. {format(max(measured), fmt)} over "
            f"{len(values)} filaments")
    return text + (f", {missing} {NOT_MEASURED}" if missing else "")
