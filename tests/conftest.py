"""Shared fixtures, and what makes the suite safe to run on several cores (pytest-xdist, `make test`).

Every xdist worker runs in a working directory of its own, build/xdist/<worker> of the checkout,
entered at pytest_configure, before any test module imports the product.  Everything the tools write
relative to the working directory -- build/ (firmware, harnesses, generated code, the replay
cache, the schema registry), build/demo, build/fuzz, .hypothesis -- is then the worker's own, and
the subprocesses the tests start inherit it.  The user's schema cache (~/.cache/lnoc/telemetry) is
the worker's own too (LNOC_SCHEMA_CACHE), unless the caller set it.  A test names a file of the
checkout by an absolute path (ROOT / ..., Path(__file__)), never relative to the working directory.
With `-n 0` (one process, no xdist) nothing changes: the checkout's own build/ is used."""
import json
import os
import pathlib
import resource
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
WORKER = os.environ.get("PYTEST_XDIST_WORKER")
if WORKER:
    WORKER_DIR = ROOT / "build" / "xdist" / WORKER
    WORKER_DIR.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("LNOC_SCHEMA_CACHE", str(WORKER_DIR / "schema-cache"))


def pytest_configure(config):
    """The worker's chdir: after pytest has found testpaths (relative to the checkout: a chdir at
    import made each worker warn 'No files were found in testpaths'), before any test module is
    imported (collection)."""
    if WORKER:
        os.chdir(WORKER_DIR)


def pytest_addoption(parser):
    parser.addoption("--update-golden", action="store_true", help="rewrite tests/golden/ from the generator")
    parser.addoption("--cost-out", default=None, metavar="FILE",
                     help="append each test's wall and CPU seconds to FILE (JSON lines; scripts/suite_cost.py sums them)")


def _cpu_seconds() -> float:
    """User+system CPU of this process and of the children it has waited for (gcc, simavr, lnoc)."""
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def pytest_collection_modifyitems(config, items):
    """Under xdist, the files with an end-to-end (slow) test first, each file's tests in their order:
    the scheduler (--dist loadfile --no-loadscope-reorder) hands out files in this order, so the
    long ones start early and the short ones fill in at the end instead of one long file running
    alone while the other core idles."""
    if not WORKER:
        return
    slow_files = {item.path for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.path not in slow_files)   # stable: the order within a file is kept


_OUTCOME = pytest.StashKey[str]()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    report = (yield).get_result()
    if report.failed or item.stash.get(_OUTCOME, "passed") == "passed":
        item.stash[_OUTCOME] = "failed" if report.failed else report.outcome


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """--cost-out: setup, call and teardown together, so a fixture's cost lands on its first test.
    CPU is what to judge the suite by on a loaded machine; wall time there is noise."""
    out = item.config.getoption("--cost-out")
    if not out:
        yield
        return
    out = item.config.invocation_params.dir / out    # an xdist worker runs elsewhere (above)
    w0, c0 = time.monotonic(), _cpu_seconds()
    yield
    rec = {"test": item.nodeid, "file": item.nodeid.split("::")[0], "wall": round(time.monotonic() - w0, 3),
           "cpu": round(_cpu_seconds() - c0, 3), "outcome": item.stash.get(_OUTCOME, "?"), "worker": WORKER or "main"}
    fd = os.open(out, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)   # whole lines from every xdist worker
    try:
        os.write(fd, (json.dumps(rec) + "\n").encode())
    finally:
        os.close(fd)


@pytest.fixture(scope="session")
def update_golden(request):
    return request.config.getoption("--update-golden")


@pytest.fixture(scope="session")
def gen_cache(tmp_path_factory):
    """Generated code per (example, seed, overrides), built once per session."""
    from host_tools.sil.build import generate
    from lnoc_codegen.examples import load

    root = tmp_path_factory.mktemp("gen")
    cache = {}

    def get(name, seed=0, **overrides):
        key = (name, seed, repr(sorted(overrides.items())))
        if key not in cache:
            model = load(name, seed=seed, **overrides)
            cache[key] = (model, generate(model, root / f"{name}_{seed}_{len(cache)}"))
        return cache[key]

    return get
