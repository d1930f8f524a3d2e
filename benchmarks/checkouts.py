"""What the benchmarks that compare several checkouts of stokesfil share.

A checkout is a directory holding ``stokesfil/``; a child process runs it with PYTHONPATH
set to it (:func:`checkout_env`). The checkouts are measured in interleaved rounds
(:func:`interleaved_rounds`: a round runs every checkout once, then the next round starts,
so a change of the machine's load hits them alike), and each measured quantity is told as
its median and spread (max - min) over the rounds (:func:`median_spread`,
:func:`median_spread_text`) and as a ratio to the first checkout's: of the medians
(:func:`ratio_of_medians`) or per round (:func:`per_round_ratios`).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Generic, TypeVar

Measurement = TypeVar("Measurement")


def add_checkout_arguments(parser: argparse.ArgumentParser, repeats: int,
                           labels: bool = True, out: str | None = None,
                           labels_help: str = "comma-separated names of the checkouts") -> None:
    """Add the positional ``checkouts``, ``--repeats`` (default ``repeats``), ``--labels``
    (unless ``labels`` is False) and ``--out`` (with help ``out``; none if None)."""
    parser.add_argument("checkouts", nargs="+", help="checkout directories (holding stokesfil/)")
    parser.add_argument("--repeats", type=int, default=repeats)
    if labels:
        parser.add_argument("--labels", help=labels_help)
    if out is not None:
        parser.add_argument("--out", help=out)


def parse_checkouts(parser: argparse.ArgumentParser, argv: Sequence[str] | None = None,
                    ) -> tuple[argparse.Namespace, list[str]]:
    """The arguments parsed from ``argv`` (the command line if None) and one name a checkout:
    ``--labels`` split at commas, else the checkouts as given. Exits with the parser's error
    unless every checkout is named once (measurements are kept by checkout: compare a
    checkout with itself as ``. ./``), there is one distinct label a checkout and at least
    one repeat."""
    args = parser.parse_args(argv)
    if len(set(args.checkouts)) != len(args.checkouts):
        parser.error("checkouts: each once (a checkout against itself: `. ./`)")
    names = args.labels.split(",") if getattr(args, "labels", None) else list(args.checkouts)
    if len(names) != len(args.checkouts) or len(set(names)) != len(names):
        parser.error("--labels: one distinct name per checkout")
    if args.repeats < 1:
        parser.error(f"--repeats: at least 1, got {args.repeats}")
    return args, names


def checkout_env(checkout: str, one_blas_thread: bool = True, **extra: str) -> dict[str, str]:
    """This process's environment with PYTHONPATH the absolute path of ``checkout`` (and
    OPENBLAS_NUM_THREADS=1 if ``one_blas_thread``), updated with ``extra``.

    Without PYTHONDONTWRITEBYTECODE: the children read and write Python's bytecode cache as
    a user's shell does (the warm-up run of a benchmark writes it). A host that sets it
    (some containers do) makes every child compile the package's modules from source, about
    0.2-0.3 s of each process's start on a Zen 5, which a user never pays twice."""
    env = dict(os.environ, PYTHONPATH=os.path.abspath(checkout))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    if one_blas_thread:
        env["OPENBLAS_NUM_THREADS"] = "1"
    env.update(extra)
    return env


def children_cpu_seconds() -> float:
    """User + system CPU seconds of this process's waited-for children so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def exit_on_failure(proc: subprocess.CompletedProcess, what: str) -> None:
    """Exit with ``what``, the exit code and the end of stderr if ``proc`` failed."""
    if proc.returncode != 0:
        raise SystemExit(f"{what}: exit {proc.returncode}\n{proc.stderr[-2000:]}")


@dataclass
class Rounds(Generic[Measurement]):
    """The measurements of interleaved rounds, by checkout in round order, and the 1, 5 and
    15 minute load averages just before the first round and just after the last."""

    by_checkout: dict[str, list[Measurement]]
    load_before: tuple[float, float, float]
    load_after: tuple[float, float, float]


def interleaved_rounds(checkouts: Sequence[str], repeats: int,
                       measure: Callable[[str, int], Measurement],
                       progress: Callable[[int, str, Measurement], str] | None = None,
                       ) -> Rounds[Measurement]:
    """``repeats`` rounds, each calling ``measure(checkout, round_index)`` (round_index from 0)
    for every checkout in turn; after each call prints ``progress(round_number, checkout,
    measurement)`` (round_number from 1) unless ``progress`` is None."""
    by_checkout: dict[str, list[Measurement]] = {c: [] for c in checkouts}
    load_before = os.getloadavg()
    for r in range(repeats):
        for c in checkouts:
            by_checkout[c].append(m := measure(c, r))
            if progress is not None:
                print(progress(r + 1, c, m), flush=True)
    return Rounds(by_checkout, load_before, os.getloadavg())


def median_spread(values: Sequence[float]) -> tuple[float, float]:
    """(median, spread = max - min) of ``values`` (at least one)."""
    return statistics.median(values), max(values) - min(values)


def median_spread_text(values: Sequence[float], digits: int = 2) -> str:
    """``"median (spread)"``, both with ``digits`` decimals."""
    median, spread = median_spread(values)
    return f"{median:.{digits}f} ({spread:.{digits}f})"


def ratio_of_medians(values: Sequence[float], reference: Sequence[float]) -> float:
    """The median of ``values`` over the median of ``reference``."""
    return statistics.median(values) / statistics.median(reference)


def per_round_ratios(values: Sequence[float], reference: Sequence[float]) -> list[float]:
    """``values[r] / reference[r]`` for every round r (the two of equal length)."""
    return [v / b for v, b in zip(values, reference, strict=True)]


def print_and_write(lines: Sequence[str], out: str | None) -> None:
    """Print the report ``lines`` (one string, a newline after each line) and write them to
    the file ``out`` unless it is None."""
    text = "\n".join(lines) + "\n"
    print(text)
    if out:
        Path(out).write_text(text)
