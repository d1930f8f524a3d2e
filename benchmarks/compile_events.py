"""Where a cold compile's time goes: numba's compile events of one run, per function.

Runs one integration in this process with an empty compile cache of its own (a new
``XDG_CACHE_HOME``, set before stokesfil is imported) and listens to numba's
``numba:compile`` events. Prints the whole wall time, then per compiled function its
exclusive seconds (its own typing, lowering and LLVM work, its callees' compiles taken out),
its inclusive seconds and how often it was compiled, largest first::

    python benchmarks/compile_events.py                     # one filament, bdf
    python benchmarks/compile_events.py --filaments 2 --method ros2 --top 20

The times are those of this CPU and its load: compare functions within one run.
"""

from __future__ import annotations

import argparse
import collections
import os
import tempfile
import time


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--filaments", type=int, choices=(1, 2), default=1)
    p.add_argument("--method", default="bdf", help="a native method (default bdf)")
    p.add_argument("--top", type=int, default=15, help="functions to list (default 15)")
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        os.environ["XDG_CACHE_HOME"] = cache
        os.environ.pop("NUMBA_CACHE_DIR", None)
        from numba.core import event

        marks: list[tuple[str, str, float]] = []

        class Listener(event.Listener):
            def on_start(self, ev):
                marks.append(("start", _name(ev), time.perf_counter()))

            def on_end(self, ev):
                marks.append(("end", _name(ev), time.perf_counter()))

        event.register("numba:compile", Listener())
        from stokesfil.integrators import integrate
        from stokesfil.model.scene import pair_scene, single_scene

        scene = single_scene(1.0) if a.filaments == 1 else pair_scene(0.7, 0.49, 3.0)
        t0 = time.perf_counter()
        integrate(scene, a.method, 1e-3)
        total = time.perf_counter() - t0
    exclusive, inclusive, count = _attribute(marks)
    print(f"{a.method}, {a.filaments} filament(s): {total:.1f} s in all, "
          f"{sum(exclusive.values()):.1f} s compiling, {len(count)} functions")
    print(f"{'exclusive s':>12} {'inclusive s':>12} {'times':>6}  function")
    for name, seconds in exclusive.most_common(a.top):
        print(f"{seconds:12.2f} {inclusive[name]:12.2f} {count[name]:6d}  {name}")
    return 0


def _name(ev) -> str:
    dispatcher = ev.data.get("dispatcher")
    fn = getattr(dispatcher, "py_func", None)
    return getattr(fn, "__qualname__", "?")


def _attribute(marks):
    """Exclusive and inclusive seconds and compile counts from nested start/end marks."""
    stack: list[tuple[str, float]] = []
    exclusive: collections.Counter = collections.Counter()
    inclusive: collections.Counter = collections.Counter()
    count: collections.Counter = collections.Counter()
    last = None
    for kind, name, t in marks:
        if stack and last is not None:
            exclusive[stack[-1][0]] += t - last
        if kind == "start":
            stack.append((name, t))
            count[name] += 1
        else:
            started_name, started = stack.pop()
            inclusive[started_name] += t - started
        last = t
    return exclusive, inclusive, count


if __name__ == "__main__":
    raise SystemExit(main())
