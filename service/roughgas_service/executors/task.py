"""The Dask task of a job: the local worker's run (runner.execute), on a Dask worker.

The dispatcher submits ``run_task(spec)`` with the key ``task_key(job id, attempts)``; the task
returns the job's ``JobResult`` (curves, histograms, snapshots, summary), which the dispatcher
stores.  Nothing here touches the database.

- Kernel version: a worker whose kernel differs from the job's refuses the task
  (``KernelVersionMismatch``, naming both versions and the worker).
- Progress: after a chunk (at most every CHECK_S, and always at the last stop) the task
  publishes ``{"key", "job", "tau", "collisions"}`` on Dask's pub/sub topic PROGRESS_TOPIC
  (``Worker.log_event``; the dispatcher reads it with ``Client.subscribe_topic``).
- Cancellation: at the same moments the task looks at the ``distributed.Event`` named
  ``cancel_event_name(key)``; once it is set, the task clears it and stops there (returns None).
  Stopping between chunks never changes a trajectory, and a job's keys are never reused after a
  cancellation (a cancelled job stays cancelled; a lost one comes back with attempts + 1).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from ..binding import kernel_version
from ..jobs import decode_params
from ..runner import Stopped, execute
from ..storage import JobResult

PROGRESS_TOPIC = "roughgas-progress"
#: progress reports and cancellation checks closer together than this are skipped
CHECK_S = 0.2


def task_key(job_id: int, attempt: int) -> str:
    """The Dask key of a job's attempt: a resubmission after a dispatcher restart (attempts
    unchanged) has the same key, a rerun after a lost worker a new one."""
    return f"roughgas-job-{int(job_id)}-{int(attempt)}"


def cancel_event_name(key: str) -> str:
    return f"roughgas-cancel-{key}"


class KernelVersionMismatch(RuntimeError):
    """This Dask worker's kernel is not the one the job asks for."""


@dataclass(frozen=True)
class TaskSpec:
    """What a Dask worker needs of a job (no database handle, no lease)."""
    job_id: int
    attempt: int
    params: dict[str, Any]       # the job's stored (canonical) parameters
    seed: int
    kernel_version: str
    chunk_s: float

    @property
    def key(self) -> str:
        return task_key(self.job_id, self.attempt)


class _Reporter:
    """``on_chunk`` of a Dask task: progress out, cancellation in, every CHECK_S at most."""

    def __init__(self, spec: TaskSpec):
        from distributed import Event, get_worker

        self.spec, self.worker = spec, get_worker()
        self.cancel = Event(cancel_event_name(spec.key))
        self._last = float("-inf")

    def __call__(self, tau: float, collisions: int, last: bool) -> None:
        now = time.monotonic()
        if not last and now - self._last < CHECK_S:
            return
        self._last = now
        self.worker.log_event(PROGRESS_TOPIC, {"key": self.spec.key, "job": self.spec.job_id,
                                               "tau": float(tau),
                                               "collisions": int(collisions)})
        if self.cancel.is_set():
            self.cancel.clear()
            raise Stopped("cancelled")


def run_task(spec: TaskSpec) -> JobResult | None:
    """Run the job on this Dask worker; None when it was cancelled (nothing to store)."""
    from distributed import get_worker

    address = get_worker().address
    mine = kernel_version()
    if spec.kernel_version != mine:
        raise KernelVersionMismatch(
            f"Dask worker {address} runs kernel {mine}, but job {spec.job_id} needs kernel "
            f"{spec.kernel_version}: run every Dask worker from the same roughgas installation "
            "as the dispatcher (the container image, or one venv on a shared file system)")
    started = time.time()
    try:
        result = execute(decode_params(spec.params), spec.seed, _Reporter(spec),
                         chunk_s=spec.chunk_s, worker=address)
    except Stopped:
        return None
    result.summary["run"].update({"executor": "dask", "task_started": started,
                                  "task_finished": time.time()})
    return result
