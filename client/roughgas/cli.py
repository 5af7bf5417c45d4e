"""``roughgas``: the command line of the roughgas client.

    roughgas submit --eps 0.97 --mu 0.092 --beta0 0.44 --replicas 4 --wait
    roughgas status [SWEEP]
    roughgas wait SWEEP
    roughgas results SWEEP --csv out.csv
    roughgas find --eps 0.9 --mu-min 0.1 --state done   (--json, --csv PATH, --limit N)
    roughgas plot --sweep SWEEP -o sweep.png      (or --job JOB)
    roughgas boltzmann JOB --n-particles 100000   (queue the job's DSMC reference)
    roughgas export SWEEP -o curves.parquet       (or .nc)
    roughgas theory critical --eps 0.9 --beta0 0.5

The server is ``--url`` (or $ROUGHGAS_URL, default http://127.0.0.1:8000); the token for
submitting and cancelling is ``--token`` (or $ROUGHGAS_API_TOKEN).  Results go to stdout (tables,
or JSON with ``--json``), progress bars and errors to stderr.  Exit codes: 0 ok, 1 an error of the
server or the connection (or a sweep with failed jobs), 2 bad usage (including invalid
parameters, refused by the client or by the server).

The flags of ``submit`` are generated from the fields of ``models.SweepRequest``, those of
``find`` from ``models.JobQuery`` (itself made from SweepRequest's job parameters), those of
``boltzmann`` from ``models.BoltzmannRequest`` and those of each ``theory`` query from its
query model (:mod:`roughgas.flags`): a parameter added to a model is a flag, with its
description, range and default in ``--help``.

A command imports only what it needs, when it runs: ``roughgas --help``, a command's own
``--help`` and a usage error load neither httpx, nor numpy, nor (but for the commands whose
flags come from them: submit, find, boltzmann, theory) the pydantic models, since the flags of
a command are added only when it is the command given (:class:`Commands`); the commands that
list, submit or cancel load httpx and the models but no numpy, which comes with the first array
(plot, export, theory curve), matplotlib with plot.
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import functools
import json
import os
import sys
from typing import TYPE_CHECKING, Any, Callable, Iterable, Iterator, Sequence, TextIO

from . import __version__
from .defaults import DEFAULT_THEORY, DEFAULT_URL, THEORIES
from .encoding import encode
from .errors import APIError, RoughgasError, ValidationError, describe_detail

if TYPE_CHECKING:  # pragma: no cover
    from pydantic import BaseModel

    from .client import Client
    from .sweep import Sweep

EXIT_OK, EXIT_ERROR, EXIT_USAGE = 0, 1, 2


def _grid_axes() -> list[str]:
    """The grid axes of a sweep (models.SweepRequest's), in product order."""
    from . import models
    return models.grid_axes()


def summary_columns() -> list[str]:
    """The summary table: the job, its parameters, final values, and one theory's verdict (the
    columns after "measured" come from summary.theory.<theory>, picked client-side)."""
    return ["job_id", "state", *_grid_axes(), "n_particles", "seed", "final.T", "final.R",
            "final.R_over_T", "measured", "theory", "phase", "agrees", "dev.T", "dev.R"]


THEORY_COLUMNS = {"phase": "phase", "agrees": "agrees", "dev.T": "deviation.T_final",
                  "dev.R": "deviation.R_final"}

EPILOG = """\
environment:
  ROUGHGAS_URL         server URL (default %s)
  ROUGHGAS_API_TOKEN   bearer token for submit and cancel, when the server requires one

exit codes: 0 ok, 1 server or connection error (or failed jobs), 2 bad usage or invalid
parameters (the message names the field and what is allowed)

examples:
  roughgas submit --eps 0.97 --mu 0.092 --beta0 0.44 --replicas 4 --wait
  roughgas submit --eps 0.9 0.97 --mu 0.05 inf --beta0 0.44 --n-particles 1000 --tau-max 1e3
  roughgas status            # every sweep
  roughgas status 3          # one sweep and its jobs
  roughgas wait 3            # progress bar; rides out a restart of the server
  roughgas results 3 --csv out.csv
  roughgas find --eps 0.9 --mu-min 0.1 --state done   # jobs of every sweep
  roughgas find --sweep 3 --sort=-finished_at --limit 10 --csv jobs.csv
  roughgas plot --sweep 3 -o sweep.png     # every point: replica mean and band, theories
  roughgas plot --job 12 -o job.png --theory paper
  roughgas boltzmann 12 --n-particles 100000 --wait   # the DSMC reference of job 12
  roughgas export 3 -o curves.parquet      # or curves.nc (NetCDF), with provenance
  roughgas theory critical --eps 0.9 --beta0 0.5
  roughgas theory curve --eps 0.97 --mu 0.092 --beta0 0.44 --csv theory.csv
""" % DEFAULT_URL


# ------------------------------------------------------------------------- output helpers
def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_cell(x) for x in v) + "]"
    return str(v)


