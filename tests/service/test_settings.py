"""Settings: ROUGHGAS_ variables, defaults, the cache, and the server flags writing them."""
from __future__ import annotations

import os

import pytest

from roughgas_service.settings import Settings, get_settings


@pytest.fixture(autouse=True)
def clean_env(monkeypatch):
    for k in list(os.environ):
        if k.startswith("ROUGHGAS_"):
            monkeypatch.delenv(k)
    get_settings.cache_clear()
    yield
    get_settings.cache_clear()


def test_defaults():
    s = Settings()
    assert s.db == "./data/roughgas.db" and s.host == "127.0.0.1" and s.port == 8000
    assert s.workers == (os.cpu_count() or 1) and s.api_token is None
    assert s.max_jobs_per_sweep == 10_000 and s.max_n_particles == 2_000_000
    assert s.lease_s == 30.0 and s.chunk_s == 0.5


def test_environment_and_cache(monkeypatch):
    monkeypatch.setenv("ROUGHGAS_DB", "/tmp/x.db")
    monkeypatch.setenv("ROUGHGAS_PORT", "9001")
    monkeypatch.setenv("ROUGHGAS_WORKERS", "3")
    monkeypatch.setenv("ROUGHGAS_LEASE_S", "2.5")
    monkeypatch.setenv("ROUGHGAS_API_TOKEN", "t")
    monkeypatch.setenv("ROUGHGAS_MAX_JOBS_PER_SWEEP", "7")
    s = get_settings()
    assert (s.db, s.port, s.workers, s.lease_s, s.api_token, s.max_jobs_per_sweep) == \
        ("/tmp/x.db", 9001, 3, 2.5, "t", 7)
    monkeypatch.setenv("ROUGHGAS_PORT", "9002")
    assert get_settings() is s and get_settings().port == 9001  # cached
    get_settings.cache_clear()
    assert get_settings().port == 9002


def test_invalid_values_are_refused(monkeypatch):
    monkeypatch.setenv("ROUGHGAS_PORT", "70000")
    with pytest.raises(Exception, match="port"):
        Settings()


def test_the_store_is_opened_with_the_timeouts_of_the_settings(monkeypatch, tmp_path):
    """SQLiteStorage.from_settings (how the server, its workers, the dispatcher and the app open
    it): the database, the busy timeout and the migration timeout of ROUGHGAS_ variables; the
    migration timeout is bounded (above 0, at most a day) and is 600 s by default."""
    from roughgas_service.storage import SQLiteStorage
    assert Settings().migration_timeout_s == 600.0
    monkeypatch.setenv("ROUGHGAS_DB", str(tmp_path / "m.db"))
    monkeypatch.setenv("ROUGHGAS_BUSY_TIMEOUT_S", "2.5")
    monkeypatch.setenv("ROUGHGAS_MIGRATION_TIMEOUT_S", "900")
    s = SQLiteStorage.from_settings(get_settings())
    assert (s.path, s.migration_timeout_s) == (str(tmp_path / "m.db"), 900.0)
    assert s._conn().execute("PRAGMA busy_timeout").fetchone()[0] == 2500
    s.close()
    for bad in ("0", "-1", "86401"):
        monkeypatch.setenv("ROUGHGAS_MIGRATION_TIMEOUT_S", bad)
        with pytest.raises(Exception, match="migration_timeout_s"):
            Settings()


def test_worker_flags_override(monkeypatch, tmp_path):
    from roughgas_service import worker
    monkeypatch.setenv("ROUGHGAS_DB", str(tmp_path / "a.db"))
    # --max-jobs 0 exits at once; the database named by --db is created and migrated
    assert worker.main(["--db", str(tmp_path / "b.db"), "--max-jobs", "0"]) == 0
    assert (tmp_path / "b.db").exists() and not (tmp_path / "a.db").exists()


def test_every_setting_is_a_server_flag(monkeypatch, tmp_path, capsys):
    """roughgas-server has one flag per setting; a flag wins over its variable."""
    from roughgas_service import server
    monkeypatch.setenv("ROUGHGAS_MAX_JOBS_PER_SWEEP", "7")
    server.apply_flags(["--db", str(tmp_path / "x.db"), "--max-jobs-per-sweep", "5",
                        "--max-tau-max", "1e6", "--workers", "3"])
    s = get_settings()
    assert (s.db, s.max_jobs_per_sweep, s.max_tau_max, s.workers) == \
        (str(tmp_path / "x.db"), 5, 1e6, 3)
    with pytest.raises(SystemExit):
        server.apply_flags(["--help"])
    usage = capsys.readouterr().out
    for name in Settings.model_fields:
        assert "--" + name.replace("_", "-") in usage and "ROUGHGAS_" + name.upper() in usage


def test_an_empty_token_needs_no_token_and_says_so(monkeypatch):
    """Issue 11, item 8: ROUGHGAS_API_TOKEN="" (or blank) is no token, with a warning to log;
    blanks around a token are not part of it; no token on a loopback address is on purpose."""
    monkeypatch.setenv("ROUGHGAS_API_TOKEN", "")
    s = Settings()
    assert s.api_token == "" and s.auth == "none"
    assert s.auth_warning().startswith("ROUGHGAS_API_TOKEN is set but empty: authentication "
                                       "is OFF, anyone who reaches 127.0.0.1:8000 may submit")
    assert Settings(api_token=" \t").auth == "none" and Settings(api_token=" \t").auth_warning()
    token = Settings(api_token=" secret\n")
    assert (token.api_token, token.auth, token.auth_warning()) == ("secret", "token", None)
    monkeypatch.delenv("ROUGHGAS_API_TOKEN")
    assert Settings().auth == "none" and Settings().auth_warning() is None
    assert "ROUGHGAS_API_TOKEN is not set" in Settings(host="0.0.0.0").auth_warning()


def test_the_caps_of_expensive_reads_and_the_retry_delay():
    s = Settings()
    assert (s.max_phase_diagram_points, s.max_expensive_requests, s.retry_after_s) == (200, 2, 5)
    with pytest.raises(Exception, match="max_expensive_requests"):
        Settings(max_expensive_requests=0)
