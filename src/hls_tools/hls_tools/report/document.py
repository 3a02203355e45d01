"""``report.md``: the bags analysed, grouped by kind of reference, with their tables,
figures, design revisions and design figures (:func:`write_report`)."""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from hls_common import topics

from ..bag import BagData, BagMetadata, bag_namespaces, read_bag, read_bag_metadata, read_loop_samples
from .evaluation import bag_integrity, run_metrics
from .figures import (
    VELOCITY_WINDOW_S,
    plot_current,
    plot_position,
    plot_velocity,
    revision_changes,
    time_origin,
)
from .pool import map_jobs
from .signals import (
    ERROR_ZOOM_UM,
    KIND_TITLES,
    PAPER_FIGURES,
    DesignRevision,
    ReportOptions,
    RunSignals,
    drive_run_signals,
    relabel,
    run_signals,
)


def _slug(text: str) -> str:
    slug = re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_").lower()
    return slug or "run"


def _fmt(value: Any, scale: float = 1.0, digits: int = 4) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value * scale:.{digits}g}"
    return str(value)


#: (metrics key, table heading, scale, kinds it applies to)
TABLE_ROWS: Tuple[Tuple[str, str, float, Tuple[str, ...]], ...] = (
    ("step_size_m", "step size [mm]", 1e3, ("step",)),
    ("overshoot_pct", "overshoot [%]", 1.0, ("step",)),
    ("rise_time_s", "rise time 10–90 % [ms]", 1e3, ("step",)),
    ("settling_time_s", "settling time (±2 %) [ms]", 1e3, ("step",)),
    ("time_within_tolerance_s", "time to ±1 µm [ms]", 1e3, ("step",)),
    ("steady_state_error_m", "steady-state error [µm]", 1e6, ("step",)),
    ("reference_speed_m_s", "reference speed [mm/s]", 1e3, ("ramp", "other")),
    ("tracking_error_p2p_m", "tracking error p-p [µm]", 1e6, ("ramp", "other")),
    ("tracking_error_rms_m", "tracking error rms [µm]", 1e6, ("ramp", "other")),
    ("tracking_error_mean_m", "tracking error mean [µm]", 1e6, ("ramp", "other")),
    ("stick_slip_events", "stick-slip events", 1.0, ("ramp", "other")),
    ("dominant_frequency_rad_s", "dominant error frequency [rad/s]", 1.0, ("ramp", "other")),
    ("residual_error_counts", "final error [encoder counts]", 1.0, ("step", "ramp", "other")),
    ("iae", "IAE [µm·s]", 1e6, ("step", "ramp", "other")),
    ("peak_current_a", "peak current [A]", 1.0, ("step", "ramp", "other")),
    ("breakaway_peak_current_a", "breakaway pulse peak [A]", 1.0, ("step", "ramp", "other")),
    ("hold_current_p2p_a", "hold current p-p [A]", 1.0, ("step", "ramp", "other")),
    ("n_sim_steps", "simulation steps", 1.0, ("step", "ramp", "other")),
    ("loop_periods_due", "loop periods due", 1.0, ("step", "ramp", "other")),
    ("loop_missed_periods", "loop periods missed", 1.0, ("step", "ramp", "other")),
)

#: Rows of runs read from ``loop_samples`` only: left out of a table none of whose runs has them.
_LOOP_ROWS = frozenset({"loop_periods_due", "loop_missed_periods"})


def _metrics_table(entries: Sequence[Tuple[RunSignals, Dict[str, Any]]], kind: str) -> List[str]:
    heads = [run.label for run, _ in entries]
    lines = ["| metric | " + " | ".join(heads) + " |", "|---|" + "---|" * len(heads)]
    for key, heading, scale, kinds in TABLE_ROWS:
        if kind not in kinds or (key in _LOOP_ROWS and not any(key in values for _run, values in entries)):
            continue
        cells = []
        for _run, values in entries:
            value = values.get(key)
            cells.append(
                _fmt(value, scale)
                if not isinstance(value, int) or scale == 1.0
                else _fmt(float(value), scale)
            )
        lines.append(f"| {heading} | " + " | ".join(cells) + " |")
    return lines


