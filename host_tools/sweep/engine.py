"""`lnoc sweep`'s engine: a grid of closed-loop cells on dask.distributed, one CSV row each.

A cell is (controller, plant draw, seed) plus the run's length, arithmetic and target; it
runs on a Dask worker (`run_cell`) and gives one row: the cell's parameters, the measures
of `lnoc sil` (mean |e|, std e, final-window max |e|, J_final of (3.3), the saturated
fraction), whether the loop diverged, and its wall time -- or the error that stopped it.

* The engine is distributed: a `distributed.LocalCluster` (one single-threaded worker
  process per core) unless `scheduler` names an existing one (tcp://HOST:PORT, whose
  workers must have lnoc installed).  No scheduling is done here.
* Each worker keeps the compiled C loop of each controller (`_loop_for`): code generation
  and gcc run once per controller and worker, then a cell is a few milliseconds of C.
* Rows are appended to the CSV and flushed as cells complete.  A rerun with the same file
  skips the cells already in it (by `Cell.key`, a hash of everything that makes the
  result); a partial last line -- the process killed mid-write -- is cut off first.
* A cell that raises is a row with the error; a worker lost under a cell (KilledWorker)
  is a row too.
* A cell has `timeout` seconds (`lnoc sweep --cell-timeout`, default CELL_TIMEOUT_S), setup
  included: past it, the cell's thread gets a CellTimeout (raised at the next Python line, so
  a model whose build() never returns ends there) and the row's error says so; a cell stuck
  in C code for TIMEOUT_GRACE_S more ends its worker process, which the cluster replaces (the
  row: KilledWorker).  The scheduler of a local cluster does not run a lost cell again.

target "sil": the C closed loop (host_tools/sil/cloop.py) on the perturbed reference
motor (motor_plant.py) when the controller's scenario runs the reference motor, else on
its scenario's own C plant (draw 0 only).  target "pil": the firmware in simavr on the
nominal motor (draw 0 only; the PIL's motor is the reference one): slower, seconds a cell.
"""
from __future__ import annotations

import contextlib
import csv
import dataclasses
import functools
import hashlib
import json
import math
import os
import signal
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from host_tools.sweep.motor import MotorDraw
from lnoc_codegen.errors import ModelError
from lnoc_codegen.files import naming

TARGETS = ("sil", "pil")
REALS = ("float", "double")
CELL_TIMEOUT_S = 600.0       # a cell's wall time, setup (code generation, gcc) included
TIMEOUT_GRACE_S = 10.0       # then, a cell that the timeout could not stop ends its worker

ID_COLUMNS = ["key", "sweep", "controller", "model", "sets", "overrides", "target", "real", "seconds", "seed",
              "plant", "draw_seed"]
PLANT_COLUMNS = ["draw", "inertia", "viscous", "c1", "c2", "c3", "tau_c", "u_dz", "v_supply", "load", "load_at",
                 "noise_counts", "noise_seed"]
MEASURES = ["mean_abs_error", "std_error", "final_window_max_abs_error", "J_final", "saturation_fraction",
            "estimate_error"]
RESULT_COLUMNS = [*MEASURES, "T", "Q", "diverged", "diverged_at", "error", "wall_s", "setup_s", "worker",
                  "finished_at"]
COLUMNS = ID_COLUMNS + PLANT_COLUMNS + RESULT_COLUMNS


@dataclasses.dataclass(frozen=True)
class Controller:
    """A controller of a sweep: a model reference, its --set strings and builder keyword
    overrides ((name, value) pairs of picklable objects, e.g. a LnocLaw); `performance`
    (T, Q) of J_final when the cells are to share one (None: the controller's own, as
    `lnoc sil` computes it)."""

    label: str
    ref: str
    sets: tuple = ()
    overrides: tuple = ()
    performance: tuple | None = None
    source: str = ""   # the model file's hash, taken where the sweep is built (source_hash)

    def __post_init__(self):
        if not self.source:
            object.__setattr__(self, "source", source_hash(self.ref))

    def load(self, seed: int = 0):
        from lnoc_codegen.loader import load

        return load(self.ref, seed=seed, sets=self.sets, **dict(self.overrides))

    def spec(self) -> dict:
        return {"label": self.label, "ref": self.ref, "sets": list(self.sets),
                "overrides": repr(sorted(self.overrides, key=lambda kv: kv[0])), "performance": self.performance,
                "source": self.source}


