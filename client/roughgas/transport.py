"""The client's retry policy as an httpx transport: :class:`RetryTransport`.

It wraps another transport (by default ``httpx.HTTPTransport``) and repeats a request when that
is safe, so that nothing above it loops.  What is safe depends on whether the request may have
acted on the server, and on whether acting twice matters:

===============================================  ==================  =========================
what happened                                    idempotent request  any other request (POST)
===============================================  ==================  =========================
no connection was made (ConnectError,            retried             retried: nothing was sent
ConnectTimeout, PoolTimeout)
429 Too Many Requests                            retried             retried: the server did
                                                                     not act on it
500, 502, 503, 504                               retried             returned as it is
sent, then no answer or a broken connection      retried             raised as it is
(ReadTimeout, WriteTimeout, ReadError,
WriteError, RemoteProtocolError)
any other answer or error                        returned / raised   returned / raised
===============================================  ==================  =========================

A request is idempotent when its method is (GET, HEAD, OPTIONS, PUT, DELETE, TRACE) or when it
says so in its extensions: ``extensions={"idempotent": True}`` (the cancel endpoints: cancelling
twice is cancelling once); ``{"idempotent": False}`` marks a GET unsafe to repeat.  A request
may also set its own ``extensions={"max_retries": n}`` (a waiting sweep polls with 0: it keeps
its own pace and rides out a restart of the server for as long as its timeout).

The delay before retry ``n`` (1, 2, ...) is the answer's ``Retry-After`` (seconds or an HTTP
date, at most ``max_retry_after``) when it has one, else ``backoff * 2**(n - 1)`` seconds, at
most ``max_backoff``, with +-25 % jitter.  After ``max_retries`` retries the last answer is
returned (or the last error raised).  The number of attempts made is left in the request's
extensions as ``"attempts"``.
"""
from __future__ import annotations

import email.utils
import logging
import random
import time
from datetime import datetime, timezone

import httpx

__all__ = ["RetryTransport", "IDEMPOTENT_METHODS", "RETRY_STATUSES"]

log = logging.getLogger("roughgas")

IDEMPOTENT_METHODS = frozenset({"GET", "HEAD", "OPTIONS", "PUT", "DELETE", "TRACE"})
#: answers worth repeating an idempotent request for (429 is repeated for every request)
RETRY_STATUSES = frozenset({429, 500, 502, 503, 504})
#: errors before anything reached the server
NOTHING_SENT = (httpx.ConnectError, httpx.ConnectTimeout, httpx.PoolTimeout)
#: errors after the request may have reached the server
MAYBE_SENT = (httpx.ReadTimeout, httpx.WriteTimeout, httpx.ReadError, httpx.WriteError,
              httpx.RemoteProtocolError)


class RetryTransport(httpx.BaseTransport):
    """``transport`` with the retry policy of the module docstring.

    Args:
        transport: the transport that sends (default: a new ``httpx.HTTPTransport()``); it is
            closed with this one.
        max_retries: retries after the first attempt (0: none).
        backoff: the first delay in seconds when the answer has no ``Retry-After``; doubles
            with every retry, at most ``max_backoff``.
        max_retry_after: the longest ``Retry-After`` honoured, in seconds.
    """

    def __init__(self, transport: httpx.BaseTransport | None = None, *, max_retries: int = 5,
                 backoff: float = 0.5, max_backoff: float = 10.0,
                 max_retry_after: float = 60.0):
        self.transport = transport if transport is not None else httpx.HTTPTransport()
        self.max_retries = max(0, int(max_retries))
        self.backoff = backoff
        self.max_backoff = max_backoff
        self.max_retry_after = max_retry_after

    @staticmethod
    def idempotent(request: httpx.Request) -> bool:
        """True when repeating ``request`` cannot do more than sending it once."""
        said = request.extensions.get("idempotent")
        return bool(said) if said is not None else request.method in IDEMPOTENT_METHODS

    @staticmethod
    def retry_status(status: int, idempotent: bool) -> bool:
        return status == 429 or (idempotent and status in RETRY_STATUSES)

    @staticmethod
    def retry_error(error: httpx.TransportError, idempotent: bool) -> bool:
        return isinstance(error, NOTHING_SENT) or (idempotent and isinstance(error, MAYBE_SENT))

    def delay(self, retry: int, response: httpx.Response | None = None) -> float:
        """Seconds to wait before retry number ``retry`` (1, 2, ...) after ``response``."""
        after = _retry_after(response.headers.get("Retry-After")) if response is not None \
            else None
        if after is not None:
            return min(after, self.max_retry_after)
        base = min(self.max_backoff, self.backoff * 2 ** (retry - 1))
        return base * (0.75 + 0.5 * random.random())

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        request.read()  # a streamed body becomes bytes, which can be sent again
        idempotent = self.idempotent(request)
        retries = max(0, int(request.extensions.get("max_retries", self.max_retries)))
        attempt = 0
        while True:
            attempt += 1
            request.extensions["attempts"] = attempt
            try:
                response = self.transport.handle_request(request)
            except httpx.TransportError as exc:
                if attempt > retries or not self.retry_error(exc, idempotent):
                    raise
                wait, what = self.delay(attempt), type(exc).__name__
            else:
                if attempt > retries or not self.retry_status(response.status_code,
                                                              idempotent):
                    return response
                wait, what = self.delay(attempt, response), f"HTTP {response.status_code}"
                response.close()
            log.info("%s %s: %s; retry %d/%d in %.2fs", request.method, request.url, what,
                     attempt, retries, wait)
            time.sleep(wait)

    def close(self) -> None:
        self.transport.close()


def _retry_after(value: str | None) -> float | None:
    """Seconds from a Retry-After header (delay-seconds or an HTTP date); None if absent or
    unreadable."""
    if not value:
        return None
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    if when.tzinfo is None:
        when = when.replace(tzinfo=timezone.utc)
    return max(0.0, (when - datetime.now(timezone.utc)).total_seconds())
