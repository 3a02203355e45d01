"""The benchmarks page, from a ``bench.json`` that ``make bench`` (``python -m bench``) wrote.

The tables are :mod:`bench.readme_table`'s, under the host and date of the run. Without a
``bench.json`` the page says how to make one: the site never shows figures of a run it cannot
name.
"""

from __future__ import annotations

import datetime as _dt
import json
from pathlib import Path
from typing import Any, Mapping, Optional

from .nodes import REPO

__all__ = ["DEFAULT_BENCH_JSON", "render_benchmarks"]

#: Where ``make bench`` writes its report.
DEFAULT_BENCH_JSON = REPO / "runs" / "bench" / "bench.json"


def _host(report: Mapping[str, Any]) -> str:
    host = report.get("host")
    if not isinstance(host, Mapping):
        return "not recorded in this bench.json (written before runs recorded their host)"
    parts = [str(host.get(k)) for k in ("name", "cpu", "platform", "python") if host.get(k)]
    if host.get("cpu_count"):
        parts.insert(2, f"{host['cpu_count']} CPUs")
    return ", ".join(parts)


def _date(report: Mapping[str, Any], path: Path) -> str:
    if report.get("date"):
        return str(report["date"])
    stamp = _dt.datetime.fromtimestamp(path.stat().st_mtime, tz=_dt.timezone.utc)
    return f"{stamp:%Y-%m-%d %H:%M} UTC (the file's modification time; the run did not record it)"


def render_benchmarks(path: Optional[Path] = None) -> str:
    """The Markdown of the benchmarks page for ``path`` (default :data:`DEFAULT_BENCH_JSON`)."""
    from bench.readme_table import render, render_goals

    path = Path(path or DEFAULT_BENCH_JSON)
    lines = [
        "# Benchmarks",
        "",
        "Speed and timing are measured by `make bench` (`python -m bench [NAME ...] "
        "[--quick]`, `bench/`), each figure as a fraction of a floor or a ratio to a "
        "baseline measured in the same run, so that the fractions travel between "
        "machines better than the figures. This page is generated from the run's "
        "`bench.json` when the site is built.",
        "",
    ]
    if not path.is_file():
        lines += [
            '!!! note "No benchmark run in this checkout"',
            "",
            f"    There is no `{_relative(path)}`: run `make bench` (or "
            "`python -m bench --quick`) and build the site again.",
            "",
        ]
        return "\n".join(lines) + "\n"
    report = json.loads(path.read_text())
    lines += [
        "| | |",
        "|---|---|",
        f"| report | `{_relative(path)}` |",
        f"| host | {_host(report)} |",
        f"| date | {_date(report, path)} |",
        f"| run | {'quick' if report.get('quick') else 'full'}: "
        f"{', '.join(report.get('benchmarks') or []) or 'n/a'}, "
        f"{report.get('elapsed_s', 'n/a')} s |",
        "",
    ]
    failed = report.get("failed") or {}
    for name, problem in failed.items():
        lines += [f'!!! failure "{name} failed"', "", f"    {problem}", ""]
    if not report.get("figures"):
        lines += ["This run recorded no figures.", ""]
        return "\n".join(lines) + "\n"
    lines += [
        "## Goals",
        "",
        render_goals([report]),
        "## Every figure",
        "",
        render([report], [_relative(path)]),
    ]
    return "\n".join(lines) + "\n"


def _relative(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(REPO))
    except ValueError:
        return str(path)
