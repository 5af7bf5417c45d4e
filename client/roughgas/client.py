"""The HTTP client of the roughgas service: :class:`Client` and its ``theory`` namespace.

Everything goes over HTTP (httpx); nothing is imported from the service.  The client sits on
httpx's extension points:

* retries are a transport (:class:`~roughgas.transport.RetryTransport`, its module docstring
  has the policy): idempotent requests are repeated on connection errors and 429/5xx answers,
  honouring Retry-After, with backoff, at most ``max_retries`` times.  ``POST /sweeps`` is
  repeated only when it cannot have reached the server (no connection, or 429): a second post
  would list the sweep twice (its jobs would be reused, not rerun, by their identity);
* every listing is read through one paginator, :meth:`Client.pages`;
* infinities and NaN go through :mod:`roughgas.encoding`.
"""
from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Iterator, Sequence, TypeVar

import httpx
import pydantic

from . import __version__
from .defaults import DEFAULT_URL
from .errors import ConnectionError, TimeoutError, ValidationError, error_from_response
from .models import (AsymptoteOut, AsymptoteQuery, BoltzmannRequest, CriticalOut,
                     CriticalQuery, CurveOut, CurveQuery, HealthOut, HistogramsOut, JobOut,
                     JobPage, JobQuery, Page, PhaseDiagramOut, PhaseDiagramQuery, SnapshotsOut,
                     SweepCancelOut, SweepCreatedOut, SweepOut, SweepPage, SweepRequest,
                     TheoryCurveOut, _TheoryQuery, allowed)
from .sweep import (Asymptote, Critical, PhaseDiagram, Result, Sweep, TheoryCurve, _array,
                    rows_frame)
from .transport import RetryTransport

if TYPE_CHECKING:  # pragma: no cover
    import pandas

__all__ = ["Client", "TheoryAPI", "DEFAULT_URL", "PAGE_SIZE"]

PAGE_SIZE = 500  # the server's largest page
M = TypeVar("M", bound=pydantic.BaseModel)
P = TypeVar("P", bound=Page)


def _pydantic_problems(model: type[pydantic.BaseModel],
                       exc: pydantic.ValidationError) -> list[dict[str, Any]]:
    out = []
    for err in exc.errors():
        loc = [str(x) for x in err.get("loc", ())]
        field = loc[0] if loc else "body"
        msg = str(err.get("msg", "invalid"))
        out.append({"field": field, "loc": loc, "msg": f"{field}: {msg}",
                    "type": str(err.get("type", "value_error")),
                    "allowed": allowed(model, field)})
    return out


def _build(model: type[pydantic.BaseModel], values: dict[str, Any]) -> dict[str, Any]:
    """Validate ``values`` (the ones given, None meaning "the server's default") with a request
    model and return the JSON-ready dict of what was given; the client's own ValidationError
    (status None, naming the field and what is allowed) when a value cannot be sent."""
    given = {k: v for k, v in values.items() if v is not None}
    try:
        obj = model(**given)
    except pydantic.ValidationError as exc:
        raise ValidationError(None, _pydantic_problems(model, exc)) from None
    return obj.model_dump(mode="json", exclude_unset=True)


