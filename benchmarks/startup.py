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
    env = dict(os.environ, PYTHONPATH=os.path.abspath(checkout), OPENBLAS_NUM_THREADS="1")
    with tempfile.TemporaryDirectory() as out:
        if args is None:
            argv = [sys.executable, "-c", "import numpy"]
        else:
            argv = [sys.executable, "-m", "stokesfil", *args]
            if args[0] == "run":
                argv += ["--out", out]
        t0 = time.perf_counter()
        proc = subprocess.run(argv, env=env, cwd=out, capture_output=True, text=True)
        seconds = time.perf_counter() - t0
        if proc.returncode != 0:
            raise SystemExit(f"{checkout}: {' '.join(argv[1:])}: exit {proc.returncode}\n"
                             f"{proc.stderr[-2000:]}")
        summary = Path(out) / "summary.json"
        inside = json.loads(summary.read_text())["wall_seconds"] if summary.exists() else None
    return seconds, inside


def stats(values: list[float]) -> str:
    return f"{statistics.median(values):.2f} ({max(values) - min(values):.2f})"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("checkouts", nargs="+", help="checkout directories (holding stokesfil/)")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--labels", help="comma-separated names of the checkouts in the report "
                   "(default: their paths)")
    p.add_argument("--after-verification", action="store_true",
                   help="warm each cache with `verify --quick --only mms_time` first")
    p.add_argument("--out", help="markdown file to write (and its .json next to it)")
    a = p.parse_args()
    names = a.labels.split(",") if a.labels else a.checkouts
    if len(names) != len(a.checkouts) or len(set(names)) != len(names):
        p.error("--labels: one distinct name per checkout")
    labels = dict(zip(a.checkouts, names, strict=True))
    for c in a.checkouts:  # warm each checkout's cache
        if a.after_verification:
            with tempfile.TemporaryDirectory() as out:
                timed(c, ["verify", "--quick", "--only", "mms_time", "--out", out])
        for args in COMMANDS.values():
            timed(c, args)
    load0 = os.getloadavg()
    whole: dict[tuple[str, str], list[float]] = {}
    inside: dict[tuple[str, str], list[float]] = {}
    for r in range(a.repeats):
        for c in a.checkouts:
            for name, args in COMMANDS.items():
                seconds, loop = timed(c, args)
                whole.setdefault((c, name), []).append(seconds)
                if loop is not None:
                    inside.setdefault((c, name), []).append(loop)
            print(f"round {r + 1}: {c}: " + ", ".join(
                f"{n} {whole[(c, n)][-1]:.2f} s" for n in COMMANDS), flush=True)
    load1 = os.getloadavg()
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
        numpy_s = statistics.median(whole[(c, "import numpy")])
        lines.append(f"| {labels[c]} | {stats(whole[(c, 'import numpy')])} | "
                     f"{stats(whole[(c, '--version')])} | {stats(whole[(c, '--help')])} | "
                     f"{statistics.median(whole[(c, '--version')]) / numpy_s:.2f} |")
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
            share = [o / x for o, x in zip(outside, w, strict=True)]
            entry[f"{name}, integration"] = i
            figures = "no" if "no-figures" in name else "yes"
            lines.append(f"| {labels[c]} | {figures} | {stats(w)} | {stats(i)} | "
                         f"{stats(outside)} | "
                         f"{statistics.median(share):.0%} ({min(share):.0%} to "
                         f"{max(share):.0%}) |")
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out:
        Path(a.out).write_text(text)
        Path(a.out).with_suffix(".json").write_text(json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
