"""JUnit XML of a list of :class:`~.result.StudyResult` (one test case per study), so a CI
system shows each verification check as a test: FAIL is a failure whose message states the
measured value and the criterion, FINDING and INFO pass with that text as system output, and
a study that did not apply (``data["not_applicable"]``) is skipped with its reason."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

from .markdown import fmt
from .result import StudyResult


def junit_tree(suite_name: str, results: list[StudyResult]) -> ET.ElementTree:
    """The ``<testsuite>`` of the results (tests, failures, time attributes)."""
    failures = sum(r.failed for r in results)
    skipped = sum(bool(r.data.get("not_applicable")) for r in results)
    total = sum(r.seconds for r in results if math.isfinite(r.seconds))
    suite = ET.Element("testsuite", name=suite_name, tests=str(len(results)),
                       failures=str(failures), errors="0", skipped=str(skipped),
                       time=f"{total:.3f}")
    for r in results:
        case = ET.SubElement(suite, "testcase", classname=suite_name, name=r.name,
                             time=f"{r.seconds:.3f}" if math.isfinite(r.seconds) else "0")
        measured = "not measured" if r.measured is None else f"measured {fmt(r.measured)}"
        message = (f"{r.status}: {measured}; criterion: "
                   f"{r.criterion or 'none'}" + (f"; {r.summary}" if r.summary else ""))
        if r.failed:
            failure = ET.SubElement(case, "failure", message=message, type="CheckFailed")
            failure.text = r.details
        elif r.data.get("not_applicable"):
            ET.SubElement(case, "skipped", message=r.summary)
        else:
            ET.SubElement(case, "system-out").text = message
    return ET.ElementTree(suite)


def write_junit(path: str | Path, suite_name: str, results: list[StudyResult]) -> Path:
    """Write the JUnit XML file (UTF-8, with an XML declaration)."""
    path = Path(path)
    tree = junit_tree(suite_name, results)
    ET.indent(tree)
    tree.write(path, encoding="utf-8", xml_declaration=True)
    return path
