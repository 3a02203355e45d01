"""The tuner's search: optuna's TPE sampler asks for designs, Dask evaluates them.

Each trial is one Dask task (:func:`hls_tools.tune.evaluate.evaluate_design`: a synthesis,
then some tens of cases of a few milliseconds each). The sampler proposes a batch of
``budget.batch`` designs (``constant_liar`` keeps the designs of a batch apart), the workers
evaluate them, and the sampler is told the batch's results in trial order once all are in:
the designs proposed next depend on the seed and on nothing else, so the same spec gives the
same trials and the same winner on any number of workers. Constraints follow optuna's
convention (a value <= 0 is satisfied) and steer the sampler towards feasible designs.

The study lives in ``DIR/study.journal`` (optuna's append-only journal file): a tune that
was stopped continues where it was when started again. A trial that was running when the
tune stopped is marked failed ("interrupted") and its design asked again.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, Optional, TextIO

from ..report import ReportOptions
from ..sweep.engine import SweepProgress
from ..sweep.errors import SweepError
from .evaluate import CaseFactory, evaluate_design, worst_case
from .space import design_overrides
from .spec import TuneSpec, constraint_values, objective_value

__all__ = [
    "STUDY_NAME",
    "TuneProgress",
    "TrialRecord",
    "record_outcome",
    "run_study",
    "evaluate_baselines",
    "open_study",
    "feasible",
]

STUDY_NAME = "hls_tune"
INTERRUPTED = "interrupted: the tune stopped while this trial ran (its design is asked again)"


class TuneProgress(SweepProgress):
    """One line of progress: trials done, the best feasible objective so far, ETA."""

    def __init__(
        self, total: int, already_done: int = 0, stream: Optional[TextIO] = None, enabled: bool = True
    ) -> None:
        super().__init__(total, already_done, stream, enabled)
        self.best: Optional[float] = None
        self.best_trial: Optional[int] = None

    def line(self) -> str:
        fraction = self.done / self.total if self.total else 1.0
        rate = self.rate
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        kept = f" (+{self.already_done} from before)" if self.already_done else ""
        best = (
            "no feasible design yet"
            if self.best is None
            else f"best {self.best:.4g} (trial {self.best_trial})"
        )
        return (
            f"tune: {self.done}/{self.total} trials{kept} ({100 * fraction:.0f} %), {best}, "
            f"{rate:.2f} trials/s, ETA {'--' if not math.isfinite(eta) else f'{eta:.0f} s'}"
        )


@dataclass(frozen=True)
class TrialRecord:
    """What a trial's evaluation gave, in the form the journal keeps (JSON).

    Attributes
    ----------
    objective : float or None
        None when the design failed or a case could not run.
    constraints : dict of {str: float}
        Violations (<= 0: satisfied).
    attrs : dict
        ``values``, ``overrides``, ``worst``, ``analysis``, ``label``, ``error``,
        ``wall_time_s``: the trial's user attributes.
    """

    objective: Optional[float]
    constraints: Dict[str, float]
    attrs: Dict[str, Any]

    @property
    def feasible(self) -> bool:
        return self.objective is not None and all(v <= 0.0 for v in self.constraints.values())


def record_outcome(
    spec: TuneSpec,
    values: Dict[str, float],
    overrides: Dict[str, Any],
    outcome: Dict[str, Any],
    sample_time_s: float,
    wall_time_s: float,
) -> TrialRecord:
    """Turn :func:`~hls_tools.tune.evaluate.evaluate_design`'s result into a record."""
    attrs: Dict[str, Any] = {
        "values": values,
        "overrides": overrides,
        "wall_time_s": wall_time_s,
        "error": outcome.get("error"),
    }
    if attrs["error"] is not None:
        return TrialRecord(None, {c.name: 1.0 for c in spec.constraints}, attrs)
    worst = worst_case(outcome["rows"])
    analysis = outcome["analysis"]
    attrs.update({"label": outcome["label"], "analysis": analysis, "gamma": outcome["gamma"], "worst": worst})
    constraints = constraint_values(spec.constraints, analysis, worst, sample_time_s)
    if worst["errors"]:
        attrs["error"] = f"{worst['errors']} cases could not run; first: {worst['first_error']}"
        return TrialRecord(None, constraints, attrs)
    missing = [t.key for t in spec.objective if t.key not in worst]
    if missing:
        attrs["error"] = f"objective metric {missing[0]} does not apply to its scenario"
        return TrialRecord(None, constraints, attrs)
    value = objective_value(spec.objective, worst)
    if not math.isfinite(value):
        attrs["error"] = (
            "an objective metric was never reached on some plant (e.g. a step that never came within ±1 µm)"
        )
        return TrialRecord(None, constraints, attrs)
    return TrialRecord(value, constraints, attrs)


def feasible(trial) -> bool:
    """Whether a finished optuna trial is a feasible design."""
    import optuna

    return trial.state == optuna.trial.TrialState.COMPLETE and all(
        v <= 0.0 for v in trial.constraints.values()
    )


def open_study(directory: Path, spec: TuneSpec):
    """The study of ``directory`` (created, or loaded to resume).

    The sampler's seed is ``budget.seed`` plus the trials the study already has: a resumed
    tune seeded as at its start would propose the same first designs again.
    """
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = JournalStorage(JournalFileBackend(str(Path(directory) / "study.journal")))
    study = optuna.create_study(
        study_name=STUDY_NAME, storage=storage, direction="minimize", load_if_exists=True
    )
    study.sampler = optuna.samplers.TPESampler(
        seed=spec.seed + len(study.get_trials(deepcopy=False)),
        n_startup_trials=spec.startup_trials,
        multivariate=True,
        constant_liar=True,
    )
    return study


