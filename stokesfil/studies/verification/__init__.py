"""Verification studies: the checks behind ``stokesfil verify`` and ``reports/verification.md``.

A *check* is a study of the engine (:mod:`stokesfil.studies.engine`) in the suite
:data:`SUITE`: ``check(ctx) -> StudyResult``, registered with :func:`register`. The registry
is filled on first use by importing the modules of :data:`STUDY_MODULES`, so adding a check
is one function (in one of those modules, or a new module plus one entry there) and its
table in the suite definition ``verification/suite.toml`` (sizes of --quick and --full,
tolerances; read by :mod:`.suite`), which the check reads through ``ctx.size(key)`` and
``ctx.criterion(key)``.

Groups (one module each):

- :mod:`.kernel_checks`: kernel_no_slip, kernel_reciprocity, kernel_divergence,
  kernel_blake_limit, mobility_positive_definite
- :mod:`.operator_3d`: operator_3d (the 3D problem's mobility)
- :mod:`.time_convergence`: convergence_dt
- :mod:`.space_convergence`: convergence_N, length_vs_K
- :mod:`.paper_checks`: frequency_vs_paper, limit_cycle_independent_of_ic, asymmetric_switch
- :mod:`.agreement`: integrator_agreement
- :mod:`.manufactured`: mms_time, mms_time_3d
- :mod:`.manufactured_space`: mms_space_rft, mms_space_sbt
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ...errors import ParameterError
from ..engine import MODES, StudyContext, StudyResult, Suite

STUDY_MODULES = tuple(f"{__name__}.{m}" for m in (
    "kernel_checks", "operator_3d", "time_convergence", "manufactured", "manufactured_space",
    "space_convergence", "paper_checks", "agreement"))
SUITE = Suite("verification", STUDY_MODULES)
register = SUITE.register


def check_names() -> list[str]:
    """Names of all checks, in the order of the report."""
    return SUITE.names()


def select(names: list[str] | None) -> list[str]:
    """The checks to run: all, or ``names`` in registry order (ParameterError if unknown)."""
    return SUITE.select(names, "--only")


def load_definitions(suite_dir: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """check name -> its definition, from ``suite_dir`` (default: the checkout's
    ``verification/``; see :func:`.suite.find_suite_dir`)."""
    from .suite import find_suite_dir, load_suite

    return load_suite(find_suite_dir(suite_dir), check_names())


def run_check(name: str, mode: str, figure_dir: str | Path,
              suite_dir: str | Path | None = None) -> StudyResult:
    """Run one registered check with its suite definition (exceptions propagate; the runner
    records them)."""
    if mode not in MODES:
        raise ParameterError(f"mode must be one of {MODES}, got {mode!r}")
    figure_dir = Path(figure_dir)
    figure_dir.mkdir(parents=True, exist_ok=True)
    (name,) = select([name])
    config = load_definitions(suite_dir)[name]
    return SUITE.studies()[name](StudyContext(mode, figure_dir, config, name=name))


__all__ = ["MODES", "SUITE", "check_names", "load_definitions", "register", "run_check",
           "select"]
