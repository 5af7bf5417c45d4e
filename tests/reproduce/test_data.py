"""reproduce.data reads through the Catalog interface alone: a Store over a view that hides
everything else reads the sweeps, points, curves, histograms and snapshots of a stored database
(tests/service/data/roughgas-pre-split.db), and ``Store.open`` opens a file read-only.

No ``__init__.py`` here on purpose (see test_reproduce.py)."""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from roughgas_service.storage import Catalog, SQLiteStorage  # noqa: E402

from reproduce.data import Store  # noqa: E402
from support.interfaces import Only  # noqa: E402

DB = ROOT / "tests" / "service" / "data" / "roughgas-pre-split.db"


@pytest.fixture
def db_copy(tmp_path):
    path = tmp_path / "stored.db"
    shutil.copy(DB, path)
    return path


def test_a_store_reads_through_the_catalog_alone(db_copy):
    store = Store(Only(SQLiteStorage(db_copy), Catalog))
    data = store.sweep("pre-split A")
    assert data.sweep_id == 1 and data.n_jobs == 4
    assert data.counts == {"queued": 0, "running": 0, "done": 3, "failed": 1, "cancelled": 0}
    assert sorted((p.eps, p.mu) for p in data.points) == [(0.9, 0.1), (0.9, float("inf")),
                                                          (0.95, 0.1)]
    point = data.point(eps=0.9, mu=0.1)
    (run,) = point.runs
    assert run.tau[0] == 0.0 and run.tau[-1] == 2.0 and run.T[0] == pytest.approx(1.0)
    assert [h.quantity for h in run.histograms()] == ["ln_w", "v"]
    assert run.snapshots()[0].v.shape == (32, 3)
    assert store.sweep("pre-split B").points == []  # none of its jobs is done
    assert store.sweep("no such label") is None
    store.close()


def test_store_open_reads_a_file_without_writing_it(db_copy):
    before = db_copy.read_bytes()
    store = Store.open(str(db_copy))
    assert len(store.sweep("pre-split A").points) == 3
    store.close()
    assert db_copy.read_bytes() == before  # read-only: not even migrated
