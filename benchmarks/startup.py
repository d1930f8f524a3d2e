"""Where a user waits outside the integration: start-up, and a pair run's time around its loop.

Whole processes, warm compile cache, every command of every checkout once per round, rounds
repeated (so load changes hit all alike); the median and the spread (max - min) of each::

    git worktree add ../stokesfil-before HEAD~1
    python benchmarks/startup.py --repeats 5 ../stokesfil-before . --labels before,after \
        --out reports/startup.md

Measured per checkout:

- ``python -c "import numpy"`` (the yardstick), ``stokesfil --version``, ``stokesfil --help``;
- the pair run ``run --filaments 2 --Mb 3 --d 0.7 --dphi0 0.49 --T 20`` with its figures and
  with ``--no-figures``: the whole process, the integration (``wall_seconds`` of its
  summary.json: the time loop, compiled code loaded) and the share outside it.

Each checkout runs on its own compile cache (its digest names it), warmed by one run of each
command before the first round, and with ``--after-verification`` by a run of the
manufactured-solution check first: numba's cache index of the time loop then holds that
problem too, as it does for a user who has run ``stokesfil verify`` (unpickling the index
imports every problem module it names).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from checkouts import (
    add_checkout_arguments,
    checkout_env,
    exit_on_failure,
    interleaved_rounds,
    median_spread_text,
    parse_checkouts,
    per_round_ratios,
    print_and_write,
    ratio_of_medians,
)

from stokesfil.studies.engine.provenance import cpu_model, cpu_target

PAIR = ["run", "--filaments", "2", "--Mb", "3", "--d", "0.7", "--dphi0", "0.49", "--T", "20",
        "--quiet"]
COMMANDS = {
    "import numpy": None,
    "--version": ["--version"],
    "--help": ["--help"],
    "pair run": PAIR,
    "pair run --no-figures": [*PAIR, "--no-figures"],
}


def timed(checkout: str, args: list[str] | None) -> tuple[float, float | None]:
    """(whole-process seconds, integration seconds or None) of one command in checkout."""
    with tempfile.TemporaryDirectory() as out:
        if args is None:
            argv = [sys.executable, "-c", "import numpy"]
        else:
            argv = [sys.executable, "-m", "stokesfil", *args]
            if args[0] == "run":
                argv += ["--out", out]
        t0 = time.perf_counter()
        proc = subprocess.run(argv, env=checkout_env(checkout), cwd=out, capture_output=True,
                              text=True)
        seconds = time.perf_counter() - t0
        exit_on_failure(proc, f"{checkout}: {' '.join(argv[1:])}")
        summary = Path(out) / "summary.json"
        inside = json.loads(summary.read_text())["wall_seconds"] if summary.exists() else None
    return seconds, inside


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_checkout_arguments(p, repeats=5, out="markdown file to write (and its .json next to it)",
                           labels_help="comma-separated names of the checkouts in the report "
                           "(default: their paths)")
    p.add_argument("--after-verification", action="store_true",
                   help="warm each cache with `verify --quick --only mms_time` first")
    a, names = parse_checkouts(p)
    labels = dict(zip(a.checkouts, names, strict=True))
    for c in a.checkouts:  # warm each checkout's cache
        if a.after_verification:
            with tempfile.TemporaryDirectory() as out:
                timed(c, ["verify", "--quick", "--only", "mms_time", "--out", out])
        for args in COMMANDS.values():
            timed(c, args)
    rounds = interleaved_rounds(
        a.checkouts, a.repeats, lambda c, _round: {n: timed(c, args)
                                                   for n, args in COMMANDS.items()},
        lambda r, c, m: f"round {r}: {c}: " + ", ".join(f"{n} {m[n][0]:.2f} s"
                                                        for n in COMMANDS))
    load0, load1 = rounds.load_before, rounds.load_after
    #: whole-process seconds, and the integration's where there is one, by (checkout, command)
    whole = {(c, n): [m[n][0] for m in ms] for c, ms in rounds.by_checkout.items()
             for n in COMMANDS}
    inside = {(c, n): [m[n][1] for m in ms] for c, ms in rounds.by_checkout.items()
              for n in COMMANDS if ms[0][n][1] is not None}
    lines = [
        "# Start-up and the time around a run's loop",
        "",
        f"Whole processes, warm compile cache"
        f"{' (after a verification run)' if a.after_verification else ''}, "
        f"{a.repeats} interleaved rounds (every command "
        "of every checkout per round); median (spread = max - min) in seconds. "
        f"CPU: {cpu_model()} ({cpu_target()}), {os.cpu_count()} cores; load {load0[0]:.2f} before, "
        f"{load1[0]:.2f} after.",
        f"Command: `python benchmarks/startup.py --repeats {a.repeats} "
        f"{'--after-verification ' if a.after_verification else ''}"
        f"{' '.join(labels.values())}` (checkouts named by label)",
        "",
        "| checkout | `import numpy` | `--version` | `--help` | ratio of `--version` to "
        "`import numpy` |",
        "|---|---|---|---|---|",
    ]
    record: dict = {"cpu": cpu_model(), "cpu_target": cpu_target(),
                    "load": [load0[0], load1[0]], "repeats": a.repeats, "checkouts": {}}
    for c in a.checkouts:
        version_to_numpy = ratio_of_medians(whole[(c, "--version")], whole[(c, "import numpy")])
        lines.append("| " + " | ".join([labels[c]] + [
            median_spread_text(whole[(c, n)]) for n in ("import numpy", "--version", "--help")])
            + f" | {version_to_numpy:.2f} |")
    lines += [
        "",
        "The pair run (`stokesfil " + " ".join(PAIR) + "`): whole process, integration "
        "(summary.json `wall_seconds`), and the share of the whole outside the integration "
        "(per round, then the median).",
        "",
        "| checkout | figures | whole | integration | outside | share outside |",
        "|---|---|---|---|---|---|",
    ]
    for c in a.checkouts:
        record["checkouts"][labels[c]] = entry = {n: whole[(c, n)] for n in COMMANDS}
        for name in ("pair run", "pair run --no-figures"):
            w, i = whole[(c, name)], inside[(c, name)]
            outside = [x - y for x, y in zip(w, i, strict=True)]
            share = per_round_ratios(outside, w)
            entry[f"{name}, integration"] = i
            figures = "no" if "no-figures" in name else "yes"
            cells = " | ".join(median_spread_text(v) for v in (w, i, outside))
            lines.append(f"| {labels[c]} | {figures} | {cells} | "
                         f"{statistics.median(share):.0%} ({min(share):.0%} to "
                         f"{max(share):.0%}) |")
    print_and_write(lines, a.out)
    if a.out:
        Path(a.out).with_suffix(".json").write_text(json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
