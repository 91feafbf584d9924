"""`pip install .` (not editable) gives a working `lnoc build` and `lnoc pil` outside the
repository: the firmware and PIL harness sources are package data (pyproject.toml,
`host_tools.firmware` = firmware/), found with importlib.resources, and the builds go to
./build of the current directory."""
from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess
import sys
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
# what is not the source: the project's own outputs, setuptools' in-tree build (a stale
# build/lib would leak into the wheel), caches, the venv
NOT_SOURCE = (".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", ".hypothesis", "runs")
PIP_TIMEOUT_S = 600
FLASH_BUDGET = 32_256


def _pyproject() -> dict:
    tomllib = pytest.importorskip("tomllib")
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_every_package_directory_is_listed():
    """pyproject.toml lists the packages (host_tools.firmware cannot be found by a directory
    search): a package directory missing from the list would be missing from the wheel."""
    find_packages = pytest.importorskip("setuptools").find_packages
    tool = _pyproject()["tool"]["setuptools"]
    listed = set(tool["packages"])
    found = set(find_packages(str(ROOT), include=["lnoc_codegen*", "host_tools*"]))
    assert found <= listed, f"add to [tool.setuptools] packages in pyproject.toml: {sorted(found - listed)}"
    assert tool["package-dir"]["host_tools.firmware"] == "firmware"
    for pkg in listed - {"host_tools.firmware"}:
        d = _package_path(pkg)
        assert (d / "__init__.py").is_file() or pkg in tool["package-data"], pkg


def _package_path(pkg: str) -> pathlib.Path:
    if pkg == "host_tools.firmware" or pkg.startswith("host_tools.firmware."):
        return ROOT / "firmware" / "/".join(pkg.split(".")[2:])
    return ROOT / pkg.replace(".", "/")


def test_every_data_directory_is_a_listed_package():
    """Every directory of the source tree that holds files (templates, C sources, the board's
    JSON) is a listed package with package-data, so setuptools warns about none ("Package
    'host_tools.firmware.agent' is absent from the packages configuration", issue 26)."""
    tool = _pyproject()["tool"]["setuptools"]
    listed = set(tool["packages"])
    dirs = {}
    for top, name in ((ROOT / "lnoc_codegen", "lnoc_codegen"), (ROOT / "host_tools", "host_tools"),
                      (ROOT / "firmware", "host_tools.firmware")):
        for d in [top, *(p for p in top.rglob("*") if p.is_dir())]:
            if "__pycache__" in d.parts or not any(f.is_file() for f in d.iterdir()):
                continue
            rel = d.relative_to(top).parts
            dirs[".".join((name, *rel))] = d
    missing = sorted(set(dirs) - listed)
    assert not missing, f"add to [tool.setuptools] packages (and its files to package-data) in pyproject.toml: {missing}"
    for pkg in listed:
        assert _package_path(pkg).is_dir(), pkg


def _env() -> dict:
    env = dict(os.environ)
    for k in ("PYTHONPATH", "PYTHONHOME", "LNOC_BUILD_DIR", "VIRTUAL_ENV"):
        env.pop(k, None)
    return env


