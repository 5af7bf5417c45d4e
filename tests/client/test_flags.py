"""The command-line flags generated from the request models (roughgas.flags): every field of
SweepRequest is a flag of ``roughgas submit`` and every field of a theory query a flag of its
``roughgas theory`` command; ``--help`` shows the server's defaults (read from the live server's
schema) and what is allowed; a value JSON cannot carry gets the client's own validation error
naming the field, with nothing sent; and a field added to the model gets its flag with no other
edit."""
from __future__ import annotations

import argparse
import re
from typing import Any, Literal

import httpx
import pydantic
import pytest

from roughgas import models as cm
from roughgas.cli import build_parser, main
from roughgas.flags import add_flags, flag_name, given

#: options of roughgas submit that are not sweep parameters
SUBMIT_OPTIONS = {"help", "url", "token", "timeout", "retries", "json", "wait", "no_progress",
                  "wait_timeout", "theory"}


def subcommand(*names: str) -> argparse.ArgumentParser:
    parser = build_parser()
    for name in names:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = sub.choices[name]
    return parser


def help_blocks(text: str) -> dict[str, str]:
    """The help of each option of an argparse --help text, whitespace collapsed, by flag."""
    blocks = {}
    for block in re.split(r"\n(?=  -)", text):
        m = re.match(r"\s+(--[\w-]+)", block)
        if m:
            blocks[m.group(1)] = " ".join(block.split())
    return blocks


def shown(value: Any) -> str:
    """A server default as the help writes it."""
    if isinstance(value, list):
        return " ".join(shown(v) for v in value) or "none"
    if isinstance(value, bool):
        return "on" if value else "off"
    if value is None:
        return "none"
    return f"{value:g}" if isinstance(value, float) else str(value)


@pytest.fixture(scope="module")
def server_sweep_schema(server) -> dict[str, Any]:
    r = httpx.get(server.url + "/openapi.json", timeout=30.0)
    r.raise_for_status()
    return r.json()["components"]["schemas"]["SweepRequest"]["properties"]


def test_every_sweep_field_is_a_flag_of_submit():
    dests = {a.dest for a in subcommand("submit")._actions}
    assert dests - SUBMIT_OPTIONS == set(cm.SweepRequest.model_fields)
    # every flag parses into its field: the grid axes (and time lists) take several values
    samples = {"label": "a label", "histogram_taus": [1.0, 2.0], "snapshot_taus": [3.0]}
    argv = ["submit"]
    for name, field in cm.SweepRequest.model_fields.items():
        argv.append(flag_name(name))
        if field.annotation is not bool:
            value = samples.get(name, field.default)
            argv += [shown(v) for v in value] if isinstance(value, list) else [shown(value)]
    values = given(build_parser().parse_args(argv), cm.SweepRequest)
    assert set(values) == set(cm.SweepRequest.model_fields)
    assert values["eps"] == [0.97] and values["mu"] == [0.092] and values["force"] is True
    assert values["histogram_taus"] == [1.0, 2.0] and values["n_particles"] == 3250
    assert values["label"] == "a label" and values["tc_mode"] == "smooth"
    assert cm.SweepRequest(**values) == cm.SweepRequest(**samples, force=True)
    args = build_parser().parse_args(["submit", "--mu", "0.1", "inf", "--beta0", "0.3"])
    assert given(args, cm.SweepRequest) == {"mu": [0.1, float("inf")], "beta0": [0.3]}
    groups = {g.title: [a.dest for a in g._group_actions]
              for g in subcommand("submit")._action_groups}
    assert groups["grid (one value or several each)"] == cm.grid_axes()


def test_every_query_field_is_a_flag_of_its_theory_command():
    for name, model in (("critical", cm.CriticalQuery), ("asymptote", cm.AsymptoteQuery),
                        ("curve", cm.CurveQuery), ("phase-diagram", cm.PhaseDiagramQuery)):
        dests = {a.dest for a in subcommand("theory", name)._actions}
        assert set(model.model_fields) <= dests, name


def test_every_job_filter_is_a_flag_of_find():
    """roughgas find: a flag per filter of JobQuery (but its page), parsed into the filter;
    JobQuery's filters are the job parameters of SweepRequest, with ranges for numbers."""
    dests = {a.dest for a in subcommand("find")._actions}
    page = set(cm.PAGE_FIELDS)
    assert dests - SUBMIT_OPTIONS - {"csv"} == set(cm.JobQuery.model_fields) - {"offset"}
    params = cm.job_params()
    assert set(cm.SweepRequest.model_fields) - set(params) == {"label", "replicas", "seed",
                                                               "priority", "force"}
    assert page.isdisjoint(cm.PARAM_FILTERS)
    assert {"eps_min", "mu_max", "n_particles_min", "tau_max_max"} <= set(cm.PARAM_FILTERS)
    assert not {"tc_mode_min", "histogram_taus_max"} & set(cm.PARAM_FILTERS)
    args = build_parser().parse_args(["find", "--eps", "0.9", "0.7", "--mu-min", "inf",
                                      "--state", "done", "failed", "--tc-mode", "rough",
                                      "--histogram-taus", "[1, 50]", "--limit", "5"])
    values = {k: v for k, v in given(args, cm.JobQuery).items() if k not in page}
    assert values == {"eps": [0.9, 0.7], "mu_min": float("inf"), "state": ["done", "failed"],
                      "tc_mode": ["rough"], "histogram_taus": ["[1, 50]"]}
    assert args.limit == 5
    assert cm.JobQuery(**values).model_dump(mode="json", exclude_unset=True) == {
        "eps": [0.9, 0.7], "mu_min": "inf", "state": ["done", "failed"], "tc_mode": ["rough"],
        "histogram_taus": ["[1.0, 50.0]"]}


