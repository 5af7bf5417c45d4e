"""roughgas_service: the roughgas kernel as a Python object, a job queue and an HTTP service.

Layers (each imports only those before it): ``binding`` (cffi over libroughgas), ``theory`` (HCS
theory, pure), ``analysis`` (summary statistics, pure), ``settings``, ``storage`` (all SQL),
``models`` (pydantic request/response models), ``runner`` (one job's run through the kernel),
``worker`` (``roughgas-worker``), ``executors`` (``roughgas-dispatcher``: the jobs on a Dask
cluster), ``api`` (FastAPI routes) and ``server`` (``roughgas-server``: uvicorn plus supervised
workers or a dispatcher).
"""
__version__ = "0.1.0"
