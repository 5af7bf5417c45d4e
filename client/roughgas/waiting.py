"""Waiting for a sweep: polling that survives a restart of the server, and its progress line.

:class:`Poller` reads the sweep with one request per poll and never more than about one request
per second: the interval starts at ``poll_interval`` (1 s), grows by 1.5 up to ``max_interval``
while nothing changes and goes back to the start when something does.  The poll's request is
sent without the transport's retries (they would add requests and their own pauses); instead a
poll that finds the server unreachable (no connection, no answer in time, or 502/503/504) is
said once (on stderr, or above the progress bar) with the fact that the sweep goes on on the
server, and the poller keeps trying, with the interval doubling up to ``max_interval``, until
the server answers again (said once as well) or the wait's own ``timeout`` runs out.

:class:`ProgressBar` shows, from the sweep's status alone (no request of its own): the jobs
done of the total, the server's sweep progress (finished jobs plus the log-time progress,
ln(1 + tau)/ln(1 + tau_max), of the running ones: "tau reached of tau_max" as one fraction), and
an estimate of the time left from how fast that fraction grew during the wait.
"""
from __future__ import annotations

import sys
import time
import warnings
from typing import TYPE_CHECKING, Callable, Iterator

from .errors import APIError, ConnectionError, TimeoutError
from .models import SweepOut

if TYPE_CHECKING:  # pragma: no cover
    from .sweep import Sweep

__all__ = ["Poller", "ProgressBar", "UNREACHABLE_STATUSES", "format_duration"]

#: answers that mean "the server (or the storage behind it) is not there right now"
UNREACHABLE_STATUSES = frozenset({502, 503, 504})


def _unreachable(exc: Exception) -> bool:
    if isinstance(exc, (ConnectionError, TimeoutError)):
        return True
    return isinstance(exc, APIError) and exc.status in UNREACHABLE_STATUSES


def format_duration(seconds: float) -> str:
    """12s, 3m05s, 2h10m."""
    s = max(0, int(round(seconds)))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{(s % 3600) // 60:02d}m"


class Poller:
    """Polls a sweep until it is finished (see the module docstring)."""

    def __init__(self, sweep: "Sweep", timeout: float | None = None,
                 poll_interval: float = 1.0, max_interval: float = 10.0,
                 say: Callable[[str], None] | None = None):
        if poll_interval <= 0 or max_interval < poll_interval:
            raise ValueError("need 0 < poll_interval <= max_interval")
        self.sweep, self.timeout = sweep, timeout
        self.poll_interval, self.max_interval = poll_interval, max_interval
        self.say = say or (lambda text: print(text, file=sys.stderr, flush=True))
        self.down_since: float | None = None
        self.requests = 0

    def _read(self) -> SweepOut | None:
        """One request; None when the server is unreachable (said once per outage)."""
        self.requests += 1
        url = self.sweep._client.url
        try:
            status = self.sweep.refresh(retries=0)
        except (APIError, ConnectionError, TimeoutError) as exc:
            if not _unreachable(exc):
                raise
            if self.down_since is None:
                self.down_since = time.monotonic()
                until = (f"for up to {format_duration(self.timeout)} in all"
                         if self.timeout is not None else "until it answers")
                self.say(f"roughgas: the server at {url} is unreachable ({exc}); sweep "
                         f"{self.sweep.id} goes on there; still waiting, {until}")
            return None
        if self.down_since is not None:
            gone = time.monotonic() - self.down_since
            self.say(f"roughgas: the server at {url} answers again (after "
                     f"{format_duration(gone)}); waiting for sweep {self.sweep.id} goes on")
            self.down_since = None
        return status

    def __iter__(self) -> Iterator[SweepOut]:
        """Every status read, until the sweep is finished; TimeoutError after ``timeout``."""
        start = time.monotonic()
        interval = self.poll_interval
        last: tuple | None = None
        while True:
            status = self._read()
            if status is not None:
                yield status
                if self.sweep.finished:
                    return
                key = (tuple(status.counts.model_dump().values()), status.progress)
                interval = (self.poll_interval if key != last
                            else min(self.max_interval, interval * 1.5))
                last = key
            else:
                interval = min(self.max_interval, max(self.poll_interval, interval * 2))
            if self.timeout is not None:
                left = self.timeout - (time.monotonic() - start)
                if left <= 0:
                    raise TimeoutError(self._timeout_text(status))
                interval = min(interval, left)
            time.sleep(interval)

    def _timeout_text(self, status: SweepOut | None) -> str:
        done = (f"{status.counts.done}/{status.n_jobs} done" if status is not None
                else "the server unreachable at the end")
        return (f"sweep {self.sweep.id} not finished after {self.timeout:g}s ({done}); it "
                "goes on on the server")


class ProgressBar:
    """tqdm over a sweep's jobs (text lines on stderr without tqdm); see the module
    docstring for what it shows."""

    def __init__(self, sweep: "Sweep"):
        self.sweep = sweep
        self.tau_max = float(sweep.status.spec.get("tau_max", 0.0) or 0.0)
        self._first: tuple[float, float] | None = None
        self._last_shown: tuple | None = None
        try:
            from tqdm.auto import tqdm
        except ImportError:
            warnings.warn("no progress bar: tqdm is not installed (pip install "
                          "'roughgas[progress]'); printing progress lines instead", stacklevel=3)
            self.bar = None
        else:
            self.bar = tqdm(total=sweep.n_jobs, desc=f"sweep {sweep.id}", unit="job",
                            bar_format="{l_bar}{bar}| {n:.1f}/{total_fmt} jobs "
                                       "[{elapsed}{postfix}]")

    def say(self, text: str) -> None:
        """A message above the bar (or a line on stderr)."""
        if self.bar is not None:
            self.bar.write(text, file=sys.stderr)
        else:
            print(text, file=sys.stderr, flush=True)

    def time_left(self, progress: float, now: float) -> str:
        """The time left at the rate the progress grew since the first status seen."""
        if progress >= 1.0:
            return "0s left"
        if self._first is None:
            self._first = (now, progress)
        t0, p0 = self._first
        if progress <= p0 or now <= t0:
            return "time left unknown"
        rate = (progress - p0) / (now - t0)
        return f"about {format_duration((1.0 - progress) / rate)} left"

    def text(self, status: SweepOut, now: float | None = None) -> str:
        c = status.counts
        progress = float(status.progress)
        text = f"done {c.done}, running {c.running}, queued {c.queued}"
        if c.failed or c.cancelled:
            text += f", failed {c.failed}, cancelled {c.cancelled}"
        text += f" | tau reached {100 * progress:.0f}% of {self.tau_max:g} (log scale)"
        return text + " | " + self.time_left(progress, time.monotonic() if now is None else now)

    def update(self, status: SweepOut) -> None:
        text = self.text(status)
        n = round(float(status.progress) * status.n_jobs, 3)
        if self.bar is not None:
            self.bar.n = min(n, float(status.n_jobs))
            self.bar.set_postfix_str(text, refresh=False)
            self.bar.refresh()
        else:  # a line when the jobs or the progress changed, not for every new estimate
            shown = (tuple(status.counts.model_dump().values()), status.progress)
            if shown != self._last_shown:
                print(f"sweep {status.id}: {n:.1f}/{status.n_jobs} jobs, {text}",
                      file=sys.stderr, flush=True)
                self._last_shown = shown

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