@functools.lru_cache(maxsize=None)
def source_hash(ref: str) -> str:
    """sha256 of the file a model reference names (a model file, a shipped example's module, a
    package.module's file), so that a cell's key changes when its model is edited; "" when no
    file is found."""
    import importlib.util

    from lnoc_codegen.loader import SHIPPED_PACKAGE, is_file_ref, shipped_names

    spec = str(ref).partition(":")[0]
    path = None
    if is_file_ref(spec):
        path = Path(spec)
    else:
        name = f"{SHIPPED_PACKAGE}.{spec}" if spec in shipped_names() else spec
        try:
            found = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            found = None
        path = Path(found.origin) if found is not None and found.origin else None
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()[:16] if path is not None else ""
    except OSError:
        return ""


@dataclasses.dataclass(frozen=True)
class Cell:
    """One closed-loop run of a sweep.  draw None: the controller's scenario plant as it is."""

    controller: Controller
    draw: MotorDraw | None
    seed: int = 0
    seconds: float = 8.0
    real: str = "float"
    target: str = "sil"
    sweep: str = "grid"
    draw_seed: int = 0

    @property
    def key(self) -> str:
        """A stable name of the cell: the hash of everything its result depends on."""
        ident = {"controller": self.controller.spec(), "draw": dataclasses.asdict(self.draw) if self.draw else None,
                 "draw_seed": self.draw_seed, "seed": self.seed, "seconds": float(self.seconds), "real": self.real,
                 "target": self.target}
        return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:16]

    def columns(self) -> dict:
        c = self.controller
        plant = {k: "" for k in PLANT_COLUMNS}
        if self.draw is not None:
            plant.update(self.draw.columns())
        return {"key": self.key, "sweep": self.sweep, "controller": c.label, "model": c.ref, "sets": " ".join(c.sets),
                "overrides": c.spec()["overrides"] if c.overrides else "", "target": self.target, "real": self.real,
                "seconds": self.seconds, "seed": self.seed,
                "plant": "perturbed reference motor" if self.draw is not None else "scenario",
                "draw_seed": self.draw_seed if self.draw is not None else "", **plant}


# -- on the worker -------------------------------------------------------------

class _Entry:
    """What a worker keeps per controller: the model, its scenario, the built loop."""

    def __init__(self, cell: Cell):
        from host_tools.scenario import scenario_of
        from host_tools.sil.build import generate
        from host_tools.sil.report import performance_params

        self.model = cell.controller.load(cell.seed)
        self.scenario = scenario_of(self.model)
        self._dir = tempfile.TemporaryDirectory(prefix="lnoc-sweep-")   # this process's own generated C
        self.gen = generate(self.model, Path(self._dir.name) / "gen")
        self.T, self.Q = cell.controller.performance or performance_params(self.model, self.scenario)
        self.perturbable = self.scenario.plant == "reference_dc_motor"
        self.loop = self.fw = None
        self.lock = threading.Lock()
        if cell.target == "sil":
            self.loop = self._sil_loop(cell.real)
        else:
            from host_tools.pil import build

            self.fw = build.build_firmware(self.model, gen_dir=self.gen.out_dir)

    def _sil_loop(self, real: str):
        from host_tools.sil.cloop import CLoop
        from host_tools.sweep.motor_plant import MotorLoop

        if self.perturbable:
            return MotorLoop(self.model, real, gen=self.gen, scenario=self.scenario)
        return CLoop(self.model, real, gen=self.gen, scenario=self.scenario)


_ENTRIES: dict = {}
_ENTRIES_LOCK = threading.Lock()


def _loop_for(cell: Cell) -> tuple[_Entry, float]:
    """The worker's entry for the cell's controller (built on first use) and the seconds spent building it."""
    k = (json.dumps(cell.controller.spec(), sort_keys=True), cell.seed, cell.real, cell.target)
    with _ENTRIES_LOCK:
        if k in _ENTRIES:
            return _ENTRIES[k], 0.0
        t0 = time.perf_counter()
        _ENTRIES[k] = entry = _Entry(cell)
        return entry, time.perf_counter() - t0


