"""roughgas: the Python client of the roughgas service.

Drive sweeps of the rough-sphere cooling kernel on a (local or remote) ``roughgas-server`` over
HTTP, and get numpy arrays, progress bars and plots against the HCS theory back::

    import roughgas

    with roughgas.Client("http://127.0.0.1:8000") as client:
        sweep = client.submit(eps=[0.9, 0.97], mu=0.092, beta0=0.44, replicas=4)
        sweep.wait(progress=True)
        for result in sweep.results():
            print(result.params["eps"], result.T[-1], result.R[-1])
        for point in sweep.points():       # replicas combined: mean, standard error, range
            print(point.label(), point.band("T").mean[-1], point.deviation("T").se[-1])
        sweep.plot(path="sweep.png")       # per point: band, both theories, residuals
        sweep.to_parquet("curves.parquet")  # or to_netcdf, curves(), to_xarray()
        print(client.theory.critical(eps=0.9, beta0=0.5))

The package depends on httpx, pydantic and numpy only; matplotlib (``[plot]``), pandas
(``[pandas]``), tqdm (``[progress]``), xarray (``[xarray]``), pyarrow (``[parquet]``) and
h5netcdf (``[netcdf]``) are optional (``[all]``).  It imports nothing from the service.
``import roughgas`` is quick: each name below is imported from its module when first used.
"""
__version__ = "0.1.0"

import importlib
import importlib.util
from typing import TYPE_CHECKING, Any

#: the public names, each imported from its module when first used (``roughgas.Client``, ``from
#: roughgas import Client``), so that ``import roughgas`` (and the ``roughgas`` command, whose
#: ``--help`` needs none of them) does not load httpx, pydantic and numpy up front
_EXPORTS = {
    "analysis": ("Band", "Point"),
    "client": ("Client", "TheoryAPI"),
    "defaults": ("DEFAULT_URL",),
    "errors": ("APIError", "AuthenticationError", "ConflictError", "ConnectionError",
               "NotFoundError", "RoughgasError", "TheoryUnavailableError", "TimeoutError",
               "ValidationError"),
    "sweep": ("Asymptote", "Critical", "Histogram", "PhaseDiagram", "Result", "Snapshot",
              "Sweep", "TheoryCurve"),
    "transport": ("RetryTransport",),
}
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}


def __getattr__(name: str) -> Any:
    """A public name from its module, or a submodule (``roughgas.models`` after a bare
    ``import roughgas``), imported at its first use."""
    if name in _MODULE_OF:
        value = getattr(importlib.import_module(f".{_MODULE_OF[name]}", __name__), name)
    elif not name.startswith("_") and importlib.util.find_spec(f".{name}", __name__):
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_MODULE_OF))


if TYPE_CHECKING:  # pragma: no cover  (what the names are, for type checkers and editors)
    from .analysis import Band, Point
    from .client import Client, TheoryAPI
    from .defaults import DEFAULT_URL
    from .errors import (APIError, AuthenticationError, ConflictError, ConnectionError,
                         NotFoundError, RoughgasError, TheoryUnavailableError, TimeoutError,
                         ValidationError)
    from .sweep import (Asymptote, Critical, Histogram, PhaseDiagram, Result, Snapshot, Sweep,
                        TheoryCurve)
    from .transport import RetryTransport

__all__ = [*_MODULE_OF, "__version__"]