@dataclass(frozen=True)
class BagAnalysis:
    """One axis of one bag, analysed (:func:`analyse_bag`): its signals, its
    ``metrics.json`` content and the bag's metadata. Picklable, so that bags can be
    analysed in other processes."""

    run: RunSignals
    values: Dict[str, Any]
    metadata: BagMetadata


#: The series of a bag the report reads (:func:`hls_tools.bag.reader.read_bag`): ``/clock``
#: is never used; the current and reference topics only stand in for a controller state that
#: lacks them (:func:`_report_series`).
_REPORT_SERIES = ("joint_states", "true_state", "controller_state")
_TYPED_CONTROLLER_STATE = "hls_interfaces/msg/ControllerState"


def _report_series(metadata: BagMetadata) -> Tuple[str, ...]:
    """The series :func:`run_signals` can use: a typed controller state holds the
    reference and the current, so their own topics are read only when some axis has
    no typed controller state, or an empty one."""
    states = [t for t in metadata.message_types if t.rpartition("/")[2] == topics.CONTROLLER_STATE]
    if states and all(
        metadata.message_types[t] == _TYPED_CONTROLLER_STATE and metadata.message_counts.get(t)
        for t in states
    ):
        return _REPORT_SERIES
    return (*_REPORT_SERIES, "current_command", "reference")


def analyse_bag(
    bag: Path,
    namespace: Optional[str] = None,
    label: Optional[str] = None,
    options: ReportOptions = ReportOptions(),
) -> BagAnalysis:
    """Read one axis of a bag and compute its signals and metrics.

    Raises
    ------
    BagError
        The bag cannot be read or has nothing to analyse.
    """
    metadata = read_bag_metadata(bag)
    data = read_bag(bag, namespace=namespace, series=_report_series(metadata))
    if _is_drive_axis(data):
        loop = read_loop_samples(bag, data.namespace)
        run = drive_run_signals(data, loop, label)
        return BagAnalysis(run=run, values=run_metrics(run, data, options, loop), metadata=data.metadata)
    run = run_signals(data, label)
    return BagAnalysis(run=run, values=run_metrics(run, data, options), metadata=data.metadata)


def _is_drive_axis(data: BagData) -> bool:
    """The axis has ``loop_samples`` messages and no plant state or encoder topic to read."""
    counts = data.message_counts
    return counts.get(topics.qualify(topics.LOOP_SAMPLES, data.namespace), 0) > 0 and not any(
        counts.get(topics.qualify(name, data.namespace), 0)
        for name in (topics.PLANT_STATE, topics.JOINT_STATES)
    )


def analysis_key(bag: Path, namespace: Optional[str]) -> Tuple[str, Optional[str]]:
    """The key of a bag's axis in :func:`write_report`'s ``analyses``."""
    return str(Path(bag)), namespace


