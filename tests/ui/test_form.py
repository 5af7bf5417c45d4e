"""The new-sweep form's fields (roughgas_service/ui/form.py) are read from the OpenAPI document:
one per property of the body of POST /sweeps, with the input kind, the default as typed and the
allowed range taken from the schema, so that a parameter added to the model becomes a field.
No browser needed.  (No ``from __future__ import annotations``: the routes below are built
from a model passed in, so their annotations must be evaluated where they are written.)"""
from typing import Annotated, Literal

from fastapi import FastAPI
from pydantic import Field

from roughgas_service.models import SweepRequest
from roughgas_service.ui.form import sweep_form_fields


def openapi_of(model: type) -> dict:
    app = FastAPI()

    @app.post("/sweeps")
    def create(request: model):  # type: ignore[valid-type]
        return {}

    return app.openapi()


def test_a_field_for_every_property_of_the_sweep_request():
    fields = sweep_form_fields(openapi_of(SweepRequest))
    assert [f.name for f in fields] == list(SweepRequest.model_fields)
    by = {f.name: f for f in fields}

    def hint(name: str, allowed: str) -> str:  # "description (allowed)", as the form shows it
        description = SweepRequest.model_fields[name].description
        return f"{description} ({allowed})" if description else allowed

    assert (by["eps"].kind, by["eps"].value, by["eps"].hint) == \
        ("list", "0.97", hint("eps", "comma-separated, each in [0, 1]"))
    assert by["mu"].hint == hint("mu", "comma-separated, each in [0, inf) or inf")
    assert by["beta0"].hint == hint("beta0", "comma-separated, each in (-1, 1]")
    assert by["histogram_taus"].value == ""
    assert (by["n_particles"].kind, by["n_particles"].value) == ("integer", "3250")
    assert by["n_particles"].hint.startswith(hint("n_particles", "integer in [2, ")[:-1])
    assert (by["volume_fraction"].kind, by["volume_fraction"].hint) == ("number", hint("volume_fraction", "(0, 0.524]"))
    assert by["t_c"].value == "1e-5" and by["tau_max"].value == "10000"
    assert by["priority"].hint == hint("priority", "integer in [-1000, 1000]")
    assert (by["tc_mode"].kind, by["tc_mode"].choices, by["tc_mode"].value) == \
        ("choice", ("smooth", "rough"), "smooth")
    assert by["force"].kind == "boolean" and by["force"].checked is False
    assert (by["label"].kind, by["label"].value, by["label"].hint) == \
        ("text", "", hint("label", "at most 200 characters"))


def test_a_parameter_added_to_the_model_becomes_a_field():
    """The form is made from the schema: the real grid axis ``method`` is a list field, and a
    parameter added to the model (``shape``, made up) is one more field with nothing else
    changed."""
    by = {f.name: f for f in sweep_form_fields(openapi_of(SweepRequest))}
    assert (by["method"].kind, by["method"].value) == ("list", "edmd")
    assert by["method"].hint.endswith("(comma-separated, each edmd or dsmc)")

    class WithShape(SweepRequest):
        shape: Annotated[list[Literal["sphere", "cube"]],
                         Field(description="particle shape")] = ["sphere"]

    fields = sweep_form_fields(openapi_of(WithShape))
    assert [f.name for f in fields][-1] == "shape"
    shape = fields[-1]
    assert (shape.kind, shape.value) == ("list", "sphere")
    assert shape.hint == "particle shape (comma-separated, each sphere or cube)"
