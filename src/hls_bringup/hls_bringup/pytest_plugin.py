"""The suite's pytest plugin: regression tests of your machine in three lines.

Installed with hls_bringup (entry point ``hls`` in the ``pytest11`` group), so any pytest of
the environment has it; ``-p no:hls`` turns it off. A test in your own project::

    def test_my_axis(hls_run, hls_baseline):
        run = hls_run(case="case2", scenario="step", params=["my_axis.yaml"])
        hls_baseline.assert_matches(run, "baselines/case2_step", tolerances="tol.yaml")

* ``hls_run(case, scenario, params=(), duration_s=None, compose=False, axes=())`` runs the
  scenario through the ROS graph as ``hls run`` does (``compose=True``: ``hls run
  --compose``, one process, the same bag) into a temporary run directory and returns an
  :class:`HlsRun`. The same run asked twice in a session (same arguments, same params files'
  content) runs once.
* ``hls_baseline.assert_matches(run, baseline, tolerances=None, signals=False)`` compares the
  run with the baseline directory (``hls regress BASELINE RUN``; the shipped tolerances
  when none are named) and fails the test with the table of what regressed.
* ``pytest --hls-update-baselines`` writes the baselines from this session's runs instead,
  never silently: each rewritten baseline is listed at the end of the session with what
  changed against the one it replaced. A missing baseline fails the test and says so.

Relative paths (params files, baselines, tolerances) are taken from the test file's
directory. ROS discovery stays on this host (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``)
unless the environment says otherwise; set ``ROS_DOMAIN_ID`` to keep concurrent test runs
apart. The plugin imports nothing of ROS until a fixture is used.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import pytest

__all__ = ["HlsRun", "RunFactory", "Baselines", "UPDATE_OPTION"]

UPDATE_OPTION = "--hls-update-baselines"
PathLike = Union[str, Path]


def pytest_addoption(parser) -> None:
    group = parser.getgroup("hls", "hls regression tests (hls_bringup)")
    group.addoption(
        UPDATE_OPTION,
        action="store_true",
        default=False,
        help="write the baselines that hls_baseline.assert_matches compares with "
        "from this session's runs (each one is listed at the end)",
    )


@dataclass
class _Session:
    update: bool
    runs: Dict[Tuple[Any, ...], "HlsRun"] = field(default_factory=dict)
    rewritten: List[str] = field(default_factory=list)


_SESSION_KEY = pytest.StashKey[_Session]()


def pytest_configure(config) -> None:
    config.stash[_SESSION_KEY] = _Session(update=bool(config.getoption(UPDATE_OPTION)))


def pytest_report_header(config) -> Optional[str]:
    if config.getoption(UPDATE_OPTION):
        return "hls: --hls-update-baselines: the baselines of hls_baseline are written again"
    return None


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    session = config.stash.get(_SESSION_KEY, None)
    if session is None or not session.rewritten:
        return
    terminalreporter.section("hls: baselines written (--hls-update-baselines)")
    for line in session.rewritten:
        terminalreporter.write_line(line)


@dataclass(frozen=True)
class HlsRun:
    """A run of ``hls_run``: its directory (``hls run --out``) and the runner's summary."""

    path: Path
    summary: Dict[str, Any]

    @property
    def bag(self) -> Path:
        return self.path / "bag"


def _resolve(path: PathLike, base: Path) -> Path:
    path = Path(path)
    return path if path.is_absolute() else base / path


