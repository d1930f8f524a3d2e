"""``stokesfil study ...``: the studies of a user's own scene. Each module of
:data:`STUDY_COMMAND_MODULES` adds its subcommand with ``register_study(subparsers)``."""

from __future__ import annotations

import importlib

#: ``converge`` (observed order, Richardson extrapolation, GCI), ``work-precision`` (the
#: cheapest integrator setting at an accuracy) and ``defaults`` (the default settings on
#: their validation set)
STUDY_COMMAND_MODULES = ("stokesfil.studies.converge.cli", "stokesfil.studies.bench.study",
                         "stokesfil.studies.defaults")


def register(sub, help_text: str) -> None:
    """Add this subcommand's parser to ``sub`` (help_text: its line in ``stokesfil --help``)."""
    p = sub.add_parser("study", help=help_text)
    ssub = p.add_subparsers(dest="study_command", required=True)
    for name in STUDY_COMMAND_MODULES:
        importlib.import_module(name).register_study(ssub)
