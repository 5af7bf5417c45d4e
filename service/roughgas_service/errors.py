"""The service's one error type for bad input: ``InputError`` names the field, says what is wrong
and what is allowed.

Models (cross-field checks and configured caps), the theory's argument checks and the kernel
binding's parameter check all raise it; the API turns it into the same body as pydantic's own
validation errors: ``{"detail": [{"field", "loc", "msg", "type", "allowed"}]}`` with status
``status`` (422 unless said otherwise).  No layer parses another layer's message text to find the
field: the raiser knows it and says it.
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
        return {"field": self.field, "loc": [self.field], "msg": str(self),
                "type": "value_error", "allowed": self.allowed}


def number_text(x: float) -> str:
    """A bound as an allowed range writes it: 1e+06, 0.523599, inf, integers in full."""
    if isinstance(x, int):
        return str(x)
    return ("inf" if x > 0 else "-inf") if x in (math.inf, -math.inf) else f"{x:g}"


def interval(lo: float, hi: float, lo_open: bool = False, hi_open: bool = False) -> str:
    """An allowed range as text: "[0, 1]", "(0, 1e+12]", "[0, inf)"."""
    return (f"{'(' if lo_open else '['}{number_text(lo)}, {number_text(hi)}"
            f"{')' if hi_open else ']'}")


__all__ = ["InputError", "interval", "number_text"]
