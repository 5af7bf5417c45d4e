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
"""
__version__ = "0.1.0"

from .analysis import Band, Point  # noqa: E402
from .client import DEFAULT_URL, Client, TheoryAPI  # noqa: E402
from .errors import (APIError, AuthenticationError, ConflictError, ConnectionError,  # noqa: E402
                     NotFoundError, RoughgasError, TheoryUnavailableError, TimeoutError,
                     ValidationError)
from .sweep import (Asymptote, Critical, Histogram, PhaseDiagram, Result, Snapshot,  # noqa: E402
                    Sweep, TheoryCurve)
from .transport import RetryTransport  # noqa: E402

__all__ = ["Client", "TheoryAPI", "DEFAULT_URL", "Sweep", "Result", "Point", "Band",
           "TheoryCurve", "Critical",
           "Asymptote", "PhaseDiagram", "Histogram", "Snapshot", "RoughgasError", "APIError",
           "ValidationError", "AuthenticationError", "NotFoundError", "ConflictError",
           "ConnectionError", "TimeoutError", "TheoryUnavailableError", "RetryTransport",
           "__version__"]
