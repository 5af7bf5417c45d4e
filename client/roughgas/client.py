"""The HTTP client of the roughgas service: :class:`Client` and its ``theory`` namespace.

Everything goes over HTTP (httpx); nothing is imported from the service.  Requests are retried
with exponential backoff (``backoff * 2**attempt`` seconds with jitter, at most
``max_backoff``; a ``Retry-After`` header wins) when retrying is safe:

* every request, when the connection could not be made (nothing was sent) or the server answered
  429 (too many requests: it did not act on it);
* idempotent requests (GET, and the cancel endpoints, which may be repeated), also on 5xx
  answers, read timeouts and broken connections.

``POST /sweeps`` is not retried after it may have reached the server: a second sweep would be
created (its jobs would be reused, not rerun, but the sweep would be listed twice).
"""
from __future__ import annotations

import logging
import math
import os
import random
import time
from typing import Any, Iterable, Sequence, TypeVar

import httpx
import pydantic

from . import __version__
from .errors import (ConnectionError, TimeoutError, ValidationError, error_from_response)
from .models import (AsymptoteOut, AsymptoteQuery, CriticalOut, CriticalQuery, CurveOut,
                     CurveQuery, HealthOut, HistogramsOut, JobOut, JobPage, PhaseDiagramOut,
                     PhaseDiagramQuery, SnapshotsOut, SweepCreatedOut, SweepOut, SweepPage,
                     SweepRequest, TheoryCurveOut, _TheoryQuery)
from .sweep import (Asymptote, Critical, PhaseDiagram, Result, Sweep, TheoryCurve, _array)

__all__ = ["Client", "TheoryAPI", "DEFAULT_URL"]

log = logging.getLogger("roughgas")

DEFAULT_URL = "http://127.0.0.1:8000"
_PAGE = 500  # the server's largest page
_RETRY_STATUS = {500, 502, 503, 504}
_IDEMPOTENT_METHODS = {"GET", "HEAD", "OPTIONS", "PUT", "DELETE"}
M = TypeVar("M", bound=pydantic.BaseModel)


def _pydantic_problems(exc: pydantic.ValidationError) -> list[dict[str, Any]]:
    out = []
    for err in exc.errors():
        loc = [str(x) for x in err.get("loc", ())]
        field = loc[0] if loc else "body"
        msg = str(err.get("msg", "invalid"))
        out.append({"field": field, "loc": loc, "msg": f"{field}: {msg}",
                    "type": str(err.get("type", "value_error")), "allowed": None})
    return out


def _build(model: type[pydantic.BaseModel], values: dict[str, Any]) -> dict[str, Any]:
    """Validate ``values`` (the ones given, None meaning "the server's default") with a request
    model and return the JSON-ready dict of what was given."""
    given = {k: v for k, v in values.items() if v is not None}
    try:
        obj = model(**given)
    except pydantic.ValidationError as exc:
        raise ValidationError(None, _pydantic_problems(exc)) from None
    return obj.model_dump(mode="json", exclude_unset=True)