def _sil_measures(entry: _Entry, cell: Cell) -> dict:
    from host_tools.sil.run import tracking_measures

    if cell.draw is not None and not entry.perturbable:
        raise ModelError("draw", f"{cell.controller.ref}'s scenario plant is {entry.scenario.plant!r}, not the "
                         "reference motor the draws perturb", "sweep it with --draws 0 (its own plant)")
    if cell.draw is not None:
        run = entry.loop.run(cell.draw, cell.seconds, record=True)
    else:
        with entry.lock:
            run = entry.loop.run(max(1, int(round(cell.seconds / float(entry.model.h)))), record=True)
    traj = run.trajectory
    tm = tracking_measures(traj, entry.scenario.final_window, entry.T, entry.Q)
    sat = 0.0
    if entry.model.saturation:
        u = np.stack([traj.outputs[n] for n in entry.gen.program.u_names], axis=1)
        sat = float(np.mean(np.any(np.abs(u) >= entry.model.saturation * (1 - 1e-6), axis=1)))
    diverged_at = run.windows.diverged_at
    est = estimate_error(entry, cell, traj) if cell.draw is not None else ""
    return {**{m: tm[m] for m in MEASURES if m in tm}, "saturation_fraction": sat, "estimate_error": est,
            "diverged": int(diverged_at is not None or not math.isfinite(tm["mean_abs_error"])),
            "diverged_at": "" if diverged_at is None else diverged_at}


BOARD_FAILED = "board failed: "   # the start of a PIL row's error when the firmware overran or faulted
MOTOR_TERMS = ("c1", "c2", "c3", "tau_c", "u_dz", "v_supply", "v_rig")


def estimate_error(entry: _Entry, cell: Cell, traj):
    """The worst estimate's relative error at the end of the run, |W^ - W| / |W|, against the
    draw's own true values (the scenario's true_values_of, with the load step in c3 once it is
    on); "" for a controller without learnt estimates or without true_values_of."""
    fn = entry.scenario.true_values_of
    names = [s.name for s in entry.gen.program.estimates()]
    if fn is None or not names:
        return ""
    p = cell.draw.params(float(entry.model.h), cell.seconds)
    terms = {k: p[k] for k in MOTOR_TERMS}
    if p["load_time"] <= cell.seconds - 0.5 * float(entry.model.h):
        terms["c3"] = p["c3"] - p["load"]
    true = fn(**terms)
    errs = [abs(float(traj.states[n][-1]) - v) / abs(v) for n, v in true.items() if n in names and v != 0]
    return max(errs) if errs else ""


def _pil_measures(entry: _Entry, cell: Cell) -> dict:
    """The PIL's measures, at the telemetry's samples (10 ms): no J_final, which needs every sample."""
    from host_tools.pil import run as pil_run

    if cell.draw is not None and not cell.draw.nominal:
        raise ModelError("target", "the PIL runs the nominal reference motor only", "give pil cells draw 0")
    with entry.lock:
        r = pil_run.run_pil(entry.fw.example, cell.seconds, fw=entry.fw)
    s = pil_run.summarise(r)
    tm = s["tracking"] or {"mean_abs_error": math.nan}
    sat = float(np.mean(np.abs(r.frames.u) >= entry.model.saturation * (1 - 1e-6))) if entry.model.saturation else 0.0
    # a board that failed (overruns, a latched fault) is the row's error: lnoc sweep exits 3 on it
    failed = {} if s["ok"] else {"error": f"{BOARD_FAILED}{s['board_failure']}"}
    return {**{m: tm[m] for m in MEASURES if m in tm}, "J_final": "", "saturation_fraction": sat,
            "estimate_error": "", "diverged": int(not math.isfinite(tm["mean_abs_error"])), "diverged_at": "",
            **failed}


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


class CellTimeout(BaseException):
    """Raised in a cell's thread when it runs past its timeout (a BaseException, so that no
    `except Exception` in the code it interrupts mistakes it for the model's own error)."""