def print_table(rows: Sequence[dict[str, Any]], columns: Sequence[str],
                out: TextIO | None = None) -> None:
    """An aligned text table of ``columns`` (missing values as "-") on ``out`` (stdout)."""
    out = out if out is not None else sys.stdout
    cells = [[_cell(r.get(c)) for c in columns] for r in rows]
    widths = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(columns)]
    print("  ".join(c.ljust(w) for c, w in zip(columns, widths)).rstrip(), file=out)
    for row in cells:
        print("  ".join(x.ljust(w) for x, w in zip(row, widths)).rstrip(), file=out)


def _csv_value(v: Any) -> Any:
    if isinstance(v, (list, dict)):
        return json.dumps(encode(v))
    v = encode(v)
    return "" if v is None else v


def write_csv(rows: Sequence[dict[str, Any]], path: str,
              columns: Sequence[str] | None = None) -> None:
    """Rows as CSV (the union of their keys, in first-seen order, unless ``columns``); "-" is
    stdout.  Lists are written as JSON, infinities as inf, NaN and None as empty cells."""
    if columns is None:
        seen: dict[str, None] = {}
        for r in rows:
            seen.update(dict.fromkeys(r))
        columns = list(seen)

    def emit(f: TextIO) -> None:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(columns)
        for r in rows:
            w.writerow([_csv_value(r.get(c)) for c in columns])

    if path == "-":
        emit(sys.stdout)
    else:
        with open(path, "w", newline="", encoding="utf-8") as f:
            emit(f)


def print_json(obj: Any) -> None:
    print(json.dumps(encode(obj), indent=2))


def summary_rows(sweep: Sweep, theory: str = DEFAULT_THEORY) -> list[dict[str, Any]]:
    """The sweep's table with the verdict of ``theory`` in the columns of summary_columns()."""
    rows = sweep.table()
    for row in rows:
        row["theory"] = theory
        for column, key in THEORY_COLUMNS.items():
            row[column] = row.get(f"theory.{theory}.{key}")
    return rows


def _columns(series: dict[str, Iterable[float]]) -> list[dict[str, Any]]:
    keys = list(series)
    return [dict(zip(keys, vals)) for vals in zip(*(list(map(float, series[k])) for k in keys))]


# ------------------------------------------------------------------------- commands
def cmd_health(client: Client, args: argparse.Namespace) -> int:
    h = client.health()
    if args.json:
        print_json(h.model_dump())
    else:
        print(f"{client.url}: {h.status}, version {h.version}, kernel {h.kernel_version}, "
              f"{h.workers_alive} workers alive, {h.queue_depth} jobs queued")
    return EXIT_OK


def _sweep_line(s: Sweep) -> str:
    c = s.status.counts
    made = (f" ({s.jobs_new} new, {s.jobs_reused} reused)" if s.jobs_new is not None else "")
    label = f" '{s.label}'" if s.label else ""
    return (f"sweep {s.id}{label}: {s.state}, {s.n_jobs} jobs{made}; done {c.done}, running "
            f"{c.running}, queued {c.queued}, failed {c.failed}, cancelled {c.cancelled}")


def _created_json(sweep: Sweep) -> dict[str, Any]:
    """A created (or found again) sweep as --json prints it."""
    return {"sweep": sweep.status.model_dump(), "jobs_new": sweep.jobs_new,
            "jobs_reused": sweep.jobs_reused, "job_ids": sweep.job_ids}


def _write_rows(rows: list[dict[str, Any]], path: str) -> None:
    """Rows as CSV to path ("-": standard output), saying how many when it is a file."""
    write_csv(rows, path)
    if path != "-":
        print(f"wrote {len(rows)} rows to {path}", file=sys.stderr)


