"""Executors: where the jobs of the queue run.

``local`` (the default) is worker.py: worker processes that each claim from the queue.  ``dask``
is this package: one ``roughgas-dispatcher`` process (dispatcher.py) claims jobs and runs each
as a Dask task (task.py) on a cluster from cluster.py (a running scheduler, a LocalCluster or a
dask-jobqueue cluster), and stores what the tasks return; status.py tells /health about it.
Both run the same job code (runner.py).
"""