class Client:
    """A connection to a roughgas server.

    Args:
        url: the server, e.g. ``"http://127.0.0.1:8000"`` (default: $ROUGHGAS_URL, then that).
        token: bearer token for the mutating endpoints (default: $ROUGHGAS_API_TOKEN).
        timeout: seconds per request (connect, read, write).
        max_retries: retries of a failed request when retrying is safe (0: none).
        backoff: first retry delay in seconds; doubles every retry, capped at ``max_backoff``.
        http_client: an ``httpx.Client`` to use instead of one of our own (it is not closed by
            :meth:`close`; its own timeout applies).

    Use it as a context manager, or call :meth:`close`::

        with roughgas.Client() as client:
            sweep = client.submit(eps=[0.9, 0.97], mu=0.092, beta0=0.44, replicas=4)
            sweep.wait()
    """

    def __init__(self, url: str | None = None, token: str | None = None, timeout: float = 30.0,
                 max_retries: int = 5, backoff: float = 0.5, max_backoff: float = 10.0,
                 http_client: httpx.Client | None = None):
        self.url = (url or os.environ.get("ROUGHGAS_URL") or DEFAULT_URL).rstrip("/")
        self.token = token if token is not None else (os.environ.get("ROUGHGAS_API_TOKEN")
                                                      or None)
        self.timeout = timeout
        self.max_retries = max(0, int(max_retries))
        self.backoff = backoff
        self.max_backoff = max_backoff
        self._own = http_client is None
        self._http = http_client if http_client is not None else httpx.Client(
            timeout=timeout, headers={"User-Agent": f"roughgas-client/{__version__}"})
        self.theory = TheoryAPI(self)

    # -- life cycle --------------------------------------------------------------------------
    def close(self) -> None:
        """Close the HTTP connection pool (unless it was injected)."""
        if self._own:
            self._http.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<roughgas.Client {self.url}>"

    # -- transport ---------------------------------------------------------------------------
    def _delay(self, attempt: int, response: httpx.Response | None) -> float:
        if response is not None:
            after = response.headers.get("Retry-After")
            if after:
                try:
                    return min(max(0.0, float(after)), 60.0)
                except ValueError:
                    pass
        base = min(self.max_backoff, self.backoff * 2 ** attempt)
        return base * (0.75 + 0.5 * random.random())

    def request(self, method: str, path: str, *, params: dict[str, Any] | None = None,
                json: Any = None, idempotent: bool | None = None) -> httpx.Response:
        """Send a request with the retry policy of the module docstring; return the 2xx
        response or raise the matching :class:`~roughgas.errors.RoughgasError`."""
        method = method.upper()
        if idempotent is None:
            idempotent = method in _IDEMPOTENT_METHODS
        url = self.url + path
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else {}
        attempt = 0
        while True:
            response: httpx.Response | None = None
            error: Exception | None = None
            try:
                response = self._http.request(method, url, params=params, json=json,
                                              headers=headers)
            except (httpx.ConnectError, httpx.ConnectTimeout) as exc:
                error, retry = exc, True  # nothing was sent
            except httpx.TimeoutException as exc:
                error, retry = exc, idempotent
            except httpx.TransportError as exc:
                error, retry = exc, idempotent
            else:
                if response.is_success:
                    return response
                retry = response.status_code == 429 or (
                    idempotent and response.status_code in _RETRY_STATUS)
            if not retry or attempt >= self.max_retries:
                break
            delay = self._delay(attempt, response)
            what = (f"HTTP {response.status_code}" if response is not None
                    else type(error).__name__)
            log.info("%s %s: %s; retry %d/%d in %.2fs", method, url, what, attempt + 1,
                     self.max_retries, delay)
            time.sleep(delay)
            attempt += 1
        if response is not None:
            raise error_from_response(response)
        tries = f" after {attempt + 1} attempts" if attempt else ""
        if isinstance(error, httpx.TimeoutException):
            raise TimeoutError(f"{method} {url}: no answer within the timeout{tries} "
                               f"({type(error).__name__})") from error
        raise ConnectionError(f"cannot reach the roughgas server at {self.url}{tries}: {error} "
                              "(is roughgas-server running? set url= / --url / ROUGHGAS_URL)"
                              ) from error

    def _json(self, method: str, path: str, model: type[M], **kw: Any) -> M:
        return model.model_validate(self.request(method, path, **kw).json())

    # -- service -----------------------------------------------------------------------------
    def health(self) -> HealthOut:
        """GET /health: versions, live workers, queue depth."""
        return self._json("GET", "/health", HealthOut)

    # -- sweeps ------------------------------------------------------------------------------
    def submit(self, eps: float | Sequence[float] | None = None,
               mu: float | str | Sequence[float | str] | None = None,
               beta0: float | Sequence[float] | None = None, *,
               n_particles: int | None = None, replicas: int | None = None,
               beta_min: float | Sequence[float] | None = None,
               cohesion: float | Sequence[float] | None = None,
               volume_fraction: float | None = None, q: float | None = None,
               tau_min: float | None = None, tau_max: float | None = None,
               samples: int | None = None, histogram_taus: Iterable[float] | None = None,
               histogram_bins: int | None = None, snapshot_taus: Iterable[float] | None = None,
               t_c: float | None = None, tc_mode: str | None = None,
               equilibration: float | None = None, seed: int | None = None,
               priority: int | None = None, label: str | None = None,
               force: bool | None = None) -> Sweep:
        """POST /sweeps: run every combination eps x mu x beta0 x beta_min x cohesion, each
        ``replicas`` times (replica seeds derive from ``seed``).

        Lists or single values are accepted for the grid parameters (numpy arrays too); ``mu``
        accepts ``math.inf`` or ``"inf"`` (perfectly rough spheres).  Parameters left as None
        take the server's defaults (the paper's soda-lime glass case: eps 0.97, mu 0.092,
        beta0 0.44, N 3250, phi 0.101, tau up to 1e4).  Jobs the server already has with the
        same parameters, seed and kernel are reused, not rerun (``force=True`` reruns them).

        Returns a :class:`Sweep` (``.id``, ``.jobs_new``, ``.jobs_reused``).  Raises
        :class:`ValidationError` naming the field when a value is not allowed.
        """
        body = _build(SweepRequest, dict(
            eps=eps, mu=mu, beta0=beta0, n_particles=n_particles, replicas=replicas,
            beta_min=beta_min, cohesion=cohesion, volume_fraction=volume_fraction, q=q,
            tau_min=tau_min, tau_max=tau_max, samples=samples,
            histogram_taus=list(histogram_taus) if histogram_taus is not None else None,
            histogram_bins=histogram_bins,
            snapshot_taus=list(snapshot_taus) if snapshot_taus is not None else None,
            t_c=t_c, tc_mode=tc_mode, equilibration=equilibration, seed=seed,
            priority=priority, label=label, force=force))
        out = self._json("POST", "/sweeps", SweepCreatedOut, json=body)
        return Sweep(self, out.sweep, jobs_new=out.jobs_new, jobs_reused=out.jobs_reused,
                     job_ids=out.job_ids)

    def sweep(self, sweep_id: int) -> Sweep:
        """The sweep ``sweep_id`` (NotFoundError if there is none)."""
        return Sweep(self, self._get_sweep(sweep_id))

    def sweeps(self, state: str | None = None, limit: int | None = None,
               offset: int = 0) -> list[Sweep]:
        """Sweeps in id order, optionally only those in ``state``; all of them unless
        ``limit``."""
        out: list[Sweep] = []
        while limit is None or len(out) < limit:
            size = _PAGE if limit is None else min(_PAGE, limit - len(out))
            params: dict[str, Any] = {"limit": size, "offset": offset + len(out)}
            if state:
                params["state"] = state
            page = self._json("GET", "/sweeps", SweepPage, params=params)
            out.extend(Sweep(self, s) for s in page.items)
            if not page.items or offset + len(out) >= page.total:
                break
        return out

    def _get_sweep(self, sweep_id: int) -> SweepOut:
        return self._json("GET", f"/sweeps/{int(sweep_id)}", SweepOut)

    def _cancel_sweep(self, sweep_id: int) -> SweepOut:
        return self._json("POST", f"/sweeps/{int(sweep_id)}/cancel", SweepOut, idempotent=True)

    def _sweep_jobs(self, sweep_id: int, state: str | None = None) -> list[JobOut]:
        out: list[JobOut] = []
        while True:
            params: dict[str, Any] = {"limit": _PAGE, "offset": len(out)}
            if state:
                params["state"] = state
            page = self._json("GET", f"/sweeps/{int(sweep_id)}/jobs", JobPage, params=params)
            out.extend(page.items)
            if not page.items or len(out) >= page.total:
                return out

    # -- jobs --------------------------------------------------------------------------------
    def job(self, job_id: int) -> JobOut:
        """GET /jobs/{id}: state, parameters, progress, summary."""
        return self._json("GET", f"/jobs/{int(job_id)}", JobOut)

    def result(self, job_id: int) -> Result:
        """The job ``job_id`` as a :class:`Result` (its arrays are fetched on first use)."""
        return Result(self, self.job(job_id))

    def cancel_job(self, job_id: int) -> JobOut:
        """POST /jobs/{id}/cancel."""
        return self._json("POST", f"/jobs/{int(job_id)}/cancel", JobOut, idempotent=True)

    def curve(self, job_id: int) -> CurveOut:
        """GET /jobs/{id}/curve: the simulated curve and both theories on its tau grid."""
        return self._json("GET", f"/jobs/{int(job_id)}/curve", CurveOut)

    def curve_csv(self, job_id: int) -> str:
        """GET /jobs/{id}/curve?format=csv, as text."""
        return self.request("GET", f"/jobs/{int(job_id)}/curve",
                            params={"format": "csv"}).text

    def histograms(self, job_id: int) -> HistogramsOut:
        """GET /jobs/{id}/histograms."""
        return self._json("GET", f"/jobs/{int(job_id)}/histograms", HistogramsOut)

    def snapshots(self, job_id: int) -> SnapshotsOut:
        """GET /jobs/{id}/snapshots."""
        return self._json("GET", f"/jobs/{int(job_id)}/snapshots", SnapshotsOut)