def _run(cmd, cwd, what, timeout=PIP_TIMEOUT_S) -> str:
    p = subprocess.run([str(c) for c in cmd], cwd=cwd, env=_env(), capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, f"{what} failed ({p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    return p.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv, working directory outside the repository) with lnoc pip-installed from a copy of
    the source tree (so setuptools' in-tree build/ and egg-info land in the copy)."""
    tmp = tmp_path_factory.mktemp("install")
    src, venv, wd = tmp / "src", tmp / "venv", tmp / "wd"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(*NOT_SOURCE), symlinks=True)
    wd.mkdir()
    t0 = time.monotonic()
    _run([sys.executable, "-m", "venv", venv], tmp, "python -m venv")
    py = venv / "bin" / "python"
    # without build isolation only when the venv can build the wheel itself (setuptools >= 64,
    # and before setuptools 70.1 the wheel package); else pip fetches setuptools for the build
    can_build = subprocess.run(
        [py, "-c", "import setuptools as s, importlib.util as u; v = tuple(map(int, s.__version__.split('.')[:2])); "
                   "raise SystemExit(0 if v >= (70, 1) or (v >= (64, 0) and u.find_spec('wheel')) else 1)"],
        env=_env(), capture_output=True).returncode == 0
    # --no-compile: no .pyc of sympy, numpy, casadi, ... ahead of time (half of the install's
    # CPU: 41 -> 22 s measured); the test's imports compile what they use, as any first run does
    _run([py, "-m", "pip", "install", "-q", "--no-compile", *(["--no-build-isolation"] if can_build else []), src],
         tmp, "pip install (not editable)")
    print(f"\nvenv + pip install: {time.monotonic() - t0:.1f} s (build isolation: {not can_build})")
    return venv, wd


@pytest.mark.slow
def test_installed_package_is_not_the_repository(installed):
    venv, wd = installed
    out = _run([venv / "bin" / "python", "-c",
                "import json, sysconfig, importlib.metadata as md, host_tools, lnoc_codegen\n"
                "from host_tools.pil import build\n"
                "(script,) = md.entry_points(group='console_scripts', name='lnoc')\n"
                "print(json.dumps({'script': script.value, 'purelib': sysconfig.get_paths()['purelib'], "
                "'host_tools': host_tools.__file__, "
                "'lnoc_codegen': lnoc_codegen.__file__, 'firmware': str(build.FIRMWARE_DIR), "
                "'pil': str(build.PIL_DIR), 'build': str(build.DEFAULT_BUILD)}))"], wd, "import")
    paths = json.loads(out)
    assert paths.pop("script") == "host_tools.cli:main"
    site = pathlib.Path(paths.pop("purelib")).resolve()
    assert site.is_relative_to(venv.resolve())
    assert paths.pop("build") == "build"
    for what, p in paths.items():
        p = pathlib.Path(p).resolve()
        assert p.is_relative_to(site), (what, p)
        assert not p.is_relative_to(ROOT), (what, p)
    fw, pil = pathlib.Path(paths["firmware"]), pathlib.Path(paths["pil"])
    for f in ("Makefile", "main.c", "config.h", "replay.c", "bench_hook.h", "tools/size_report.py"):
        assert (fw / f).is_file(), f
    for f in ("Makefile", "pil.c", "motor.c", "motor.h"):
        assert (pil / f).is_file(), f
    assert (site / "lnoc_codegen" / "backends" / "c" / "templates" / "model.c.j2").is_file()
    assert list((site / "lnoc_codegen" / "telemetry" / "templates").glob("*.j2"))


@pytest.mark.slow
def test_installed_lnoc_build_and_pil_outside_the_repository(installed):
    venv, wd = installed
    lnoc = venv / "bin" / "lnoc"
    b = json.loads(_run([lnoc, "build", "dc_motor", "--json"], wd, "lnoc build dc_motor"))
    elf = pathlib.Path(b["elf"])
    assert elf == (wd / "build" / "firmware" / "dc_motor" / "lnoc_fw.elf").resolve()
    assert elf.stat().st_size > 1000 and pathlib.Path(b["hex"]).read_text().startswith(":")
    assert 0 < b["flash_bytes"] <= FLASH_BUDGET and b["fits"]
    assert b["static_ram_bytes"] > 0 and b["stack_bytes"] > 0

    p = json.loads(_run([lnoc, "pil", "dc_motor", "--seconds", "2", "--json", "--no-sil"], wd, "lnoc pil dc_motor"))
    # 1,999 ticks in 2 s; dc_motor's last step and frame end after the run (1,998 counted)
    assert abs(p["steps"] - 2000) <= 2, p["steps"]
    assert p["overruns"] == 0
    assert len(list((wd / "build" / "pil").glob("*/pil"))) == 1   # the harness (one per plant), from the package's sources
    assert 0 < p["cycles_per_step"]["mean"] < p["period_cycles"]
    # the builds went to ./build, nothing into the installed package
    for pkg in venv.glob("lib/python*/site-packages/host_tools"):
        assert not [f for f in pkg.rglob("*") if f.suffix in (".o", ".elf", ".su") or (f.name == "pil" and f.is_file())]
