"""``stokesfil oscillator sweep``: the ``oscillator-pair`` kind on the sweep engine.

The same store, executors, progress and resume as ``stokesfil sweep`` (this parser only
fixes ``--kind oscillator-pair`` and lists that kind's parameters); ``stokesfil sweep show``
and ``stokesfil sweep plot`` read the store. Example (the paper's figure 10 grid)::

    stokesfil oscillator sweep --F 0.1:1.0:0.1 --d 3.5:6:0.5 --dphi0 0.01,0.49 --mc 20 \\
        --store osc.sqlite
    stokesfil sweep plot osc.sqlite --out figures/
"""

from __future__ import annotations

from .sweep_kind import KIND_NAME, OSCILLATOR_PAIR_KIND


def add_sweep_parser(osc) -> None:
    from ..sweep.cli import OneLineParser, add_param_flags, add_sweep_flags, cmd_sweep

    p = osc.add_parser(
        "sweep", help="map a grid of pair runs (F, d, dphi0, Monte Carlo) into a sweep store",
        description="Compute every oscillator-pair run of a grid that the store lacks, each "
        "written as it finishes (kill and rerun to resume). Lists are comma-separated, "
        "ranges start:stop:step with stop included. Read the store with `stokesfil sweep "
        "show STORE` and draw figure 10 with `stokesfil sweep plot STORE`.")
    p.__class__ = OneLineParser
    add_param_flags(p.add_argument_group("parameters (values, lists or ranges)"),
                    OSCILLATOR_PAIR_KIND.params)
    add_sweep_flags(p, "random draws dphi0 ~ U(-0.5, 0.5) per (F, d, ...) combination")
    p.set_defaults(handler=cmd_sweep, kind=KIND_NAME)

