"""A sweep's curves in the formats people load: a long pandas DataFrame, an xarray Dataset, and
Parquet and NetCDF files, each with its provenance.

The long format (:func:`curves_frame`, and the Parquet file) has one row per job and sample,
with the columns of :data:`LONG_COLUMNS` in that order (the parameter columns are those of the
sweep's jobs: the grid axes first, then the other scalar parameters in name order):

=========================  ===================================================================
sweep_id                   the sweep exported
point                      0, 1, ...: the parameter point (distinct values of the grid axes),
                           in the sweep's order
replica                    0, 1, ...: the replica of that point, in the sweep's order (the
                           order of the seeds derived from the sweep's seed)
job_id, seed               the job and its kernel seed
kernel_version             the kernel that ran the job
eps, mu, beta0, beta_min,  the grid axes (mu = inf: perfectly rough)
cohesion
n_particles, q, ...        every other scalar parameter of the job
tau                        reduced time (units of the initial mean free time)
T, R, R_over_T             the simulation: T = T_tr/T_tr(0), R = T_rot/T_tr(0), and R/T
T_consistent, R_consistent,  the consistent theory on the same tau (NaN where not computed)
R_over_T_consistent
T_paper, R_paper,          the paper's theory likewise
R_over_T_paper
=========================  ===================================================================

The Dataset (:func:`to_dataset`) has dimensions (point, replica, tau): T, R and R_over_T on all
three, the theories on (point, tau), job_id, seed and the job times (created_at, started_at,
finished_at) on (point, replica) (-1 and NaT where a point has fewer done replicas), the grid
axes as coordinates along ``point`` and the parameters common to every job as attributes.

Provenance (:func:`provenance`) is a dict, stored as JSON under the key ``roughgas`` in the
Parquet file's schema metadata and as the attribute ``provenance`` of the NetCDF file (its
main entries also as plain attributes): the format, the export time (UTC), the roughgas client
version, the server's URL, version, kernel version and build, the kernel versions of the jobs,
the sweep (id, label, seed, spec, creation time), and per job its point, replica, seed, kernel
version, parameters and times (created, started, finished; ISO 8601 UTC).
:func:`read_provenance` reads it back from either file.
"""
from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from . import __version__
from .analysis import QUANTITIES, THEORIES, Point, column_name
from .encoding import encode
from .models import grid_axes

if TYPE_CHECKING:  # pragma: no cover
    import pandas
    import xarray

    from .sweep import Result, Sweep

__all__ = ["FORMAT", "LONG_COLUMNS", "provenance", "curves_frame", "to_dataset", "to_parquet",
           "to_netcdf", "read_provenance", "parameter_columns"]

FORMAT = "roughgas.curves/1"
GRID_AXES = tuple(grid_axes())
#: the columns of the long format; "<parameters>" stands for the parameter columns
LONG_COLUMNS = ("sweep_id", "point", "replica", "job_id", "seed", "kernel_version",
                "<parameters>", "tau", "T", "R", "R_over_T",
                *(f"{column_name(q)}_{t}" for t in THEORIES for q in QUANTITIES))
METADATA_KEY = b"roughgas"


def _need(module: str, extra: str) -> Any:
    import importlib
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ImportError(f"this export needs {module}: pip install 'roughgas[{extra}]'"
                          ) from exc


def _iso(t: float | None) -> str | None:
    return None if t is None else datetime.fromtimestamp(t, timezone.utc).isoformat()


def parameter_columns(points: Sequence[Point]) -> list[str]:
    """The grid axes, then every other scalar parameter, in name order."""
    names = {k for p in points for k in p.params}
    return [a for a in GRID_AXES if a in names] + sorted(names - set(GRID_AXES))


def _index(points: Sequence[Point]) -> dict[int, tuple[int, int]]:
    """job id -> (point, replica)."""
    return {job: (i, k) for i, p in enumerate(points) for k, job in enumerate(p.job_ids)}