def cmd_submit(client: Client, args: argparse.Namespace) -> int:
    from .flags import given
    from .models import SweepRequest
    sweep = client.submit(**given(args, SweepRequest))
    if not args.wait:
        if args.json:
            print_json(_created_json(sweep))
        else:
            print(_sweep_line(sweep))
        return EXIT_OK
    if not args.json:
        print(_sweep_line(sweep), flush=True)
    sweep.wait(progress=not args.no_progress, timeout=args.wait_timeout)
    rows = summary_rows(sweep, args.theory)
    if args.json:
        print_json({"sweep": sweep.status.model_dump(), "jobs_new": sweep.jobs_new,
                    "jobs_reused": sweep.jobs_reused, "results": rows})
    else:
        print(_sweep_line(sweep))
        print_table(rows, summary_columns())
    return _failed_exit(sweep)


def _failed_exit(sweep: Sweep) -> int:
    failed = sweep.status.counts.failed
    if failed:
        print(f"roughgas: {failed} of {sweep.n_jobs} jobs of sweep {sweep.id} failed "
              f"(roughgas status {sweep.id} shows why)", file=sys.stderr)
        return EXIT_ERROR
    return EXIT_OK


def cmd_status(client: Client, args: argparse.Namespace) -> int:
    from .sweep import Result
    if args.sweep is None:
        return _status_of_all(client, args)
    sweep = client.sweep(args.sweep)
    jobs = sweep.jobs(state=args.state)
    if args.json:
        print_json({"sweep": sweep.status.model_dump(), "jobs": [j.model_dump() for j in jobs]})
        return EXIT_OK
    print(_sweep_line(sweep))
    axes = _grid_axes()
    rows: list[dict[str, Any]] = []
    for j in jobs:
        params = Result(client, j).params
        rows.append({"job": j.id, "state": j.state, **{a: params.get(a) for a in axes},
                     "seed": j.seed, "tau": float(j.progress.tau),
                     "progress": f"{100 * j.progress.fraction:.0f}%", "error": j.error})
    print_table(rows, ["job", "state", *axes, "seed", "tau", "progress", "error"])
    return EXIT_OK


def _status_of_all(client: Client, args: argparse.Namespace) -> int:
    sweeps = client.sweeps(state=args.state)
    if args.json:
        print_json([s.status.model_dump() for s in sweeps])
        return EXIT_OK
    if not sweeps:
        print("no sweeps")
        return EXIT_OK
    listing = [{"id": s.id, "state": s.state, "done": f"{s.status.counts.done}/{s.n_jobs}",
                "running": s.status.counts.running, "failed": s.status.counts.failed,
                "progress": f"{100 * s.progress:.0f}%", "label": s.label} for s in sweeps]
    print_table(listing, ["id", "state", "done", "running", "failed", "progress", "label"])
    return EXIT_OK


def cmd_wait(client: Client, args: argparse.Namespace) -> int:
    sweep = client.sweep(args.sweep)
    sweep.wait(progress=not args.no_progress, timeout=args.wait_timeout)
    if args.json:
        print_json(sweep.status.model_dump())
    else:
        print(_sweep_line(sweep))
    return _failed_exit(sweep)


def cmd_results(client: Client, args: argparse.Namespace) -> int:
    sweep = client.sweep(args.sweep)
    if args.wait:
        sweep.wait(progress=not args.no_progress, timeout=args.wait_timeout)
    rows = summary_rows(sweep, args.theory)
    if args.csv:
        _write_rows(rows, args.csv)
    elif args.json:
        print_json(rows)
    else:
        print_table(rows, summary_columns())
    return EXIT_OK


def cmd_plot(client: Client, args: argparse.Namespace) -> int:
    from .plotting import save_plot
    if args.sweep is not None:
        client.sweep(args.sweep).plot(path=args.output, theory=args.theory, band=args.band,
                                      dpi=args.dpi)
    else:
        job = args.job if args.job is not None else args.job_id
        save_plot(client.result(job), args.output, theory=args.theory, dpi=args.dpi)
    print(args.output)
    return EXIT_OK


#: the table of ``find`` around the parameters: the job, its sweep and state, then the grid
#: axes, n_particles and any other parameter that differs between the jobs listed, then these
FIND_TAIL = ["seed", "tau_reached", "tau_max"]