class _Deadline:
    """Raise CellTimeout in the calling thread `seconds` from now unless it has left the block
    (PyThreadState_SetAsyncExc: delivered at the thread's next Python bytecode); if it is still
    inside TIMEOUT_GRACE_S later (stuck in C), end this process: its worker is replaced."""

    def __init__(self, seconds: float | None):
        self.seconds, self.thread = seconds, threading.get_ident()
        self.lock, self.active, self.fired = threading.Lock(), False, False
        self.timers: list[threading.Timer] = []

    def __enter__(self):
        if self.seconds is not None:
            self.active = True
            self.timers = [threading.Timer(self.seconds, self._fire),
                           threading.Timer(self.seconds + TIMEOUT_GRACE_S, self._kill)]
            for t in self.timers:
                t.daemon = True
                t.start()
        return self

    def _fire(self) -> None:
        import ctypes

        with self.lock:
            if self.active:
                self.fired = True
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self.thread), ctypes.py_object(CellTimeout))

    def _kill(self) -> None:
        with self.lock:
            if self.active:
                os._exit(70)

    def __exit__(self, *exc):
        import ctypes

        with self.lock:
            self.active = False
            for t in self.timers:
                t.cancel()
            if self.fired:     # fired as the block ended: clear what is still pending
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self.thread), None)
        return False


def run_cell(cell: Cell, timeout: float | None = None) -> dict:
    """The row of one cell, computed on whichever process runs it (a Dask worker).  Never
    raises: an exception is the row's `error`, and so is running past `timeout` seconds."""
    t0 = time.perf_counter()
    row = cell.columns()
    setup = 0.0
    try:
        with _Deadline(timeout):
            entry, setup = _loop_for(cell)
            t1 = time.perf_counter()
            row.update(_pil_measures(entry, cell) if cell.target == "pil" else _sil_measures(entry, cell))
            row.update(T=entry.T, Q=entry.Q, wall_s=round(time.perf_counter() - t1, 6))
    except CellTimeout:
        row.update(error=f"CellTimeout: the cell ran longer than its timeout ({timeout:g} s, --cell-timeout)",
                   wall_s=round(time.perf_counter() - t0, 6))
    except Exception as exc:  # noqa: BLE001 - a failed run is a row, never a lost one
        row.update(error=one_line(exc), wall_s=round(time.perf_counter() - t0 - setup, 6))
    row.update(setup_s=round(setup, 6), worker=_worker_name(), finished_at=f"{time.time():.6f}")
    return row


def one_line(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}"
    return " | ".join(line.strip() for line in text.splitlines() if line.strip())


def error_row(cell: Cell, exc: BaseException) -> dict:
    """The row of a cell whose task itself failed (its worker died, say)."""
    return {**cell.columns(), "error": one_line(exc), "worker": "", "finished_at": f"{time.time():.6f}"}


# -- the results table ---------------------------------------------------------

class ResultsTable:
    """The CSV of a sweep: COLUMNS, one row per finished cell, appended and flushed as
    cells complete.  Opening an existing file keeps its complete rows (a partial last line,
    from a process killed while writing it, is cut off) so a rerun can skip them."""

    def __init__(self, path):
        self.path = Path(path)
        self.rows: list[dict] = []
        if not (self.path.exists() and self._read()):
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with naming(self.path), open(self.path, "w", newline="") as f:
                csv.writer(f).writerow(COLUMNS)
        self.keys = {r["key"] for r in self.rows}
        self._file = open(self.path, "a", newline="")
        self._writer = csv.DictWriter(self._file, COLUMNS, extrasaction="ignore")

    def _read(self) -> bool:
        """The complete rows of the file; False when it has not even a complete header."""
        data = self.path.read_bytes()
        # another file is refused before anything in it is touched: its first line must be the
        # header (or, with no line yet, the start of it: killed while writing it)
        first = data.split(b"\n", 1)[0].rstrip(b"\r").decode(errors="replace")
        ours = (next(csv.reader([first]), []) == COLUMNS if b"\n" in data
                else ",".join(COLUMNS).startswith(first))
        if data and not ours:
            raise ModelError("--out", f"{self.path} is not a results table of this lnoc sweep (other columns)",
                             "give a new file, or delete it to start over")
        end = data.rfind(b"\n") + 1
        if end < len(data):   # killed mid-row: drop the partial line (that cell runs again)
            with open(self.path, "r+b") as f:
                f.truncate(end)
            data = data[:end]
        if not data:
            return False
        lines = list(csv.reader(data.decode().splitlines()))
        if not lines or lines[0] != COLUMNS:
            raise ModelError("--out", f"{self.path} is not a results table of this lnoc sweep (other columns)",
                             "give a new file, or delete it to start over")
        self.rows = [dict(zip(COLUMNS, r)) for r in lines[1:] if len(r) == len(COLUMNS) and r[0]]
        return True

    def append(self, row: dict) -> None:
        with naming(self.path):
            self._writer.writerow(row)
            self._file.flush()
        self.rows.append({k: str(row.get(k, "")) for k in COLUMNS})
        self.keys.add(row["key"])

    def close(self) -> None:
        with naming(self.path):
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# -- the driver ----------------------------------------------------------------

