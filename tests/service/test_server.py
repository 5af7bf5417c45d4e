"""roughgas-server's start on a storage it cannot use (issue 11, item 6): a read-only file
system, a folder that cannot be created, and a setting out of range each stop it before it
starts anything, with one line on stderr and exit status 1 (no traceback, no worker)."""
from __future__ import annotations

import subprocess

from test_storage import small_disk  # noqa: F401 (a fixture: a real 1 MB tmpfs)

#: what roughgas-server writes, alone, when it cannot start
CANNOT_START = "roughgas-server: cannot start: "


def failed_start(make_server, db, log, **env: str) -> str:
    """The output of a server that must exit at once, checked: status 1, one line."""
    s = make_server(db=db, workers=1, env=env)
    s.log_path = log  # beside the test, wherever the database is
    s.start(wait=False)
    assert s.proc.wait(timeout=60) == 1
    lines = s.log().splitlines()
    assert len(lines) == 1 and lines[0].startswith(CANNOT_START), lines
    return lines[0]


def test_a_folder_that_cannot_be_created(make_server, tmp_path):
    (tmp_path / "a-file").write_text("not a folder")
    line = failed_start(make_server, tmp_path / "a-file" / "data" / "rg.db", tmp_path / "log")
    assert "storage unavailable: its folder cannot be created" in line
    assert str(tmp_path / "a-file" / "data" / "rg.db") in line


def test_a_read_only_file_system(make_server, small_disk, tmp_path):  # noqa: F811
    existing = small_disk / "rg.db"
    s = make_server(db=existing, workers=0)
    s.log_path = tmp_path / "first.log"
    s.start()
    s.stop()
    subprocess.run(["mount", "-o", "remount,ro", str(small_disk)], check=True, timeout=30)
    line = failed_start(make_server, existing, tmp_path / "ro.log")
    assert "storage unavailable: the database cannot be opened" in line and str(existing) in line
    line = failed_start(make_server, small_disk / "new" / "rg.db", tmp_path / "new.log")
    assert "its folder cannot be created" in line and "Read-only file system" in line


def test_a_setting_out_of_range(make_server, tmp_path):
    line = failed_start(make_server, tmp_path / "rg.db", tmp_path / "log",
                        ROUGHGAS_MAX_EXPENSIVE_REQUESTS="0", ROUGHGAS_RETRY_AFTER_S="x")
    assert "ROUGHGAS_MAX_EXPENSIVE_REQUESTS: Input should be greater than or equal to 1" in line
    assert "ROUGHGAS_RETRY_AFTER_S: Input should be a valid integer" in line
    assert not (tmp_path / "rg.db").exists()


