"""roughgas_service: the roughgas kernel as a Python object, a job queue and an HTTP service.

Layers (each imports only those before it): ``binding`` (cffi over libroughgas), ``theory`` (HCS
theory, pure), ``analysis`` (summary statistics, pure), ``settings``, ``storage`` (all SQL),
``models`` (pydantic request/response models), ``worker`` (``roughgas-worker``), ``api`` (FastAPI
routes) and ``server`` (``roughgas-server``: uvicorn plus supervised workers).
"""
__version__ = "0.1.0"
