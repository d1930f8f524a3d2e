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
