"""The client's one encoder of non-finite floats, in both directions.

JSON has no infinity and no NaN.  The server writes an infinite float as the string ``"inf"`` or
``"-inf"`` and NaN as ``null``; a request field that allows an infinity (``mu``: perfectly rough
spheres) takes ``"inf"``.  Every place of the client that reads or writes such a value (the
models, the results, the CLI's JSON, CSV and tables) goes through these functions:

* :func:`decode_float`: one float as the server wrote it: ``"inf"``, ``"-inf"``, ``"nan"`` or
  ``null`` (NaN) become floats, numbers stay numbers;
* :func:`decode`: nested data (a job's parameters, its summary): strings naming an infinity
  become floats; ``null`` stays ``None`` there (in a dict it means "no value", not NaN);
* :func:`encode_float`: a float to JSON: ``inf`` -> ``"inf"``, ``-inf`` -> ``"-inf"``, NaN ->
  ``None``;
* :func:`encode`: nested data (numpy arrays and scalars included) to JSON-ready Python.

``decode_float(encode_float(x))`` gives ``x`` back for every float, NaN included.
"""
from __future__ import annotations

import math
from typing import Any

__all__ = ["INFINITIES", "decode_float", "decode", "encode_float", "encode", "plain"]

#: the spellings of an infinity the client reads (case-insensitive, surrounding blanks ignored)
INFINITIES: dict[str, float] = {"inf": math.inf, "+inf": math.inf, "infinity": math.inf,
                                "+infinity": math.inf, "-inf": -math.inf,
                                "-infinity": -math.inf}


def _infinity(text: str) -> float | None:
    return INFINITIES.get(text.strip().lower())


def plain(value: Any) -> Any:
    """numpy arrays and scalars as Python lists and numbers; anything else unchanged."""
    return value.tolist() if hasattr(value, "tolist") else value


def decode_float(value: Any) -> Any:
    """A float as the server writes it: ``"inf"``/``"-inf"``/``"nan"`` and ``None`` (NaN)
    become floats; any other value is returned unchanged (for the model to validate)."""
    if value is None:
        return math.nan
    if isinstance(value, str):
        if value.strip().lower() == "nan":
            return math.nan
        infinite = _infinity(value)
        if infinite is not None:
            return infinite
    return value


def decode(value: Any) -> Any:
    """Nested data from the server with every string naming an infinity as a float."""
    if isinstance(value, str):
        infinite = _infinity(value)
        return value if infinite is None else infinite
    if isinstance(value, dict):
        return {k: decode(v) for k, v in value.items()}
    if isinstance(value, list):
        return [decode(v) for v in value]
    return value


def encode_float(value: float) -> float | str | None:
    """A float for JSON: ``"inf"``, ``"-inf"``, ``None`` for NaN, else the float itself."""
    if math.isfinite(value):
        return value
    if math.isnan(value):
        return None
    return "inf" if value > 0 else "-inf"


def encode(value: Any) -> Any:
    """Nested data as JSON-ready Python: non-finite floats encoded (:func:`encode_float`),
    numpy arrays and scalars as lists and numbers, tuples as lists."""
    value = plain(value)
    if isinstance(value, float):
        return encode_float(value)
    if isinstance(value, dict):
        return {k: encode(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [encode(v) for v in value]
    return value
