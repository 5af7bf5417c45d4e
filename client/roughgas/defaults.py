"""The client's defaults that need no dependency: the server's URL and the theories.

They live here, apart from the modules that use them (:mod:`roughgas.client`,
:mod:`roughgas.analysis`, which re-export them), so that ``roughgas --help`` can name them
without loading httpx, pydantic or numpy.
"""
from __future__ import annotations

__all__ = ["DEFAULT_URL", "THEORIES", "DEFAULT_THEORY"]

#: the server when neither ``url=`` (``--url``) nor $ROUGHGAS_URL says another
DEFAULT_URL = "http://127.0.0.1:8000"
#: the theories the server computes beside every curve; the default first
THEORIES = ("consistent", "paper")
DEFAULT_THEORY = "consistent"
