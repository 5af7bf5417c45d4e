"""A sweep's curves out: the long DataFrame, the (point, replica, tau) xarray Dataset, Parquet and
NetCDF files read back (values and provenance), and ``roughgas export``."""
from __future__ import annotations

import time
from datetime import datetime

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import xarray as xr

import roughgas
from roughgas.cli import main
from roughgas.export import LONG_COLUMNS, read_provenance


def _by_job(sweep):
    return {r.id: r for r in sweep.results()}


def test_curves_long_format(sweep34):
    df = sweep34.curves()
    results = _by_job(sweep34)
    n_tau = next(iter(results.values())).tau.size
    assert len(df) == 12 * n_tau
    head = list(LONG_COLUMNS[:LONG_COLUMNS.index("<parameters>")])
    tail = list(LONG_COLUMNS[LONG_COLUMNS.index("<parameters>") + 1:])
    cols = list(df.columns)
    assert cols[:len(head)] == head and cols[-len(tail):] == tail
    params = cols[len(head):-len(tail)]
    assert params[:5] == ["eps", "mu", "beta0", "beta_min", "cohesion"]
    assert {"n_particles", "tau_max", "q", "volume_fraction"} <= set(params)
    assert sorted(df.point.unique()) == [0, 1, 2] and sorted(df.replica.unique()) == [0, 1, 2, 3]
    for job_id, rows in df.groupby("job_id"):
        r = results[job_id]
        np.testing.assert_array_equal(rows.tau, r.tau)
        np.testing.assert_array_equal(rows["T"], r.T)
        np.testing.assert_array_equal(rows["R"], r.R)
        np.testing.assert_allclose(rows.R_over_T[1:], (r.R / r.T)[1:])
        np.testing.assert_array_equal(rows.T_consistent, r.theory("consistent").T)
        np.testing.assert_array_equal(rows.R_paper, r.theory("paper").R)
        assert set(rows.seed) == {r.seed} and set(rows.eps) == {r.params["eps"]}
        assert set(rows.kernel_version) == {r.job.kernel_version}
    # replicas of a point: one parameter point, four seeds
    one = df[df.point == 1]
    assert one.eps.nunique() == 1 and one.seed.nunique() == 4
    assert df.attrs["roughgas"]["sweep"]["id"] == sweep34.id


def _check_provenance(prov, sweep, server):
    health = roughgas.Client(server.url).health()
    assert prov["format"] == "roughgas.curves/1"
    assert prov["roughgas_version"] == roughgas.__version__
    assert prov["server"] == {"url": server.url, "version": health.version,
                              "kernel_version": health.kernel_version,
                              "kernel_build": health.kernel_build,
                              "schema_version": health.schema_version}
    assert prov["kernel_versions"] == [health.kernel_version]
    exported = datetime.fromisoformat(prov["exported_at"])
    assert abs(exported.timestamp() - time.time()) < 600
    assert prov["sweep"]["id"] == sweep.id and prov["sweep"]["seed"] == 91
    assert prov["sweep"]["spec"]["eps"] == [0.9, 0.8, 0.7]
    results = _by_job(sweep)
    assert sorted(j["job_id"] for j in prov["jobs"]) == sorted(results)
    assert sorted(prov["seeds"]) == sorted(r.seed for r in results.values())
    for j in prov["jobs"]:
        r = results[j["job_id"]]
        assert j["seed"] == r.seed and j["params"]["eps"] == r.params["eps"]
        for key in ("created_at", "started_at", "finished_at"):
            assert datetime.fromisoformat(j[key]).timestamp() == pytest.approx(
                getattr(r.job, key), abs=1e-3)


def test_parquet_round_trip_with_provenance(sweep34, server, tmp_path):
    path = sweep34.to_parquet(tmp_path / "curves.parquet")
    back = pd.read_parquet(path)
    pd.testing.assert_frame_equal(back, sweep34.curves(), check_like=False)
    prov = read_provenance(path)
    _check_provenance(prov, sweep34, server)
    assert b"roughgas" in pq.read_schema(path).metadata


def test_xarray_and_netcdf_round_trip_with_provenance(sweep34, server, tmp_path):
    ds = sweep34.to_xarray()
    assert dict(ds.sizes) == {"point": 3, "replica": 4, "tau": 25}
    assert ds["T"].dims == ("point", "replica", "tau")
    assert ds["T_consistent"].dims == ("point", "tau")
    np.testing.assert_array_equal(ds.eps.values, [0.9, 0.8, 0.7])
    assert ds.eps.dims == ("point",) and float(ds.mu[0]) == 0.2
    assert ds.attrs["n_particles"] == 300 and ds.attrs["server_url"] == server.url
    results = _by_job(sweep34)
    for p in range(3):
        for k in range(4):
            r = results[int(ds.job_id[p, k])]
            np.testing.assert_array_equal(ds["T"][p, k].values, r.T)
            assert int(ds.seed[p, k]) == r.seed and r.params["eps"] == float(ds.eps[p])
    path = sweep34.to_netcdf(tmp_path / "curves.nc")
    with xr.open_dataset(path) as back:
        xr.testing.assert_allclose(back[["T", "R", "R_over_T", "T_paper", "job_id"]],
                                   ds[["T", "R", "R_over_T", "T_paper", "job_id"]])
        first = results[int(back.job_id[0, 0])]
        started = back.started_at[0, 0].values.astype("datetime64[ns]").astype(np.int64) / 1e9
        assert started == pytest.approx(first.job.started_at, abs=1e-3)
        assert back.attrs["kernel_build"] == ds.attrs["kernel_build"]
        assert "reduced time" in back.tau.attrs["long_name"]
    _check_provenance(read_provenance(path), sweep34, server)
    # the mean over replicas is the analysis' band mean
    np.testing.assert_allclose(ds["T"].mean("replica")[0].values,
                               sweep34.points()[0].band("T").mean)


def test_cli_export(sweep34, server, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("ROUGHGAS_URL", server.url)
    for name in ("c.parquet", "c.nc"):
        out = tmp_path / name
        assert main(["export", str(sweep34.id), "-o", str(out)]) == 0
        assert capsys.readouterr().out.strip() == str(out)
        assert read_provenance(out)["sweep"]["id"] == sweep34.id
    assert main(["export", str(sweep34.id), "-o", str(tmp_path / "c.xlsx")]) == 1
    assert "the suffix says the format" in capsys.readouterr().err