def _digest(path: Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return "missing"


class RunFactory:
    """The ``hls_run`` fixture: ``hls_run(case, scenario, ...)`` -> :class:`HlsRun`."""

    def __init__(self, session: _Session, base: Path, tmp_path_factory) -> None:
        self._session, self._base, self._tmp = session, base, tmp_path_factory

    def __call__(
        self,
        case: str,
        scenario: str,
        params: Sequence[PathLike] = (),
        duration_s: Optional[float] = None,
        compose: bool = False,
        axes: Sequence[str] = (),
    ) -> HlsRun:
        """Run ``case``/``scenario`` through the graph (module docstring); a failed run fails
        the test with the runner's message."""
        files = [_resolve(p, self._base) for p in params]
        key = (
            case,
            scenario,
            tuple((str(f), _digest(f)) for f in files),
            duration_s,
            bool(compose),
            tuple(axes),
        )
        if key in self._session.runs:
            return self._session.runs[key]
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        from hls_common.errors import HlsError

        from .graph import GraphError
        from .runner import RunError, run_scenario

        # <tmp>/hls_runN/<case>_<scenario>: the run is named after its case and scenario.
        out = self._tmp.mktemp("hls_run", numbered=True) / f"{case}_{scenario}"
        try:
            if compose:
                from .composed import ComposedError, run_composed

                if axes:
                    raise RunError("compose=True runs one axis; drop axes or compose")
                try:
                    summary = run_composed(
                        case, scenario, out, files, show_progress=False, duration_s=duration_s
                    )
                except ComposedError as exc:
                    raise RunError(str(exc)) from exc
            else:
                summary = run_scenario(
                    case, scenario, out, files, show_progress=False, duration_s=duration_s, axes=axes
                )
        except (RunError, GraphError, HlsError) as exc:
            pytest.fail(f"hls_run({case!r}, {scenario!r}): {exc}", pytrace=False)
        run = HlsRun(out, dict(summary))
        self._session.runs[key] = run
        return run


class Baselines:
    """The ``hls_baseline`` fixture: :meth:`assert_matches`."""

    def __init__(self, session: _Session, base: Path, nodeid: str) -> None:
        self._session, self._base, self._nodeid = session, base, nodeid

    def assert_matches(
        self,
        run: Union[HlsRun, PathLike],
        baseline: PathLike,
        tolerances: Optional[PathLike] = None,
        signals: bool = False,
        options: Any = None,
    ) -> Any:
        """Compare ``run`` (an :class:`HlsRun`, a run directory or a bag) with ``baseline``,
        or write the baseline with ``--hls-update-baselines``.

        Parameters
        ----------
        run : HlsRun or path
        baseline : path
            The baseline directory (relative: to the test file's directory).
        tolerances : path, optional
            A tolerances file (relative: to the test file's directory); default: the shipped
            one (``hls regress --default-tolerances``).
        signals : bool
            Also compare the traces (``hls regress --signals``).
        options : hls_tools.report.ReportOptions, optional
            The metrics' options (default: ``hls report``'s).

        Returns
        -------
        hls_tools.regress.Regression or None
            The comparison (None when a baseline was written with nothing to compare).
        """
        from hls_common.errors import HlsError
        from hls_tools.regress import compare, write_baseline
        from hls_tools.report import ReportOptions

        options = options if options is not None else ReportOptions()
        source = run.path if isinstance(run, HlsRun) else _resolve(run, self._base)
        target = _resolve(baseline, self._base)
        tol = None if tolerances is None else _resolve(tolerances, self._base)
        regression = None
        try:
            if target.exists():
                regression = compare(target, source, tol, signals=signals, options=options)
            if self._session.update:
                write_baseline(source, target, options)
                if regression is None:
                    change = "new"
                elif regression.passed:
                    change = "matched the one it replaced"
                else:
                    change = "replaced one it did not match: " + "; ".join(regression.failures)
                self._session.rewritten.append(f"{target} ({self._nodeid}): {change}")
                return regression
        except HlsError as exc:
            pytest.fail(f"hls_baseline: {exc}", pytrace=False)
        if regression is None:
            pytest.fail(
                f"hls_baseline: the baseline {target} does not exist; run pytest with "
                f"{UPDATE_OPTION} to write it from this run",
                pytrace=False,
            )
        if not regression.passed:
            pytest.fail(
                f"hls_baseline: {source} regressed against {target}:\n" + regression.table(verbose=False),
                pytrace=False,
            )
        return regression


@pytest.fixture
def hls_run(request, tmp_path_factory) -> RunFactory:
    """Run a case and scenario through the ROS graph: ``hls_run(case, scenario, params=[...],
    duration_s=None, compose=False, axes=())`` -> :class:`HlsRun` (module docstring)."""
    return RunFactory(request.config.stash[_SESSION_KEY], Path(request.path).parent, tmp_path_factory)


@pytest.fixture
def hls_baseline(request) -> Baselines:
    """Compare runs with baselines: ``hls_baseline.assert_matches(run, "baselines/x",
    tolerances="tol.yaml")``; ``--hls-update-baselines`` writes them (module docstring)."""
    return Baselines(request.config.stash[_SESSION_KEY], Path(request.path).parent, request.node.nodeid)