def find_columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The columns of the ``find`` table for ``rows`` (Result.row dicts)."""
    from .models import job_params
    shown = [*_grid_axes(), "n_particles"]
    varying = [n for n in job_params() if n not in shown and n not in FIND_TAIL
               and len({_cell(r.get(n)) for r in rows}) > 1]
    return ["job_id", "sweep", "state", *shown, *varying, *FIND_TAIL]


def cmd_find(client: Client, args: argparse.Namespace) -> int:
    from .flags import given
    from .models import PAGE_FIELDS, JobQuery
    filters = {k: v for k, v in given(args, JobQuery).items() if k not in PAGE_FIELDS}
    found = list(client.find_jobs(limit=args.limit, **filters))
    if args.json:
        print_json([r.job.model_dump() for r in found])
        return EXIT_OK
    rows = [r.row() for r in found]
    if args.csv:
        _write_rows(rows, args.csv)
    elif not rows:
        print("no jobs found")
    else:
        print_table(rows, find_columns(rows))
    return EXIT_OK


def cmd_boltzmann(client: Client, args: argparse.Namespace) -> int:
    from .flags import given
    from .models import BoltzmannRequest
    sweep = client.request_boltzmann(args.job, **given(args, BoltzmannRequest))
    if args.wait:
        if not args.json:
            print(_sweep_line(sweep), flush=True)
        sweep.wait(progress=not args.no_progress, timeout=args.wait_timeout)
    if args.json:
        print_json(_created_json(sweep))
    else:
        print(_sweep_line(sweep))
    return _failed_exit(sweep) if args.wait else EXIT_OK


EXPORTS = {".parquet": "to_parquet", ".nc": "to_netcdf", ".nc4": "to_netcdf",
           ".h5": "to_netcdf"}


def cmd_export(client: Client, args: argparse.Namespace) -> int:
    suffix = os.path.splitext(args.output)[1].lower()
    if suffix not in EXPORTS:
        raise ValueError(f"--output: the suffix says the format: one of "
                         f"{', '.join(EXPORTS)} (got {args.output!r})")
    getattr(client.sweep(args.sweep), EXPORTS[suffix])(args.output)
    print(args.output)
    return EXIT_OK


def cmd_cancel(client: Client, args: argparse.Namespace) -> int:
    if args.job:
        job = client.cancel_job(args.sweep)
        if args.json:
            print_json(job.model_dump())
        else:
            print(f"job {job.id}: {job.state}")
        return EXIT_OK
    sweep = client.sweep(args.sweep)
    sweep.cancel()
    if args.json:
        print_json(sweep.status.model_dump())
    else:
        print(_sweep_line(sweep))
    return EXIT_OK


#: roughgas theory QUERY: the name of its query model in roughgas.models, the help line, the
#: flags that must be given
THEORY_QUERIES: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "critical": ("CriticalQuery", "critical friction coefficients mu1 <= mu2 at (eps, beta0)",
                 ("eps", "beta0")),
    "asymptote": ("AsymptoteQuery", "phase and asymptotic R/T at (eps, mu, beta0)",
                  ("eps", "mu", "beta0")),
    "curve": ("CurveQuery", "T(tau) and R(tau) on a log grid", ("eps", "mu", "beta0")),
    "phase-diagram": ("PhaseDiagramQuery", "mu1(eps) and mu2(eps) at fixed beta0",
                      ("beta0",)),
}


def query_model(what: str) -> type[BaseModel]:
    """The query model of ``roughgas theory WHAT``."""
    from . import models
    return getattr(models, THEORY_QUERIES[what][0])


def cmd_theory(client: Client, args: argparse.Namespace) -> int:
    from .flags import given
    values = given(args, query_model(args.what))
    if args.what == "critical":
        o = client.theory.critical(**values)
        return _emit_values(args, {"theory": o.theory, "eps": o.eps, "beta0": o.beta0,
                                   "q": o.q, "mu1": o.mu1, "mu2": o.mu2})
    if args.what == "asymptote":
        a = client.theory.asymptote(**values)
        return _emit_values(args, {"theory": a.theory, "phase": a.phase, "ratio": a.ratio,
                                   "reached": a.reached, "zeros": a.zeros.tolist(),
                                   "mu1": a.mu1, "mu2": a.mu2})
    if args.what == "curve":
        c = client.theory.curve(**values)
        return _emit_series(args, {"tau": c.tau, "T": c.T, "R": c.R})
    d = client.theory.phase_diagram(**values)
    return _emit_series(args, {"eps": d.eps, "mu1": d.mu1, "mu2": d.mu2})


def _emit_values(args: argparse.Namespace, values: dict[str, Any]) -> int:
    if args.json:
        print_json(values)
    else:
        for k, v in values.items():
            print(f"{k:8s} {_cell(v)}")
    return EXIT_OK


def _emit_series(args: argparse.Namespace, series: dict[str, Any]) -> int:
    rows = _columns(series)
    if args.csv:
        write_csv(rows, args.csv, columns=list(series))
    elif args.json:
        print_json(series)
    else:
        print_table(rows, list(series))
    return EXIT_OK


# ------------------------------------------------------------------------- parser
def _common_parser() -> argparse.ArgumentParser:
    """Options every command takes, before or after the command name."""
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("connection and output")
    g.add_argument("--url", default=argparse.SUPPRESS,
                   help=f"server URL (default: $ROUGHGAS_URL or {DEFAULT_URL})")
    g.add_argument("--token", default=argparse.SUPPRESS,
                   help="API token (default: $ROUGHGAS_API_TOKEN)")
    g.add_argument("--timeout", type=float, default=argparse.SUPPRESS,
                   help="seconds per HTTP request (default 30)")
    g.add_argument("--retries", type=int, default=argparse.SUPPRESS,
                   help="retries of a failed request when safe (default 5)")
    g.add_argument("--json", action="store_true", default=argparse.SUPPRESS,
                   help="print JSON instead of tables")
    return p


def _wait_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-progress", action="store_true", help="no progress bar while waiting")
    p.add_argument("--wait-timeout", type=float, metavar="S",
                   help="give up waiting after S seconds (exit 1; the sweep goes on)")


Fill = Callable[[argparse.ArgumentParser], None]
AddCommand = Callable[..., argparse.ArgumentParser]


class Commands(argparse._SubParsersAction):
    """The subcommands of a parser.  A command added with a ``fill`` gets the arguments that
    ``fill(parser)`` adds only when it is the command given (or when :func:`complete` fills
    every command), so that ``roughgas --help`` and the other commands neither build its flags
    nor import the models they are generated from."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.fills: dict[str, Fill] = {}

    def command(self, name: str, help_: str, parents: list[argparse.ArgumentParser],
                fill: Fill | None = None) -> argparse.ArgumentParser:
        parser = self.add_parser(name, parents=parents, help=help_, description=help_)
        if fill is not None:
            self.fills[name] = fill
        return parser

    def filled(self, name: str) -> argparse.ArgumentParser:
        """The parser of the command ``name`` with all its arguments."""
        fill = self.fills.pop(name, None)
        if fill is not None:
            fill(self.choices[name])
        return self.choices[name]

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        self.filled(values[0])  # the command given (argparse has checked that it is one)
        super().__call__(parser, namespace, values, option_string)


