"""The fields of the new-sweep form, read from the API's own OpenAPI document.

``sweep_form_fields(openapi)`` walks the request-body schema of ``POST /sweeps`` (the document
``/openapi.json`` serves, so a parameter added to ``SweepRequest`` becomes a field) and describes
each property as a ``FormField``: its input kind, the default as it is typed, and the allowed
range as a hint.  The form validates nothing itself: the browser sends what was typed and shows
the API's 422 messages beside the fields they name.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

Kind = Literal["list", "number", "integer", "boolean", "choice", "text"]


@dataclass(frozen=True)
class FormField:
    """One input of the form: ``name`` is the request's field name."""

    name: str
    kind: Kind
    value: str
    hint: str
    choices: tuple[str, ...] = ()
    checked: bool = False


def _resolve(openapi: dict[str, Any], schema: dict[str, Any]) -> dict[str, Any]:
    """The schema itself, or the component a local ``$ref`` points to."""
    ref = schema.get("$ref")
    if ref is None:
        return schema
    node: Any = openapi
    for part in ref.removeprefix("#/").split("/"):
        node = node[part]
    return _resolve(openapi, node)


def _exponent(text: str) -> str:
    """1e-05 -> 1e-5, 2.68e+08 -> 2.68e8 (the dashboard's way of writing numbers)."""
    mantissa, e, power = text.partition("e")
    return f"{mantissa}e{int(power)}" if e else text


def _number(x: Any) -> str:
    """A default as a person types it, exact to 12 digits (1e-5, 10000, 0.101)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return str(x)
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return _exponent(f"{x:.12g}")


def _bound(x: float) -> str:
    """A bound to 3 significant digits, in exponent notation below 1e-3 and from 1e4 on."""
    if x != 0 and not 1e-3 <= abs(x) < 1e4:
        mantissa, _, power = f"{x:.2e}".partition("e")
        return f"{mantissa.rstrip('0').rstrip('.')}e{int(power)}"
    rounded = float(f"{x:.3g}")
    return str(int(rounded)) if rounded.is_integer() else repr(rounded)


def _range(schema: dict[str, Any]) -> str:
    """The interval a number schema allows, e.g. "(-1, 1]", or "" when it has no bounds."""
    lo, hi = schema.get("exclusiveMinimum"), schema.get("exclusiveMaximum")
    left = "(" if lo is not None else "["
    right = ")" if hi is not None else "]"
    lo = lo if lo is not None else schema.get("minimum")
    hi = hi if hi is not None else schema.get("maximum")
    if lo is None and hi is None:
        return ""
    low = f"{left}{_bound(lo)}" if lo is not None else "(-inf"
    high = f"{_bound(hi)}{right}" if hi is not None else "inf)"
    return f"{low}, {high}"


def _variants(schema: dict[str, Any]) -> list[dict[str, Any]]:
    """The alternatives of an ``anyOf`` (or the schema alone), ``null`` left out."""
    return [s for s in schema.get("anyOf", [schema]) if s.get("type") != "null"]


def _value_hint(schema: dict[str, Any]) -> str:
    """What one value may be: its range, "or inf" for the string "inf", a text's length."""
    parts = []
    for s in _variants(schema):
        if "enum" in s:
            parts.append(" or ".join(str(c) for c in s["enum"]))
        elif "const" in s:
            parts.append(f"or {s['const']}")
        elif s.get("type") == "string" and "maxLength" in s:
            parts.append(f"at most {s['maxLength']} characters")
        elif s.get("type") in ("number", "integer"):
            text = _range(s)
            parts.append(("integer in " + text if s["type"] == "integer" else text) if text
                         else s["type"])
    return " ".join(p for p in parts if p)


def _kind(schema: dict[str, Any]) -> Kind:
    if "enum" in schema:
        return "choice"
    kind = _variants(schema)[0].get("type", "string")
    return {"array": "list", "boolean": "boolean", "integer": "integer",
            "number": "number"}.get(kind, "text")


def _field(openapi: dict[str, Any], name: str, prop: dict[str, Any]) -> FormField:
    prop = _resolve(openapi, prop)
    kind = _kind(prop)
    default = prop.get("default")
    if kind == "list":
        each = _value_hint(_resolve(openapi, prop.get("items", {})))
        hint = "comma-separated" + (f", each {'in ' if each[:1] in '[(' else ''}{each}"
                                    if each else "")
        value = ", ".join(_number(v) for v in default or [])
    else:
        hint = _value_hint(prop)
        value = "" if default is None or kind == "boolean" else _number(default)
    if prop.get("description"):
        hint = f"{prop['description']} ({hint})" if hint else prop["description"]
    return FormField(name=name, kind=kind, value=value, hint=hint,
                     choices=tuple(str(c) for c in prop.get("enum", ())),
                     checked=bool(default) if kind == "boolean" else False)


def sweep_form_fields(openapi: dict[str, Any], path: str = "/sweeps") -> list[FormField]:
    """The form's fields, one per property of the JSON body of ``POST path``, in schema order."""
    body = openapi["paths"][path]["post"]["requestBody"]["content"]["application/json"]
    schema = _resolve(openapi, body["schema"])
    return [_field(openapi, name, prop) for name, prop in schema.get("properties", {}).items()]
