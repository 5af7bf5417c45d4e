"""Command-line flags generated from a request model's fields, the way ``roughgas-server``'s
flags come from its Settings.

Every field becomes one flag, named after it (``beta_min`` -> ``--beta-min``) and typed after it:
an int or a float takes one number (a float also takes ``inf`` and ``nan``, which the model
then accepts or refuses), a Literal gives the choices, a list takes one value or several (of its
choices, for a list of Literals), a bool is a switch.  Its help is the field's description, what
the server allows and the server's default (unless that is None), separated by semicolons.  A
flag left out is None, so only the values given are sent and the server's defaults apply to the
rest.  Adding a field to the model adds its flag.
"""
from __future__ import annotations

import argparse
import typing
from typing import Any, Iterable, Literal

from pydantic import BaseModel
from pydantic.fields import FieldInfo

from .models import allowed, list_item

__all__ = ["add_flags", "flag_name", "given"]


def flag_name(field: str) -> str:
    """The flag of a field: ``beta_min`` -> ``--beta-min``."""
    return "--" + field.replace("_", "-")


def add_flags(parser: argparse.ArgumentParser | argparse._ArgumentGroup,
              model: type[BaseModel], names: Iterable[str] | None = None,
              required: Iterable[str] = ()) -> None:
    """Add one flag per field of ``model`` (or per field in ``names``) to ``parser``; the
    fields in ``required`` must be given (their help shows no default)."""
    must = set(required)
    for name in (names if names is not None else model.model_fields):
        kind = _kind(model.model_fields[name])
        parser.add_argument(flag_name(name), dest=name, default=None, required=name in must,
                            help=_help(model, name, kind, name in must), **kind)


def given(args: argparse.Namespace, model: type[BaseModel]) -> dict[str, Any]:
    """The fields of ``model`` given on the command line, by name."""
    return {name: getattr(args, name) for name in model.model_fields
            if getattr(args, name, None) is not None}


def _scalar(annotation: Any) -> type:
    while typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    return annotation if annotation in (int, float) else str


def _kind(field: FieldInfo) -> dict[str, Any]:
    """argparse keywords for a field's type."""
    annotation = field.annotation
    item = list_item(annotation)
    if item is not None and typing.get_origin(item) is Literal:
        return {"choices": list(typing.get_args(item)), "nargs": "+"}
    if item is not None:
        return {"type": _scalar(item), "nargs": "+"}
    if annotation is bool:
        return {"action": "store_true"}
    options = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) is not Literal and len(options) == 1:
        annotation = options[0]  # Optional[X] -> X
    if typing.get_origin(annotation) is Literal:
        return {"choices": list(typing.get_args(annotation))}
    return {"type": _scalar(annotation)}


def _show(value: Any) -> str:
    if isinstance(value, list):
        return " ".join(_show(v) for v in value) if value else "none"
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, float):
        return f"{value:g}"
    return "none" if value is None else str(value)


def _help(model: type[BaseModel], name: str, kind: dict[str, Any], required: bool) -> str:
    field = model.model_fields[name]
    notes = []
    if "choices" not in kind and "action" not in kind:  # argparse shows those itself
        notes.append(allowed(model, name))
    if not required and field.default is not None:  # None: not sent (no filter, no label)
        notes.append(f"default {_show(field.default)}")
    return "; ".join(n for n in [field.description or name, *notes] if n).replace("%", "%%")