def complete(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """``parser`` with every command (and subcommand) filled."""
    for action in parser._actions:
        if isinstance(action, Commands):
            for name in list(action.choices):
                complete(action.filled(name))
    return parser


def _add_submit(add: AddCommand) -> None:
    add("submit", "submit a sweep: every combination of the grid values, REPLICAS times",
        fill=_fill_submit)


def _fill_submit(p: argparse.ArgumentParser) -> None:
    from .flags import add_flags
    from .models import SweepRequest
    axes = _grid_axes()
    add_flags(p.add_argument_group("grid (one value or several each)"), SweepRequest,
              names=axes)
    add_flags(p.add_argument_group("common to every job (server defaults when left out)"),
              SweepRequest, names=[n for n in SweepRequest.model_fields if n not in axes])
    p.add_argument("--wait", action="store_true",
                   help="wait for the sweep (progress bar on stderr), then print its results")
    _theory_option(p, "whose verdict the results show")
    _wait_options(p)


def _theory_option(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--theory", choices=list(THEORIES), default=DEFAULT_THEORY,
                   help=f"the theory {what} (default {DEFAULT_THEORY})")


def _add_lookups(add: AddCommand) -> None:
    """status, wait, results, plot, boltzmann, export and cancel."""
    p = add("status", "list sweeps, or show one sweep and its jobs")
    p.add_argument("sweep", type=int, nargs="?", metavar="SWEEP", help="sweep id")
    p.add_argument("--state", choices=["queued", "running", "done", "failed", "cancelled"],
                   help="only sweeps (or jobs) in this state")

    p = add("wait", "wait for a sweep with a progress bar (through restarts of the server)")
    p.add_argument("sweep", type=int, metavar="SWEEP", help="sweep id")
    _wait_options(p)

    p = add("results", "parameters and summaries of a sweep's jobs (table, CSV or JSON)")
    p.add_argument("sweep", type=int, metavar="SWEEP", help="sweep id")
    p.add_argument("--csv", metavar="PATH", help="write every column as CSV to PATH (- stdout)")
    p.add_argument("--wait", action="store_true", help="wait for the sweep first")
    _theory_option(p, "whose phase, agreement and deviation the table shows")
    _wait_options(p)

    p = add("plot", "plot a sweep (every point: replica mean and band, both theories, "
                    "residuals) or one job into a file")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("job_id", type=int, nargs="?", metavar="JOB", help="job id (as --job)")
    which.add_argument("--job", type=int, dest="job", metavar="ID", help="one job")
    which.add_argument("--sweep", type=int, metavar="ID", help="a sweep, replicas combined")
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help="image file; the format follows the suffix (png, pdf, svg)")
    _theory_option(p, "of the residual panel (both are drawn)")
    p.add_argument("--band", choices=["se", "2se", "range"], default="se",
                   help="the band around a sweep's replica mean: standard error, twice it, or "
                        "min..max (default se)")
    p.add_argument("--dpi", type=int, default=120, help="resolution of raster images")

    add("boltzmann", "queue the Boltzmann-level (DSMC) reference of an event-driven job: a "
                     "sweep of DSMC jobs with its parameters; its curve and plot then carry it, "
                     "with the split of its deviation from theory", fill=_fill_boltzmann)

    p = add("export", "a sweep's curves with their provenance to Parquet (long format) or "
                      "NetCDF (point x replica x tau)")
    p.add_argument("sweep", type=int, metavar="SWEEP", help="sweep id")
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help="the file; its suffix says the format: .parquet, or .nc for NetCDF-4")

    p = add("cancel", "cancel a sweep (or, with --job, one job)")
    p.add_argument("sweep", type=int, metavar="ID", help="sweep id (job id with --job)")
    p.add_argument("--job", action="store_true", help="ID is a job id")


