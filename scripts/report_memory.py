"""Peak memory of `lnoc report` on a long log (issue 21: a day at 100 Hz, 8.6e6 rows, in < 300 MB).

    python scripts/report_memory.py [--rows 8640000] [--csv PATH] [--limit-mb 300] [--in-memory]

Writes a CSV as `lnoc log` writes it (the dc_motor telemetry's columns, 100 frames/s, a sine
tracking error; unless --csv names one that exists), runs `lnoc report CSV --json` in a child
process and prints the child's peak resident memory (getrusage's ru_maxrss), the rows it
reported and the time it took.  --in-memory also measures the whole-log loader (`load_run`,
what `--plot` uses) for comparison.  Exit 1 when the peak is above --limit-mb.  A measurement
printed by a command, not a test: it takes about a minute for a day's log.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from host_tools.logger.csvlog import header  # noqa: E402
from lnoc_codegen.telemetry import dc_motor_schema  # noqa: E402

BLOCK = 200_000


def write_log(path: Path, rows: int) -> None:
    schema = dc_motor_schema()
    names = [c.split(" [")[0] for c in header(schema)]
    with open(path, "w") as f:
        f.write(",".join(header(schema)) + "\n")
        for a in range(0, rows, BLOCK):
            k = np.arange(a, min(rows, a + BLOCK))
            t = k * 0.01
            cols = {"t": np.round(t, 9), "seq": k % 65536, "segment": np.zeros_like(k), "tick": 10 * k,
                    "theta_d": np.sin(t), "theta": np.sin(t) - 0.05 * np.sin(2 * np.pi * t), "omega_e": np.cos(t),
                    "u": 3.0 * np.cos(t), "cycles_last": np.full_like(k, 7000), "cycles_max": np.full_like(k, 8000),
                    "flags": np.ones_like(k)}
            block = np.column_stack([cols.get(n, np.zeros(len(k))) for n in names])
            np.savetxt(f, block, fmt="%.9g", delimiter=",")


_WRAPPER = ("import resource, subprocess, sys; p = subprocess.run(sys.argv[1:], capture_output=True, text=True); "
            "sys.stdout.write(p.stdout); sys.stderr.write(p.stderr); "
            "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, file=sys.stderr); sys.exit(p.returncode)")


def peak_of(argv: list[str]) -> tuple[float, float, subprocess.CompletedProcess]:
    """(peak RSS in MB, seconds, the process) of argv, run as the only child of a small wrapper
    (getrusage's RUSAGE_CHILDREN is the largest of all of a process's children)."""
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-c", _WRAPPER, *argv], capture_output=True, text=True)
    seconds = time.monotonic() - t0
    *err, last = p.stderr.rstrip("\n").split("\n")
    p.stderr = "\n".join(err)
    return int(last) / 1024.0, seconds, p


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=8_640_000, help="rows of the log (default 8,640,000: 24 h at 100 Hz)")
    ap.add_argument("--csv", type=Path, default=None, help="the log (default build/report_memory/day.csv)")
    ap.add_argument("--limit-mb", type=float, default=300.0, help="exit 1 above this peak (default 300)")
    ap.add_argument("--in-memory", action="store_true", help="also measure load_run (the whole log in memory)")
    args = ap.parse_args()
    path = args.csv or ROOT / "build" / "report_memory" / f"rows_{args.rows}.csv"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        t0 = time.monotonic()
        write_log(path, args.rows)
        print(f"wrote {path} ({path.stat().st_size / 1e6:.0f} MB, {args.rows:,} rows) in {time.monotonic() - t0:.0f} s")
    peak, seconds, p = peak_of([sys.executable, "-m", "host_tools.cli", "report", str(path), "--json"])
    if p.returncode != 0:
        print(p.stderr.strip(), file=sys.stderr)
        return 3
    m = json.loads(p.stdout)["runs"][0]["measures"]
    print(f"lnoc report {path.name}: {m['samples']:,} rows, duration {m['duration_s']:.2f} s, mean |e| "
          f"{m['mean_abs_error']:.6f}; peak RSS {peak:.0f} MB (limit {args.limit_mb:g} MB), {seconds:.0f} s")
    if args.in_memory:
        code = ("import sys; from host_tools.report import load_run; r = load_run(sys.argv[1]); "
                "print(len(r.t))")
        peak2, seconds2, p2 = peak_of([sys.executable, "-c", code, str(path)])
        print(f"load_run (the whole log in memory, as --plot): peak RSS {peak2:.0f} MB, {seconds2:.0f} s"
              + ("" if p2.returncode == 0 else f" (failed: {p2.stderr.strip()[-200:]})"))
    return 0 if peak <= args.limit_mb else 1


if __name__ == "__main__":
    sys.exit(main())
