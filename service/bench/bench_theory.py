"""Benchmarks of roughgas_service.theory (issue 3): one JSON line per workload.

Each line: ``workload``, ``median_s`` (median wall time over ``repeats`` runs after one warm-up),
``repeats`` and ``target_s`` (null where issue 3 sets none).  Run with ``PYTHONPATH=service python service/bench/bench_theory.py``.
"""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Callable

from roughgas_service import theory

REPEATS = 7


def _median_seconds(work: Callable[[], object], repeats: int) -> float:
    work()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


WORKLOADS: list[tuple[str, Callable[[], object], float | None, int]] = [  # target None: no target
    (
        "curve_200_points_tau_1e6",
        lambda: theory.curve(eps=0.97, mu=0.092, beta0=0.44, n=200, tau_max=1e6),
        0.020,
        REPEATS,
    ),
    (
        "curve_200_points_tau_1e6_consistent_beta_min",
        lambda: theory.curve(
            eps=0.3, mu=0.2, beta0=0.5, n=200, tau_max=1e6, theory="consistent", beta_min=-0.9
        ),
        None,
        REPEATS,
    ),
    ("mu1_eps0.9_beta0.5", lambda: theory.mu1(eps=0.9, beta0=0.5), 0.020, REPEATS),
    ("mu1_eps0.97_beta-0.99", lambda: theory.mu1(eps=0.97, beta0=-0.99), 0.020, REPEATS),
    ("phase_diagram_100_eps", lambda: theory.phase_diagram(beta0=0.5), 2.0, 5),
    (
        "phase_diagram_100_eps_beta-0.99",
        lambda: theory.phase_diagram(beta0=-0.99),
        2.0,
        5,
    ),
]


def main() -> None:
    for name, work, target, repeats in WORKLOADS:
        median = _median_seconds(work, repeats)
        print(
            json.dumps(
                {"workload": name, "median_s": median, "repeats": repeats, "target_s": target}
            )
        )


if __name__ == "__main__":
    main()
