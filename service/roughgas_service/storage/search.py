"""The SQL of a job search (``Catalog.find_jobs``): a WHERE clause and an ORDER BY from
``jobs.JobFilters`` and ``jobs.JobSort``, with every value bound as a named parameter.

The SQL text holds only constant fragments and the names of placeholders (``:p0_path``); the
JSON paths of parameters are bound too (``jobs.param_path`` refuses every name that is not a
plain identifier before a path exists).  A parameter's value is ``json_extract(params, path)``,
or the filter's default where a job has no such parameter.

Exact values compare the stored JSON text (``params -> path``) with the canonical JSON of the
value, as job identity compares them, so a float matches exactly without SQLite parsing it.
Ranges and sorting compare numbers: the strings "inf" and "-inf" become SQLite's infinities
(9e999), so mu = "inf" lies above every number; any other string never satisfies a range and
sorts after the numbers.

No index serves a parameter (json_extract over a bound path is not indexable): a filter on
parameters reads every job the other filters leave.  Measured with 100k jobs on a loaded 2-core
machine: an exact value 50-200 ms, a range 140-300 ms (a page, and a count unless the page is
the last); with a sweep filter only its jobs are read (10k jobs: 20-60 ms).  Jobs in a state by
finish time come from the index (state, finished_at) in under 3 ms (90 ms without it), the jobs
of a collision rule (``reference_key``, the Boltzmann reference's search) from the index
(reference_key, state).
"""
from __future__ import annotations

import math
from typing import Any

from ..jobs import JobFilters, JobSort, ParamFilter, canonical_json, param_path

def _bindable(value: Any) -> Any:
    """A canonical parameter value as SQLite takes it (lists and objects as their JSON)."""
    return canonical_json(value) if isinstance(value, (list, dict)) else value


def _value(p: str) -> str:
    """The parameter of placeholders ``:{p}_path`` and ``:{p}_default``: its stored value, or
    the default where it is absent."""
    return f"COALESCE(json_extract(params, :{p}_path), :{p}_default)"


def _number(p: str) -> str:
    """The parameter as a number: numbers as they are, "inf" and "-inf" as infinities, NULL for
    anything else (so no range holds for it).  The value is extracted twice a row."""
    v = _value(p)
    return (f"(CASE typeof({v}) WHEN 'integer' THEN {v} WHEN 'real' THEN {v} WHEN 'text' THEN "
            f"(CASE {v} WHEN 'inf' THEN 9e999 WHEN '-inf' THEN -9e999 END) END)")


def _sort_value(p: str) -> str:
    """The parameter as it sorts: numbers and infinities as in _number, other strings as they
    are (after every number)."""
    v = _value(p)
    return f"(CASE {v} WHEN 'inf' THEN 9e999 WHEN '-inf' THEN -9e999 ELSE {v} END)"


def _param_condition(p: str, f: ParamFilter, args: dict[str, Any]) -> list[str]:
    """The conditions of one ParamFilter; its values go into args under the prefix p."""
    args[f"{p}_path"] = param_path(f.name)
    args[f"{p}_default"] = _bindable(f.default)
    out = []
    if f.values:
        args[f"{p}_default_json"] = None if f.default is None else canonical_json(f.default)
        marks = []
        for k, v in enumerate(f.values):
            args[f"{p}_v{k}"] = canonical_json(v)
            marks.append(f":{p}_v{k}")
        out.append(f"COALESCE(params -> :{p}_path, :{p}_default_json) IN ({', '.join(marks)})")
    if f.minimum is not None or f.maximum is not None:
        args[f"{p}_min"] = -math.inf if f.minimum is None else f.minimum
        args[f"{p}_max"] = math.inf if f.maximum is None else f.maximum
        out.append(f"{_number(p)} BETWEEN :{p}_min AND :{p}_max")
    return out


def _in(column: str, name: str, values: tuple[Any, ...], args: dict[str, Any]) -> str:
    for k, v in enumerate(values):
        args[f"{name}{k}"] = v
    return f"{column} IN ({', '.join(f':{name}{k}' for k in range(len(values)))})"


def where_clause(filters: JobFilters, args: dict[str, Any]) -> str:
    """The WHERE condition (over the jobs table) of filters; their values go into args."""
    conds = ["1"]
    for i, f in enumerate(filters.params):
        conds += _param_condition(f"p{i}", f, args)
    if filters.states:
        conds.append(_in("state", "state", filters.states, args))
    if filters.kernel_versions:
        conds.append(_in("kernel_version", "kernel", filters.kernel_versions, args))
    if filters.sweep_id is not None:
        args["sweep_id"] = filters.sweep_id
        conds.append("id IN (SELECT job_id FROM sweep_jobs WHERE sweep_id = :sweep_id)")
    if filters.reference_key is not None:
        args["reference_key"] = filters.reference_key
        conds.append("reference_key = :reference_key")
    return " AND ".join(conds)


def order_clause(sort: JobSort, args: dict[str, Any]) -> str:
    """The ORDER BY terms of sort (then by id in the same direction); values go into args."""
    direction = "DESC" if sort.descending else "ASC"
    if sort.by_column:
        key = sort.key  # one of the constants of jobs.JOB_SORT_COLUMNS
    else:
        args["s_path"], args["s_default"] = param_path(sort.key), _bindable(sort.default)
        key = _sort_value("s")
    return f"{key} {direction} NULLS LAST, id {direction}"


__all__ = ["where_clause", "order_clause"]
