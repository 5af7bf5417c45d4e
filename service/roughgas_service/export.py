"""A sweep's curves in long format, with their provenance: ``GET /sweeps/{id}/curves``.

``curves_table`` makes one Arrow table of the sweep's done jobs, one row per (job, tau) in the
order of the sweep's grid (the order of the product of the grid axes, replicas innermost):

* ``job_id``, ``point`` (the grid point's index), ``replica`` (0 to replicas - 1), ``seed``;
* every job parameter (params.JOB_PARAMS) as a column of its declared type (floats, integers,
  strings; the sets of times as lists of floats; mu = inf as infinity);
* ``tau``, ``T``, ``R``, ``R_over_T``, ``collisions_per_particle`` (the stored curve);
* ``T_paper``, ``R_paper``, ``T_consistent``, ``R_consistent``: both theories as the worker
  stored them beside the curve (analysis.stored_theory), null where a theory does not apply;
* ``T_deviation``, ``R_deviation``: simulation / theory - 1 against the theory asked for
  (analysis.DEFAULT_THEORY, "consistent", unless "paper"), null where it has no value > 0.

Jobs that are not done (queued, running, failed, cancelled) have no rows; the provenance lists
them under ``left_out`` with their state.  The provenance (``provenance``: one JSON object) says
what made the data: the roughgas version, the kernel version and build and the host of the
server that exported it, the export time, the sweep (id, label, seed, replicas, spec, state),
and per job its seed, point, replica, kernel version and build, worker, attempts and its
created, started and finished times (seconds since the epoch).  It travels with every format:
in the Parquet schema's metadata under the key ``roughgas`` (``parquet_bytes``), as the first
line of the CSV, ``# roughgas: <JSON>`` (``csv_text``), and beside the columns in JSON.

Pure of HTTP and SQL: the route reads the records and the curves and hands them here.
"""
from __future__ import annotations

import io
import json
import socket
import time
from typing import Any, Mapping, Sequence, get_origin

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from . import __version__, analysis
from .binding import kernel_build, kernel_version
from .jobs import canonical_value, decode_params
from .params import JOB_PARAMS, SweepParameters, scalar_type
from .storage import JobRecord, SweepRecord

#: the key of the provenance in the Parquet schema's metadata
PROVENANCE_KEY = "roughgas"
#: what the provenance calls this layout
LAYOUT = "roughgas sweep curves, long format, version 1"
#: the stored curve's columns in the table (the curve's own names), then R_over_T after R
CURVE_COLUMNS = ("tau", "T", "R", "R_over_T", "collisions_per_particle")
THEORY_COLUMNS = tuple(f"{k}_{name}" for name in analysis.THEORIES for k in ("T", "R"))
DEVIATION_COLUMNS = ("T_deviation", "R_deviation")
ID_COLUMNS = ("job_id", "point", "replica", "seed")


def _param_type(name: str) -> pa.DataType:
    """The Arrow type of job parameter ``name``, from its declaration (params.py)."""
    kind = scalar_type(SweepParameters.model_fields[name])
    if get_origin(kind) is list:
        return pa.list_(pa.float64())
    return {float: pa.float64(), int: pa.int64(), bool: pa.bool_()}.get(kind, pa.string())


#: the table's columns and types, in order
SCHEMA = pa.schema(
    [pa.field(c, pa.int64(), nullable=False) for c in ID_COLUMNS]
    + [pa.field(p, _param_type(p)) for p in JOB_PARAMS]
    + [pa.field(c, pa.float64()) for c in (*CURVE_COLUMNS, *THEORY_COLUMNS,
                                           *DEVIATION_COLUMNS)])


def server_context() -> dict[str, Any]:
    """What the exporting server says about itself: versions, its host, the time."""
    return {"roughgas_version": __version__, "kernel_version": kernel_version(),
            "kernel_build": kernel_build(), "host": socket.gethostname(),
            "exported_at": time.time()}


def _placement(position: int, replicas: int) -> tuple[int, int]:
    """(point, replica) of the job at ``position`` of a sweep's grid (replicas innermost)."""
    return divmod(position, max(1, replicas))


def _floats(values: np.ndarray | None, n: int) -> pa.Array:
    """A float column; NaN and a missing array as null."""
    if values is None:
        return pa.nulls(n, pa.float64())
    return pa.array(np.asarray(values, dtype=np.float64), type=pa.float64(), from_pandas=True)


