"""reproduce.verdicts, the clauses that quote standard errors: the closure/spatial split of a
figure (split_clause) and the range of figure 7's parts over μ (_fig7_split) read a missing SE
(one DSMC replica) as missing, "n/a", never as 0, and claim no significance from it.

No ``__init__.py`` here on purpose (see test_reproduce.py)."""
from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_closure import point  # noqa: E402

from reproduce import closure, verdicts  # noqa: E402

EDMD = [[1, 1, 1, 1.5], [1, 1, 1, 1.52]]  # 1.51 +- 0.01 against the theory 1


def split(*dsmc_T):
    return closure.split_at(point(edmd_T=EDMD, dsmc_T=list(dsmc_T)), 100.0)


def test_split_clause_with_one_dsmc_replica():
    text = verdicts.split_clause([split([1, 1, 1, 1.01])])
    assert "± 0" not in text and "spatial +49.5 % ± n/a" in text
    assert text.endswith("at the end: spatial, by magnitude only: no standard error of the "
                         "closure and the spatial parts)")
    two = verdicts.split_clause([split([1, 1, 1, 1.0], [1, 1, 1, 1.02])])
    assert two.endswith("at the end: spatial)") and "n/a" not in two


def test_fig7_range_of_standard_errors():
    one, two = split([1, 1, 1, 1.01]), split([1, 1, 1, 1.0], [1, 1, 1, 1.02])
    text = verdicts._fig7_split(SimpleNamespace(splits={0.1: one, 0.2: one}, tmax=100.0))
    assert "(SE n/a)" in text and "SE ≤ 0.0" not in text
    mixed = verdicts._fig7_split(SimpleNamespace(splits={0.1: one, 0.2: two}, tmax=100.0))
    se = two["theory"]["consistent"]["T"]["closure"][1]
    assert f"(SE ≤ {100 * se:.1f} %, n/a at 1 of 2 μ)" in mixed
    both = verdicts._fig7_split(SimpleNamespace(splits={0.1: two, 0.2: two}, tmax=100.0))
    assert "n/a" not in both and f"SE ≤ {100 * se:.1f} %" in both
