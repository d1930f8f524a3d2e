"""JSON output shared by the CLI, the studies and the benchmarks."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np


def canonical_float(value: float) -> float:
    """A float rounded to 12 significant digits, so 0.1 + 0.2 and 0.3 are the same point
    (sweep keys, canonical scene JSON)."""
    return float(f"{float(value):.12g}")


def jsonable(obj: Any) -> Any:
    """Plain JSON types: numpy scalars and arrays converted, non-finite floats -> None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_json(path: str | Path, obj: Any, indent: int = 1) -> Path:
    """Write ``jsonable(obj)`` to path (with a final newline) and return the path."""
    path = Path(path)
    path.write_text(json.dumps(jsonable(obj), indent=indent) + "\n")
    return path
