"""Every exception of the client raised by the matching answer of a real server (422, 404,
409, 401 from a token-protected server, connection refused, a server that does not answer),
retries on a server that is briefly down (started late), and a unit test of the retry policy
(429 / 5xx / Retry-After, which a healthy server never answers) on httpx's MockTransport.

The retries happen in the client's transport (roughgas.RetryTransport), below httpx's event
hooks, so the tests that count attempts count them with a transport underneath it
(``counting_transport``), not with an event hook."""
from __future__ import annotations

import builtins
import threading
import time

import httpx
import pytest

import roughgas
from roughgas import (APIError, AuthenticationError, ConflictError, NotFoundError,
                      RoughgasError, ValidationError)


class CountingTransport(httpx.HTTPTransport):
    """httpx's own transport, recording every attempt as "METHOD /path"."""

    def __init__(self) -> None:
        super().__init__()
        self.sent: list[str] = []

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        self.sent.append(f"{request.method} {request.url.path}")
        return super().handle_request(request)


def counting_transport() -> tuple[CountingTransport, list[str]]:
    transport = CountingTransport()
    return transport, transport.sent


def counting_client(**kw) -> tuple[httpx.Client, list[str]]:
    sent: list[str] = []
    http = httpx.Client(event_hooks={"request": [lambda r: sent.append(f"{r.method} "
                                                                       f"{r.url.path}")]}, **kw)
    return http, sent


# ------------------------------------------------------------------------- the hierarchy
def test_hierarchy():
    for cls in (APIError, ValidationError, AuthenticationError, NotFoundError, ConflictError,
                roughgas.ConnectionError, roughgas.TimeoutError,
                roughgas.TheoryUnavailableError):
        assert issubclass(cls, RoughgasError)
    for cls in (ValidationError, AuthenticationError, NotFoundError, ConflictError):
        assert issubclass(cls, APIError)
    assert issubclass(roughgas.ConnectionError, builtins.ConnectionError)
    assert issubclass(roughgas.TimeoutError, builtins.TimeoutError)
    assert issubclass(roughgas.TheoryUnavailableError, ValueError)
    e = ValidationError(422, [{"loc": ["body", "eps", 0], "msg": "too big"},
                              {"field": "q", "msg": "q: bad", "allowed": "(0, 1]"}])
    assert e.fields == ["eps", "q"] and e.field == "eps" and "allowed: (0, 1]" in str(e)
    assert ValidationError(422, "plain").fields == []


# ------------------------------------------------------------------------- server answers
def test_422_validation_error_names_the_field(client, small):
    with pytest.raises(ValidationError) as info:
        client.submit(eps=[0.5, 2.0], **small)
    e = info.value
    assert isinstance(e, APIError) and e.status == 422 and e.fields == ["eps"]
    assert e.problems[0]["allowed"] == "each value in [0, 1]"
    assert "eps" in str(e) and "[0, 1]" in str(e) and "POST" in str(e)
    with pytest.raises(ValidationError) as info:
        client.submit(eps=2.0, q=0.0, **small)
    assert set(info.value.fields) == {"eps", "q"}
    with pytest.raises(ValidationError) as info:  # a cross-field check of the server
        client.submit(tau_min=10.0, tau_max=1.0, n_particles=300)
    assert info.value.fields == ["tau_min"]
    with pytest.raises(ValidationError) as info:  # theory query strings too
        client.theory.critical(eps=1.5, beta0=0.5)
    assert info.value.fields == ["eps"] and info.value.status == 422
    with pytest.raises(ValidationError) as info:
        client.theory.curve(0.9, 0.2, 0.5, beta_min=0.0, theory="paper")  # a floor needs consistent
    assert info.value.fields == ["beta_min"]


def test_local_validation_error_sends_nothing(server):
    http, sent = counting_client()
    with roughgas.Client(server.url, http_client=http) as c:
        with pytest.raises(ValidationError) as info:
            c.submit(eps="abc")
        with pytest.raises(ValidationError):
            c.submit(mu=["fast"])
        with pytest.raises(ValidationError):
            c.theory.curve(0.9, 0.2, 0.5, theory="other")
    assert info.value.status is None and info.value.fields == ["eps"]
    assert sent == []
    http.close()


def test_404_not_found(client):
    with pytest.raises(NotFoundError) as info:
        client.job(10**12)
    assert info.value.status == 404 and "not found" in str(info.value.detail)
    with pytest.raises(NotFoundError):
        client.sweep(10**12)
    with pytest.raises(NotFoundError):
        client.result(10**12)
    with pytest.raises(NotFoundError):
        client.curve(10**12)


def test_409_conflict_for_an_unfinished_job(client, long_params):
    sweep = client.submit(seed=71, **long_params)
    try:
        with pytest.raises(ConflictError) as info:
            client.result(sweep.job_ids[0]).T
        assert info.value.status == 409 and "when it is done" in info.value.detail
        with pytest.raises(ConflictError):
            client.result(sweep.job_ids[0]).histograms
    finally:
        sweep.cancel()


