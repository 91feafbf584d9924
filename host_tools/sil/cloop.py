"""The closed loop in C on the host: N samples of the generated step and the plant per call.

`host_tools/sil/run.py` closes the loop in Python (one ctypes call, dicts and an RK4 in
Python per sample: 13-40 k samples/s).  This module builds one shared library per model
and arithmetic from

* the generated `<name>.c`, compiled on its own with the SIL's host flags (the same code
  CController loads),
* `cloop_glue.h`, written here: the struct layouts of `StepProgram` (inputs, outputs,
  states, `u_names`, `ref0_names`, estimates) and the plant's C (`cloop_plant.py`: the
  model's sympy plant through sympy's C99 printer, or the reference motor of
  host_tools/pil/motor.c),
* `cloop.c`, the loop: the same sample as `run_closed_loop` (sense, step, record, stop
  on a non-finite or |x| > 1e6 state, RK4 with the scenario's sub-steps and latency),

and runs it in chunks, keeping per-window statistics in C (mean and max |e|, saturated
fraction, each estimate at the window's end and its min and max), so memory stays flat
for hours of simulated time; `record=True` also returns the full arrays (short runs).

The one documented difference from the Python loop: sensor noise comes from a seeded
xoshiro256** generator (polar Gaussian) in C, not Python's `random.gauss`, so a noisy
scenario gives a statistically equal, not identical, run.

    run = run_cloop(model, seconds=3600, controller="float", window_s=60)
    run.windows.mean_abs_error        # one value per window
    traj = run_c_closed_loop(model)   # a host_tools.sil.run.Trajectory, like run_closed_loop
    report = soak(model, hours=1)     # what `lnoc soak --json` prints
"""
from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import math
import os
import re
import tempfile
import time
from pathlib import Path

import numpy as np

from host_tools.scenario import scenario_of
from host_tools.sil.build import generate, run_tool, source_dir
from host_tools.sil.cloop_plant import CPlant, c_plant
from host_tools.sil.run import Trajectory
from lnoc_codegen.errors import ModelError, ToolError

CLOOP_C = Path(__file__).resolve().with_name("cloop.c")
# the generated step: exactly the SIL's host build (host_tools/sil/build.py) minus -shared/-Werror
STEP_CFLAGS = ["-std=c99", "-O2", "-fPIC"]
LOOP_CFLAGS = ["-std=gnu11", "-O2", "-fPIC", "-Wall", "-Wextra"]
CHUNK = 1 << 20  # samples per call into C (responsive to Ctrl-C; the statistics carry over)
MAX_RECORD = 20_000_000  # samples a record=True run may hold
MAX_WINDOW_VALUES = 50_000_000  # doubles of per-window statistics a run may hold (400 MB)
DIVERGED_LIMIT = 1e6  # |x| beyond which the run stops (run.py)


# -- what the program looks like from C --------------------------------------

def estimate_names(program) -> list[str]:
    """The learnt estimates, in the state's order: scalar estimates, then the elements of
    each learnt layer array (`name_j`, as CController.state_by_name names them)."""
    names = [s.name for s in program.estimates()]
    for layer in program.layers():
        for a in layer.arrays:
            if getattr(a, "estimate", True):
                names += [f"{a.name}_{j}" for j in range(layer.count)]
    return names


def state_names(program) -> list[str]:
    """The real-valued states after each step, as CController.state_by_name orders them."""
    names = [s.name for s in program.states]
    for layer in program.layers():
        for a in layer.arrays:
            names += [f"{a.name}_{j}" for j in range(layer.count)]
    return names


def _saturated_mask(gen) -> int:
    """The value of the step's "saturated" status bit (interface.json), 0 when it has none."""
    import json

    path = gen.out_dir / f"{gen.program.name}.interface.json"
    try:
        status = json.loads(path.read_text()).get("status", [])
    except (OSError, ValueError):
        return 1
    return next((int(s["value"]) for s in status if s.get("name") == "saturated"), 0)


def _literal(v: float) -> str:
    if not math.isfinite(v):
        raise ModelError("plant.x0", f"{v!r} is not finite", "give finite initial states")
    text = repr(float(v))
    return text if any(c in text for c in ".en") else text + ".0"


def struct_reader(fn: str, struct: str, ptr: str, names, arrays=()) -> str:
    """A C function `fn(const struct *ptr, double *v)` copying the named fields, then each
    (array, count), into v as doubles."""
    body = "".join(f"    v[{i}] = (double){ptr}->{n};\n" for i, n in enumerate(names))
    k = len(names)
    for a, c in arrays:
        body += f"    for (int j = 0; j < {c}; ++j) v[{k} + j] = (double){ptr}->{a}[j];\n"
        k += c
    return f"static void {fn}(const {struct} *{ptr}, double *v)\n{{\n    (void){ptr}; (void)v;\n{body}}}\n"