def _job_rows(job: JobRecord, point: int, replica: int, curve: Mapping[str, np.ndarray],
              theory: str) -> pa.RecordBatch:
    """The rows of one done job (see the module docstring)."""
    tau = np.asarray(curve["tau"], dtype=np.float64)
    n = tau.size
    T, R = (np.asarray(curve[k], dtype=np.float64) for k in ("T", "R"))
    params = decode_params(job.params)
    stored = analysis.stored_theory(curve, job.summary)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(T > 0, R / np.where(T > 0, T, 1.0), np.nan)
    columns: dict[str, pa.Array] = {
        "job_id": pa.repeat(pa.scalar(job.id, pa.int64()), n),
        "point": pa.repeat(pa.scalar(point, pa.int64()), n),
        "replica": pa.repeat(pa.scalar(replica, pa.int64()), n),
        "seed": pa.repeat(pa.scalar(job.seed, pa.int64()), n)}
    for name in JOB_PARAMS:
        kind = SCHEMA.field(name).type
        columns[name] = pa.repeat(pa.scalar(params.get(name), kind), n)
    columns.update(tau=_floats(tau, n), T=_floats(T, n), R=_floats(R, n),
                   R_over_T=_floats(ratio, n),
                   collisions_per_particle=_floats(curve["collisions_per_particle"], n))
    for name in analysis.THEORIES:
        for k in ("T", "R"):
            columns[f"{k}_{name}"] = _floats(stored[name].get(k), n)
    ref = stored[theory]
    for k, sim in (("T", T), ("R", R)):
        dev = analysis.relative_deviation(sim, ref[k]) if k in ref else None
        columns[f"{k}_deviation"] = _floats(dev, n)
    return pa.RecordBatch.from_arrays([columns[f.name] for f in SCHEMA], schema=SCHEMA)


def _job_provenance(job: JobRecord, point: int, replica: int) -> dict[str, Any]:
    run = (job.summary or {}).get("run", {})
    return {"job_id": job.id, "point": point, "replica": replica, "seed": job.seed,
            "state": job.state, "identity": job.identity, "kernel_version": job.kernel_version,
            "kernel_build": run.get("kernel_build"), "worker": run.get("worker"),
            "attempts": job.attempts, "created_at": job.created_at,
            "started_at": job.started_at, "finished_at": job.finished_at}


def curves_table(sweep: SweepRecord, jobs: Sequence[JobRecord],
                 curves: Mapping[int, Mapping[str, np.ndarray]], theory: str,
                 context: Mapping[str, Any]) -> pa.Table:
    """The long table of the sweep's jobs (``jobs``: all of them, in the order of its grid) that
    have a curve in ``curves`` (job id -> stored curve), with T_deviation and R_deviation
    against ``theory`` and the provenance (``context``: server_context()) in its metadata."""
    if theory not in analysis.THEORIES:
        raise ValueError(f"theory must be one of {', '.join(analysis.THEORIES)}, got {theory!r}")
    replicas = int(sweep.spec.get("replicas", 1))
    batches, done, left_out = [], [], []
    for position, job in enumerate(jobs):
        point, replica = _placement(position, replicas)
        if job.id in curves:
            batches.append(_job_rows(job, point, replica, curves[job.id], theory))
            done.append(_job_provenance(job, point, replica))
        else:
            left_out.append({"job_id": job.id, "point": point, "replica": replica,
                             "state": job.state})
    provenance = {"layout": LAYOUT, **context, "theory": theory,
                  "sweep": {"id": sweep.id, "label": sweep.spec.get("label"), "seed": sweep.seed,
                            "replicas": replicas, "created_at": sweep.created_at,
                            "state": sweep.state, "n_jobs": sweep.n_jobs, "spec": sweep.spec},
                  "jobs": done, "left_out": left_out}
    table = pa.Table.from_batches(batches, schema=SCHEMA)
    return table.replace_schema_metadata({PROVENANCE_KEY: provenance_json(provenance)})


def provenance_json(provenance: Mapping[str, Any]) -> str:
    """The provenance as JSON (infinities as "inf", NaN as null)."""
    return json.dumps(canonical_value(dict(provenance), nan_ok=True), allow_nan=False,
                      separators=(",", ":"))


def provenance_of(table: pa.Table) -> dict[str, Any]:
    """The provenance a table carries (curves_table's)."""
    return json.loads(table.schema.metadata[PROVENANCE_KEY.encode()])


def parquet_bytes(table: pa.Table) -> bytes:
    """The table as a Parquet file (the provenance in the schema's metadata)."""
    buf = io.BytesIO()
    pq.write_table(table, buf)
    return buf.getvalue()


def csv_text(table: pa.Table) -> str:
    """The table as CSV: a first line ``# roughgas: <provenance JSON>``, the header, the rows
    (the sets of times as JSON lists, null as an empty field, infinity as inf)."""
    plain = table
    for i, f in enumerate(table.schema):
        if pa.types.is_list(f.type):
            text = pa.array([None if v is None else json.dumps(v)
                             for v in table.column(i).to_pylist()], pa.string())
            plain = plain.set_column(i, f.name, text)
    buf = io.BytesIO()
    pa_csv.write_csv(plain.replace_schema_metadata(None), buf)
    first = f"# {PROVENANCE_KEY}: {table.schema.metadata[PROVENANCE_KEY.encode()].decode()}\n"
    return first + buf.getvalue().decode()


def json_columns(table: pa.Table) -> dict[str, Any]:
    """The table as {"n_rows", "columns": {name: values}, "provenance"}."""
    return {"n_rows": table.num_rows, "columns": table.to_pydict(),
            "provenance": provenance_of(table)}


__all__ = ["curves_table", "server_context", "parquet_bytes", "csv_text", "json_columns",
           "provenance_of", "provenance_json", "SCHEMA", "PROVENANCE_KEY", "LAYOUT"]
