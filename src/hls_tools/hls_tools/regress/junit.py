"""JUnit XML of a regression, for CI systems (Jenkins, GitLab, GitHub test reporters).

One ``<testsuite>`` per run (``name`` = the run), one ``<testcase>`` per metric and signal
compared (``classname`` = ``hls_regress.<run>``, ``name`` = the metric or ``signal
<name>``): a ``<failure>`` for a regression, ``<skipped>`` for a metric with no tolerance,
and a ``<testcase name="comparable">`` with an ``<error>`` for a run that could not be
compared. The values are in each case's ``<system-out>``. Written with the standard
library's ElementTree, in the schema the common readers take (the Jenkins/Ant one).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Union

from .compare import IGNORED, UNCHECKED
from .text import format_value

__all__ = ["write_junit", "junit_tree"]


def _case(suite: ET.Element, run: str, name: str) -> ET.Element:
    return ET.SubElement(suite, "testcase", classname=f"hls_regress.{run}", name=name, time="0")


def junit_tree(regression) -> ET.ElementTree:
    """The ``<testsuites>`` document of a :class:`~hls_tools.regress.comparison.Regression`."""
    root = ET.Element("testsuites", name="hls regress")
    totals = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0}
    for run in regression.runs:
        suite = ET.SubElement(root, "testsuite", name=run.name)
        counts = dict.fromkeys(totals, 0)
        for problem in run.problems:
            case = _case(suite, run.name, "comparable")
            ET.SubElement(
                case, "error", message=problem, type="not compared"
            ).text = f"baseline: {run.baseline}\ncandidate: {run.candidate}\n{problem}"
            counts["tests"] += 1
            counts["errors"] += 1
        for m in run.metrics:
            if m.verdict == IGNORED:
                continue
            case = _case(suite, run.name, m.name)
            counts["tests"] += 1
            out = (
                f"baseline {format_value(m.baseline)}, candidate {format_value(m.candidate)}, "
                f"difference {m.difference if m.difference is not None else '–'}, tolerance "
                f"{m.tolerance.describe() if m.tolerance else 'none'}"
                + (f" (bound {m.bound:g})" if m.bound is not None else "")
                + f": {m.verdict}"
                + (f" ({m.reason})" if m.reason else "")
            )
            if m.failed:
                ET.SubElement(case, "failure", message=f"{m.name}: {m.reason}", type=m.verdict).text = out
                counts["failures"] += 1
            elif m.verdict == UNCHECKED:
                ET.SubElement(case, "skipped", message=m.reason)
                counts["skipped"] += 1
            ET.SubElement(case, "system-out").text = out
        for s in run.signals:
            case = _case(suite, run.name, f"signal {s.name}")
            counts["tests"] += 1
            out = (
                f"max |difference| {s.max_abs_difference:g} at {s.at_s:g} s, rms "
                f"{s.rms_difference:g}, {s.samples} samples aligned by {s.alignment}, "
                f"band {s.band.abs:g}"
            )
            if s.failed:
                ET.SubElement(
                    case, "failure", message=f"signal {s.name}: {s.reason}", type="regressed"
                ).text = out
                counts["failures"] += 1
            ET.SubElement(case, "system-out").text = out
        for key, value in counts.items():
            suite.set(key, str(value))
            totals[key] += value
        suite.set("time", "0")
    for key, value in totals.items():
        root.set(key, str(value))
    return ET.ElementTree(root)


def write_junit(regression, path: Union[str, Path]) -> Path:
    """Write :func:`junit_tree` to ``path`` (its directory created); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tree = junit_tree(regression)
    ET.indent(tree)
    tree.write(path, encoding="utf-8", xml_declaration=True)
    return path