def _fill_boltzmann(p: argparse.ArgumentParser) -> None:
    from .flags import add_flags
    from .models import BoltzmannRequest
    p.add_argument("job", type=int, metavar="JOB", help="job id (an event-driven job)")
    add_flags(p, BoltzmannRequest)
    p.add_argument("--wait", action="store_true", help="wait for the DSMC jobs")
    _wait_options(p)


def _add_find(add: AddCommand) -> None:
    add("find", "search the jobs of every sweep by parameter, state, sweep or kernel version (a "
                "table, CSV or JSON)", fill=_fill_find)


def _fill_find(p: argparse.ArgumentParser) -> None:
    from .flags import add_flags
    from .models import PAGE_FIELDS, PARAM_FILTERS, JobQuery
    add_flags(p.add_argument_group(
        "parameters (a value or several: any of them; --NAME-min, --NAME-max: inclusive "
        "bounds of a number; all filters given must hold)"), JobQuery, names=PARAM_FILTERS)
    add_flags(p.add_argument_group("other filters and the order"), JobQuery,
              names=[n for n in JobQuery.model_fields
                     if n not in PARAM_FILTERS and n not in PAGE_FIELDS])
    p.add_argument("--limit", type=int, metavar="N", help="at most N jobs (default: all)")
    p.add_argument("--csv", metavar="PATH",
                   help="write every column of the jobs found as CSV to PATH (- stdout)")


def _add_theory(add: AddCommand, common: argparse.ArgumentParser) -> None:
    p = add("theory", "query the HCS theory (critical, asymptote, curve, phase-diagram)")
    queries = p.add_subparsers(dest="what", metavar="QUERY", required=True, action=Commands)
    for name, (_, help_, _) in THEORY_QUERIES.items():
        queries.command(name, help_, [common], fill=functools.partial(_fill_query, name))


def _fill_query(what: str, q: argparse.ArgumentParser) -> None:
    from .flags import add_flags
    add_flags(q, query_model(what), required=THEORY_QUERIES[what][2])
    if what in ("curve", "phase-diagram"):
        q.add_argument("--csv", metavar="PATH", help="write the columns as CSV to PATH (- stdout)")