def state_arrays(program) -> list:
    """(array name, count) of the layer arrays in the state, as state_names orders them."""
    return [(a.name, layer.count) for layer in program.layers() for a in layer.arrays]


def glue(gen, plant: CPlant) -> str:
    """cloop_glue.h for one model: sizes, the controller's structs and the plant's C."""
    p = gen.program
    name = p.name
    ins, outs = [i.name for i in p.inputs], [o.name for o in p.outputs]
    scalars = [s.name for s in p.states]
    arrays = state_arrays(p)
    est_scalar = [s.name for s in p.estimates()]
    est_arrays = [(a.name, layer.count) for layer in p.layers() for a in layer.arrays if getattr(a, "estimate", True)]
    n_st = len(scalars) + sum(c for _, c in arrays)
    n_est = len(est_scalar) + sum(c for _, c in est_arrays)
    u_names, ref0 = list(p.u_names), list(p.ref0_names)
    if len(u_names) != plant.n_u:
        raise ModelError("plant.input", f"the controller drives {len(u_names)} inputs, the plant takes {plant.n_u}",
                         "give the plant one input per controller output u")
    if len(ref0) != plant.n_y:
        raise ModelError("plant.output", f"the controller tracks {len(ref0)} outputs, the plant has {plant.n_y}",
                         "give one reference per plant output")

    x0 = ", ".join(_literal(v) for v in plant.x0)
    load = "".join(f"    in->{n} = (LNOC_REAL)m[{i}];\n" for i, n in enumerate(ins))
    return f"""/* cloop_glue.h for {name}: written by host_tools/sil/cloop.py; do not edit. */
#include "{gen.h_file.name}"

#define CL_N_X {plant.n_x}
#define CL_N_U {len(u_names)}
#define CL_N_Y {len(ref0)}
#define CL_N_IN {len(ins)}
#define CL_N_OUT {len(outs)}
#define CL_N_ST {n_st}
#define CL_N_EST {n_est}
#define CL_SAT_MASK {_saturated_mask(gen)}u
#define CL_PLANT_NOISY {1 if plant.noisy else 0}

typedef {name}_state_t cl_state_t;
typedef {name}_inputs_t cl_inputs_t;
typedef {name}_outputs_t cl_outputs_t;
#define cl_ctrl_init(s) {name}_init((s), 0)
#define cl_ctrl_step {name}_step

static const double cl_x0[CL_N_X] = {{{x0}}};

static void cl_load_inputs(cl_inputs_t *in, const double *m)
{{
    (void)in; (void)m;
{load}}}

{struct_reader("cl_read_u", "cl_outputs_t", "o", u_names)}
{struct_reader("cl_read_ref0", "cl_outputs_t", "o", ref0)}
{struct_reader("cl_read_outputs", "cl_outputs_t", "o", outs)}
{struct_reader("cl_read_states", "cl_state_t", "s", scalars, arrays)}
{struct_reader("cl_read_estimates", "cl_state_t", "s", est_scalar, est_arrays)}
{plant.code}"""


# -- build -------------------------------------------------------------------

def _compile(cmd: list[str], target: Path) -> None:
    """Run gcc into a temporary name beside `target`, then rename (concurrent runs share the cache)."""
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=target.name + ".", suffix=target.suffix)
    os.close(fd)
    try:
        run_tool([*cmd, "-o", tmp])
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def library_dir(gen, kind: str, real: str, glue_name: str, glue_text: str, sources: list[Path], flags: list[str]):
    """(directory, shared library, built already) of a host library of `kind` for `gen` in
    `real`, keyed by everything that goes into it (the glue, the generated step, the sources,
    the flags); a new directory gets the glue header written and the step's object compiled
    with the SIL's host flags (the same machine code as the step CController loads)."""
    for src in sources:
        if not src.is_file():
            raise ToolError(f"{src} is missing: it must be installed as package data of host_tools.sil "
                            "(pyproject.toml [tool.setuptools.package-data]); reinstall lnoc")
    step = source_dir(gen)   # this generation's .h and .c (the directory may hold another's by now)
    key = "\0".join([glue_text, step.name, *(f.read_text() for f in sources), real, " ".join(STEP_CFLAGS + flags)])
    tag = hashlib.sha256(key.encode()).hexdigest()[:12]
    out = gen.out_dir.resolve() / kind / f"{gen.program.name}_{real}_{tag}"
    so = out / f"lib{gen.program.name}_{kind}_{real}.so"
    if so.exists():
        return out, so, True
    out.mkdir(parents=True, exist_ok=True)
    (out / glue_name).write_text(glue_text)
    _compile(["gcc", *STEP_CFLAGS, f"-DLNOC_REAL={real}", "-I", str(step), "-c", str(step / gen.c_file.name)],
             out / "step.o")
    return out, so, False