def write_report(
    bags: Sequence[Path],
    out_dir: Path,
    options: ReportOptions = ReportOptions(),
    labels: Optional[Sequence[str]] = None,
    jobs: int = 1,
    analyses: Optional[Dict[Tuple[str, Optional[str]], BagAnalysis]] = None,
    design_plots: Optional[Path] = None,
) -> Dict[str, Any]:
    """Read ``bags``, write per-run ``metrics.json``, figures and ``report.md`` into ``out_dir``.

    Parameters
    ----------
    jobs : int
        Processes for reading bags and drawing figures (1: all in this one).
    analyses : dict, optional
        Bags already analysed (:func:`analyse_bag` with the same ``options`` and labels),
        by ``(str(bag), namespace)``; the others are read here.
    design_plots : Path, optional
        A directory of ``hls design --json`` documents ``<name>.json`` with their
        ``--plots`` directories ``<name>/`` (``hls demo``'s ``design/``): a design figure
        of a design whose ``inputs`` equal one of theirs is copied from there instead of
        drawn again (the same design and the same code draw the same figure).

    Returns
    -------
    dict
        ``{"runs": {run_dir: metrics}, "figures": [paths], "report": path}``.

    Raises
    ------
    BagError
        A bag cannot be read or has nothing to analyse.
    ValueError
        ``labels`` does not have one entry per bag.
    """
    if labels is not None and len(labels) != len(bags):
        raise ValueError(f"--labels: {len(labels)} labels for {len(bags)} bags")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    axis_runs, done = _analyse_axes(bags, options, labels, jobs, analyses)
    entries, analysed = _write_run_metrics(out_dir, axis_runs, done)
    figures: List[Path] = []
    # (function, *args) of every figure, drawn at the end (in parallel with jobs > 1).
    drawings: List[Tuple[Any, ...]] = []
    lines = [
        "# Positioning report",
        "",
        f"{len(entries)} run(s): " + ", ".join(f"`{r.bag}`" for r, _, _ in entries),
        "",
    ]
    for kind in ("step", "ramp", "other", "constant"):
        group = [(run, values, run_dir) for run, values, run_dir in entries if run.kind == kind]
        if group:
            kind_lines, kind_figures, kind_drawings = _kind_section(kind, group, out_dir, options)
            lines += kind_lines
            figures += kind_figures
            drawings += kind_drawings
    lines += _runs_section(entries, analysed)
    lines += _revisions_section(entries)
    design_lines, design_figures, design_drawings = _design_figures_section(entries, out_dir, design_plots)
    lines += design_lines
    figures += design_figures
    # The longest first: the design figures take about twice a run figure's time.
    map_jobs(design_drawings + drawings, jobs)
    lines += [
        "",
        'Metric definitions: src/hls_tools/README.md, "Reports", and '
        "`hls_tools.metrics`; "
        f"options: `{json.dumps(asdict(options))}`.",
        "",
    ]
    report = out_dir / "report.md"
    report.write_text("\n".join(lines))
    return {
        "runs": {run_dir: values for _, values, run_dir in entries},
        "figures": [str(p) for p in figures],
        "report": str(report),
    }


#: One axis of one bag: ``(index of the bag, bag, namespace)``.
AxisRun = Tuple[int, Path, Optional[str]]
#: A run of the report: its signals, its metrics and its directory under the report's.
ReportEntry = Tuple[RunSignals, Dict[str, Any], str]


def _analyse_axes(
    bags: Sequence[Path],
    options: ReportOptions,
    labels: Optional[Sequence[str]],
    jobs: int,
    analyses: Optional[Dict[Tuple[str, Optional[str]], BagAnalysis]],
) -> Tuple[List[AxisRun], Dict[Tuple[str, Optional[str]], BagAnalysis]]:
    """Every axis of every bag, and its analysis: given in ``analyses`` or made here (in
    ``jobs`` processes)."""
    # One run per axis: a bag of several axes (hls run --axes) gives one entry per namespace.
    axis_runs = [
        (index, bag, namespace)
        for index, bag in enumerate(bags)
        for namespace in (bag_namespaces(read_bag_metadata(bag)) or [None])
    ]
    done = dict(analyses or {})
    todo = [
        (index, bag, namespace)
        for index, bag, namespace in axis_runs
        if analysis_key(bag, namespace) not in done
    ]
    for (_index, bag, namespace), analysis in zip(
        todo,
        map_jobs(
            [
                (analyse_bag, bag, namespace, labels[index] if labels else None, options)
                for index, bag, namespace in todo
            ],
            jobs,
        ),
    ):
        done[analysis_key(bag, namespace)] = analysis
    return axis_runs, done


