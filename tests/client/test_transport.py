"""roughgas.RetryTransport: the client's retry policy, on httpx's MockTransport underneath it
(failures a healthy server never produces: 503 with Retry-After, dropped connections, read
timeouts), then through roughgas.Client (which has no retry loop of its own).  The real-socket
cases (connection refused, a server that does not answer, one that starts late) are in
test_errors.py."""
from __future__ import annotations

import email.utils
import time
from datetime import datetime, timedelta, timezone
from typing import Any

import httpx
import pytest

import roughgas
from roughgas import APIError
from roughgas.transport import RetryTransport


class Script:
    """A MockTransport handler that plays ``answers`` in turn (a status, a (status, headers)
    pair, or an httpx exception class), then 200; records every attempt it receives."""

    def __init__(self, answers: list[Any]):
        self.answers = list(answers)
        self.attempts: list[tuple[str, bytes]] = []

    def __call__(self, request: httpx.Request) -> httpx.Response:
        self.attempts.append((request.method, request.read()))
        answer = self.answers.pop(0) if self.answers else 200
        if isinstance(answer, type) and issubclass(answer, Exception):
            raise answer("scripted failure", request=request)
        status, headers = answer if isinstance(answer, tuple) else (answer, {})
        return httpx.Response(status, headers=headers, json={"detail": f"status {status}"})


def scripted(answers: list[Any], **kw: Any) -> tuple[httpx.Client, Script]:
    script = Script(answers)
    kw.setdefault("backoff", 0.001)
    transport = RetryTransport(httpx.MockTransport(script), **kw)
    return httpx.Client(transport=transport, base_url="http://roughgas.test"), script


def test_503_with_retry_after_and_connection_errors_then_success():
    http, script = scripted([(503, {"Retry-After": "1"}), httpx.ConnectError,
                             httpx.ReadError, (503, {"Retry-After": "0"})])
    t0 = time.monotonic()
    response = http.get("/health")
    waited = time.monotonic() - t0
    assert response.status_code == 200 and len(script.attempts) == 5
    assert response.request.extensions["attempts"] == 5
    assert 1.0 <= waited < 5.0  # Retry-After: 1 was honoured, the backoff is milliseconds


def test_a_post_is_retried_only_when_it_cannot_have_acted():
    for answers in ([httpx.ConnectError, httpx.ConnectTimeout], [429, (429, {})]):
        http, script = scripted(answers)
        assert http.post("/sweeps", json={"eps": [0.9]}).status_code == 200
        assert [m for m, _ in script.attempts] == ["POST"] * 3
        assert all(body == b'{"eps":[0.9]}' for _, body in script.attempts)  # sent whole again
    for status in (500, 502, 503, 504):  # it may have acted: returned as it is
        http, script = scripted([(status, {"Retry-After": "0"})])
        assert http.post("/sweeps", json={}).status_code == status
        assert len(script.attempts) == 1
    for error in (httpx.ReadTimeout, httpx.ReadError, httpx.RemoteProtocolError,
                  httpx.WriteError):
        http, script = scripted([error])
        with pytest.raises(error):
            http.post("/sweeps", json={})
        assert len(script.attempts) == 1


def test_the_request_says_whether_it_is_idempotent():
    http, script = scripted([503, httpx.ReadTimeout])  # cancelling twice is cancelling once
    assert http.post("/sweeps/1/cancel", extensions={"idempotent": True}).status_code == 200
    assert len(script.attempts) == 3
    http, script = scripted([503])
    assert http.get("/x", extensions={"idempotent": False}).status_code == 503
    assert len(script.attempts) == 1


def test_retries_are_bounded():
    http, script = scripted([503] * 10, max_retries=3)
    response = http.get("/health")
    assert response.status_code == 503 and len(script.attempts) == 4  # the last answer
    http, script = scripted([httpx.ConnectError] * 10, max_retries=2)
    request = http.build_request("GET", "/health")
    with pytest.raises(httpx.ConnectError):
        http.send(request)
    assert len(script.attempts) == 3 and request.extensions["attempts"] == 3
    http, script = scripted([503], max_retries=0)
    assert http.get("/health").status_code == 503 and len(script.attempts) == 1


def test_client_errors_are_never_retried():
    for status in (400, 401, 404, 409, 413, 422):
        http, script = scripted([status])
        assert http.get("/jobs/1").status_code == status and len(script.attempts) == 1


def test_a_streamed_body_is_sent_again_whole():
    http, script = scripted([httpx.ConnectError])
    chunks = iter([b'{"eps":', b" [0.9]}"])
    assert http.post("/sweeps", content=chunks).status_code == 200
    assert [body for _, body in script.attempts] == [b'{"eps": [0.9]}'] * 2


def test_delays():
    t = RetryTransport(httpx.MockTransport(Script([])), backoff=0.5, max_backoff=4.0,
                       max_retry_after=30.0)
    for retry in range(1, 10):
        base = min(4.0, 0.5 * 2 ** (retry - 1))
        assert 0.75 * base <= t.delay(retry) <= 1.25 * base
    assert t.delay(1, httpx.Response(503, headers={"Retry-After": "7"})) == 7.0
    assert t.delay(1, httpx.Response(503, headers={"Retry-After": "3600"})) == 30.0  # capped
    soon = email.utils.format_datetime(datetime.now(timezone.utc) + timedelta(seconds=12),
                                       usegmt=True)
    assert 9.0 <= t.delay(1, httpx.Response(429, headers={"Retry-After": soon})) <= 12.0
    assert 0.375 <= t.delay(1, httpx.Response(503, headers={"Retry-After": "soon"})) <= 0.625


def test_a_long_retry_after_is_capped():
    http, script = scripted([(503, {"Retry-After": "3600"})], max_retry_after=0.2)
    t0 = time.monotonic()
    assert http.get("/health").status_code == 200
    assert 0.2 <= time.monotonic() - t0 < 3.0 and len(script.attempts) == 2


def test_the_client_retries_through_its_transport():
    script = Script([(503, {"Retry-After": "0"}), httpx.ConnectError])
    with roughgas.Client("http://roughgas.test", transport=httpx.MockTransport(script),
                         backoff=0.001) as c:
        assert c.request("GET", "/health").json() == {"detail": "status 200"}
        assert len(script.attempts) == 3
        script.answers = [503]
        with pytest.raises(APIError) as info:  # POST /sweeps: a second post, a second sweep
            c.request("POST", "/sweeps", json={})
        assert info.value.status == 503 and len(script.attempts) == 4
    with pytest.raises(ValueError):
        roughgas.Client(transport=httpx.MockTransport(script), http_client=httpx.Client())