class Client:
    """A connection to a roughgas server.

    Args:
        url: the server, e.g. ``"http://127.0.0.1:8000"`` (default: $ROUGHGAS_URL, then that).
        token: bearer token for the mutating endpoints (default: $ROUGHGAS_API_TOKEN).
        timeout: seconds per request (connect, read, write).
        max_retries: retries of a failed request when retrying is safe (0: none).
        backoff: first retry delay in seconds; doubles every retry, capped at ``max_backoff``.
        transport: the httpx transport under the retries (default ``httpx.HTTPTransport()``;
            e.g. one with proxies, certificates or a Unix socket); closed by :meth:`close`.
        http_client: an ``httpx.Client`` to use as it is instead of one of our own: its
            transport is the caller's (put a :class:`~roughgas.RetryTransport` in it for
            retries), its own timeout applies, and :meth:`close` leaves it open.

    Use it as a context manager, or call :meth:`close`::

        with roughgas.Client() as client:
            sweep = client.submit(eps=[0.9, 0.97], mu=0.092, beta0=0.44, replicas=4)
            sweep.wait()
    """

    def __init__(self, url: str | None = None, token: str | None = None, timeout: float = 30.0,
                 max_retries: int = 5, backoff: float = 0.5, max_backoff: float = 10.0,
                 transport: httpx.BaseTransport | None = None,
                 http_client: httpx.Client | None = None):
        if transport is not None and http_client is not None:
            raise ValueError("give transport= or http_client=, not both")
        self.url = (url or os.environ.get("ROUGHGAS_URL") or DEFAULT_URL).rstrip("/")
        self.token = token if token is not None else (os.environ.get("ROUGHGAS_API_TOKEN")
                                                      or None)
        self.timeout = timeout
        self._own = http_client is None
        if http_client is None:
            retrying = RetryTransport(transport, max_retries=max_retries, backoff=backoff,
                                      max_backoff=max_backoff)
            http_client = httpx.Client(transport=retrying, timeout=timeout,
                                       headers={"User-Agent": f"roughgas-client/{__version__}"})
        self._http = http_client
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

    # -- requests ----------------------------------------------------------------------------
    def request(self, method: str, path: str, *, params: dict[str, Any] | None = None,
                json: Any = None, idempotent: bool | None = None,
                retries: int | None = None) -> httpx.Response:
        """Send a request (retried by the transport when safe; ``idempotent`` overrides what
        the method says, ``retries`` the client's ``max_retries`` for this request); return
        the 2xx response or raise the matching :class:`~roughgas.errors.RoughgasError`."""
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else {}
        extensions: dict[str, Any] = {} if idempotent is None else {"idempotent": idempotent}
        if retries is not None:
            extensions["max_retries"] = retries
        request = self._http.build_request(method.upper(), self.url + path, params=params,
                                           json=json, headers=headers, extensions=extensions)
        try:
            response = self._http.send(request)
        except httpx.TransportError as exc:
            raise self._unreachable(request, exc) from exc
        if not response.is_success:
            raise error_from_response(response)
        return response

    def _unreachable(self, request: httpx.Request,
                     error: httpx.TransportError) -> ConnectionError | TimeoutError:
        attempts = int(request.extensions.get("attempts", 1))
        tries = f" after {attempts} attempts" if attempts > 1 else ""
        if isinstance(error, httpx.TimeoutException):
            return TimeoutError(f"{request.method} {request.url}: no answer within the timeout"
                                f"{tries} ({type(error).__name__})")
        return ConnectionError(f"cannot reach the roughgas server at {self.url}{tries}: {error} "
                               "(is roughgas-server running? set url= / --url / ROUGHGAS_URL)")

    def _json(self, method: str, path: str, model: type[M], **kw: Any) -> M:
        return model.model_validate(self.request(method, path, **kw).json())

    # -- service -----------------------------------------------------------------------------
    def health(self) -> HealthOut:
        """GET /health: versions, live workers, queue depth."""
        return self._json("GET", "/health", HealthOut)

    # -- listings ----------------------------------------------------------------------------
    def pages(self, path: str, page: type[P], *, params: dict[str, Any] | None = None,
              offset: int = 0, limit: int | None = None,
              page_size: int = PAGE_SIZE) -> Iterator[P]:
        """GET a paged listing (``{items, total, limit, offset}``) one page at a time, from
        ``offset`` until it is exhausted or ``limit`` items were read; ``params`` filter it
        (None values are left out).  Every listing of the client goes through here."""
        query = {k: v for k, v in (params or {}).items() if v is not None}
        read = 0
        while limit is None or read < limit:
            size = page_size if limit is None else min(page_size, limit - read)
            got = self._json("GET", path, page,
                             params={**query, "limit": size, "offset": offset + read})
            yield got
            read += len(got.items)
            if not got.items or offset + read >= got.total:
                return

    def items(self, path: str, page: type[Page], **kw: Any) -> Iterator[Any]:
        """The items of :meth:`pages` (same arguments), one by one."""
        for got in self.pages(path, page, **kw):
            yield from got.items

    # -- sweeps ------------------------------------------------------------------------------
    def submit(self, eps: float | Sequence[float] | None = None,
               mu: float | str | Sequence[float | str] | None = None,
               beta0: float | Sequence[float] | None = None, **params: Any) -> Sweep:
        """POST /sweeps: run every combination of the grid axes (eps x mu x beta0 x beta_min x
        cohesion), each ``replicas`` times (replica seeds derive from ``seed``).

        The keywords are the fields of :class:`~roughgas.models.SweepRequest`
        (``help(roughgas.models.SweepRequest)`` lists them with their bounds and defaults).
        Lists or single values are accepted for the grid axes and the time lists (numpy arrays
        too); ``mu`` accepts ``math.inf`` or ``"inf"`` (perfectly rough spheres).  Parameters
        left out or None take the server's defaults (the paper's soda-lime glass case).  Jobs
        the server already has with the same parameters, seed and kernel are reused, not rerun
        (``force=True`` reruns them).

        Returns a :class:`Sweep` (``.id``, ``.jobs_new``, ``.jobs_reused``).  Raises
        :class:`ValidationError` naming the field when a value is not allowed: the client's
        own (``status`` None, nothing sent) for an unknown field, a wrong type, NaN or an
        infinity where none is allowed; the server's (422) for a value out of range.
        """
        body = _build(SweepRequest, dict(params, eps=eps, mu=mu, beta0=beta0))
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
        return [Sweep(self, s) for s in self.items("/sweeps", SweepPage, params={"state": state},
                                                   offset=offset, limit=limit)]

    def _get_sweep(self, sweep_id: int, retries: int | None = None) -> SweepOut:
        return self._json("GET", f"/sweeps/{int(sweep_id)}", SweepOut, retries=retries)

    def _cancel_sweep(self, sweep_id: int) -> SweepCancelOut:
        return self._json("POST", f"/sweeps/{int(sweep_id)}/cancel", SweepCancelOut,
                          idempotent=True)

    # -- jobs --------------------------------------------------------------------------------
    def job(self, job_id: int) -> JobOut:
        """GET /jobs/{id}: state, parameters, progress, summary."""
        return self._json("GET", f"/jobs/{int(job_id)}", JobOut)

    def result(self, job_id: int) -> Result:
        """The job ``job_id`` as a :class:`Result` (its arrays are fetched on first use)."""
        return Result(self, self.job(job_id))

    def find_jobs(self, *, limit: int | None = None, offset: int = 0,
                  page_size: int = PAGE_SIZE, **filters: Any) -> Iterator[Result]:
        """GET /jobs: the jobs of the whole store that meet every filter, lazily, one
        :class:`Result` at a time (``.params``, ``.summary``, ``.tau``/``.T``/``.R``,
        ``.curves()``, ``.plot()``), read a page of ``page_size`` at a time as the iteration
        goes; ``limit`` jobs at most, from ``offset``::

            for r in client.find_jobs(eps=0.9, mu_min=0.1, state="done"):
                r.plot()

        The filters are the fields of :data:`roughgas.models.JobQuery`, made from the job
        parameters of SweepRequest: ``<parameter>=`` one value or a list (any of them; mu may
        be ``math.inf`` or "inf"; a set of times such as ``histogram_taus`` is one list),
        ``<parameter>_min=`` and ``<parameter>_max=`` for numbers (inclusive; mu = inf lies
        above every number), ``state=`` a state or a list, ``sweep=`` a sweep id,
        ``kernel_version=`` a version or a list, and ``sort=`` a column (id, created_at,
        started_at, finished_at) or a parameter, ``-`` in front for descending (default "id":
        pages of a store that grows meanwhile neither skip nor repeat a job).

        An unknown filter, a wrong type, NaN or an infinity where none is allowed raise the
        client's own :class:`ValidationError` (``status`` None) here, before anything is sent;
        the server judges the ranges and the sort (its 422 comes as :class:`ValidationError`
        when the first page is read)."""
        params = _build(JobQuery, filters)
        pages = self.items("/jobs", JobPage, params=params, offset=offset, limit=limit,
                           page_size=page_size)
        return (Result(self, job) for job in pages)

    def to_dataframe(self, *, limit: int | None = None, **filters: Any) -> "pandas.DataFrame":
        """The jobs of :meth:`find_jobs` (same filters; all jobs of the store without any) as
        a pandas DataFrame, one row per job, indexed by ``job_id``, read page by page; the
        columns are those of :meth:`Result.row`: ``sweep`` (the first sweep that asked for
        the job) and ``sweep_ids`` (all of them), ``state``, ``seed``, ``kernel_version``,
        every scalar parameter (``eps``, ``mu`` (inf: perfectly rough), ``beta0``, ...,
        ``n_particles``, ``tau_max``, ...), ``tau_reached`` (the job's progress), the summary
        of a done job with nested keys joined by dots (``final.T``, ``final.R``,
        ``final.R_over_T``, ``measured``, ``theory.consistent.agrees``,
        ``theory.paper.phase``, ...; missing before it is done) and ``error`` where a job
        failed (``pip install 'roughgas[pandas]'``)."""
        return rows_frame((r.row() for r in self.find_jobs(limit=limit, **filters)),
                          "Client.to_dataframe()")

    def cancel_job(self, job_id: int) -> JobOut:
        """POST /jobs/{id}/cancel."""
        return self._json("POST", f"/jobs/{int(job_id)}/cancel", JobOut, idempotent=True)

    def curve(self, job_id: int) -> CurveOut:
        """GET /jobs/{id}/curve: the simulated curve and both theories on its tau grid."""
        return self._json("GET", f"/jobs/{int(job_id)}/curve", CurveOut)

    def request_boltzmann(self, job_id: int, n_particles: int | None = None,
                          replicas: int | None = None) -> Sweep:
        """POST /jobs/{id}/boltzmann: queue the Boltzmann-level (DSMC) reference of an
        event-driven job, a sweep of DSMC jobs with its parameters but method "dsmc"
        (``n_particles``: default the job's own, up to the server's DSMC cap; ``replicas``:
        default 1).  Returns the sweep (``jobs_new`` 0 and the same id when it was requested
        before).  Once a DSMC job is done, the job's ``Result.boltzmann`` has it.  ConflictError
        for a DSMC job (it is a reference itself), NotFoundError for an unknown one."""
        body = _build(BoltzmannRequest, {"n_particles": n_particles, "replicas": replicas})
        out = self._json("POST", f"/jobs/{int(job_id)}/boltzmann", SweepCreatedOut, json=body,
                         idempotent=True)
        return Sweep(self, out.sweep, jobs_new=out.jobs_new, jobs_reused=out.jobs_reused,
                     job_ids=out.job_ids)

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
        return Critical(o.theory, o.eps, o.beta0, o.q, o.mu1, o.mu2)

    def asymptote(self, eps: float | None = None, mu: float | str | None = None,
                  beta0: float | None = None, *, theory: str | None = None,
                  q: float | None = None, R0: float | None = None) -> Asymptote:
        """The phase (rough, intermediate, smooth) and the asymptotic R/T at (eps, mu,
        beta0)."""
        o = self._get(AsymptoteQuery, AsymptoteOut, dict(eps=eps, mu=mu, beta0=beta0,
                                                         theory=theory, q=q, R0=R0))
        return Asymptote(o.theory, o.phase, _array(o.zeros), o.ratio, o.reached, o.mu1, o.mu2)

    def phase_diagram(self, beta0: float | None = None, *, theory: str | None = None,
                      q: float | None = None, eps_min: float | None = None,
                      eps_max: float | None = None,
                      eps_points: int | None = None) -> PhaseDiagram:
        """mu1(eps) and mu2(eps) on ``eps_points`` values of eps in [eps_min, eps_max]."""
        o = self._get(PhaseDiagramQuery, PhaseDiagramOut, dict(
            beta0=beta0, theory=theory, q=q, eps_min=eps_min, eps_max=eps_max,
            eps_points=eps_points))
        return PhaseDiagram(o.theory, o.beta0, _array(o.eps), _array(o.mu1), _array(o.mu2))