def provenance(sweep: "Sweep", points: Sequence[Point],
               results: Sequence["Result"]) -> dict[str, Any]:
    """Where the exported numbers come from (see the module docstring); asks the server's
    /health for its version and kernel build."""
    health = sweep._client.health()
    where = _index(points)
    jobs = []
    for r in results:
        if r.id not in where:
            continue
        point, replica = where[r.id]
        jobs.append({"job_id": r.id, "point": point, "replica": replica, "seed": r.seed,
                     "kernel_version": r.job.kernel_version, "params": r.job.params,
                     "created_at": _iso(r.job.created_at), "started_at": _iso(r.job.started_at),
                     "finished_at": _iso(r.job.finished_at)})
    status = sweep.status
    return {
        "format": FORMAT, "exported_at": datetime.now(timezone.utc).isoformat(),
        "roughgas_version": __version__,
        "server": {"url": sweep._client.url, "version": health.version,
                   "kernel_version": health.kernel_version, "kernel_build": health.kernel_build,
                   "schema_version": health.schema_version},
        "kernel_versions": sorted({j["kernel_version"] for j in jobs}),
        "sweep": {"id": status.id, "label": status.label, "seed": status.seed,
                  "state": status.state, "n_jobs": status.n_jobs,
                  "created_at": _iso(status.created_at), "spec": status.spec},
        "seeds": [j["seed"] for j in jobs], "jobs": jobs,
    }


def _theory_or_nan(point: Point, quantity: str, theory: str) -> np.ndarray:
    if not point.has_theory(theory):
        return np.full(point.tau.shape, np.nan)
    return point.theory(quantity, theory)


def curves_frame(sweep_id: int, points: Sequence[Point],
                 kernel_versions: dict[int, str]) -> "pandas.DataFrame":
    """The long format (module docstring): one row per job and tau sample."""
    pd = _need("pandas", "pandas")
    params = parameter_columns(points)
    blocks = []
    for i, p in enumerate(points):
        n = p.tau.size
        theory = {f"{column_name(q)}_{t}": _theory_or_nan(p, q, t)
                  for t in THEORIES for q in QUANTITIES}
        for k, job in enumerate(p.job_ids):
            block: dict[str, Any] = {"sweep_id": sweep_id, "point": i, "replica": k,
                                     "job_id": job, "seed": p.seeds[k],
                                     "kernel_version": kernel_versions.get(job, "")}
            block.update({name: p.params.get(name) for name in params})
            block.update(tau=p.tau, T=p.T[k], R=p.R[k], R_over_T=p.samples("R/T")[k])
            block.update(theory)
            blocks.append(pd.DataFrame({c: (v if isinstance(v, np.ndarray) else [v] * n)
                                        for c, v in block.items()}))
    if not blocks:
        raise ValueError(f"sweep {sweep_id} has no done jobs to export")
    frame = pd.concat(blocks, ignore_index=True)
    for name in ("sweep_id", "point", "replica", "job_id", "seed"):
        frame[name] = frame[name].astype("int64")
    return frame


def _common_params(points: Sequence[Point]) -> dict[str, Any]:
    first = points[0].params
    return {k: v for k, v in first.items() if k not in GRID_AXES
            and all(p.params.get(k) == v for p in points[1:])}


def _attr(value: Any) -> Any:
    """A value NetCDF can store as an attribute."""
    if isinstance(value, bool):
        return int(value)
    if value is None:
        return ""
    if isinstance(value, (int, float, str)):
        return value
    return json.dumps(encode(value))


def to_dataset(points: Sequence[Point], results: Sequence["Result"],
               prov: dict[str, Any]) -> "xarray.Dataset":
    """The (point, replica, tau) Dataset (module docstring) with the provenance as
    attributes."""
    xr = _need("xarray", "xarray")
    if not points:
        raise ValueError("no done jobs to export")
    tau = points[0].tau
    for p in points[1:]:
        if p.tau.shape != tau.shape or not np.allclose(p.tau, tau, rtol=1e-12, atol=0.0):
            raise ValueError(f"the point {p.label()} has another tau grid than the first: a "
                             "Dataset needs one (export the long format instead)")
    P, K, n = len(points), max(p.n_replicas for p in points), tau.size
    by_id = {r.id: r for r in results}
    data: dict[str, Any] = {}
    for q in QUANTITIES:
        a = np.full((P, K, n), np.nan)
        for i, p in enumerate(points):
            a[i, :p.n_replicas] = p.samples(q)
        data[column_name(q)] = (("point", "replica", "tau"), a)
        for t in THEORIES:
            data[f"{column_name(q)}_{t}"] = (("point", "tau"), np.vstack(
                [_theory_or_nan(p, q, t) for p in points]))
    ids, seeds = np.full((P, K), -1, dtype=np.int64), np.full((P, K), -1, dtype=np.int64)
    times = {k: np.full((P, K), np.datetime64("NaT", "ns")) for k in
             ("created_at", "started_at", "finished_at")}
    for i, p in enumerate(points):
        ids[i, :p.n_replicas], seeds[i, :p.n_replicas] = p.job_ids, p.seeds
        for k, job in enumerate(p.job_ids):
            for name, arr in times.items():
                t = getattr(by_id[job].job, name) if job in by_id else None
                if t is not None:
                    arr[i, k] = np.datetime64(int(round(t * 1e9)), "ns")
    data["job_id"], data["seed"] = (("point", "replica"), ids), (("point", "replica"), seeds)
    data.update({k: (("point", "replica"), v) for k, v in times.items()})
    coords: dict[str, Any] = {"point": np.arange(P), "replica": np.arange(K), "tau": tau}
    for axis in GRID_AXES:
        if all(axis in p.params for p in points):
            coords[axis] = ("point", _coordinate([p.params[axis] for p in points]))
    ds = xr.Dataset(data, coords=coords)
    _describe(ds)
    ds.attrs.update({k: _attr(v) for k, v in _common_params(points).items()})
    ds.attrs.update(_flat_provenance(prov))
    return ds


