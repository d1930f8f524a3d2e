"""``run_sweep``: compute the runs of a grid that a store lacks, writing each as it finishes."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from .. import __version__
from ..errors import ParameterError
from .executors import DaskExecutor, InlineExecutor, LocalPool
from .grid import Grid, Point
from .kinds import get_kind
from .store import Store


@dataclass
class SweepSummary:
    """What a sweep did: points in the grid, already stored (skipped), computed now (ok /
    failed), wall time of the whole call (s)."""

    points: int
    skipped: int
    computed: int
    ok: int
    failed: int
    kept_failed: int
    wall_seconds: float
    executor: str
    workers: int


def package_commit() -> str | None:
    """The git commit of the package source, with ``+modified`` when tracked files differ."""
    from ..studies.engine.provenance import source_revision

    commit, dirty = source_revision()
    if commit is None:
        return None
    return commit + ("+modified" if dirty else "")


def run_sweep(grid: Grid | list[Point], store: Store | str | Path, client: Any = None, *,
              workers: int | None = None, retry_failed: bool = False, progress: bool = True,
              log: TextIO | bool | None = True, warm: bool = True) -> SweepSummary:
    """Compute every point of ``grid`` that ``store`` lacks and write each in its own
    transaction as it finishes.

    grid : a :class:`Grid` or a list of its points
    store : a :class:`Store` or a path (created when missing)
    client : a ``distributed.Client``: the runs go to its cluster; None: a local process pool
        of ``workers`` processes (default: the machine's cores; 0 runs in this process)
    retry_failed : rerun points stored as failed (otherwise they are kept and skipped)
    progress : a tqdm bar (runs, rate, ETA) on stderr; log : where the summary lines go
        (True: stderr; None or False: nowhere)
    warm : load (or compile) the kind's kernels once in every worker as it starts, before
        its first run (dask: on every worker of the cluster)
    """
    start = time.perf_counter()
    if log is True:
        log = sys.stderr
    elif log is False:
        log = None
    points = grid.points() if isinstance(grid, Grid) else list(grid)
    own_store = not isinstance(store, Store)
    db = Store(store) if own_store else store
    try:
        stored = db.statuses()  # a bad row is not done: it is computed again
        if log is not None and db.bad_rows:
            keys = {p.key for p in points}
            for key in db.bad_rows:
                fate = "computed again" if key in keys else "not in this grid, left as is"
                print(f"sweep: {db.bad_row_line(key)}; {fate}", file=log, flush=True)
        todo = [p for p in points
                if p.key not in stored or (retry_failed and stored[p.key] == "failed")]
        skipped = len(points) - len(todo)
        kept_failed = sum(1 for p in points if stored.get(p.key) == "failed") \
            if not retry_failed else 0
        if client is not None:
            executor = DaskExecutor(client)
        elif workers == 0:
            executor = InlineExecutor()
        else:
            executor = LocalPool(workers)
        if log is not None:
            note = (f", {kept_failed} of them failed (--retry-failed reruns them)"
                    if kept_failed else "")
            print(f"sweep: {len(points)} runs in the grid, {skipped} already in {db.path} "
                  f"(skipped{note}), {len(todo)} to compute on {executor.name} "
                  f"({executor.workers} workers)", file=log, flush=True)
        counts = {"ok": 0, "failed": 0}
        if todo:
            _compute(todo, db, executor, counts, progress, warm)
        summary = SweepSummary(len(points), skipped, counts["ok"] + counts["failed"],
                               counts["ok"], counts["failed"], kept_failed,
                               time.perf_counter() - start, executor.name, executor.workers)
        if log is not None and todo:
            print(f"sweep: computed {summary.computed} ({summary.ok} ok, {summary.failed} "
                  f"failed) in {summary.wall_seconds:.1f} s; store {db.path} has "
                  f"{db.count()} rows", file=log, flush=True)
        return summary
    finally:
        if own_store:
            db.close()


def _compute(todo: list[Point], db: Store, executor, counts: dict[str, int], progress: bool,
             warm: bool) -> None:
    kinds = {p.kind: get_kind(p.kind) for p in todo}
    if warm:
        for name, kind in kinds.items():
            if kind.warm is not None:
                first = next(p for p in todo if p.kind == name)
                try:
                    executor.warm(kind.warm, dict(first.params))
                except Exception:  # noqa: S110 - the runs themselves record what fails
                    pass
    commit = package_commit()
    bar = None
    pending = iter(todo)
    in_flight: dict[Any, Point] = {}
    limit = 2 * executor.workers  # few in flight: a kill loses little, the bar is honest

    def fill() -> None:
        while len(in_flight) < limit:
            point = next(pending, None)
            if point is None:
                return
            kind = kinds[point.kind]
            in_flight[executor.submit(kind.run, point.params,
                                      kind.version_of(point.params))] = point

    try:
        fill()  # starts the pool: forked workers are started before the bar's thread
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(todo), desc="sweep", unit="run", file=sys.stderr,
                       smoothing=0.1, dynamic_ncols=True)
        while in_flight:
            for future in executor.wait_any(in_flight):
                point = in_flight.pop(future)
                outcome = executor.outcome(future)
                outcome.setdefault("model_version", kinds[point.kind].version_of(point.params))
                db.record(point, outcome, __version__, commit)
                counts[outcome["status"]] += 1
                if bar is not None:
                    bar.set_postfix(failed=counts["failed"], refresh=False)
                    bar.update(1)
            fill()
    except KeyboardInterrupt:  # Ctrl-C, SIGTERM or SIGHUP (stokesfil.signals)
        executor.close(kill=True)
        raise
    finally:
        if bar is not None:
            bar.close()
    executor.close()


def check_workers(workers: int | None) -> int | None:
    if workers is not None and (int(workers) != workers or workers < 0):
        raise ParameterError(f"--workers must be an integer >= 0 (0: in this process), "
                             f"got {workers!r}")
    return workers
