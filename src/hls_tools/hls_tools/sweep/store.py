"""The results of a sweep: ``DIR/results.parquet``, written as cases finish.

``results.parquet`` is a Parquet dataset, a directory of part files as Spark and Dask
write it, one part per finished chunk of cases. Each part is written to a temporary name
and renamed into place, so a part is either complete or absent: a killed sweep keeps every
chunk that finished, and a resumed one skips their cases. Read it whole with
``pyarrow.parquet.read_table('DIR/results.parquet')`` or
``pandas.read_parquet('DIR/results.parquet')``; DuckDB reads ``'DIR/results.parquet/*.parquet'``.

Every part has the same schema (:func:`row_schema`): a column missing in a chunk (a step
metric in a ramp sweep) is a typed null, not a column of another type.
"""

from __future__ import annotations

import json
import os
import uuid
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Sequence, Set

from ..report import COUNT_METRICS, FLAG_METRICS, SIGNAL_METRICS, STATE_METRICS
from .errors import SweepError

__all__ = ["RESULTS_NAME", "row_schema", "ResultsStore", "read_row"]

RESULTS_NAME = "results.parquet"
CERTIFICATE_COLUMNS = ("gamma", "ncf_margin", "nu_gap")
FLAG_COLUMNS = ("certified_stable", "diverged")


def _metric_type(name: str):
    """The column type of one of the report's metrics (float64 unless it counts, says yes or
    no, or names a state)."""
    import pyarrow as pa

    if name in COUNT_METRICS:
        return pa.int64()
    if name in STATE_METRICS:
        return pa.string()
    if name in FLAG_METRICS:
        return pa.bool_()
    return pa.float64()


def _value_type(values: Sequence[Any]):
    import pyarrow as pa

    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.bool_()
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.int64()
    if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return pa.float64()
    return pa.string()


def row_schema(swept: Mapping[str, Sequence[Any]]):
    """The ``pyarrow.Schema`` of a row: ``case_id``, ``design``, the swept values (typed from
    the values they take; lists as JSON text), ``reference_kind``, the report's metrics, the
    certificate, ``diverged``, ``verdict``, ``error`` and ``wall_time_s``."""
    import pyarrow as pa

    fields = [pa.field("case_id", pa.string()), pa.field("design", pa.string())]
    fields += [pa.field(key, _value_type(values)) for key, values in swept.items()]
    fields.append(pa.field("reference_kind", pa.string()))
    fields += [pa.field(k, _metric_type(k)) for k in SIGNAL_METRICS]
    fields += [pa.field(k, pa.float64()) for k in CERTIFICATE_COLUMNS]
    fields += [pa.field(k, pa.bool_()) for k in FLAG_COLUMNS]
    fields += [
        pa.field("verdict", pa.string()),
        pa.field("error", pa.string()),
        pa.field("wall_time_s", pa.float64()),
    ]
    return pa.schema(fields)


def _cell(value: Any, arrow_type) -> Any:
    import pyarrow as pa

    if value is None:
        return None
    if arrow_type == pa.string() and not isinstance(value, str):
        return json.dumps(value)
    if arrow_type == pa.int64() and isinstance(value, float):
        return None if value != value else int(value)
    return value


class ResultsStore:
    """The part files of ``DIR/results.parquet``.

    Parameters
    ----------
    directory : Path
        The sweep's output directory (``DIR``).
    schema : pyarrow.Schema
        :func:`row_schema` of the sweep.
    """

    def __init__(self, directory: Path, schema) -> None:
        self.path = Path(directory) / RESULTS_NAME
        self.schema = schema
        self.path.mkdir(parents=True, exist_ok=True)

    def parts(self) -> List[Path]:
        return sorted(self.path.glob("part-*.parquet"))

    def done_case_ids(self) -> Set[str]:
        """Case ids of every complete part (what a resumed sweep skips).

        Raises
        ------
        SweepError
            A part is not a Parquet file of this sweep's columns.
        """
        import pyarrow.parquet as pq

        done: Set[str] = set()
        for part in self.parts():
            try:
                table = pq.read_table(part, columns=["case_id"])
            except Exception as exc:  # pyarrow.ArrowInvalid and OSError
                raise SweepError(
                    f"{part}: not a readable results part ({exc}); remove it to recompute its cases"
                ) from exc
            done.update(table.column("case_id").to_pylist())
        return done

    def write(self, rows: Iterable[Mapping[str, Any]]) -> Path:
        """Write one part atomically (temporary name, then rename); returns its path."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        rows = list(rows)
        columns: Dict[str, List[Any]] = {
            f.name: [_cell(r.get(f.name), f.type) for r in rows] for f in self.schema
        }
        table = pa.Table.from_pydict(columns, schema=self.schema)
        name = f"part-{uuid.uuid4().hex}.parquet"
        temporary = self.path / f".{name}.tmp"
        pq.write_table(table, temporary)
        os.replace(temporary, self.path / name)
        return self.path / name

    def read(self):
        """Every row so far, one ``pyarrow.Table`` (empty with the schema when none)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        parts = self.parts()
        if not parts:
            return self.schema.empty_table()
        return pa.concat_tables([pq.read_table(p).cast(self.schema) for p in parts])


def read_row(directory: Path, case_id: str) -> Dict[str, Any]:
    """The row of ``case_id`` in ``directory/results.parquet``.

    Raises
    ------
    SweepError
        No results there, or no such case.
    """
    import pyarrow.dataset as ds

    path = Path(directory) / RESULTS_NAME
    if not path.is_dir():
        raise SweepError(f"{directory}: no {RESULTS_NAME}; run `hls sweep SPEC --out {directory}`")
    table = ds.dataset(path, format="parquet").to_table(filter=ds.field("case_id") == case_id)
    if table.num_rows == 0:
        raise SweepError(f"{path}: no case {case_id!r}")
    return table.slice(0, 1).to_pylist()[0]