def _write_run_metrics(
    out_dir: Path, axis_runs: List[AxisRun], done: Dict[Tuple[str, Optional[str]], BagAnalysis]
) -> Tuple[List[ReportEntry], List[BagAnalysis]]:
    """Each run's ``metrics.json`` in a directory of its own (named after the run, made
    unique); the runs' entries and analyses, in order."""
    entries: List[ReportEntry] = []
    used_dirs: set = set()
    analysed: List[BagAnalysis] = []
    for index, bag, namespace in axis_runs:
        analysis = done[analysis_key(bag, namespace)]
        run, values = analysis.run, analysis.values
        analysed.append(analysis)
        run_dir = _slug(run.name)
        while run_dir in used_dirs:
            run_dir = f"{run_dir}_{index}"
        used_dirs.add(run_dir)
        (out_dir / run_dir).mkdir(parents=True, exist_ok=True)
        (out_dir / run_dir / "metrics.json").write_text(json.dumps(values, indent=2, allow_nan=False))
        entries.append((run, values, run_dir))

    return entries, analysed


def _kind_section(
    kind: str, group: List[ReportEntry], out_dir: Path, options: ReportOptions
) -> Tuple[List[str], List[Path], List[Tuple[Any, ...]]]:
    """The section of one kind of run (step, ramp, ...): its lines, its figures' paths and
    the drawings that make them."""
    figures: List[Path] = []
    drawings: List[Tuple[Any, ...]] = []
    # Two runs of one group with the same label (e.g. two Case 2 bags): add run names.
    seen: Dict[str, int] = {}
    for run, _, _ in group:
        seen[run.label] = seen.get(run.label, 0) + 1
    group = [
        (run if seen[run.label] == 1 else relabel(run, f"{run.label} ({run.name})"), values, run_dir)
        for run, values, run_dir in group
    ]
    runs = [run for run, _, _ in group]
    title = KIND_TITLES[kind]
    paper = PAPER_FIGURES.get(kind)
    cases = ", ".join(run.label for run in runs)
    holds = [
        (values["hold"]["start_s"], values["hold"]["end_s"]) if values.get("hold") else None
        for _, values, _ in group
    ]
    pos, cur = out_dir / f"{kind}_position.png", out_dir / f"{kind}_current.png"
    drawings += [
        (plot_position, runs, pos, f"{title}: table position ({cases})", options.tolerance_m),
        (plot_current, runs, cur, f"{title}: current input ({cases})", holds),
    ]
    figures += [pos, cur]
    lines = [f"## {title}", ""]
    lines += _metrics_table([(run, values) for run, values, _ in group], kind)
    lines += ["", f"![{title}: position]({pos.name})", ""]
    marks = (
        " Dotted verticals: a design revision taking effect (see Design revisions)."
        if any(revision_changes(run) for run in runs)
        else ""
    )
    zoom = (
        f" The error is drawn linear within ±{ERROR_ZOOM_UM:g} µm and logarithmic "
        f"beyond; shaded: ±{1e6 * options.tolerance_m:g} µm."
        + (" The panels share one scale." if kind != "step" else "")
    )
    lines += [
        "Table position and reference (top); the error r − y of each run below, one "
        "panel per run" + (f", like the paper's {paper[0]}." if paper else ".") + zoom + marks,
        "",
    ]
    lines += [f"![{title}: current]({cur.name})", ""]
    lines += [
        "Current input, one panel per run"
        + (f", like the paper's {paper[1]}" if paper else "")
        + "; shaded: the hold window of `hold_current_p2p_a` (a loop that hunts "
        "against static friction shows a sawtooth there)." + marks,
        "",
    ]
    held = [
        (run.label, values["hold_current_p2p_a"])
        for run, values, _ in group
        if values.get("hold_current_p2p_a") is not None
    ]
    if held:
        lines += [
            "Current while holding (peak to peak over the hold window): "
            + ", ".join(f"{label} {value:.3g} A" for label, value in held)
            + ". A settled loop holds a constant current; a sawtooth of this size "
            "is the loop hunting around the target against static friction.",
            "",
        ]
    if kind in ("ramp", "other"):
        vel = out_dir / f"{kind}_velocity.png"
        drawings.append((plot_velocity, runs, vel, f"{title}: table velocity ({cases})"))
        figures.append(vel)
        lines += [
            f"![{title}: velocity]({vel.name})",
            "",
            f"Table velocity, the true position differenced over "
            f"{1e3 * VELOCITY_WINDOW_S:g} ms (the true velocity's ms-long slips of "
            "up to mm/s average out): a stick-slip stop is a dip towards zero, the "
            "slip after it a bump above the reference velocity.",
            "",
        ]
    lines += [
        "Per-run metrics: "
        + ", ".join(f"[{run.label}]({run_dir}/metrics.json)" for run, _, run_dir in group),
        "",
    ]
    for run, values, _ in group:
        if values.get("notes"):
            lines += [f"- {run.label}: " + "; ".join(values["notes"])]
    lines += [""]
    return lines, figures, drawings


