"""The report writer: ``STEM.json`` and ``STEM.md`` of a list of study results."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

from ...errors import ParameterError
from ...jsonio import write_json
from ...output import make_directory
from .markdown import result_section, summary_table
from .provenance import Provenance
from .result import StudyResult

#: the default output directory of the study commands: outside the tracked reports/, so a
#: run does not overwrite the committed reports unless asked to (``--out reports``)
DEFAULT_OUT = "stokesfil-reports"


def ensure_writable_dir(path: str | Path, option: str = "--out") -> Path:
    """Create ``path`` if needed and check a file can be written in it, before a long run.

    Raises ParameterError (one line, naming ``option``) otherwise.
    """
    path = Path(path)
    try:
        make_directory(path)
        fd, probe = tempfile.mkstemp(prefix=".write-test-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ParameterError(f"{option} {path}: not a writable directory "
                             f"({exc.strerror or exc})") from None
    return path


def write_report(out_dir: str | Path, stem: str, title: str, results: list[StudyResult],
                 provenance: Provenance, *, intro: str = "", figure_subdir: str = "",
                 results_key: str = "results", extra: dict[str, Any] | None = None,
                 sections: bool | None = None) -> tuple[Path, Path]:
    """Write ``out_dir/STEM.json`` and ``out_dir/STEM.md``; returns their paths.

    JSON: ``{"title", "provenance", **extra, results_key: [result.as_dict(), ...]}``.
    Markdown: the title, the provenance paragraph, ``intro``, then a summary table and one
    section per result (``sections`` True, the default for several results), or the single
    result's section without a heading (``sections`` False, the default for one). Figures
    are linked relative to the Markdown file, under ``figure_subdir`` (where the studies
    wrote them: the context's ``figure_dir``).
    """
    out_dir = Path(out_dir)
    doc = {"title": title, "provenance": provenance.as_dict(), **(extra or {}),
           results_key: [r.as_dict() for r in results]}
    json_path = write_json(out_dir / f"{stem}.json", doc, indent=1)
    prefix = f"{figure_subdir}/" if figure_subdir else ""
    lines = [f"# {title}", "", provenance.markdown(), ""]
    if intro:
        lines += [intro.rstrip("\n"), ""]
    if not (len(results) > 1 if sections is None else sections):
        (result,) = results
        lines += result_section(result, prefix, heading=False)
    else:
        lines += summary_table(results) + [""]
        for r in results:
            lines += result_section(r, prefix)
    md_path = out_dir / f"{stem}.md"
    md_path.write_text("\n".join(lines).rstrip("\n") + "\n")
    return json_path, md_path
