"""Where the dispatcher's Dask cluster comes from: exactly one of

- ``--dask-scheduler tcp://host:8786`` (ROUGHGAS_DASK_SCHEDULER): a running scheduler, started
  with ``dask scheduler`` and ``dask worker`` as Dask users do;
- ``--dask-cluster local``: a ``distributed.LocalCluster`` of --max-workers one-thread worker
  processes on this machine;
- ``--dask-cluster jobqueue``: a dask-jobqueue cluster of the class ROUGHGAS_DASK_JOBQUEUE
  (slurm, pbs, sge, lsf, htcondor, moab, oar, or local: dask-jobqueue's stand-in that runs the
  "batch jobs" as local processes), every setting from the user's Dask configuration
  (``jobqueue.yaml``: cores, memory, queue, walltime, ...), scaled adaptively between
  --min-workers and --max-workers.

A cluster started here sets Dask's ``distributed.scheduler.allowed-failures`` to 0: a task lost
with its worker is reported (KilledWorker) instead of rerun by Dask, and the dispatcher counts
the attempt.  A scheduler started by hand should get the same setting
(``DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=0``); the dispatcher warns when it has not.
"""
from __future__ import annotations

import importlib
import logging
from typing import Any

from ..errors import InputError
from ..settings import Settings

log = logging.getLogger("roughgas.dispatcher")

#: ROUGHGAS_DASK_JOBQUEUE -> (module, class) of dask-jobqueue
JOBQUEUE_CLASSES = {
    "slurm": ("dask_jobqueue", "SLURMCluster"), "pbs": ("dask_jobqueue", "PBSCluster"),
    "sge": ("dask_jobqueue", "SGECluster"), "lsf": ("dask_jobqueue", "LSFCluster"),
    "htcondor": ("dask_jobqueue", "HTCondorCluster"), "moab": ("dask_jobqueue", "MoabCluster"),
    "oar": ("dask_jobqueue", "OARCluster"), "local": ("dask_jobqueue.local", "LocalCluster"),
}
#: Dask configuration of the clusters started here
NO_DASK_RETRIES = {"distributed.scheduler.allowed-failures": 0}


def jobqueue_cluster(settings: Settings) -> Any:
    """The dask-jobqueue cluster named by settings.dask_jobqueue, configured by the Dask
    configuration alone (``jobqueue.<name>.*``), not yet scaled."""
    import dask

    module, name = JOBQUEUE_CLASSES[settings.dask_jobqueue]
    cls = getattr(importlib.import_module(module), name)
    with dask.config.set(NO_DASK_RETRIES):
        return cls()


def local_cluster(settings: Settings) -> Any:
    import dask
    from distributed import LocalCluster

    with dask.config.set(NO_DASK_RETRIES):
        return LocalCluster(n_workers=settings.max_workers, threads_per_worker=1,
                            processes=True, host="127.0.0.1")


class ClusterSource:
    """Opens clients to the cluster the settings name; starts it first (once) when it is ours,
    and closes it with ``close``."""

    def __init__(self, settings: Settings):
        if settings.dask_scheduler and settings.dask_cluster:
            raise InputError("dask_scheduler", "give a scheduler address or a cluster to start "
                             f"(dask_cluster = {settings.dask_cluster}), not both")
        if not settings.dask_scheduler and not settings.dask_cluster:
            raise InputError("dask_scheduler", "the Dask executor needs a cluster",
                             allowed="a scheduler address (tcp://host:port) or dask_cluster "
                             "local | jobqueue")
        if settings.dask_cluster == "jobqueue" and settings.min_workers > settings.max_workers:
            raise InputError("min_workers", f"{settings.min_workers} exceeds max_workers "
                             f"({settings.max_workers})", allowed=f"0 .. {settings.max_workers}")
        self.settings = settings
        self.cluster: Any = None

    @property
    def name(self) -> str:
        """The scheduler address given, or "local" / "jobqueue:<class>"."""
        s = self.settings
        if s.dask_scheduler:
            return s.dask_scheduler
        return "local" if s.dask_cluster == "local" else f"jobqueue:{s.dask_jobqueue}"

    @property
    def adaptive(self) -> bool:
        """Whether the cluster grows with the tasks it is given (so submit before it has
        workers)."""
        return self.settings.dask_cluster == "jobqueue"

    @property
    def owns_scheduler(self) -> bool:
        return self.settings.dask_cluster is not None

    def address(self) -> str:
        if self.settings.dask_scheduler:
            return self.settings.dask_scheduler
        if self.cluster is None:
            log.info("starting the Dask cluster: %s", self.name)
            if self.settings.dask_cluster == "local":
                self.cluster = local_cluster(self.settings)
            else:
                self.cluster = jobqueue_cluster(self.settings)
                self.cluster.adapt(minimum=self.settings.min_workers,
                                   maximum=self.settings.max_workers)
        return self.cluster.scheduler_address

    def connect(self) -> Any:
        """A new ``distributed.Client`` (OSError or TimeoutError when the scheduler does not
        answer within dask_timeout_s)."""
        from distributed import Client

        return Client(self.address(), timeout=self.settings.dask_timeout_s,
                      set_as_default=False)

    def close(self) -> None:
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None