def test_401_authentication(server, small):
    with roughgas.Client(server.url, token=None, max_retries=0) as anonymous:
        assert anonymous.health().status == "ok"  # reading needs no token
        with pytest.raises(AuthenticationError) as info:
            anonymous.submit(**small)
        assert info.value.status == 401 and "Bearer" in str(info.value)
        with pytest.raises(AuthenticationError):
            anonymous.cancel_job(1)
    with roughgas.Client(server.url, token="wrong-token", max_retries=0) as wrong:
        with pytest.raises(AuthenticationError):
            wrong.submit(**small)


def test_connection_refused(port):
    transport, sent = counting_transport()
    c = roughgas.Client(f"http://127.0.0.1:{port}", max_retries=2, backoff=0.05,
                        transport=transport)
    with pytest.raises(roughgas.ConnectionError) as info:
        c.health()
    e = info.value
    assert isinstance(e, builtins.ConnectionError) and isinstance(e, RoughgasError)
    assert f"127.0.0.1:{port}" in str(e) and "after 3 attempts" in str(e)
    assert sent == ["GET /health"] * 3  # retried twice
    sent.clear()
    with pytest.raises(roughgas.ConnectionError):
        c.submit(eps=0.9)  # nothing was sent: safe to retry even a POST
    assert sent == ["POST /sweeps"] * 3
    c.close()


def test_timeout_from_a_server_that_does_not_answer(make_server):
    srv = make_server(workers=0).start()
    srv.pause()  # accepts connections (the kernel's backlog), never answers
    try:
        transport, sent = counting_transport()
        c = roughgas.Client(srv.url, timeout=0.5, max_retries=1, backoff=0.05,
                            transport=transport)
        t0 = time.monotonic()
        with pytest.raises(roughgas.TimeoutError) as info:
            c.health()
        assert isinstance(info.value, builtins.TimeoutError)
        assert isinstance(info.value, RoughgasError)
        assert sent == ["GET /health"] * 2 and time.monotonic() - t0 < 10
        sent.clear()
        with pytest.raises(roughgas.TimeoutError):
            c.submit(eps=0.9, n_particles=300)  # may have reached the server: not retried
        assert sent == ["POST /sweeps"]
    finally:
        srv.resume()
    with roughgas.Client(srv.url) as c2:
        health = c2.health()  # answering again; no worker runs the job the POST may have queued
        assert health.status == ("degraded" if health.queue_depth else "ok")
    c.close()


def test_retries_until_a_late_server_is_up(make_server, port):
    srv = make_server(workers=0, port=port)
    transport, sent = counting_transport()
    # up to a minute of retries: a loaded machine can take many seconds to start a server
    c = roughgas.Client(srv.url, timeout=5.0, max_retries=120, backoff=0.1, max_backoff=0.5,
                        transport=transport)
    out: dict = {}

    def call():
        try:
            out["health"] = c.health()
        except Exception as exc:  # reported below
            out["error"] = exc

    t = threading.Thread(target=call)
    t.start()
    time.sleep(1.0)  # the client is retrying against nothing
    assert t.is_alive() and len(sent) >= 2
    srv.start(wait=False)
    t.join(90)
    assert not t.is_alive()
    assert "error" not in out, f"{out.get('error')}\nserver log:\n{srv.log()}"
    assert out["health"].status == "ok" and len(sent) >= 3
    c.close()


# ------------------------------------------------------------------------- retry policy
def mock_client(answers: list[int], **kw) -> tuple[roughgas.Client, list[str]]:
    """A Client whose transport answers the given statuses in turn (then 200)."""
    seen: list[str] = []

    def handler(request: httpx.Request) -> httpx.Response:
        seen.append(request.method)
        status = answers.pop(0) if answers else 200
        headers = {"Retry-After": "0"} if status == 429 else {}
        body = {"detail": "busy"} if status >= 400 else {"ok": True}
        return httpx.Response(status, json=body, headers=headers)

    return roughgas.Client("http://roughgas.test", transport=httpx.MockTransport(handler),
                           backoff=0.001, **kw), seen


def test_retry_policy_unit():
    c, seen = mock_client([503, 502, 500])
    assert c.request("GET", "/health").status_code == 200 and seen == ["GET"] * 4
    c, seen = mock_client([500])
    with pytest.raises(APIError) as info:  # a POST that may have acted is not repeated
        c.request("POST", "/sweeps", json={})
    assert info.value.status == 500 and seen == ["POST"]
    c, seen = mock_client([429, 429])  # 429: the server did not act, retry anything
    assert c.request("POST", "/sweeps", json={}).status_code == 200 and len(seen) == 3
    c, seen = mock_client([500, 200])  # cancel is idempotent
    assert c.request("POST", "/sweeps/1/cancel", idempotent=True).status_code == 200
    c, seen = mock_client([503] * 10, max_retries=2)
    with pytest.raises(APIError) as info:
        c.request("GET", "/health")
    assert info.value.status == 503 and info.value.detail == "busy" and len(seen) == 3
    c, seen = mock_client([404, 200])
    with pytest.raises(NotFoundError):  # client errors are never retried
        c.request("GET", "/jobs/1")
    assert seen == ["GET"]
