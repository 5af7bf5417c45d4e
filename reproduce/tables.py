"""Tables of the reproduction report: cells are numbers, (mean, std) pairs or strings, rendered
as Markdown for docs/REPRODUCTION.md and as plain JSON (numbers stay numbers) for tables.json.

A missing spread (NaN: the standard error of a mean over one replica, which has none) stays
missing: "± n/a" (``NO_SE``) in the Markdown, null in the JSON pair [mean, null]; it is never
shown or stored as 0."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .data import mean_std

#: how a missing standard error (or spread) reads, in tables and verdict clauses alike
NO_SE = "n/a"


class Table:
    """A table: cells are numbers, (mean, std) pairs, or strings (a missing value says why)."""

    def __init__(self, name: str, columns: list[str], fmt: dict[str, str] | None = None):
        self.name, self.columns = name, columns
        self.rows: list[list[Any]] = []
        self.fmt = fmt or {}

    def add(self, *cells: Any) -> None:
        assert len(cells) == len(self.columns), (self.name, cells)
        self.rows.append([_clean(c) for c in cells])

    def markdown(self) -> str:
        head = "| " + " | ".join(_esc(c) for c in self.columns) + " |"
        sep = "|" + "|".join("---" for _ in self.columns) + "|"
        lines = [head, sep]
        for r in self.rows:
            lines.append("| " + " | ".join(_esc(_fmt(c, self.fmt.get(col, "{:.3g}")))
                                           for c, col in zip(r, self.columns)) + " |")
        return "\n".join(lines)

    def json(self) -> dict[str, Any]:
        return {"columns": self.columns, "rows": self.rows}


def _clean(c: Any) -> Any:
    """NaN/None become explicit strings; (mean, std) pairs with a NaN mean likewise, and a
    pair's NaN spread None (missing, not 0)."""
    if c is None:
        return "n/a"
    if isinstance(c, (float, np.floating)):
        return float(c) if math.isfinite(c) else "n/a"
    if isinstance(c, (int, np.integer)) and not isinstance(c, bool):
        return int(c)
    if isinstance(c, tuple):
        m, s = float(c[0]), float(c[1])
        if not math.isfinite(m):
            return "n/a"
        return [m, s if math.isfinite(s) else None]
    return str(c)


def _esc(text: str) -> str:
    return str(text).replace("|", "\\|")


def _fmt(c: Any, f: str) -> str:
    if isinstance(c, list):
        fs = f.replace("+", "")
        if "g}" in fs:
            fs = "{:.2g}"
        return f.format(c[0]) + " ± " + (NO_SE if c[1] is None else fs.format(c[1]))
    if isinstance(c, (int, float)):
        return f.format(c)
    return c


def pct(x: float) -> float:
    return 100.0 * x


def ms(a) -> tuple[float, float]:
    m, s, _ = mean_std(a)
    return (m, s)


def ms_pct(a) -> tuple[float, float]:
    m, s = ms(a)
    return (pct(m), pct(s))