def _runs_section(entries: List[ReportEntry], analysed: List[BagAnalysis]) -> List[str]:
    """``## Runs``: each run's bag (storage, version, messages, integrity) and sources, and
    what is wrong with a bag that is not complete."""
    lines = [
        "## Runs",
        "",
        "| run | label | reference | storage | version | messages | bag | sources |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (run, values, run_dir), analysis in zip(entries, analysed):
        meta = analysis.metadata
        integrity = bag_integrity(meta.custom_data)
        lines.append(
            f"| [{run.name}]({run_dir}/metrics.json) | {run.label} | {run.kind} | "
            f"{meta.storage_id} | {meta.version} | {sum(meta.message_counts.values())} | "
            f"{integrity['state']} | " + "; ".join(f"{k}: {v}" for k, v in run.sources.items()) + " |"
        )
    damaged = [(run, bag_integrity(a.metadata.custom_data)) for (run, _, _), a in zip(entries, analysed)]
    damaged = [(run, i) for run, i in damaged if i["state"] != "complete"]
    if damaged:
        lines += [""] + [f"- **{run.name}: the bag is {i['state']}**: {i['detail']}." for run, i in damaged]
    return lines


def _revisions_section(entries: Sequence[Tuple[RunSignals, Dict[str, Any], str]]) -> List[str]:
    """``## Design revisions``: every design each bag's ``design_record`` carried, with the
    time it was published and the time it took effect, on the figures' time axis."""
    lines = [
        "",
        "## Design revisions",
        "",
        "Every design on the axis's `design_record` (hls_interfaces/DesignRecord) in each "
        "bag. Times are on the figures' axis (0 = "
        "the run's first position sample); *in force from* is the stamp of the first "
        "controller update computed with the revision. A design the controller never "
        "used says so (a PID run: the design node served it, the controller ran on its "
        "own gains).",
        "",
        "| run | revision | design | γ | ncf margin b | ωc [rad/s] | published [s] | in force from [s] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for run, _values, run_dir in entries:
        t0 = time_origin(run)
        if not run.revisions:
            lines.append(
                f"| [{run.name}]({run_dir}/metrics.json) | – | no design_record in the bag | | | | | |"
            )
        own_gains = all(revision.effective_s is None for revision in run.revisions)
        for revision in run.revisions:
            if revision.effective_s is not None:
                effective, design = f"{revision.effective_s - t0:.4f}", revision.label
            else:
                effective = "–"
                design = (
                    f"{revision.label}, served but not used: the controller ran on its own gains"
                    if own_gains
                    else f"{revision.label}, never in force"
                )
            lines.append(
                f"| [{run.name}]({run_dir}/metrics.json) | {revision.revision} | "
                f"{design} | {_fmt(revision.gamma)} | "
                f"{_fmt(revision.ncf_margin)} | {_fmt(revision.crossover_rad_s)} | "
                f"{revision.published_s - t0:.4f} | {effective} |"
            )
    return lines


#: The design figures of the report (``hls_design.plots``), with their captions.
DESIGN_FIGURES = (
    (
        "sensitivity.png",
        "Sensitivity S = 1/(1 + L) and complementary sensitivity T = L/(1 + L), "
        "loop broken at the plant input, continuous and sampled; the peaks "
        "marked.",
    ),
    (
        "ncf_margin.png",
        "ncf stability margin b(ω) = 1/σ̄ of the four-block [I; K](I − Ps K)⁻¹ "
        "[I Ps] (Eq. 7) of the full-order and reduced C∞; its minimum is the "
        "design's ncf margin, 1/γ the guaranteed one.",
    ),
    (
        "nyquist.png",
        "Nyquist plot of the sampled loop Ld = Cd Pd near −1, with the unit circle "
        "and the gain- and phase-crossover points of its phase and gain margins.",
    ),
)


def _design_figures_section(
    entries: Sequence[Tuple[RunSignals, Dict[str, Any], str]],
    out_dir: Path,
    design_plots: Optional[Path] = None,
) -> Tuple[List[str], List[Path], List[Tuple[Any, ...]]]:
    """``## Designs``: the design figures of every distinct design the controllers used
    (rebuilt from the revision's ``inputs``), in ``out_dir/design/<label>/``.

    Returns the lines, the figure paths and the drawings that write them
    (``(_draw_design_figures, ...)``, for :func:`map_jobs`)."""
    from hls_common.errors import ParameterError

    from hls_design import design_from_params

    designs: Dict[str, Tuple[DesignRevision, List[str]]] = {}
    for run, _values, _run_dir in entries:
        for revision in run.revisions:
            if revision.inputs is None or revision.effective_s is None:
                continue
            key = json.dumps(revision.inputs, sort_keys=True)
            designs.setdefault(key, (revision, []))[1].append(f"{run.name} r{revision.revision}")
    if not designs:
        return [], [], []
    lines = [
        "",
        "## Designs",
        "",
        "The designs the controllers ran on, rebuilt from the `inputs` of their "
        "design record (`design_record`).",
        "",
    ]
    figures: List[Path] = []
    drawings: List[Tuple[Any, ...]] = []
    names = [name for name, _ in DESIGN_FIGURES]
    used: set = set()
    for revision, where in designs.values():
        slug = _slug(revision.label)
        while slug in used:
            slug += "_"
        used.add(slug)
        lines += [f"### {revision.label} ({', '.join(where)})", ""]
        try:
            # Here, not only where it is drawn: a design refused is a line of the report.
            design_from_params(revision.inputs)
        except (ParameterError, ValueError) as err:
            lines += [f"The design cannot be rebuilt from its inputs: {err}", ""]
            continue
        paths = [out_dir / "design" / slug / name for name in names]
        drawings.append(
            (_draw_design_figures, revision.inputs, out_dir / "design" / slug, names, design_plots)
        )
        figures += paths
        for path, (_name, caption) in zip(paths, DESIGN_FIGURES):
            lines += [f"![{revision.label}: {path.stem}]({path.relative_to(out_dir)})", "", caption, ""]
    return lines, figures, drawings


def _drawn_design_figures(
    inputs: Dict[str, Any], names: Sequence[str], design_plots: Optional[Path]
) -> Optional[Path]:
    """The directory under ``design_plots`` holding ``names`` of the design with exactly
    these ``inputs`` (``<name>.json``'s ``inputs``, compared as sorted JSON), or None."""
    if design_plots is None:
        return None
    key = json.dumps(inputs, sort_keys=True)
    for document in sorted(Path(design_plots).glob("*.json")):
        try:
            other = json.loads(document.read_text()).get("inputs")
        except (OSError, ValueError, AttributeError):
            continue
        folder = document.with_suffix("")
        if (
            isinstance(other, dict)
            and json.dumps(other, sort_keys=True) == key
            and all((folder / name).is_file() for name in names)
        ):
            return folder
    return None


def _draw_design_figures(
    inputs: Dict[str, Any], out: Path, names: Sequence[str], design_plots: Optional[Path] = None
) -> List[Path]:
    """Write the design figures ``names`` of the design of ``inputs`` into ``out``: copied
    from ``design_plots`` when it has them (:func:`_drawn_design_figures`), else drawn."""
    import shutil

    from hls_design.plots import write_design_plots

    from hls_design import design_from_params

    source = _drawn_design_figures(inputs, names, design_plots)
    if source is None:
        return write_design_plots(design_from_params(inputs), out, names)
    out.mkdir(parents=True, exist_ok=True)
    return [Path(shutil.copyfile(source / name, out / name)) for name in names]