@dataclasses.dataclass
class SweepRun:
    rows: list       # the grid's rows (as read back from the table: strings), in the grid's order
    computed: int    # cells computed by this run
    skipped: int     # cells found in the table
    wall_seconds: float
    workers: int
    scheduler: str


def unique_cells(cells) -> list[Cell]:
    seen, out = set(), []
    for c in cells:
        if c.key not in seen:
            seen.add(c.key)
            out.append(c)
    return out


@contextlib.contextmanager
def _sigint_ignored():
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


class _Cluster:
    """A Client on `scheduler` (an existing cluster) or on a new LocalCluster of `workers`
    single-threaded worker processes (default: one per core)."""

    def __init__(self, scheduler: str | None, workers: int | None):
        from distributed import Client, LocalCluster

        self.cluster = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise ModelError("--scheduler", f"cannot reach a Dask scheduler at {scheduler} ({exc})",
                                 "start one (dask scheduler; dask worker ADDRESS --nthreads 1) or omit --scheduler "
                                 "for a local cluster") from None
        else:
            import logging

            import dask

            # a cell whose worker died (a timed-out cell stuck in C ends its worker) is a row, not
            # run again on the next worker
            with dask.config.set({"distributed.scheduler.allowed-failures": 0}), _sigint_ignored():
                # the worker processes start with Ctrl-C ignored (inherited): the terminal's SIGINT
                # reaches the whole process group, and this process alone stops the sweep
                # no dashboard; the scheduler's HTTP server (health, metrics) starts anyway, on
                # 8787 unless told: a free port, or another cluster on 8787 puts distributed's
                # "Port 8787 is already in use" warning in the sweep's output
                self.cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                                            processes=True, dashboard_address=None, silence_logs=logging.ERROR,
                                            scheduler_kwargs={"dashboard_address": ":0"})
            self.client = Client(self.cluster)
        self.address = self.client.scheduler.address
        self.workers = len(self.client.scheduler_info().get("workers", {}))

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def run_sweep(cells, out, scheduler: str | None = None, workers: int | None = None,
              progress: bool = True, cell_timeout: float | None = CELL_TIMEOUT_S) -> SweepRun:
    """Run the cells not yet in the table `out` on Dask and append their rows as they
    complete; return the grid's rows (every cell's, the skipped ones as the table has them).
    cell_timeout: seconds a cell may take (None: no limit); one that takes longer is an error row."""
    from distributed import as_completed
    from tqdm import tqdm

    cells = unique_cells(cells)
    t0 = time.perf_counter()
    with ResultsTable(out) as table:
        todo = [c for c in cells if c.key not in table.keys]
        n_workers, address = 0, scheduler or "local"
        if todo:
            cluster = _Cluster(scheduler, workers)
            n_workers, address = cluster.workers, cluster.address
            try:
                _submit_and_collect(cluster.client, todo, table, progress, as_completed, tqdm, cell_timeout)
            finally:
                cluster.close()
        by_key = {r["key"]: r for r in table.rows}
    rows = [by_key[c.key] for c in cells if c.key in by_key]
    return SweepRun(rows, len(todo), len(cells) - len(todo), time.perf_counter() - t0, n_workers, address)


def _submit_and_collect(client, todo, table, progress, as_completed, tqdm, cell_timeout=None) -> None:
    token = hashlib.sha256(f"{time.time()}:{os.getpid()}".encode()).hexdigest()[:8]
    futures = client.map(functools.partial(run_cell, timeout=cell_timeout), todo,
                         key=[f"lnoc-sweep-{c.key}-{token}" for c in todo], retries=0)
    cell_of = {f.key: c for f, c in zip(futures, todo)}
    bar = tqdm(total=len(todo), file=sys.stderr, unit="run", disable=not progress, mininterval=0.5)
    try:
        for fut in as_completed(futures):
            try:
                row = fut.result()
            except Exception as exc:  # noqa: BLE001 - the worker died under the cell
                row = error_row(cell_of[fut.key], exc)
            table.append(row)
            fut.release()
            bar.update(1)
    finally:
        bar.close()
