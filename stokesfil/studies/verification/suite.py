"""The suite definition of ``stokesfil verify``: found, read and checked against the registry.

The definition is data in the checkout's top-level ``verification/`` directory, shipped in
the package as ``stokesfil.verification_suite``:
``suite.toml`` (per check: the model section, the criterion in words, the sizes of --quick
and --full, the tolerances) and ``paper.toml`` (the statements of Guo et al. 2018 the checks
are graded against). :func:`load_suite` returns, per check, its table of ``suite.toml`` with
the paper statements it names under ``"paper"``: the ``config`` of its
:class:`~stokesfil.studies.engine.StudyContext`.
"""

from __future__ import annotations

import importlib.resources
import tomllib
from pathlib import Path
from typing import Any

from ...errors import ParameterError
from ..engine.provenance import checkout_root

SUITE_FILE = "suite.toml"
PAPER_FILE = "paper.toml"
#: the package the build maps the checkout's top-level ``verification/`` onto (setup.py)
SUITE_PACKAGE = "stokesfil.verification_suite"


def find_suite_dir(explicit: str | Path | None = None) -> Path:
    """``explicit`` (``--suite DIR``) if given; else, for code imported from a checkout,
    that checkout's ``verification/`` (the suite that goes with the code, whatever is
    installed); else the suite shipped with the package (:data:`SUITE_PACKAGE`, read through
    :mod:`importlib.resources`: the copy in an installed wheel). ParameterError (one line,
    saying where it looked) if there is no ``suite.toml`` there."""
    if explicit is not None:
        where = Path(explicit)
        if not (where / SUITE_FILE).is_file():
            raise ParameterError(f"--suite {where}: no {SUITE_FILE} in that directory")
        return where
    root = checkout_root()  # code run from a checkout reads that checkout's suite
    if root is not None and (root / "verification" / SUITE_FILE).is_file():
        return root / "verification"
    try:
        shipped = importlib.resources.files(SUITE_PACKAGE)
    except ModuleNotFoundError:
        raise ParameterError(f"verification suite not found: this installation has no "
                             f"{SUITE_PACKAGE} package (reinstall stokesfil); pass --suite "
                             f"DIR") from None
    where = Path(str(shipped))
    if not (where / SUITE_FILE).is_file():
        raise ParameterError(f"verification suite not found: no {SUITE_FILE} in {where} "
                             f"(reinstall stokesfil); pass --suite DIR")
    return where


def _read(path: Path) -> dict[str, Any]:
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(f"{path}: {exc}") from None


def load_suite(directory: str | Path, check_names: list[str]) -> dict[str, dict[str, Any]]:
    """check name -> its definition (``suite.toml`` table + ``"paper"`` statements).

    ``check_names``: the registered checks; the file must define exactly these (a check
    without a definition, or a definition without a check, is a ParameterError).
    """
    directory = Path(directory)
    suite = _read(directory / SUITE_FILE)
    paper_path = directory / PAPER_FILE
    paper = _read(paper_path) if paper_path.is_file() else {}
    missing = [n for n in check_names if n not in suite]
    unknown = [n for n in suite if n not in check_names]
    if missing or unknown:
        raise ParameterError(
            f"{directory / SUITE_FILE}: "
            + (f"no definition for check(s) {', '.join(missing)}" if missing else "")
            + ("; " if missing and unknown else "")
            + (f"unknown check(s) {', '.join(unknown)}" if unknown else ""))
    out: dict[str, dict[str, Any]] = {}
    for name in check_names:
        entry = dict(suite[name])
        keys = entry.get("paper", [])
        absent = [k for k in keys if k not in paper]
        if absent:
            raise ParameterError(f"{directory / SUITE_FILE}: check {name} cites "
                                 f"{', '.join(absent)}, not in {paper_path}")
        entry["paper"] = {k: paper[k] for k in keys}
        out[name] = entry
    return out


def check_names_in(directory: str | Path) -> list[str]:
    """The check names of a suite file, in its order (cheap: no check module is imported)."""
    return list(_read(Path(directory) / SUITE_FILE))
