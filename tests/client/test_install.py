"""Packaging: the client installs into a fresh venv without the service (and drives a server
from there), imports nothing of the service, declares its dependencies and extras; and the
container's build steps stay those of the Makefile (no container engine here: the image itself
cannot be built in these tests)."""
from __future__ import annotations

import ast
import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CLIENT = REPO / "client"
DOCKERFILE = REPO / "docker" / "Dockerfile"
COMPOSE = REPO / "docker" / "compose.yml"
MAKEFILE = REPO / "Makefile"

#: what the client package may import: the standard library, its dependencies, its extras;
#: and httpcore, httpx's transport, which the command line imports ahead of httpx (without
#: its trio backend) where it can (cli.UNUSED_OPTIONAL)
ALLOWED_IMPORTS = {"httpx", "pydantic", "numpy", "pandas", "matplotlib", "tqdm", "xarray",
                   "pyarrow", "h5netcdf", "netCDF4", "roughgas", "httpcore"}


# ------------------------------------------------------------------------- the package
def test_client_sources_import_nothing_of_the_service():
    stdlib = set(sys.stdlib_module_names)
    for path in sorted((CLIENT / "roughgas").glob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                assert top in stdlib or top in ALLOWED_IMPORTS, f"{path.name} imports {name}"


def test_importing_the_client_loads_no_service_module():
    code = ("import sys, roughgas, roughgas.cli, roughgas.plotting, roughgas.models; "
            "bad = [m for m in sys.modules if m.split('.')[0] in "
            "('roughgas_service', 'fastapi', 'uvicorn', 'scipy', 'cffi')]; print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"


def test_import_roughgas_is_quick_and_every_public_name_is_there():
    """``import roughgas`` loads none of its dependencies; each public name (and submodule) is
    imported at its first use and is the object its module defines."""
    code = """if True:
        import json, sys, roughgas
        before = sorted(sys.modules)
        from roughgas import *  # every name of __all__
        import roughgas.client
        names = [n for n in roughgas.__all__ if n[0].isupper() and n != "DEFAULT_URL"]
        same = {n: getattr(roughgas, n) is getattr(sys.modules[getattr(roughgas, n).__module__],
                                                   n) for n in names}
        print(json.dumps([before, same, roughgas.DEFAULT_URL == roughgas.client.DEFAULT_URL,
                          roughgas.export.__name__,
                          sorted(set(roughgas.__all__) - set(dir(roughgas)))]))"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    before, same, url, submodule, undir = json.loads(out.stdout)
    assert [m for m in before if m.split(".")[0] in ("httpx", "pydantic", "numpy")] == []
    assert [m for m in before if m.startswith("roughgas.")] == []
    assert len(same) > 20 and all(same.values()) and url and undir == []
    assert submodule == "roughgas.export"  # a submodule nothing imported: at its first use
    import roughgas
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        roughgas.no_such_name  # noqa: B018


def test_pyproject_declares_dependencies_extras_and_script():
    meta = tomllib.loads((CLIENT / "pyproject.toml").read_text())["project"]
    assert meta["name"] == "roughgas"
    deps = {re.split(r"[<>=!~ \[]", d, maxsplit=1)[0].lower(): d for d in meta["dependencies"]}
    assert set(deps) == {"httpx", "pydantic", "numpy"}
    assert re.search(r">=\s*2", deps["pydantic"])
    extras = meta["optional-dependencies"]
    assert any(d.startswith("pandas") for d in extras["pandas"])
    assert any(d.startswith("matplotlib") for d in extras["plot"])
    assert any(d.startswith("tqdm") for d in extras["progress"])
    assert any(d.startswith("xarray") for d in extras["xarray"])
    assert any(d.startswith("pyarrow") for d in extras["parquet"])
    assert {"xarray", "h5netcdf", "h5py"} <= {re.split(r"[<>=]", d)[0] for d in extras["netcdf"]}
    everything = {re.split(r"[<>=]", d)[0] for d in extras["all"]}
    assert everything == {re.split(r"[<>=]", d)[0] for name, ds in extras.items()
                          if name != "all" for d in ds}
    assert meta["scripts"] == {"roughgas": "roughgas.cli:main"}
    import roughgas
    assert re.search(r'__version__ = "([^"]+)"',
                     (CLIENT / "roughgas" / "__init__.py").read_text()).group(1) == \
        roughgas.__version__


def test_fresh_venv_install_without_the_service(tmp_path, server):
    """``pip install ./client`` (dependencies from the package registry) into a venv that
    cannot see this one's packages; then ``import roughgas`` and ``roughgas --help``, and a real
    call to the session's server from there."""
    src = tmp_path / "client"  # a copy: an in-tree build would leave build/ in the repository
    shutil.copytree(CLIENT, src, ignore=shutil.ignore_patterns(
        "build", "*.egg-info", "__pycache__", "dist"))
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    py, script = venv / "bin" / "python", venv / "bin" / "roughgas"
    cfg = (venv / "pyvenv.cfg").read_text()
    assert "include-system-site-packages = false" in cfg
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    pip = subprocess.run([str(py), "-m", "pip", "install", "-q", str(src)],
                         capture_output=True, text=True, timeout=600, env=env)
    assert pip.returncode == 0, pip.stdout + pip.stderr
    probe = subprocess.run([str(py), "-c", (
        "import importlib.util, json, roughgas; "
        "print(json.dumps({'version': roughgas.__version__, 'file': roughgas.__file__, "
        "'service': importlib.util.find_spec('roughgas_service') is not None, "
        "'fastapi': importlib.util.find_spec('fastapi') is not None}))")],
        capture_output=True, text=True, timeout=60, env=env, cwd=tmp_path)
    assert probe.returncode == 0, probe.stderr
    info = json.loads(probe.stdout)
    assert info["file"].startswith(str(venv)) and not info["service"] and not info["fastapi"]
    helped = subprocess.run([str(script), "--help"], capture_output=True, text=True,
                            timeout=60, env=env)
    assert helped.returncode == 0 and "usage: roughgas" in helped.stdout
    called = subprocess.run([str(script), "--url", server.url, "--json", "theory", "critical",
                             "--eps", "0.9", "--beta0", "0.5"], capture_output=True, text=True,
                            timeout=60, env=env)
    assert called.returncode == 0, called.stderr
    assert 0 < json.loads(called.stdout)["mu1"] < json.loads(called.stdout)["mu2"]


# ------------------------------------------------------------------------- the container
def _make_targets() -> set[str]:
    return set(re.findall(r"^([A-Za-z][\w-]*)\s*:(?!=)", MAKEFILE.read_text(), re.M))


def _dockerfile_runs() -> list[tuple[str, str]]:
    """(stage, command) of every RUN, with line continuations joined."""
    text = re.sub(r"\\\n", " ", DOCKERFILE.read_text())
    stage, out = "", []
    for line in text.splitlines():
        line = line.strip()
        m = re.match(r"FROM\s+\S+(?:\s+AS\s+(\S+))?", line, re.I)
        if m:
            stage = (m.group(1) or "").lower()
        elif line.upper().startswith("RUN "):
            out.append((stage, line[4:]))
    return out


def test_dockerfile_build_steps_match_the_makefile():
    make = MAKEFILE.read_text()
    runs = _dockerfile_runs()
    build = " ; ".join(cmd for stage, cmd in runs if stage == "build")
    runtime = " ; ".join(cmd for stage, cmd in runs if stage == "runtime")
    assert [s for s, _ in runs if s not in ("build", "runtime")] == [], "two named stages"
    # every make target the image runs exists in the Makefile
    targets = _make_targets()
    used = re.findall(r"\bmake\s+((?:[a-z][\w-]*\s*)+)", build)
    assert used, "the build stage runs make"
    for group in used:
        for target in group.split():
            assert target in targets, f"make {target}: no such target in the Makefile"
    assert "kernel" in " ".join(used)
    # the kernel's libraries: the Makefile installs libgsl-dev and links -lgsl -lgslcblas
    assert "libgsl-dev" in make and "libgsl-dev" in build and "build-essential" in build
    assert "-lgsl" in make and re.search(r"\blibgsl\d+\b", runtime)
    assert "libgsl-dev" not in runtime and "build-essential" not in runtime
    # the Python packages: what the Makefile's venv installs, then the service and the client
    for req in re.findall(r"pip install (?:-q )?-r (\S+)", make):
        assert f"-r {req}" in build, f"the image does not install {req} like the Makefile"
    pip_lines = [cmd for cmd in re.split(r"&&|;", build) if "pip install" in cmd]
    ours = [c for c in pip_lines if "./service" in c and "./client" in c]
    assert ours, pip_lines
    # the Makefile installs the same two packages into its venv, with the same options (less
    # -e: the image has no source tree at run time; -q is cosmetic)
    made = re.findall(r"pip install ([^\n]*?)(?:-e )?\./(service|client)\b", make)
    assert {pkg for _, pkg in made} == {"service", "client"}, made
    for flags, pkg in made:
        for flag in set(flags.split()) - {"-q", "-e"}:
            assert flag in ours[0].split(), f"the Makefile installs ./{pkg} with {flag}"
    # the files these steps need are in the build context (.dockerignore keeps them)
    ignored = (REPO / ".dockerignore").read_text().split()
    for needed in ("Makefile", "requirements.txt", "kernel", "service", "client"):
        assert needed not in ignored
        assert re.search(rf"^COPY\s+.*\b{re.escape(needed)}\b", DOCKERFILE.read_text(), re.M)
    assert {"build", ".venv", ".git", "**/*.so"} <= set(ignored)


def test_dockerfile_runtime_stage():
    text = DOCKERFILE.read_text()
    froms = re.findall(r"^FROM\s+(\S+)", text, re.M)
    assert len(froms) == 2 and "slim" in froms[1] and "slim" not in froms[0]
    assert re.search(r"python:\$\{PYTHON_VERSION\}-bookworm AS build", text)
    runtime = text.split("AS runtime", 1)[1]
    assert "COPY --from=build /opt/venv /opt/venv" in runtime
    user = re.search(r"^USER\s+(\S+)", runtime, re.M)
    assert user and user.group(1) not in ("root", "0")
    assert re.search(r'^VOLUME\s+\["?/data"?\]', runtime, re.M)
    assert "ROUGHGAS_DB=/data/roughgas.db" in runtime and "ROUGHGAS_HOST=0.0.0.0" in runtime
    assert re.search(r"^EXPOSE\s+8000\b", runtime, re.M)
    assert re.search(r'^CMD\s+\["roughgas-server"\]', runtime, re.M)


def test_compose_server_and_scaled_workers():
    text = COMPOSE.read_text()
    for needed in (r"^  server:", r"^  worker:", r"command: \[\"roughgas-worker\"\]",
                   r"command: \[\"roughgas-server\"", r"dockerfile: docker/Dockerfile",
                   r"replicas: \d+", r"- roughgas-data:/data", r"ROUGHGAS_DB: /data/roughgas.db",
                   r"ROUGHGAS_HOST: 0\.0\.0\.0", r"^volumes:\n  roughgas-data:"):
        assert re.search(needed, text, re.M), needed
    try:
        import yaml
    except ImportError:  # PyYAML is not a requirement: the text checks above must do
        return
    doc = yaml.safe_load(text)
    services = doc["services"]
    assert set(services) == {"server", "worker"}
    server, worker = services["server"], services["worker"]
    assert server["build"] == {"context": "..", "dockerfile": "docker/Dockerfile"}
    assert server["command"][0] == "roughgas-server" and worker["command"] == ["roughgas-worker"]
    assert worker["deploy"]["replicas"] >= 1
    for s in (server, worker):
        assert s["volumes"] == ["roughgas-data:/data"]
        assert s["environment"]["ROUGHGAS_DB"] == "/data/roughgas.db"
        assert s["image"] == "roughgas:latest"
    assert server["environment"]["ROUGHGAS_HOST"] == "0.0.0.0"
    assert any(str(p).endswith(":8000") for p in server["ports"])
    assert "roughgas-data" in doc["volumes"]


def test_make_docker_target_builds_this_dockerfile():
    make = MAKEFILE.read_text()
    if "docker" not in _make_targets():
        pytest.skip("the Makefile has no `docker` target yet")
    recipe = re.search(r"^docker\s*:.*\n((?:\t.*\n?)+)", make, re.M)
    assert recipe and re.search(r"docker build\b.*-f docker/Dockerfile\b.*\s\.(\s|$)",
                                recipe.group(1)), "make docker: docker build -f docker/Dockerfile ."