def _distributions(spec: TuneSpec) -> Dict[str, Any]:
    from optuna.distributions import FloatDistribution, IntDistribution

    out: Dict[str, Any] = {}
    for t in spec.tunables:
        if t.kind == "int":
            out[t.name] = IntDistribution(int(t.low), int(t.high))
        else:
            out[t.name] = FloatDistribution(t.low, t.high, log=t.kind == "loguniform")
    return out


def _counted(trial) -> bool:
    import optuna

    return (
        trial.state in (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL)
        and trial.user_attrs.get("error") != INTERRUPTED
    )


def run_study(
    spec: TuneSpec,
    factory: CaseFactory,
    directory: Path,
    client: Any,
    *,
    progress_enabled: bool = True,
    options: ReportOptions = ReportOptions(),
    on_trial: Optional[Callable[[Any], None]] = None,
) -> Dict[str, Any]:
    """Run trials on ``client``'s cluster until ``spec.trials`` are finished (counting a
    resumed study's).

    Returns
    -------
    dict
        ``{"ran": n, "kept_from_before": n, "workers": n, "wall_time_s": s}``.
    """
    import optuna
    from distributed import as_completed

    start = time.perf_counter()
    study = open_study(directory, spec)
    before = [t for t in study.get_trials(deepcopy=False) if _counted(t)]
    names = {t.name for t in spec.tunables}
    for stale in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        # A tune killed between a trial's creation and its sampled values leaves a trial
        # with no design (or part of one) in the journal: nothing to ask again.
        if names <= set(stale.params):
            study.enqueue_trial(stale.params, skip_if_exists=False)
        study._storage.set_trial_user_attr(stale._trial_id, "error", INTERRUPTED)
        study.tell(stale.number, state=optuna.trial.TrialState.FAIL)
    todo = max(spec.trials - len(before), 0)
    progress = TuneProgress(todo, len(before), enabled=progress_enabled)
    best = [(t.value, t.number) for t in before if feasible(t)]
    if best:
        progress.best, progress.best_trial = min(best)
    distributions = _distributions(spec)
    sample_time_s = float(factory.design_params()["sample_time"])
    base_design = factory.design_params()
    if todo == 0:
        return {
            "ran": 0,
            "kept_from_before": len(before),
            "workers": 0,
            "wall_time_s": time.perf_counter() - start,
        }
    ran = 0
    n_workers = max(len(client.scheduler_info().get("workers", {})), 1)
    try:
        pending: Dict[Any, Any] = {}

        def submit() -> Optional[Any]:
            trial = study.ask(distributions)
            values = {name: trial.params[name] for name in distributions}
            overrides = design_overrides(values, base_design)
            try:
                cases = factory.cases(overrides)
            except SweepError as exc:  # refused before it runs: a failed trial, not a crash
                trial.set_user_attr("values", values)
                trial.set_user_attr("overrides", overrides)
                trial.set_user_attr("error", str(exc))
                study.tell(trial, state=optuna.trial.TrialState.FAIL)
                return None
            future = client.submit(evaluate_design, cases, options, pure=False)
            pending[future] = (trial, values, overrides, time.perf_counter())
            return future

        def finish(trial, record) -> None:
            nonlocal ran
            for key, value in record.attrs.items():
                trial.set_user_attr(key, value)
            for name, violation in record.constraints.items():
                trial.set_constraint(name, violation)
            if record.objective is None:
                study.tell(trial, state=optuna.trial.TrialState.FAIL)
            else:
                study.tell(trial, record.objective)
            ran += 1
            if record.feasible and (progress.best is None or record.objective < progress.best):
                progress.best, progress.best_trial = record.objective, trial.number
            progress.update(1)
            if on_trial is not None:
                on_trial(study)

        while ran < todo:
            # A batch: proposed from the trials told so far, told in trial order once all are
            # in, so that what the sampler proposes next depends on the seed alone, not on
            # the workers or the order in which they finish.
            batch = []
            for _ in range(min(spec.batch, todo - ran)):
                future = submit()
                if future is None:
                    ran += 1
                    progress.update(1)
                else:
                    batch.append(future)
            outcomes = {}
            for future in as_completed(batch):
                outcomes[future] = future.result()
                future.release()
            for future in batch:
                trial, values, overrides, sent = pending.pop(future)
                finish(
                    trial,
                    record_outcome(
                        spec, values, overrides, outcomes[future], sample_time_s, time.perf_counter() - sent
                    ),
                )
    finally:
        progress.close()
    return {
        "ran": ran,
        "kept_from_before": len(before),
        "workers": n_workers,
        "wall_time_s": time.perf_counter() - start,
    }


def evaluate_baselines(
    spec: TuneSpec, factory: CaseFactory, client: Any, options: ReportOptions = ReportOptions()
) -> Dict[str, Dict[str, Any]]:
    """The baseline cases on the same plants, as trials are recorded:
    ``{case: {objective, constraints, feasible, worst, analysis, label, ...}}``."""
    sample_time_s = float(factory.design_params()["sample_time"])
    futures = {
        name: client.submit(evaluate_design, factory.cases({}, case=name), options, pure=False)
        for name in spec.baselines
    }
    out = {}
    for name, future in futures.items():
        record = record_outcome(spec, {}, {}, future.result(), sample_time_s, 0.0)
        out[name] = {
            **record.attrs,
            "objective": record.objective,
            "constraints": record.constraints,
            "feasible": record.feasible,
        }
    return out
