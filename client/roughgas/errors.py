"""The exceptions of the roughgas client.

Everything the client raises on purpose derives from :class:`RoughgasError`::

    RoughgasError
    ├── APIError(status, detail)          the server answered with an error status
    │   ├── ValidationError               422: a parameter is out of range; ``.fields`` names it
    │   ├── AuthenticationError           401/403: missing or wrong ROUGHGAS_API_TOKEN
    │   ├── NotFoundError                 404: no such sweep or job
    │   └── ConflictError                 409: e.g. the curve of a job that is not done yet
    ├── ConnectionError                   the server could not be reached (also a builtin
    │                                     ``ConnectionError``)
    ├── TimeoutError                      no answer in time, or ``wait(timeout=)`` ran out
    │                                     (also a builtin ``TimeoutError``)
    └── TheoryUnavailableError            a job's theory curve was not computed (e.g. cohesion
                                          > 0); also a ``ValueError``

The server's 422 ``detail`` is a list of ``{"field", "loc", "msg", "type", "allowed"}``
problems; other errors carry a string.  ``APIError.detail`` keeps it as sent.
"""
from __future__ import annotations

import builtins
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    import httpx

__all__ = ["RoughgasError", "APIError", "ValidationError", "AuthenticationError",
           "NotFoundError", "ConflictError", "ConnectionError", "TimeoutError",
           "TheoryUnavailableError", "error_from_response"]


class RoughgasError(Exception):
    """Base class of every error raised by the roughgas client."""


class APIError(RoughgasError):
    """The server answered with an error status.

    Attributes:
        status: the HTTP status code (``None`` for a problem found before anything was sent).
        detail: the server's ``detail`` as sent: a string, or a list of problem dicts.
        method, url: the request that failed (when known).
    """

    def __init__(self, status: int | None, detail: Any, *, method: str | None = None,
                 url: str | None = None):
        self.status = status
        self.detail = detail
        self.method = method
        self.url = url
        super().__init__(self._message())

    def _message(self) -> str:
        where = f" ({self.method} {self.url})" if self.method and self.url else ""
        head = f"HTTP {self.status}" if self.status is not None else "invalid request"
        return f"{head}: {describe_detail(self.detail)}{where}"


class ValidationError(APIError):
    """The request was rejected as invalid (HTTP 422), or could not be built locally (status
    ``None``, e.g. ``eps="abc"``).  ``fields`` lists the offending field names in the order the
    server gave them; ``problems`` the full problem dicts (``field``, ``msg``, ``allowed``...)."""

    @property
    def problems(self) -> list[dict[str, Any]]:
        if isinstance(self.detail, list):
            return [p for p in self.detail if isinstance(p, dict)]
        return []

    @property
    def fields(self) -> list[str]:
        out: list[str] = []
        for p in self.problems:
            name = p.get("field")
            if name is None:
                loc = [x for x in p.get("loc", []) if x not in ("body", "query", "path")
                       and not isinstance(x, int) and not str(x).isdigit()]
                name = str(loc[0]) if loc else None
            if name is not None and name not in out:
                out.append(str(name))
        return out

    @property
    def field(self) -> str | None:
        """The first offending field (or None)."""
        return self.fields[0] if self.fields else None


class AuthenticationError(APIError):
    """HTTP 401 or 403: the server wants ``Authorization: Bearer <token>`` (pass ``token=`` to
    the Client, ``--token`` to the CLI, or set ROUGHGAS_API_TOKEN)."""


class NotFoundError(APIError):
    """HTTP 404: no such sweep or job."""


class ConflictError(APIError):
    """HTTP 409: the resource is not in the right state (e.g. the curve of a running job)."""


class ConnectionError(RoughgasError, builtins.ConnectionError):
    """The server could not be reached (refused, reset, DNS...), after the retries."""


class TimeoutError(RoughgasError, builtins.TimeoutError):
    """The server did not answer in time (after the retries), or a wait ran out."""


class TheoryUnavailableError(RoughgasError, ValueError):
    """The server did not compute this theory for the job (its reason is the message)."""


def describe_detail(detail: Any) -> str:
    """One line from a server ``detail``: problem messages joined, with what is allowed."""
    if isinstance(detail, list):
        parts = []
        for p in detail:
            if isinstance(p, dict):
                msg = str(p.get("msg", p))
                if p.get("allowed"):
                    msg += f" (allowed: {p['allowed']})"
                parts.append(msg)
            else:
                parts.append(str(p))
        return "; ".join(parts) if parts else "error"
    if detail is None:
        return "error"
    return str(detail)


_BY_STATUS: dict[int, type[APIError]] = {401: AuthenticationError, 403: AuthenticationError,
                                         404: NotFoundError, 409: ConflictError,
                                         422: ValidationError}


def error_from_response(response: httpx.Response) -> APIError:
    """The :class:`APIError` subclass matching an error response, with its ``detail``."""
    try:
        body = response.json()
        detail = body.get("detail", body) if isinstance(body, dict) else body
    except ValueError:
        detail = response.text.strip() or response.reason_phrase
    cls = _BY_STATUS.get(response.status_code, APIError)
    try:
        request: httpx.Request | None = response.request
    except RuntimeError:  # a Response built by hand has no request
        request = None
    return cls(response.status_code, detail,
               method=request.method if request is not None else None,
               url=str(request.url) if request is not None else None)