def build_cloop(gen, plant: CPlant, real: str) -> Path:
    """The shared library of the C loop for `gen` on `plant` in `real` ("float" or "double"), cached."""
    if real not in ("float", "double"):
        raise ModelError("--real", f"unknown arithmetic {real!r}", "use float or double")
    headers = [f for d in plant.include_dirs for f in sorted(Path(d).glob("*.h"))]
    out, so, built = library_dir(gen, "cloop", real, "cloop_glue.h", glue(gen, plant),
                                 [CLOOP_C, *[src for src, _ in plant.sources], *headers], LOOP_CFLAGS)
    if built:
        return so
    objs = [out / "step.o"]
    for i, (src, std) in enumerate(plant.sources):
        o = out / f"plant{i}.o"
        _compile(["gcc", f"-std={std}", "-O2", "-fPIC", "-c", str(src)], o)
        objs.append(o)
    incs = [a for d in [out, source_dir(gen), *plant.include_dirs] for a in ("-I", str(d))]
    loop_o = out / "cloop.o"
    _compile(["gcc", *LOOP_CFLAGS, f"-DLNOC_REAL={real}", *incs, "-c", str(CLOOP_C)], loop_o)
    objs.append(loop_o)
    _compile(["gcc", "-shared", *map(str, objs), "-lm"], so)
    return so


class _Lib:
    """ctypes view of one built loop."""

    _cache: dict = {}

    def __init__(self, so: Path):
        lib = ctypes.CDLL(str(so))
        P, i64, i32, d = ctypes.c_void_p, ctypes.c_int64, ctypes.c_int32, ctypes.c_double
        dp = ctypes.POINTER(ctypes.c_double)
        lib.cloop_sizes.restype = ctypes.c_size_t
        lib.cloop_sizes.argtypes = [ctypes.POINTER(ctypes.c_int32)]
        lib.cloop_new.restype = P
        lib.cloop_free.argtypes = [P]
        lib.cloop_init.argtypes = [P, d, d, i32, i32, i32, d, ctypes.c_uint64, i64]
        lib.cloop_run.restype = i64
        lib.cloop_run.argtypes = [P, i64, i32, dp, i64, ctypes.POINTER(i64), dp, dp, dp, dp,
                                  ctypes.POINTER(ctypes.c_int32)]
        lib.cloop_steps.restype = i64
        lib.cloop_steps.argtypes = [P]
        lib.cloop_diverged_at.restype = i64
        lib.cloop_diverged_at.argtypes = [P]
        lib.cloop_plant_state.argtypes = [P, dp]
        sizes = (ctypes.c_int32 * 8)()
        lib.cloop_sizes(sizes)
        (self.n_x, self.n_u, self.n_y, self.n_in, self.n_out, self.n_st, self.n_est, self.win_cols) = list(sizes)
        self.lib = lib

    @classmethod
    def load(cls, so: Path) -> "_Lib":
        if so not in cls._cache:
            cls._cache[so] = cls(so)
        return cls._cache[so]


def _ptr(a):
    if a is None:
        return None
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double if a.dtype == np.float64 else ctypes.c_int32))


# -- results -----------------------------------------------------------------

@dataclasses.dataclass
class Windows:
    """Per-window statistics of one run (a row per window; the last one may be partial,
    and a run that diverged ends with the window in which it stopped)."""

    h: float
    window_steps: int
    steps: np.ndarray  # samples in each window
    mean_abs_error: np.ndarray
    max_abs_error: np.ndarray
    saturated_fraction: np.ndarray
    estimate_names: list
    estimate_end: np.ndarray  # (windows, estimates): after the window's last step
    estimate_min: np.ndarray
    estimate_max: np.ndarray
    samples: int = 0  # samples run
    diverged_at: float | None = None  # t of the sample at which the run stopped

    @property
    def t_start(self) -> np.ndarray:
        return (np.cumsum(self.steps) - self.steps) * self.h

    @property
    def t_end(self) -> np.ndarray:
        return np.cumsum(self.steps) * self.h

    def __len__(self) -> int:
        return len(self.steps)

    @classmethod
    def from_rows(cls, rows: np.ndarray, names: list, h: float, window_steps: int, samples: int,
                  diverged_at: float | None) -> "Windows":
        n = len(names)
        return cls(h, window_steps, rows[:, 0].astype(np.int64), rows[:, 1].copy(), rows[:, 2].copy(),
                   rows[:, 3].copy(), list(names), rows[:, 5:5 + n].copy(), rows[:, 5 + n:5 + 2 * n].copy(),
                   rows[:, 5 + 2 * n:5 + 3 * n].copy(), samples, diverged_at)


