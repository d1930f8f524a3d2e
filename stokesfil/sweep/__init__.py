"""Sweeps: map a grid of runs into a store that survives kills, on a local pool or dask.

Command line::

    stokesfil sweep --Mb 0.6:3.0:0.2 --d 0.7 --dphi0 0,0.01,0.49,0.5 --mc 20 --seed 1 \\
        --T 20 --Tstar 15 --store runs.sqlite          # rerun the same line to resume
    stokesfil sweep --kind filament --Mb 0.6:3.0:0.2 --store runs.sqlite
    stokesfil sweep show runs.sqlite [--format table|csv|json]
    stokesfil sweep plot runs.sqlite --out figures/
    stokesfil sweep kinds                              # the kinds and their parameters

Python::

    from stokesfil.sweep import Grid, Store, run_sweep
    grid = Grid("filament-pair", {"Mb": (1.0, 2.0), "dphi0": (0.0, 0.49)}, mc=4, seed=1)
    summary = run_sweep(grid, "runs.sqlite")            # local process pool
    summary = run_sweep(grid, "runs.sqlite", client)    # a distributed.Client
    rows = Store("runs.sqlite", readonly=True).rows("filament-pair")

Pieces, each generic over run kinds:

- :mod:`.kinds`: :class:`RunKind` (parameters as :class:`Param`, a module-level ``run``
  function returning a dict of results, the result :class:`Column` s, ``model_version``,
  optional ``resolve``, Monte Carlo parameter, ``warm`` and ``figures``),
  :func:`register_kind`, :func:`get_kind`, and :data:`KIND_MODULES`, the modules imported to
  register kinds.
- :mod:`.grid`: value lists and ``start:stop:step`` ranges (stop included), the product over
  a kind's parameters, seeded Monte Carlo draws that do not change when the grid grows, and
  the run key (hash of the kind, its model version and the resolved parameters).
- :mod:`.store`: SQLite in WAL mode, one transaction per finished run, schema version in a
  meta table; foreign, corrupt, truncated or newer-schema files are refused untouched;
  every row is checked on read (``check_row``): a bad one is named and left out, and
  computed again by a resumed sweep.
- :mod:`.executors`: a process pool (forked from the warmed parent on Linux, spawned
  elsewhere) whose workers ignore the ending signals and die with the parent (SIGKILL
  included), and a dask ``distributed.Client`` executor; only the parent writes the store.
- :mod:`.engine`: :func:`run_sweep`: skip what the store has (``retry_failed`` reruns
  failures), warm the kernels once, keep a few runs in flight, write each as it finishes,
  progress bar (tqdm, stderr).
- :mod:`.pair`: the kinds ``filament-pair`` (the paper's pair: Q, each omega) and
  ``filament`` (the single-filament omega); :mod:`.figures`: the paper's figures 6-8.

Adding a kind (e.g. in ``stokesfil/oscillator/sweep_kind.py``)::

    from stokesfil.sweep import Column, MonteCarlo, Param, RunKind, register_kind

    def run_point(params: dict) -> dict:            # module level: pickled by reference
        ...
        return {"Q": q, "omega_1": w1, "omega_2": w2}

    register_kind(RunKind(
        name="oscillator-pair", summary="...", model_version="1",
        params=(Param("Mb", float, 1.0, "base moment", low=0.0),
                Param("dphi0", float, 0.49, "initial phase difference", low=-1, high=1,
                      low_open=False, high_open=False)),
        run=run_point, columns=(Column("Q", "order parameter", ".4f"),),
        mc=MonteCarlo("dphi0", -0.5, 0.5)))

and append the module's dotted name to :data:`stokesfil.sweep.kinds.KIND_MODULES`. Its
parameters then become ``stokesfil sweep --kind oscillator-pair`` flags. What a run kind's
``run`` raises is recorded as a failed row with the exception's one-line message.

What invalidates a stored row: a change of any resolved parameter (so also of a default,
e.g. the default integrator or its tolerance) or of the kind's ``model_version``. The
package version and git commit are recorded per row, not keyed.
"""

from .engine import SweepSummary, run_sweep
from .grid import Grid, Point, parse_values, run_key
from .kinds import (
    KIND_MODULES,
    Column,
    MonteCarlo,
    Param,
    RunKind,
    get_kind,
    load_kinds,
    register_kind,
)
from .store import SCHEMA_VERSION, Store, StoreError

__all__ = [
    "KIND_MODULES", "SCHEMA_VERSION", "Column", "Grid", "MonteCarlo", "Param", "Point",
    "RunKind", "Store", "StoreError", "SweepSummary", "get_kind", "load_kinds",
    "parse_values", "register_kind", "run_key", "run_sweep",
]
