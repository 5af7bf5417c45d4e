"""The service's error types: ``InputError`` (bad input) names the field, says what is wrong and
what is allowed; ``Overloaded`` says the server will not start more work of a kind now.

Models (cross-field checks and configured caps), the theory's argument checks and the kernel
binding's parameter check all raise it; the API turns it into the same body as pydantic's own
validation errors: ``{"detail": [{"field", "loc", "msg", "type", "allowed"}]}`` with status
``status`` (422 unless said otherwise).  No layer parses another layer's message text to find the
field: the raiser knows it and says it.  ``problem`` is that body's one entry, for every error
the API answers with it (401, 404, 413, 422, 503).
"""
from __future__ import annotations

import math


class InputError(ValueError):
    """Bad input for ``field``: ``message`` says what is wrong, ``allowed`` what is accepted
    (for example "[0, 1]"; None when the field's documented range says it all).

    The text (``str``, and ``msg`` of the problem) is "field: message" ("eps: must be in [0, 1],
    got 2"); a message that is already a sentence about the field, beginning with its name
    ("eps must be in [0, 1], got 2", as the theory's checks say it), is the text as it is."""

    def __init__(self, field: str, message: str, allowed: str | None = None, status: int = 422):
        self.field, self.message, self.allowed, self.status = field, message, allowed, status
        about_field = message.startswith((f"{field} ", f"{field}:"))
        super().__init__(message if about_field else f"{field}: {message}")

    def problem(self) -> dict[str, object]:
        """The error as one entry of a 422 body's ``detail`` list."""
        return problem(self.field, str(self), allowed=self.allowed)


class Overloaded(Exception):
    """The server runs as many requests of a kind (``what``) as it allows already: the API
    answers 503 with ``Retry-After: retry_after_s`` at once instead of queueing the request."""

    def __init__(self, what: str, limit: int, setting: str, retry_after_s: int = 1):
        self.what, self.limit, self.setting, self.retry_after_s = what, limit, setting, retry_after_s
        super().__init__(f"the server computes at most {limit} {what} at a time "
                         f"(ROUGHGAS_{setting}) and is at that limit: retry in {retry_after_s} s")


def problem(field: str, msg: str, kind: str = "value_error", allowed: str | None = None,
            loc: list[str] | None = None) -> dict[str, object]:
    """One entry of an error body's ``detail``: ``{"field", "loc", "msg", "type", "allowed"}``
    (``loc`` defaults to [field])."""
    return {"field": field, "loc": loc or [field], "msg": msg, "type": kind, "allowed": allowed}


def number_text(x: float) -> str:
    """A bound as an allowed range writes it: 1e+06, 0.523599, inf, integers in full."""
    if isinstance(x, int):
        return str(x)
    return ("inf" if x > 0 else "-inf") if x in (math.inf, -math.inf) else f"{x:g}"


def interval(lo: float, hi: float, lo_open: bool = False, hi_open: bool = False) -> str:
    """An allowed range as text: "[0, 1]", "(0, 1e+12]", "[0, inf)"."""
    return (f"{'(' if lo_open else '['}{number_text(lo)}, {number_text(hi)}"
            f"{')' if hi_open else ']'}")


__all__ = ["InputError", "Overloaded", "problem", "interval", "number_text"]
