"""Waiting that survives a restart: ``roughgas wait`` while the server is killed (SIGKILL of the
server and its workers) and restarted on the same port and database, and the wait finishing;
the request rate of a waiting client (one request per poll, at most about one a second), with
the server up and with it unreachable; the progress line (jobs, tau reached, time left)."""
from __future__ import annotations

import subprocess
import threading
import time

import httpx
import pytest

import roughgas
from roughgas.models import SweepOut
from roughgas.waiting import ProgressBar, format_duration

from .conftest import BIN, TOKEN

#: jobs of a few seconds each (smooth, nearly elastic: they keep colliding), 4 on 2 workers
STEADY = {"n_particles": 500, "eps": [0.999, 0.9985, 0.998, 0.9975], "mu": 0.0, "beta0": 0.5,
          "tau_max": 1e5, "samples": 30, "equilibration": 20.0}


class CountingTransport(httpx.BaseTransport):
    """The real HTTP transport, noting the time and path of every request it sends."""

    def __init__(self) -> None:
        self.inner = httpx.HTTPTransport()
        self.sent: list[tuple[float, str]] = []
        self.lock = threading.Lock()

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        with self.lock:
            self.sent.append((time.monotonic(), request.url.path))
        return self.inner.handle_request(request)

    def close(self) -> None:
        self.inner.close()


def test_wait_rides_out_a_killed_and_restarted_server(make_server, tmp_path, waiter):
    db = tmp_path / "restart.db"
    srv = make_server(db=db, workers=2, lease_s=2.0, token=TOKEN).start()
    with roughgas.Client(srv.url, token=TOKEN) as c:
        sweep = c.submit(seed=3, **STEADY)
        waiter(lambda: sweep.refresh().counts.running >= 1, 60, 0.1, "a running job")
    wait = subprocess.Popen([str(BIN / "roughgas"), "--url", srv.url, "wait", str(sweep.id),
                             "--wait-timeout", "300"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(2.0)  # the wait has polled a running sweep
        assert wait.poll() is None
        srv.kill_group()  # SIGKILL: server and workers, mid-job
        time.sleep(4.0)  # the waiting client finds nobody
        assert wait.poll() is None, wait.communicate()
        srv2 = make_server(db=db, port=srv.port, workers=2, lease_s=2.0, token=TOKEN).start()
        out, err = wait.communicate(timeout=300)
    finally:
        if wait.poll() is None:
            wait.kill()
    assert wait.returncode == 0, err
    assert out.startswith(f"sweep {sweep.id}: done, 4 jobs"), out
    assert err.count("is unreachable") == 1, err  # said once, not once per poll
    assert "goes on there; still waiting, for up to 5m00s in all" in err
    assert err.count("answers again") == 1 and err.index("unreachable") < err.index("again")
    assert "4.0/4 jobs" in err and "tau reached 100% of 100000" in err
    with roughgas.Client(srv2.url) as c:
        assert c.sweep(sweep.id).status.counts.done == 4


def test_a_waiting_client_sends_one_request_per_poll_at_most_one_a_second(server,
                                                                          long_params):
    counting = CountingTransport()
    with roughgas.Client(server.url, token=TOKEN, transport=counting) as c:
        sweep = c.submit(seed=83, **long_params)
        try:
            counting.sent.clear()
            start = time.monotonic()
            with pytest.raises(roughgas.TimeoutError, match="goes on on the server"):
                sweep.wait(progress=True, timeout=8.0)
            elapsed = time.monotonic() - start
            sent = list(counting.sent)
        finally:
            sweep.cancel()
    assert {p for _, p in sent} == {f"/sweeps/{sweep.id}"}  # the progress line: no request
    rate = len(sent) / elapsed
    assert 3 <= len(sent) and rate <= 1.2, (len(sent), elapsed)
    gaps = [b - a for (a, _), (b, _) in zip(sent, sent[1:])]
    assert min(gaps[:-1]) >= 0.9  # one a second at most (the last poll: at the timeout)


def test_an_unreachable_server_is_polled_with_backoff_and_said_once(server, client, port,
                                                                    capsys):
    status = client.submit(eps=0.9, mu=0.2, beta0=0.5, seed=84, n_particles=300,
                           tau_max=50.0, samples=24, equilibration=20.0).status
    counting = CountingTransport()
    with roughgas.Client(f"http://127.0.0.1:{port}", transport=counting) as gone:
        sweep = roughgas.Sweep(gone, status)
        start = time.monotonic()
        with pytest.raises(roughgas.TimeoutError, match="unreachable at the end"):
            sweep.wait(progress=False, timeout=8.0)
        elapsed = time.monotonic() - start
    # polls at 0, 2, 6 and 8 s (the interval doubling, cut at the timeout), no retries on top
    assert 3 <= len(counting.sent) <= 5 and len(counting.sent) / elapsed <= 1.0
    err = capsys.readouterr().err
    assert err.count("is unreachable") == 1 and f"sweep {status.id} goes on there" in err


def _status(done: int, running: int, progress: float) -> SweepOut:
    return SweepOut(id=5, label=None, state="running", n_jobs=4,
                    counts={"queued": 4 - done - running, "running": running, "done": done},
                    progress=progress, seed=1, priority=0, cancelled=False, created_at=0.0,
                    spec={"tau_max": 1e4})


def test_progress_line_reads_jobs_tau_fraction_and_time_left(monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "tqdm.auto", None)
    with pytest.warns(UserWarning, match="tqdm"):
        bar = ProgressBar(roughgas.Sweep(None, _status(0, 2, 0.0)))
    first = bar.text(_status(1, 2, 0.2), now=100.0)
    assert first == ("done 1, running 2, queued 1 | tau reached 20% of 10000 (log scale) | "
                     "time left unknown")
    # 0.2 -> 0.4 in 10 s: 0.02 a second, 0.6 to go: 30 s
    assert bar.text(_status(1, 2, 0.4), now=110.0).endswith("| about 30s left")
    assert bar.text(_status(4, 0, 1.0), now=120.0).endswith("| 0s left")
    assert [format_duration(s) for s in (5, 185, 7800)] == ["5s", "3m05s", "2h10m"]