def test_a_new_field_is_a_filter_of_find_with_no_other_edit():
    """A sweep parameter added to SweepRequest (a Literal, as "method" is) is a filter of
    JobQuery; a number gets its range."""
    extended = pydantic.create_model(
        "SweepRequest", __base__=cm.SweepRequest,
        method=(Literal["edmd", "dsmc"], pydantic.Field("edmd", description="the method")),
        spin=(cm.number(ge=0.0, le=1.0), pydantic.Field(0.5, description="a number")))
    filters = cm._filter_fields(extended)
    assert {"method", "spin", "spin_min", "spin_max"} <= set(filters)
    assert "method_min" not in filters
    query = pydantic.create_model("JobQuery", __base__=cm._JobSearch, **filters)
    parser = argparse.ArgumentParser(prog="x")
    add_flags(parser, query)
    args = parser.parse_args(["--method", "dsmc", "--spin-max", "0.3"])
    assert query(**given(args, query)).model_dump(mode="json", exclude_unset=True) == {
        "method": ["dsmc"], "spin_max": 0.3}
    with pytest.raises(SystemExit):
        parser.parse_args(["--method", "md"])


def test_submit_help_shows_the_server_defaults_and_ranges(server_sweep_schema, capsys):
    with pytest.raises(SystemExit) as info:
        main(["submit", "--help"])
    assert info.value.code == 0
    blocks = help_blocks(capsys.readouterr().out)
    assert set(server_sweep_schema) == set(cm.SweepRequest.model_fields)
    for name, schema in server_sweep_schema.items():
        block = blocks[flag_name(name)]
        if schema.get("default") is None:  # nothing is sent: no default to show
            assert "default" not in block, (name, block)
        else:
            assert f"default {shown(schema['default'])}" in block, (name, block)
        assert cm.SweepRequest.model_fields[name].description in block, name
    assert "each value in [0, 1]; default 0.97" in blocks["--eps"]
    assert 'each value in [0, inf) or "inf"; default 0.092' in blocks["--mu"]
    assert "integer in [2, 268435456]; default 3250" in blocks["--n-particles"]
    assert "{smooth,rough}" in blocks["--tc-mode"] and "default off" in blocks["--force"]


@pytest.mark.parametrize("argv,field", [
    (["--eps", "inf"], "eps"), (["--eps", "0.5", "nan"], "eps"), (["--tau-max", "inf"],
                                                                  "tau_max"),
    (["--mu=-inf"], "mu"), (["--mu", "nan"], "mu"), (["--q=-inf"], "q")])
def test_a_value_out_of_range_json_cannot_carry_is_the_clients_own_error(argv, field, port,
                                                                         capsys):
    """Infinities where a field takes none, and NaN: refused by the client, naming the field
    and its range.  Nothing listens on ``port``: a request would have failed with "cannot
    reach" and exit code 1.  (A finite value out of range goes to the server, which answers
    422: test_cli.test_invalid_parameters_exit_2_naming_the_field.)"""
    code = main(["--url", f"http://127.0.0.1:{port}", "--retries", "0", "--token", "t",
                 "submit", *argv])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "roughgas: error: invalid parameters\n" in err and "HTTP" not in err
    assert f"  {field}: " in err
    assert f"(allowed: {cm.allowed(cm.SweepRequest, field)})" in err
    assert "cannot reach" not in err


def test_a_wrong_type_is_a_usage_error_naming_the_flag(capsys):
    with pytest.raises(SystemExit) as info:
        main(["submit", "--n-particles", "1.5"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "usage: roughgas" in err and "--n-particles" in err and "'1.5'" in err
    with pytest.raises(SystemExit):
        main(["submit", "--tc-mode", "sticky"])
    assert "--tc-mode" in capsys.readouterr().err


def test_a_new_field_gets_its_flag_with_no_other_edit(capsys):
    """What adding a sweep parameter takes on the client side: one field."""
    extended = pydantic.create_model(
        "SweepRequest", __base__=cm.SweepRequest,
        spin_floor=(cm.axis(ge=0.0, le=1.0), pydantic.Field(
            [0.25], description="a throwaway grid axis")),
        dry_run=(bool, pydantic.Field(False, description="a throwaway switch")))
    assert cm.grid_axes(extended)[-1] == "spin_floor"
    parser = argparse.ArgumentParser(prog="x")
    add_flags(parser, extended)
    args = parser.parse_args(["--spin-floor", "0.1", "0.2", "--dry-run", "--eps", "0.9"])
    assert given(args, extended) == {"spin_floor": [0.1, 0.2], "dry_run": True, "eps": [0.9]}
    with pytest.raises(SystemExit):
        parser.parse_args(["--help"])
    blocks = help_blocks(capsys.readouterr().out)
    assert blocks["--spin-floor"].endswith(
        "a throwaway grid axis; each value in [0, 1]; default 0.25")
    assert blocks["--dry-run"].endswith("a throwaway switch; default off")