def build_parser(lazy: bool = False) -> argparse.ArgumentParser:
    """The parser of the command line: every command with all its flags, or (``lazy``, as
    :func:`main` runs it) with the flags of submit, find, boltzmann and the theory queries
    added only to the command given (:class:`Commands`)."""
    common = _common_parser()
    parser = argparse.ArgumentParser(
        prog="roughgas", parents=[common], epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Submit sweeps of the rough-sphere cooling simulation to a roughgas "
                    "server, follow them, fetch results, plot them against the HCS theory, "
                    "and query the theory.")
    parser.add_argument("--version", action="version", version=f"roughgas {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                action=Commands)

    def add(name: str, help_: str, fill: Fill | None = None) -> argparse.ArgumentParser:
        return sub.command(name, help_, [common], fill)

    add("health", "show the server's status (versions, workers, queue)")
    _add_submit(add)
    _add_lookups(add)
    _add_find(add)
    _add_theory(add, common)
    return parser if lazy else complete(parser)


COMMANDS = {"health": cmd_health, "submit": cmd_submit, "status": cmd_status,
            "wait": cmd_wait, "results": cmd_results, "find": cmd_find, "plot": cmd_plot,
            "export": cmd_export, "boltzmann": cmd_boltzmann, "cancel": cmd_cancel,
            "theory": cmd_theory}


def _report(exc: BaseException) -> None:
    if isinstance(exc, ValidationError):
        print("roughgas: error: invalid parameters" +
              (f" (HTTP {exc.status})" if exc.status else ""), file=sys.stderr)
        problems = exc.problems or [{"msg": describe_detail(exc.detail)}]
        for p in problems:
            line = f"  {p.get('msg', p)}"
            if p.get("allowed"):
                line += f" (allowed: {p['allowed']})"
            print(line, file=sys.stderr)
    elif isinstance(exc, APIError):
        print(f"roughgas: error: {describe_detail(exc.detail)} (HTTP {exc.status})",
              file=sys.stderr)
    else:
        print(f"roughgas: error: {exc}", file=sys.stderr)


#: optional imports of httpx and httpcore that a synchronous command line never uses, each
#: behind an ``except ImportError`` there: httpx's own command line (``httpx._main``: click,
#: rich and pygments, whenever those are installed) and httpcore's trio backend for async code
UNUSED_OPTIONAL = ("httpx._main", "trio")


@contextlib.contextmanager
def _skipping(names: Iterable[str]) -> Iterator[None]:
    """Inside: importing any of ``names`` not yet imported raises ImportError; after: they are
    importable again."""
    skipped = [n for n in names if n not in sys.modules]
    for name in skipped:
        sys.modules[name] = None  # type: ignore[assignment]  # "import name" raises
    try:
        yield
    finally:
        for name in skipped:
            if name in sys.modules and sys.modules[name] is None:
                del sys.modules[name]


def _client_class() -> type[Client]:
    """roughgas.client.Client, imported once the command line is parsed.  httpx and httpcore
    are imported first without UNUSED_OPTIONAL (unless they already are): this process is the
    ``roughgas`` command, which runs neither ``httpx.main`` nor trio, and those two took more of
    its start-up than httpx itself.  A version of httpx or httpcore that needs one of them after
    all is imported as it is."""
    with _skipping(UNUSED_OPTIONAL):
        try:
            import httpcore  # noqa: F401
            import httpx  # noqa: F401
        except ImportError:
            pass
    from .client import Client
    return Client


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (the console script exits with it)."""
    args = build_parser(lazy=True).parse_args(argv)
    client_class = _client_class()
    args.json = getattr(args, "json", False)
    url = getattr(args, "url", None) or os.environ.get("ROUGHGAS_URL") or DEFAULT_URL
    token = getattr(args, "token", None) or os.environ.get("ROUGHGAS_API_TOKEN") or None
    kw: dict[str, Any] = {}
    if hasattr(args, "timeout"):
        kw["timeout"] = args.timeout
    if hasattr(args, "retries"):
        kw["max_retries"] = args.retries
    try:
        with client_class(url=url, token=token, **kw) as client:
            return COMMANDS[args.command](client, args)
    except ValidationError as exc:
        _report(exc)
        return EXIT_USAGE
    except (RoughgasError, ImportError, OSError, ValueError) as exc:
        _report(exc)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("roughgas: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
