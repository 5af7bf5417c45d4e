"""NaN or infinity where they are not allowed are refused by the client before anything is sent:
``client.submit`` and ``roughgas submit`` (which goes through it) give the client's own
ValidationError (status None) naming the field, and the server sees no request."""
from __future__ import annotations

import math

import httpx
import pytest

import roughgas
from roughgas.cli import main

from .conftest import SMALL, TOKEN


class Recording(httpx.BaseTransport):
    def __init__(self) -> None:
        self.inner, self.paths = httpx.HTTPTransport(), []

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        self.paths.append(request.url.path)
        return self.inner.handle_request(request)

    def close(self) -> None:
        self.inner.close()


@pytest.mark.parametrize("bad, field", [({"eps": math.nan}, "eps"),
                                        ({"mu": math.nan}, "mu"),
                                        ({"mu": -math.inf}, "mu"),
                                        ({"q": math.inf}, "q"),
                                        ({"tau_max": math.inf}, "tau_max"),
                                        ({"histogram_taus": [1.0, math.nan]}, "histogram_taus"),
                                        ({"beta0": [0.5, math.inf]}, "beta0")])
def test_submit_refuses_non_finite_values_before_sending(server, bad, field):
    recording = Recording()
    with roughgas.Client(server.url, token=TOKEN, transport=recording) as c:
        with pytest.raises(roughgas.ValidationError) as info:
            c.submit(**{**SMALL, **bad})
    assert info.value.status is None and info.value.fields == [field]
    assert recording.paths == []  # nothing reached the server
    with roughgas.Client(server.url, token=TOKEN, transport=recording) as c:  # inf is a mu
        c.submit(eps=0.9, mu=math.inf, beta0=0.5, seed=71, **SMALL)
    assert recording.paths == ["/sweeps"]


def test_cli_refuses_nan_before_sending(server, capsys, monkeypatch):
    monkeypatch.setenv("ROUGHGAS_URL", server.url)
    monkeypatch.setenv("ROUGHGAS_API_TOKEN", TOKEN)
    with roughgas.Client(server.url) as c:
        before = c.pages("/sweeps", roughgas.models.SweepPage, limit=1).__next__().total
    for argv in (["--eps", "nan"], ["--mu=-inf"], ["--q", "inf"]):
        assert main(["submit", *argv, "--n-particles", "300"]) == 2
        err = capsys.readouterr().err
        assert "invalid parameters" in err and "HTTP" not in err
        assert argv[0].lstrip("-").split("=")[0] in err
    with roughgas.Client(server.url) as c:
        after = c.pages("/sweeps", roughgas.models.SweepPage, limit=1).__next__().total
    assert after == before