def _coordinate(values: list[Any]) -> np.ndarray:
    """A grid axis's values as a coordinate: floats ("inf" as infinity), or strings for an axis
    of words (method)."""
    if all(isinstance(v, str) and v not in ("inf", "-inf") for v in values):
        return np.array(values, dtype=str)
    return np.array([float(v) for v in values])


def _describe(ds: "xarray.Dataset") -> None:
    from .analysis import QUANTITY_LABELS
    ds["tau"].attrs["long_name"] = QUANTITY_LABELS["tau"]
    for q in QUANTITIES:
        ds[column_name(q)].attrs["long_name"] = "simulation: " + QUANTITY_LABELS[q]
        for t in THEORIES:
            ds[f"{column_name(q)}_{t}"].attrs["long_name"] = f"{t} theory: {QUANTITY_LABELS[q]}"


def _flat_provenance(prov: dict[str, Any]) -> dict[str, Any]:
    server = prov["server"]
    return {"provenance": json.dumps(encode(prov), allow_nan=False), "format": prov["format"],
            "exported_at": prov["exported_at"], "roughgas_version": prov["roughgas_version"],
            "server_url": server["url"], "server_version": server["version"],
            "kernel_version": ", ".join(prov["kernel_versions"]),
            "kernel_build": server["kernel_build"], "sweep_id": prov["sweep"]["id"]}


def to_parquet(frame: "pandas.DataFrame", prov: dict[str, Any], path: str | Path) -> Path:
    """Write the long format with the provenance in the schema metadata (key "roughgas")."""
    pa = _need("pyarrow", "parquet")
    pq = _need("pyarrow.parquet", "parquet")
    table = pa.Table.from_pandas(frame, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[METADATA_KEY] = json.dumps(encode(prov), allow_nan=False).encode()
    pq.write_table(table.replace_schema_metadata(meta), str(path))
    return Path(path)


def netcdf_engine() -> str:
    """h5netcdf if installed, else netCDF4 (both write NetCDF-4, i.e. HDF5)."""
    for module, engine in (("h5netcdf", "h5netcdf"), ("netCDF4", "netcdf4")):
        try:
            __import__(module)
        except ImportError:
            continue
        return engine
    raise ImportError("NetCDF export needs h5netcdf or netCDF4: pip install 'roughgas[netcdf]'")


def to_netcdf(ds: "xarray.Dataset", path: str | Path, engine: str | None = None) -> Path:
    """Write the Dataset as NetCDF-4 (HDF5)."""
    ds.to_netcdf(str(path), engine=engine or netcdf_engine())
    return Path(path)


def read_provenance(path: str | Path) -> dict[str, Any]:
    """The provenance of a Parquet or NetCDF file written by the client."""
    from .encoding import decode
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        pq = _need("pyarrow.parquet", "parquet")
        meta = pq.read_schema(str(path)).metadata or {}
        if METADATA_KEY not in meta:
            raise ValueError(f"{path} has no roughgas provenance")
        return decode(json.loads(meta[METADATA_KEY]))
    xr = _need("xarray", "xarray")
    with xr.open_dataset(str(path), engine=netcdf_engine()) as ds:
        text = ds.attrs.get("provenance")
    if not text:
        raise ValueError(f"{path} has no roughgas provenance")
    return decode(json.loads(text))
