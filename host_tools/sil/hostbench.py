"""`lnoc bench --host`: the host paths' speed and memory, each against the implementation it
replaced, measured in the same run (a benchmark: it prints numbers and fails only if a tool does).

* replay: `lnoc replay --target host-float` end to end on N steps (a subprocess: startup,
  generation, the batched C pass of creplay.py; its wall time and peak RSS), against the
  per-step path it replaced (host_tools.api.replay through ctypes plus csv formatting in
  Python, as cmd_replay did), timed on fewer steps and given in steps/s;
* SIL closed loop: the C loop (cloop.py) against the Python loop (run.py `run_closed_loop`)
  on the same model and scenario, steps/s each, and the mean |e| of both (they agree for a
  noise-free scenario).
"""
from __future__ import annotations

import csv
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _write_inputs(path: Path, model, n: int) -> list[str]:
    """n rows of t and every controller input: the model's own closed loop, repeated."""
    from host_tools.sil.build import generate
    from host_tools.sil.run import run_closed_loop

    gen = generate(model)
    names = [i.name for i in gen.program.inputs]
    traj = run_closed_loop(model, seconds=min(8.0, n * float(model.h)), controller="double", gen=gen)
    base = np.array([[r[k] for k in names] for r in traj.inputs])
    h = float(model.h)
    with path.open("w") as f:
        f.write(",".join(["t", *names]) + "\n")
        for k in range(n):
            row = base[k % len(base)]
            f.write(repr(k * h) + "," + ",".join(repr(float(v)) for v in row) + "\n")
    return names


def _old_replay(model, inputs: Path, out: Path, names: list[str]) -> None:
    """The replay as cmd_replay ran it before the batched path (kept here as the anchor)."""
    from host_tools.api import replay

    with inputs.open(newline="") as f:
        reader = csv.DictReader(f)
        ts, rows = [], []
        for row in reader:
            ts.append(float(row["t"]))
            rows.append({n: float(row[n]) for n in names})
    results = replay(model, rows, "host-float")
    with out.open("w", newline="") as f:
        cols = ["t", *results[0].keys()]
        w = csv.writer(f)
        w.writerow(cols)
        for t, r in zip(ts, results):
            w.writerow([repr(t)] + [repr(r[c]) if math.isfinite(r[c]) else str(r[c]) for c in cols[1:]])


LAUNCHER = """
import os, sys, time
t0 = time.perf_counter()
pid = os.fork()
if pid == 0:
    os.execv(sys.argv[1], sys.argv[1:])
_, status, usage = os.wait4(pid, 0)
print(time.perf_counter() - t0, usage.ru_maxrss, os.waitstatus_to_exitcode(status))
"""


def _run_child(cmd: list[str]) -> tuple[float, int]:
    """(wall seconds, peak RSS in bytes) of a child process.  A small launcher forks it, so the
    child's peak is its own (a child forked from this process would start as a copy of it and
    report this process's memory as its peak)."""
    proc = subprocess.run([sys.executable, "-c", LAUNCHER, *cmd], capture_output=True, text=True)
    wall, rss, code = proc.stdout.split()
    if int(code) != 0 or proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {proc.stderr.strip()[-500:]}")
    return float(wall), int(rss) * 1024


def replay_bench(ref: str = "dc_motor", steps: int = 1_000_000, old_steps: int = 50_000) -> dict:
    from host_tools.sil.creplay import replay_csv
    from host_tools.sil.build import generate
    from lnoc_codegen.loader import load

    model = load(ref)
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        inp, out = d / "in.csv", d / "out.csv"
        names = _write_inputs(inp, model, steps)
        lnoc = [sys.executable, "-m", "host_tools.cli", "replay", ref, "--inputs", str(inp), "--out", str(out)]
        _run_child(lnoc)                               # builds and caches the library
        wall, rss = _run_child(lnoc)
        gen = generate(model)
        t0 = time.perf_counter()
        replay_csv(model, inp, out, real="float", gen=gen)
        inproc = time.perf_counter() - t0
        small = d / "small.csv"
        with inp.open() as f, small.open("w") as g:
            for k, line in enumerate(f):
                if k > old_steps:
                    break
                g.write(line)
        t0 = time.perf_counter()
        _old_replay(model, small, d / "old.csv", names)
        old = time.perf_counter() - t0
    return {"model": ref, "steps": steps, "command_wall_s": wall, "command_steps_per_s": steps / wall,
            "command_peak_rss_mb": rss / 2**20, "batched_pass_s": inproc, "batched_steps_per_s": steps / inproc,
            "before_steps": old_steps, "before_steps_per_s": old_steps / old,
            "ratio_command_vs_before": (steps / wall) / (old_steps / old)}


def closed_loop_bench(ref: str = "dc_motor", seconds: float | None = None, long_steps: int = 2_000_000) -> dict:
    from host_tools.sil.cloop import CLoop
    from host_tools.sil.build import generate
    from host_tools.sil.run import run_closed_loop
    from host_tools.scenario import scenario_of
    from lnoc_codegen.loader import load

    model = load(ref)
    sc = scenario_of(model)
    seconds = float(seconds if seconds is not None else sc.seconds)
    gen = generate(model)
    t0 = time.perf_counter()
    traj = run_closed_loop(model, seconds, controller="float", gen=gen)
    py = time.perf_counter() - t0
    n = len(traj.t)
    loop = CLoop(model, "float", gen=gen)
    run = loop.run(n)                                   # the same samples, in C
    long = loop.run(long_steps, window_steps=long_steps // 100)
    return {"model": ref, "steps": n, "python_steps_per_s": n / py,
            "c_steps_per_s": long.windows.samples / long.wall_seconds, "c_long_steps": long_steps,
            "ratio": (long.windows.samples / long.wall_seconds) / (n / py),
            "python_mean_abs_error": float(np.mean(np.abs(traj.error))),
            "c_mean_abs_error": float(np.mean(run.windows.mean_abs_error))}


def format_host(r: dict) -> str:
    rp, cl = r["replay"], r["closed_loop"]
    return "\n".join([
        f"host paths, {rp['model']}:",
        f"  lnoc replay --target host-float, {rp['steps']:,} steps end to end: {rp['command_wall_s']:.2f} s "
        f"({rp['command_steps_per_s']:,.0f} steps/s, peak RSS {rp['command_peak_rss_mb']:.0f} MB); "
        f"the batched C pass alone {rp['batched_steps_per_s']:,.0f} steps/s",
        f"  the per-step path it replaced: {rp['before_steps_per_s']:,.0f} steps/s (on {rp['before_steps']:,} steps): "
        f"x{rp['ratio_command_vs_before']:.0f}",
        f"  SIL closed loop: C {cl['c_steps_per_s']:,.0f} steps/s ({cl['c_long_steps']:,} steps), Python "
        f"{cl['python_steps_per_s']:,.0f} steps/s: x{cl['ratio']:.0f}; mean |e| C {cl['c_mean_abs_error']:.6g}, "
        f"Python {cl['python_mean_abs_error']:.6g} ({cl['steps']} steps)",
    ])