def _f(v: Any) -> float:
    return float(v) if v is not None else math.nan


class TheoryAPI:
    """``client.theory``: the server's HCS theory ("paper": the paper's equations;
    "consistent": the self-consistent variant).  Parameters left as None take the server's
    defaults; every call returns numpy arrays where the answer is a curve."""

    def __init__(self, client: Client):
        self._client = client

    def _get(self, query: type[_TheoryQuery], out: type[M], values: dict[str, Any]) -> M:
        params = _build(query, values)
        return self._client._json("GET", query.endpoint, out, params=params)

    def curve(self, eps: float | None = None, mu: float | str | None = None,
              beta0: float | None = None, *, theory: str | None = None, q: float | None = None,
              R0: float | None = None, beta_min: float | None = None,
              tau_min: float | None = None, tau_max: float | None = None,
              n: int | None = None) -> TheoryCurve:
        """T(tau) and R(tau) from T = 1, R = R0 on ``n`` log-spaced times in [tau_min,
        tau_max].  ``beta_min`` > -1 needs ``theory="consistent"``."""
        o = self._get(CurveQuery, TheoryCurveOut, dict(
            eps=eps, mu=mu, beta0=beta0, theory=theory, q=q, R0=R0, beta_min=beta_min,
            tau_min=tau_min, tau_max=tau_max, n=n))
        return TheoryCurve(o.theory, _array(o.tau), _array(o.T), _array(o.R))

    def critical(self, eps: float | None = None, beta0: float | None = None, *,
                 theory: str | None = None, q: float | None = None) -> Critical:
        """The critical friction coefficients mu1 <= mu2 at (eps, beta0)."""
        o = self._get(CriticalQuery, CriticalOut, dict(eps=eps, beta0=beta0, theory=theory,
                                                       q=q))
        return Critical(o.theory, o.eps, o.beta0, o.q, _f(o.mu1), _f(o.mu2))

    def asymptote(self, eps: float | None = None, mu: float | str | None = None,
                  beta0: float | None = None, *, theory: str | None = None,
                  q: float | None = None, R0: float | None = None) -> Asymptote:
        """The phase (rough, intermediate, smooth) and the asymptotic R/T at (eps, mu,
        beta0)."""
        o = self._get(AsymptoteQuery, AsymptoteOut, dict(eps=eps, mu=mu, beta0=beta0,
                                                         theory=theory, q=q, R0=R0))
        return Asymptote(o.theory, o.phase, _array(o.zeros),
                         None if o.ratio is None or math.isnan(o.ratio) else float(o.ratio),
                         o.reached, _f(o.mu1), _f(o.mu2))

    def phase_diagram(self, beta0: float | None = None, *, theory: str | None = None,
                      q: float | None = None, eps_min: float | None = None,
                      eps_max: float | None = None,
                      eps_points: int | None = None) -> PhaseDiagram:
        """mu1(eps) and mu2(eps) on ``eps_points`` values of eps in [eps_min, eps_max]."""
        o = self._get(PhaseDiagramQuery, PhaseDiagramOut, dict(
            beta0=beta0, theory=theory, q=q, eps_min=eps_min, eps_max=eps_max,
            eps_points=eps_points))
        return PhaseDiagram(o.theory, o.beta0, _array(o.eps), _array(o.mu1), _array(o.mu2))
