"""`lnoc bench --generator`: how generation time and memory grow with the model.

Each point is one `lnoc generate MODEL --out DIR` in a fresh process, exactly as a user runs
it (interpreter start and imports included): its wall time, its CPU time (user + system, from
the child's rusage, so another process's load changes it little) and its peak resident memory
(ru_maxrss).  example1 runs first and its CPU time is the unit of the last column, the
issue-23 criterion (the 30-state chain within 2.5x example1, measured in the same run).  The
models are lnoc_codegen.scaling's: the n-state chain (n^2 + n estimates) and ch4_sim with N
neurons.  A benchmark, not a check: it fails only if a generation fails.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from lnoc_codegen import scaling
from lnoc_codegen.errors import ToolError

BASE = "example1"


def points(states=scaling.STATES, neurons=scaling.NEURONS) -> list[dict]:
    """The models of one run: example1, then the chains, then the networks."""
    out = [{"model": BASE, "ref": BASE, "states": 2, "neurons": 0}]
    out += [{"model": f"chain{n}", "ref": f"lnoc_codegen.scaling:chain{n}", "states": n, "neurons": 0}
            for n in states]
    out += [{"model": f"network{k}", "ref": f"lnoc_codegen.scaling:network{k}", "states": 2, "neurons": k}
            for k in neurons]
    return out


def generate_once(ref: str, out_dir: Path) -> dict:
    """One `lnoc generate ref` in a fresh process: wall and CPU seconds, peak RSS in MiB, and
    the FLOPs per step it reports."""
    cmd = [sys.executable, "-m", "host_tools.cli", "generate", ref, "--out", str(out_dir), "--json"]
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, text=True)
        _, status, usage = os.wait4(proc.pid, 0)   # reaped here, for this child's own rusage
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
    if proc.returncode != 0:
        raise ToolError(f"lnoc generate {ref} failed (exit {proc.returncode}):\n{stderr.strip()[-2000:]}")
    return {"wall_s": round(wall, 3), "cpu_s": round(usage.ru_utime + usage.ru_stime, 3),
            "peak_rss_mib": round(usage.ru_maxrss / 1024, 1), "flops": json.loads(stdout)["flops"]["total"]}


def run(states=scaling.STATES, neurons=scaling.NEURONS, progress=None) -> dict:
    """Every point of one run, with each one's CPU time over example1's."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="lnoc_genbench_") as tmp:
        for point in points(states, neurons):
            if progress:
                progress(point["model"])
            rows.append(point | generate_once(point["ref"], Path(tmp) / point["model"]))
    base = rows[0]["cpu_s"]
    for r in rows:
        r["cpu_vs_example1"] = round(r["cpu_s"] / base, 2)
    return {"command": "lnoc generate MODEL --out DIR --json, one fresh process each", "python": sys.version.split()[0],
            "cpus": os.cpu_count(), "load_1min_before": round(os.getloadavg()[0], 2), "results": rows}


def format_table(doc: dict) -> str:
    head = (f"{'model':<13}{'states':>7}{'neurons':>8}{'FLOPs':>7}{'wall s':>8}{'CPU s':>7}"
            f"{'CPU / example1':>16}{'peak MiB':>10}")
    lines = [head]
    for r in doc["results"]:
        lines.append(f"{r['model']:<13}{r['states']:>7}{r['neurons'] or '-':>8}{r['flops']:>7}{r['wall_s']:>8.2f}"
                     f"{r['cpu_s']:>7.2f}{r['cpu_vs_example1']:>16.2f}{r['peak_rss_mib']:>10.1f}")
    lines.append(f"(one fresh `lnoc generate` each: interpreter start and imports included; CPU = user + system of "
                 f"the process; load average before the run {doc['load_1min_before']} on {doc['cpus']} CPUs)")
    return "\n".join(lines)