@dataclasses.dataclass
class CLoopRun:
    windows: Windows
    trajectory: Trajectory | None
    controller: str
    wall_seconds: float

    @property
    def steps_per_second(self) -> float:
        return self.windows.samples / self.wall_seconds if self.wall_seconds > 0 else math.inf


class CLoop:
    """The C closed loop of one model in its scenario: built (and cached) once, then
    `run(steps, window_steps, record)` from t = 0 as often as wanted; a run goes into C in
    chunks of CHUNK samples, the window statistics carried in the C context.

    controller: "float" (the chip's arithmetic) or "double"."""

    def __init__(self, model, controller: str = "float", gen=None, scenario=None, seed: int = 0):
        if controller not in ("float", "double"):
            raise ModelError("controller", f"unknown arithmetic {controller!r}", "use 'float' or 'double'")
        self.model, self.controller, self.seed = model, controller, int(seed)
        self.scenario = sc = scenario or scenario_of(model)
        self.gen = gen or generate(model)
        self.program = prog = self.gen.program
        self.plant = c_plant(model, prog, sc)
        self._lib = _Lib.load(build_cloop(self.gen, self.plant, controller))
        self.h = float(model.h)
        self.latency = float(sc.latency)
        sub = self.plant.substeps
        self.n_old = max(1, int(round(sub * self.latency / self.h))) if self.latency > 0 else 0
        self.n_new = max(1, sub - self.n_old) if self.latency > 0 else 0
        self.noise = float(sc.sensor_noise) if self.plant.noisy else 0.0
        self.estimates = estimate_names(prog)
        self.states = state_names(prog)
        lib = self._lib
        expected = (self.plant.n_x, len(prog.u_names), len(prog.ref0_names), len(prog.inputs), len(prog.outputs),
                    len(self.states), len(self.estimates))
        got = (lib.n_x, lib.n_u, lib.n_y, lib.n_in, lib.n_out, lib.n_st, lib.n_est)
        if got != expected:  # pragma: no cover - the glue and the program disagree
            raise ToolError(f"C loop sizes {got} differ from the program's {expected}")
        self._ctx = lib.lib.cloop_new()
        if not self._ctx:  # pragma: no cover
            raise MemoryError("cloop_new")
        self._window = 0
        self.reset()

    def __del__(self):
        ctx, lib = getattr(self, "_ctx", None), getattr(self, "_lib", None)
        if ctx and lib is not None:
            lib.lib.cloop_free(ctx)
            self._ctx = None

    def reset(self, window_steps: int = 0) -> None:
        """Back to t = 0: the controller's init, the plant's x0, the noise generator's seed."""
        self._window = int(window_steps)
        self._lib.lib.cloop_init(self._ctx, self.h, self.latency, int(self.plant.substeps), self.n_old, self.n_new,
                                 self.noise, 1000 + self.seed, self._window)

    @property
    def samples(self) -> int:
        return int(self._lib.lib.cloop_steps(self._ctx))

    @property
    def diverged_at(self) -> int | None:
        k = int(self._lib.lib.cloop_diverged_at(self._ctx))
        return None if k < 0 else k

    def plant_state(self) -> np.ndarray:
        x = np.zeros(self._lib.n_x)
        self._lib.lib.cloop_plant_state(self._ctx, _ptr(x))
        return x

    def run(self, steps: int, window_steps: int = 0, record: bool = False) -> CLoopRun:
        """From t = 0, `steps` samples (fewer if the run diverges); windows of `window_steps`
        samples (0: one window); `record`: also the full arrays as a Trajectory."""
        steps = int(steps)
        if steps < 1:
            raise ModelError("steps", f"must be >= 1, got {steps}", "run at least one sample")
        window_steps = int(window_steps) if window_steps else steps
        if window_steps < 1:
            raise ModelError("window", "is shorter than one sample period", "give a window of at least h")
        if record and steps > MAX_RECORD:
            raise ModelError("record", f"{steps} samples is too many to record", f"record at most {MAX_RECORD} "
                             "samples; longer runs keep per-window statistics only")
        lib = self._lib
        n_win = -(-steps // window_steps)
        if n_win * lib.win_cols > MAX_WINDOW_VALUES:
            raise ModelError("window", f"{n_win} windows of {lib.win_cols} values is too many to keep",
                             f"give windows of at least {math.ceil(steps * lib.win_cols / MAX_WINDOW_VALUES)} samples")
        self.reset(window_steps)
        rows = np.zeros((n_win + 1, lib.win_cols))
        rec = None
        if record:
            rec = dict(y=np.full((steps, lib.n_y), np.nan), inp=np.full((steps, max(lib.n_in, 1)), np.nan),
                       out=np.full((steps, max(lib.n_out, 1)), np.nan), st=np.full((steps, max(lib.n_st, 1)), np.nan),
                       status=np.zeros(steps, dtype=np.int32))
        got = ctypes.c_int64(0)
        n_rows = done = 0
        t0 = time.perf_counter()
        while done < steps:
            chunk = min(CHUNK, steps - done)
            last = done + chunk >= steps
            args = [None] * 5
            if rec is not None:
                args = [_ptr(rec["y"][done:]), _ptr(rec["inp"][done:]), _ptr(rec["out"][done:]),
                        _ptr(rec["st"][done:]), _ptr(rec["status"][done:])]
            ran = lib.lib.cloop_run(self._ctx, chunk, 1 if last else 0, _ptr(rows[n_rows:]), len(rows) - n_rows,
                                    ctypes.byref(got), *args)
            n_rows += int(got.value)
            done += int(ran)
            if ran < chunk:  # diverged: the window in which it stopped is flushed
                break
        wall = time.perf_counter() - t0
        k_div = self.diverged_at
        win = Windows.from_rows(rows[:n_rows], self.estimates, self.h, window_steps, done,
                                None if k_div is None else k_div * self.h)
        traj = self._trajectory(rec, steps, done) if rec is not None else None
        return CLoopRun(win, traj, self.controller, wall)

    def _trajectory(self, rec, steps: int, done: int) -> Trajectory:
        prog, h = self.program, self.h
        t = np.arange(steps) * h
        y = rec["y"][:, 0] if self._lib.n_y == 1 else rec["y"]
        names = [i.name for i in prog.inputs]
        inputs = [dict(zip(names, map(float, row))) for row in rec["inp"][:done, :len(names)]]
        outs = {o.name: rec["out"][:, j].copy() for j, o in enumerate(prog.outputs)}
        states = {n: rec["st"][:, j].copy() for j, n in enumerate(self.states)}
        status = rec["status"].astype(int)
        return Trajectory(h, t, y, inputs, outs, states, status, list(prog.ref0_names))


# -- the functions the tools call -------------------------------------------

def _steps(model, seconds, sc) -> int:
    s = sc.seconds if seconds is None else seconds
    if not (isinstance(s, (int, float)) and math.isfinite(s) and s > 0):
        raise ModelError("seconds", f"must be a finite number > 0, got {s!r}", "give a positive run length")
    return max(1, int(round(s / float(model.h))))


def run_cloop(model, seconds: float | None = None, controller: str = "float", window_s: float | None = None,
              record: bool = False, gen=None, scenario=None, seed: int = 0) -> CLoopRun:
    """The C closed loop for `seconds` (default: the scenario's) with windows of `window_s`
    (default: one window), optionally recording the full trajectory."""
    sc = scenario or scenario_of(model)
    loop = CLoop(model, controller, gen=gen, scenario=sc, seed=seed)
    n = _steps(model, seconds, sc)
    w = n if window_s is None else max(1, int(round(window_s / float(model.h))))
    return loop.run(n, w, record=record)


def run_c_closed_loop(model, seconds: float | None = None, controller: str | None = None, gen=None,
                      scenario=None, seed: int = 0) -> Trajectory:
    """`host_tools.sil.run.run_closed_loop` in C: the same Trajectory.  controller "float" or
    "double"; None: run_closed_loop's own default."""
    if controller is None:
        import inspect

        from host_tools.sil.run import run_closed_loop

        controller = inspect.signature(run_closed_loop).parameters["controller"].default
    return run_cloop(model, seconds, controller, record=True, gen=gen, scenario=scenario, seed=seed).trajectory


def trajectory_windows(traj: Trajectory, window_steps: int, estimates: list[str], saturated_mask: int = 1) -> Windows:
    """The statistics cloop.c keeps, from a recorded (e.g. Python) trajectory: the reference
    the C windows are tested against."""
    n = len(traj.inputs)  # samples run (run.py records the sample at which it stops)
    e = np.abs(traj.error[:n])
    sat = (np.asarray(traj.status[:n]) & saturated_mask) != 0 if saturated_mask else np.zeros(n, bool)
    est = np.stack([np.asarray(traj.states[name][:n]) for name in estimates], axis=1) if estimates else np.zeros((n, 0))
    rows = []
    for a in range(0, n, window_steps):
        b = min(a + window_steps, n)
        rows.append([b - a, float(np.mean(e[a:b])), float(np.max(e[a:b])), float(np.mean(sat[a:b])), (b - 1) * traj.h,
                     *est[b - 1], *np.min(est[a:b], axis=0), *np.max(est[a:b], axis=0)])
    finite = np.isfinite(traj.error[:n]) & np.all(np.isfinite(est), axis=1) if n else np.zeros(0, bool)
    stopped = n < len(traj.t) or (n and not finite[-1])
    return Windows.from_rows(np.array(rows).reshape(len(rows), 5 + 3 * len(estimates)), estimates, traj.h,
                             window_steps, n, (n - 1) * traj.h if stopped else None)


# -- soak ----------------------------------------------------------------------

BASELINE_S = 60.0
DEGRADE_RATIO = 1.5


def _pair(v):
    """(lo, hi) from a bound spec: a number b -> (-b, b), a pair, or an object with lo/hi."""
    if isinstance(v, bool):
        return None
    if isinstance(v, (int, float)):
        return (-abs(float(v)), abs(float(v)))
    for lo, hi in (("lo", "hi"), ("low", "high"), ("lower", "upper"), ("min", "max")):
        if hasattr(v, lo) and hasattr(v, hi):
            return _pair((getattr(v, lo), getattr(v, hi)))
    if isinstance(v, dict):
        for lo, hi in (("lo", "hi"), ("low", "high"), ("lower", "upper"), ("min", "max")):
            if lo in v and hi in v:
                return _pair((v[lo], v[hi]))
        return None
    if isinstance(v, (list, tuple, np.ndarray)) and len(v) == 2 and all(
            isinstance(a, (int, float, np.floating)) and not isinstance(a, bool) for a in v):
        lo, hi = float(v[0]), float(v[1])
        return (lo, hi) if lo <= hi else None
    return None


def _group(name: str) -> str:
    """W1_0_1 -> W1, net_wo_7 -> net_wo, Wf_3_5 -> Wf."""
    return re.sub(r"(_\d+)+$", "", name)


def declared_bounds(model, names: list[str]) -> tuple[dict, str]:
    """Estimate name -> (lo, hi) from the model's `aux.robust.box`, when it declares one,
    and a note saying where the bounds came from (or why there are none).

    Accepted forms of box: a number b (every estimate in [-b, b]); a pair (lo, hi); a list
    with one number or pair per estimate; a dict from an estimate's name or its group (the
    name without its indices: W1, W2, Wf, Wg, net_wo, or wo for net_wo) to a number, a
    pair, or a list with one per element of the group; an object with lo/hi (low/high,
    lower/upper, min/max)."""
    aux = getattr(model, "aux", None)
    robust = getattr(aux, "robust", None)
    if isinstance(robust, dict):
        box = robust.get("box")
    else:
        box = getattr(robust, "box", None)
    if robust is None or box is None:
        return {}, "no bound declared (aux.robust.box): estimate ranges reported, not judged"
    out: dict = {}
    whole = _pair(box)
    if whole is not None:
        return {n: whole for n in names}, "aux.robust.box"
    if isinstance(box, (list, tuple)) and len(box) == len(names):
        pairs = [_pair(v) for v in box]
        if all(p is not None for p in pairs):
            return dict(zip(names, pairs)), "aux.robust.box"
    if isinstance(box, dict):
        groups: dict = {}
        for n in names:
            groups.setdefault(_group(n), []).append(n)
        for key, spec in box.items():
            key = str(key)
            if key in names and _pair(spec) is not None:
                out[key] = _pair(spec)
                continue
            members = groups.get(key) or groups.get(f"net_{key}") or []
            if not members:
                continue
            p = _pair(spec)
            if p is not None:
                out.update({n: p for n in members if n not in out})
            elif isinstance(spec, (list, tuple, np.ndarray)):
                flat = list(spec)
                if len(flat) != len(members):  # e.g. a matrix of numbers, one per element
                    try:
                        flat = list(np.asarray(spec, dtype=float).ravel())
                    except (TypeError, ValueError):
                        flat = []
                if len(flat) == len(members) and all(_pair(v) is not None for v in flat):
                    out.update({n: _pair(v) for n, v in zip(members, flat) if n not in out})
        if out:
            return out, "aux.robust.box"
    return {}, f"aux.robust.box {box!r} not understood: estimate ranges reported, not judged"


def _fmt_t(t: float) -> str:
    return f"{t:g}"


def judge(windows: Windows, bounds: dict, run_seconds: float | None = None, baseline_s: float = BASELINE_S,
          ratio: float = DEGRADE_RATIO) -> dict:
    """Which windows degrade: mean |e| above `ratio` x the first-minute mean |e| (judged on the
    windows after that minute), an estimate outside its bound, or the run stopping (diverged).

    The first minute is the windows that end by `baseline_s` -- by half the run when the
    run is shorter than 2 `baseline_s` -- and at least the first window."""
    t_end, t_start = windows.t_end, windows.t_start
    if len(windows) == 0:
        return {"baseline_mean_abs_error": math.nan, "baseline_seconds": 0.0, "threshold": math.nan, "degraded": []}
    planned = float(t_end[-1]) if run_seconds is None else max(float(run_seconds), float(t_end[-1]))
    first = t_end <= min(baseline_s, 0.5 * planned) + 0.5 * windows.h
    if not first.any():
        first = np.zeros(len(windows), bool)
        first[0] = True
    w = windows.steps[first].astype(float)
    base = float(np.sum(windows.mean_abs_error[first] * w) / np.sum(w))
    base_end = float(t_end[first][-1])
    threshold = ratio * base
    idx = {n: i for i, n in enumerate(windows.estimate_names)}
    out = []
    for k in range(len(windows)):
        reasons = []
        m = float(windows.mean_abs_error[k])
        if windows.diverged_at is not None and k == len(windows) - 1:
            reasons.append(f"diverged at t = {windows.diverged_at:.3f} s")
        if not math.isfinite(m):
            if not reasons:
                reasons.append("mean |e| is not finite")
        elif t_start[k] >= base_end - 0.5 * windows.h and math.isfinite(threshold) and m > threshold:
            reasons.append(f"mean |e| {m:.4g} > {threshold:.4g} ({ratio:g} x the first minute's {base:.4g})")
        for name, (lo, hi) in bounds.items():
            j = idx.get(name)
            if j is None:
                continue
            a, b = float(windows.estimate_min[k, j]), float(windows.estimate_max[k, j])
            if not (a >= lo and b <= hi):
                reasons.append(f"{name} in [{a:.4g}, {b:.4g}] leaves its bound [{lo:g}, {hi:g}]")
        if reasons:
            out.append({"window": k + 1, "t_start": float(t_start[k]), "t_end": float(t_end[k]), "reasons": reasons})
    return {"baseline_mean_abs_error": base, "baseline_seconds": base_end, "threshold": threshold, "degraded": out}


def soak(model, hours: float, window_s: float | None = None, controller: str = "float", seed: int = 0, sets=(),
         gen=None, scenario=None) -> dict:
    """`lnoc soak`: the C closed loop for `hours` of simulated time in the model's scenario,
    per-window measures, and the windows that degrade.  `model` an LnocModel or a reference."""
    from lnoc_codegen.loader import load

    if not (isinstance(hours, (int, float)) and not isinstance(hours, bool) and math.isfinite(hours) and hours > 0):
        raise ModelError("--hours", f"must be a number > 0, got {hours!r}", "give the simulated time, e.g. --hours 1")
    if hours > 1000:
        raise ModelError("--hours", f"{hours:g} h is more than 1000 h", "soak at most 1000 h of simulated time")
    m = load(model, seed=seed, sets=sets) if not hasattr(model, "plant") else model
    seconds = hours * 3600.0
    h = float(m.h)
    if window_s is None:
        window_s = min(BASELINE_S, seconds / 10.0)
    if not (isinstance(window_s, (int, float)) and math.isfinite(window_s) and window_s > 0):
        raise ModelError("--window-s", f"must be a number > 0, got {window_s!r}", "give the window in seconds, e.g. 60")
    if window_s > seconds * (1 + 1e-12):
        raise ModelError("--window-s", f"{window_s:g} s is longer than the run ({seconds:g} s)",
                         f"give --window-s <= {seconds:g} or a longer --hours")
    if window_s < h * (1 - 1e-9):
        raise ModelError("--window-s", f"{window_s:g} s is shorter than the sample period h = {h:g} s",
                         f"give --window-s >= {h:g}")
    sc = scenario or scenario_of(m)
    loop = CLoop(m, controller, gen=gen, scenario=sc, seed=seed)
    n = max(1, int(round(seconds / h)))
    w = max(1, int(round(window_s / h)))
    if -(-n // w) * loop._lib.win_cols > MAX_WINDOW_VALUES:
        raise ModelError("--window-s", f"{window_s:g} s makes {-(-n // w)} windows of {loop._lib.win_cols} values",
                         f"give --window-s >= {math.ceil(n * loop._lib.win_cols / MAX_WINDOW_VALUES) * h:g}")
    run = loop.run(n, w)
    win = run.windows
    bounds, bounds_note = declared_bounds(m, win.estimate_names)
    verdict = judge(win, bounds, n * h)
    bad = {d["window"]: d["reasons"] for d in verdict["degraded"]}
    rows = []
    for k in range(len(win)):
        rows.append({
            "window": k + 1, "t_start": float(win.t_start[k]), "t_end": float(win.t_end[k]),
            "steps": int(win.steps[k]), "mean_abs_error": float(win.mean_abs_error[k]),
            "max_abs_error": float(win.max_abs_error[k]), "saturated_fraction": float(win.saturated_fraction[k]),
            "estimates": {name: {"end": float(win.estimate_end[k, j]), "min": float(win.estimate_min[k, j]),
                                 "max": float(win.estimate_max[k, j])} for j, name in enumerate(win.estimate_names)},
            "degraded": k + 1 in bad, "reasons": bad.get(k + 1, []),
        })
    first = verdict["degraded"][0] if verdict["degraded"] else None
    return {
        "example": m.name, "controller_real": controller, "hours": float(hours), "seconds": n * h, "h": h,
        "steps": n, "steps_run": win.samples, "window_s": w * h, "windows_expected": -(-n // w),
        "plant": loop.plant.kind, "substeps": int(loop.plant.substeps), "latency": loop.latency,
        "sensor_noise": loop.noise, "noise_generator": "xoshiro256** + polar Gaussian (not Python's random.gauss)",
        "wall_seconds": run.wall_seconds, "steps_per_second": run.steps_per_second,
        "diverged_at": win.diverged_at, "baseline_seconds": verdict["baseline_seconds"],
        "baseline_mean_abs_error": verdict["baseline_mean_abs_error"], "degrade_ratio": DEGRADE_RATIO,
        "threshold": verdict["threshold"], "bounds": {k: list(v) for k, v in bounds.items()},
        "bounds_note": bounds_note,
        "windows": rows, "degraded": verdict["degraded"], "first_degraded": first, "ok": first is None,
    }


def format_soak(r: dict) -> str:
    """The text `lnoc soak` prints."""
    names = list(r["windows"][0]["estimates"]) if r["windows"] else []
    groups: dict = {}
    for n in names:
        groups.setdefault(n if len(names) <= 4 else _group(n), []).append(n)
    lines = [f"soak {r['example']}: {r['hours']:g} h simulated ({r['steps']:,} samples at h = {r['h'] * 1e3:g} ms, "
             f"{r['windows_expected']} windows of {r['window_s']:g} s), {r['controller_real']} controller, "
             f"plant {r['plant']}; {r['wall_seconds']:.2f} s wall ({r['steps_per_second']:.3g} samples/s)"]
    head = f"{'win':>4} {'t/s':>15} {'mean|e|':>10} {'max|e|':>10} {'sat%':>6}"
    for g, members in groups.items():
        label = g if len(members) == 1 else f"{g}[{len(members)}]"
        head += f"  {label + ' [min, max]':>24}"
    lines.append(head)
    for w in r["windows"]:
        t = f"{_fmt_t(w['t_start'])}-{_fmt_t(w['t_end'])}"
        line = (f"{w['window']:>4} {t:>15} {w['mean_abs_error']:>10.4g} {w['max_abs_error']:>10.4g} "
                f"{100 * w['saturated_fraction']:>6.1f}")
        for members in groups.values():
            lo = min(w["estimates"][n]["min"] for n in members)
            hi = max(w["estimates"][n]["max"] for n in members)
            line += f"  {f'[{lo:.4g}, {hi:.4g}]':>24}"
        if w["degraded"]:
            line += "  <- degraded"
        lines.append(line)
    lines.append(f"first minute ({_fmt_t(r['baseline_seconds'])} s): mean |e| {r['baseline_mean_abs_error']:.4g}; "
                 f"a later window degrades above {r['degrade_ratio']:g}x = {r['threshold']:.4g}")
    if r["bounds"]:
        lines.append(f"bounds ({r['bounds_note']}): " + ", ".join(
            f"{k} [{lo:g}, {hi:g}]" for k, (lo, hi) in list(r["bounds"].items())[:8])
            + (" ..." if len(r["bounds"]) > 8 else ""))
    else:
        lines.append(f"bounds: {r['bounds_note']}")
    if r["diverged_at"] is not None:
        lines.append(f"the run stopped (non-finite or |x| > 1e6) at t = {r['diverged_at']:.3f} s, "
                     f"window {len(r['windows'])} of {r['windows_expected']}")
    if r["first_degraded"]:
        d = r["first_degraded"]
        more = len(r["degraded"]) - 1
        tail = f" ({more} more window{'s' if more != 1 else ''} degrade)" if more else ""
        lines.append(f"DEGRADED: first at window {d['window']} ({_fmt_t(d['t_start'])}-{_fmt_t(d['t_end'])} s): "
                     + "; ".join(d["reasons"]) + tail)
    else:
        lines.append("OK: no window degrades")
    return "\n".join(lines)

