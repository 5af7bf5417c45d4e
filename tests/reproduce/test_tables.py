"""reproduce.tables: a (mean, spread) cell whose spread is missing (NaN: the standard error of a
mean over one replica) stays missing in both renderings, "± n/a" in the Markdown and null in
the JSON; a spread that is really zero stays 0; a missing mean says "n/a".

No ``__init__.py`` here on purpose (see test_reproduce.py)."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from reproduce.tables import NO_SE, Table  # noqa: E402


def test_a_missing_spread_is_null_and_n_a_a_zero_one_stays_zero():
    t = Table("t", ["what", "value"], {"value": "{:+.1f}%"})
    t.add("missing SE", (5.0, math.nan))
    t.add("missing SE (numpy)", (np.float64(-2.5), np.float64("nan")))
    t.add("zero spread", (5.0, 0.0))
    t.add("known", (5.0, 0.25))
    t.add("missing mean", (math.nan, 0.1))
    rows = json.loads(json.dumps(t.json(), allow_nan=False))["rows"]
    assert [r[1] for r in rows] == [[5.0, None], [-2.5, None], [5.0, 0.0], [5.0, 0.25], "n/a"]
    md = t.markdown().splitlines()[2:]
    assert md == [f"| missing SE | +5.0% ± {NO_SE} |", f"| missing SE (numpy) | -2.5% ± {NO_SE} |",
                  "| zero spread | +5.0% ± 0.0% |", "| known | +5.0% ± 0.2% |",
                  "| missing mean | n/a |"]
