"""Build and run the PIL: the firmware ELF in simavr against the model's own plant (its
scenario's: the sympy plant as C, or a registered plant such as the reference DC motor),
coupled through the peripherals of the model's I/O map.

    python -m host_tools.pil.run dc_motor --seconds 8 [--gen-dir DIR] [--json]

`run_pil` returns the decoded telemetry, the plant trajectory, the firmware's own
cycle statistics (read from its RAM at the end) and the tracking measures.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import struct
import subprocess
import sys
import tempfile

import numpy as np

from lnoc_codegen.errors import ToolError

from . import build, frames

FINAL_WINDOW_SECONDS = 1.0


# struct lnoc_stats of firmware/stats.h (AVR: no alignment padding, little-endian): steps,
# cycles_sum (64-bit), cycles min/max/last, overruns, period_cycles_lo, busy_max,
# latency_max, latency_sum (64-bit), encoder_errors, overrun_run_max, faults, wdt_resets,
# frames_deferred, frame_cycles_max, fault_tick (u32), fault_first (u8).
STATS_FORMAT = "<IQHHHHHHHQHBBBHHIB"
_STATS_FORMAT_NO_FAULT_TICK = "<IQHHHHHHHQHBBBHH"
_STATS_FORMAT_NO_DEFERRED = "<IQHHHHHHHQHBBB"
_STATS_FORMAT_32 = "<IIHHHHHHHI"   # before the 64-bit sums (no fault fields)
NO_FAULT_TICK = 0xFFFFFFFF


def _flag_names(bits: int) -> list[str]:
    return ([n for b, n in sorted(frames.FLAG_NAMES.items()) if bits >> b & 1]
            + [f"bit{b}" for b in range(8) if bits >> b & 1 and b not in frames.FLAG_NAMES])


def parse_stats(raw: bytes, period_cycles: int) -> dict:
    """struct lnoc_stats as the harness dumped it from RAM (the whole symbol: its size
    tells the layout; an ELF from before the 64-bit sums, or the fault tick, still parses)."""
    extra = {}
    if len(raw) >= struct.calcsize(_STATS_FORMAT_NO_DEFERRED):
        fmt = next(f for f in (STATS_FORMAT, _STATS_FORMAT_NO_FAULT_TICK, _STATS_FORMAT_NO_DEFERRED)
                   if len(raw) >= struct.calcsize(f))
        fields = struct.unpack(fmt, raw[:struct.calcsize(fmt)]) + (0, 0, NO_FAULT_TICK, 0)[len(fmt) - 15:]
        (steps, cyc_sum, cmin, cmax, clast, overruns, _period_lo, busy_max, lat_max, lat_sum,
         enc_errors, run_max, faults, wdt_resets, deferred, frame_max, fault_tick, fault_first) = fields
        extra = {"encoder_errors": enc_errors, "overrun_run_max": run_max, "wdt_resets": wdt_resets,
                 "frames_deferred": deferred, "frame_cycles_max": frame_max,
                 "faults": _flag_names(faults),
                 "fault_tick": None if fault_tick == NO_FAULT_TICK else fault_tick,
                 "fault_first": _flag_names(fault_first)}
    else:
        (steps, cyc_sum, cmin, cmax, clast, overruns, _period_lo, busy_max, lat_max,
         lat_sum) = struct.unpack(_STATS_FORMAT_32, raw[:struct.calcsize(_STATS_FORMAT_32)])
    return {"steps": steps, "cycles_min": cmin, "cycles_max": cmax, "cycles_last": clast,
            "cycles_mean": cyc_sum / steps if steps else float("nan"), "overruns": overruns,
            "busy_max": busy_max, "latency_max": lat_max,
            "latency_mean": lat_sum / steps if steps else float("nan"), "period_cycles": period_cycles,
            "cycles_sum": cyc_sum, "latency_sum": lat_sum, **extra}


PARAMS_FORMAT = "<HB6HI"   # params_stats_t of firmware/params.h


def parse_params(raw: bytes) -> dict:
    from lnoc_codegen.telemetry.rig import PARAM_REJECT_REASONS

    rev, req, *rej, tick = struct.unpack(PARAMS_FORMAT, raw[:struct.calcsize(PARAMS_FORMAT)])
    return {"revision": rev, "last_request": req, "applied_tick": tick,
            "rejected": dict(zip(PARAM_REJECT_REASONS, rej))}


@dataclasses.dataclass
class Faults:
    stuck_at: float | None = None                      # s: encoder pins frozen from then on
    noise: tuple[float, float, int] | None = None      # (start s, duration s, seed)
    nan: tuple[float, str] | None = None               # (time s, state field) gets a NaN
    # The next three run a test build of the firmware (its own build directory beside the
    # normal one; the production ELF has none of this code):
    slow_step: tuple[float, ...] | None = None         # (from s, extra s[, every s]): every step (or one every
                                                       # `every` s) from then on busy-waits that long
    wdt_hang: float | None = None                      # s: the loop hangs once, the watchdog resets the chip
    defines: tuple[str, ...] = ()                      # more -D flags, e.g. ("LNOC_OVERRUN_FAULT_N=3",)

    def build_defines(self, h_seconds: float) -> list[str]:
        """The -D flags of the test build these faults need ([] for the production ELF)."""
        d = []
        if self.slow_step is not None:
            d += [f"LNOC_TEST_SLOW_FROM_TICK={round(self.slow_step[0] / h_seconds)}UL",
                  f"LNOC_TEST_SLOW_CYCLES={round(self.slow_step[1] * build.F_CPU)}UL"]
            if len(self.slow_step) > 2:
                d.append(f"LNOC_TEST_SLOW_EVERY={max(1, round(self.slow_step[2] / h_seconds))}UL")
        if self.wdt_hang is not None:
            d.append(f"LNOC_TEST_WDT_HANG_TICK={round(self.wdt_hang / h_seconds)}UL")
        return d + list(self.defines)


def fault_build(fw: build.FirmwareBuild, defines: list[str]) -> build.FirmwareBuild:
    """The firmware of `fw` rebuilt with extra -D flags into its own directory (named by
    the flags, beside fw's), for fault injection; the generated C is fw's."""
    import hashlib

    if not defines:
        return fw
    tag = hashlib.sha256(" ".join(defines).encode()).hexdigest()[:10]
    build_dir = fw.build_dir.parent / f"{fw.build_dir.name}-test-{tag}"
    cflags = " ".join([f"-DLNOC_TELEMETRY_PERIOD_MS={int(fw.telemetry_period_ms)}", f"-DLNOC_BAUD={int(fw.baud)}UL",
                       *(f"-D{d}" for d in defines)])
    build._run(["make", "-s", "-C", str(build.FIRMWARE_DIR), f"GEN_DIR={fw.gen_dir}", f"MODEL={fw.example}",
                f"PYTHON={sys.executable}", f"BUILD={build_dir}", f"CFLAGS_EXTRA={cflags}", "all"],
               f"test build of {fw.example} ({' '.join(defines)})")
    return dataclasses.replace(fw, build_dir=build_dir, elf=build_dir / "lnoc_fw.elf", obj_dir=build_dir / "fw")


@dataclasses.dataclass(frozen=True)
class RxNoise:
    """Random bytes on UART0's receive line at the line's full rate (as simavr carries it: a byte
    every build.byte_cycles(baud) cycles) from t0 to t1 seconds: `length` pseudo-random bytes from
    `seed`, then a 0x00, over and over.  The harness counts the bytes and the delimited frames the
    receiver got (summary "rx_noise")."""
    t0: float
    t1: float
    length: int = 20
    seed: int = 1

    def option(self, baud: int) -> str:
        return f"{self.t0!r},{self.t1!r},{int(self.length)},{int(self.seed) & 0xFFFFFFFF},{build.byte_cycles(baud)}"


@dataclasses.dataclass
class PilRun:
    fw: build.FirmwareBuild
    seconds: float
    frames: frames.Frames
    plant_t: np.ndarray        # at every tick of the firmware: time,
    plant_y: np.ndarray        # (n, ny) the plant's true outputs,
    plant_x: np.ndarray        # (n, nx) its state,
    plant_applied: np.ndarray  # (n, nu) the actuator values the plant got (PWM-quantised),
    plant_value: np.ndarray    # (n, nu) and the 8-bit PWM values behind them
    stats: dict                # firmware's own cycle statistics over the whole run
    harness: dict              # the harness's summary (cycles, wall time, plant)

    @property
    def plant_output(self) -> np.ndarray:
        """the plant's first output y_0 (the first reference's), at every tick"""
        return self.plant_y[:, 0]

    def y_true_at_ticks(self, ticks: np.ndarray, k: int = 0) -> np.ndarray:
        """True output k when step `tick` read its sensors: the harness logs the plant once
        per period, row j at tick j (from Timer2's start, within 10 us)."""
        return self.plant_y[np.minimum(ticks.astype(int), len(self.plant_y) - 1), k]


def tracking_measures(t: np.ndarray, e: np.ndarray, final_window_seconds: float = FINAL_WINDOW_SECONDS,
                      run_seconds: float | None = None) -> dict | None:
    """The SIL's tracking keys (but J_final, which needs every sample), on
    e = y_d - y at the telemetry's sample times t; None with no sample.  A final window as long
    as the run or longer (run_seconds, default the samples' span) is the whole run: its
    `final_window_seconds` says how long it really is and `final_window_is_whole_run` is set,
    so that no report calls it a final window of the scenario's length."""
    if not len(t):
        return None
    a = np.abs(e)
    span = float(run_seconds) if run_seconds is not None else float(t[-1] - t[0])
    whole = final_window_seconds >= span
    final = a[t >= t[-1] - final_window_seconds + 1e-9]
    return {"max_abs_error": float(a.max()), "min_abs_error": float(a.min()), "mean_abs_error": float(a.mean()),
            "mean_error": float(np.mean(e)), "std_error": float(np.std(e)),
            "final_window_max_abs_error": float(final.max()),
            "final_window_seconds": round(span, 6) if whole else final_window_seconds,
            "final_window_is_whole_run": bool(whole),
            "sample_period_seconds": float(t[1] - t[0]) if len(t) > 1 else None}


def run_pil(example: str = "dc_motor", seconds: float = 8.0, fw: build.FirmwareBuild | None = None,
            gen_dir: pathlib.Path | None = None, faults: Faults | None = None,
            workdir: pathlib.Path | None = None, rx: list | None = None, rx_noise: RxNoise | None = None,
            isr_stats: bool = False, symbols: tuple[str, ...] = ()) -> PilRun:
    """rx: [(t seconds, bytes)] for UART0's receiver (parameter writes, host_tools/tune.py);
    rx_noise: random bytes there at the line's rate; isr_stats: the harness times every interrupt
    (harness["isr"]: vector -> [count, min, max, sum] cycles from dispatch to reti); symbols: more
    RAM symbols of the ELF read at the end (harness["symbols"]: name -> bytes)."""
    fw = fw or build.build_firmware(example, gen_dir=gen_dir)
    if fw.model is None:
        from lnoc_codegen.errors import ModelError

        raise ModelError("model", f"the firmware of {fw.example} was built from generated C alone, and the PIL "
                                  "simulates the model's own plant", "give the model (a shipped name or a model file)")
    pil = build.build_harness(model=fw.model, io=fw.io)
    faults = faults or Faults()
    fw = fault_build(fw, faults.build_defines(fw.header.h_seconds))
    stats_addr, stats_size = build.symbol_address(fw.elf, "lnoc_stats")
    try:   # the parameter receiver's counters (firmware/params.h), when the model has tunables
        params_at = build.symbol_address(fw.elf, "lnoc_params")
    except ToolError:
        params_at = None
    tmp = tempfile.TemporaryDirectory(prefix="lnoc_pil_") if workdir is None else None
    wd = pathlib.Path(workdir or tmp.name)
    uart, plant = wd / "uart.bin", wd / "plant.bin"
    cmd = [str(pil), "--elf", str(fw.elf), "--seconds", repr(seconds), "--uart", str(uart),
           "--plant", str(plant), "--dump", f"{stats_addr},{stats_size}",
           "--period-cycles", str(round(build.F_CPU * fw.header.h_seconds))]
    if params_at is not None:
        cmd += ["--dump", f"{params_at[0]},{params_at[1]}"]
    extra = [build.symbol_address(fw.elf, name) for name in symbols]
    for addr, size in extra:
        cmd += ["--dump", f"{addr},{size}"]
    if rx:
        (wd / "rx.txt").write_text("".join(f"{float(t)!r} {bytes(b).hex()}\n" for t, b in rx))
        cmd += ["--rx", str(wd / "rx.txt")]
    if rx_noise is not None:
        cmd += ["--rx-noise", rx_noise.option(fw.baud)]
    if isr_stats:
        cmd += ["--isr-stats", "1"]
    if faults.stuck_at is not None:
        cmd += ["--stuck", repr(faults.stuck_at)]
    if faults.noise is not None:
        cmd += ["--noise", f"{faults.noise[0]!r},{faults.noise[1]!r},{int(faults.noise[2])}"]
    if faults.nan is not None:
        state_addr, _ = build.symbol_address(fw.elf, "lnoc_ctrl_state")
        field = fw.header.state_field(faults.nan[1])
        cmd += ["--nan", f"{faults.nan[0]!r},{state_addr + field.offset}"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise ToolError(f"PIL harness failed (exit {p.returncode}): {p.stderr[-2000:]}")
    summary = json.loads(p.stdout.strip().splitlines()[-1])
    raw = bytes.fromhex(summary["dumps"][0])
    stats = parse_stats(raw, round(build.F_CPU * fw.header.h_seconds))
    fr = frames.decode(uart.read_bytes(), fw.schema)
    if params_at is not None:
        stats["params"] = parse_params(bytes.fromhex(summary["dumps"][1]))
    first = 2 if params_at is not None else 1
    summary["symbols"] = {name: bytes.fromhex(d) for name, d in zip(symbols, summary["dumps"][first:])}
    run = make_run(fw, seconds, fr, plant.read_bytes(), stats, summary)
    if tmp is not None:
        tmp.cleanup()
    return run


def make_run(fw, seconds: float, fr, plant_log: bytes, stats: dict, summary: dict) -> PilRun:
    """A PilRun from the harness's plant log (rows t, y[ny], x[nx], applied[nu], value[nu]) and summary."""
    nx, ny, nu = summary["nx"], summary["ny"], summary["nu"]
    pl = np.frombuffer(plant_log, dtype="<f8").reshape(-1, 1 + ny + nx + 2 * nu)
    return PilRun(fw, seconds, fr, pl[:, 0], pl[:, 1:1 + ny], pl[:, 1 + ny:1 + ny + nx],
                  pl[:, 1 + ny + nx:1 + ny + nx + nu], pl[:, 1 + ny + nx + nu:], stats, summary)


def _final_window(fw) -> float:
    """The model's own final window (its scenario's, as the SIL's), FINAL_WINDOW_SECONDS
    for a firmware built from generated C alone."""
    from host_tools.scenario import scenario_of

    model = getattr(fw, "model", None)
    return float(scenario_of(model).final_window) if model is not None else FINAL_WINDOW_SECONDS


def tracking_error(r: PilRun) -> np.ndarray:
    """e = y_d - y at the telemetry's samples, y the plant's true output (not the sensor's):
    for several outputs, the Euclidean norm of the error vector."""
    refs = r.frames.references()
    if refs.shape[1] == 0:
        return np.zeros(len(r.frames))
    e = np.stack([refs[:, k] - r.y_true_at_ticks(r.frames.tick, k) for k in range(refs.shape[1])], axis=1)
    return e[:, 0] if e.shape[1] == 1 else np.linalg.norm(e, axis=1)


def _units(fw) -> dict:
    """{"y": unit of the tracked output, "u": unit of the first actuator}, from the frame."""
    roles = (fw.schema.meta.get("roles") or {}) if fw.schema is not None else {}
    pairs, acts = roles.get("tracking") or [], roles.get("actuators") or []
    return {"y": fw.schema.field(pairs[0][0]).unit if pairs else "1",
            "u": fw.schema.field(acts[0]).unit if acts else "1"}


def _first_tick(r: PilRun, bit: int | None = None, overrun: bool = False) -> int | None:
    """The tick of the first telemetry frame that shows flag `bit` (or, overrun=True, an overrun)."""
    if not len(r.frames):
        return None
    hit = (r.frames.flags.astype(int) >> bit & 1).astype(bool) if bit is not None else r.frames.overruns > 0
    idx = np.flatnonzero(hit)
    return int(r.frames.tick[idx[0]]) if len(idx) else None


def board_faults(r: PilRun) -> tuple[list[dict], str | None]:
    """What went wrong on the board in a run: ([{"fault": ..., ...}], one line saying it), ([], None)
    for a clean run -- every period's step on time, no latched fault, no watchdog reset."""
    st, h = r.stats, r.fw.header.h_seconds
    period = st["period_cycles"]
    faults, words = [], []
    if st["steps"] == 0:
        started = bool(r.harness.get("timer_starts"))
        faults.append({"fault": "no_steps", "timer_started": started})
        words.append(f"the firmware ran no control step in {r.seconds:g} s"
                     + ("" if started else " (its tick timer never started)"))
    if st["overruns"]:
        first = _first_tick(r, overrun=True)
        faults.append({"fault": "overruns", "count": st["overruns"], "longest_run": st.get("overrun_run_max"),
                       "busy_cycles_max": st["busy_max"], "latency_cycles_mean": round(st["latency_mean"], 1),
                       "period_cycles": period, "first_seen_tick": first})
        words.append(f"{st['overruns']} overruns ({st.get('overrun_run_max', '?')} in a row at most"
                     + (f", the first by tick {first}" if first is not None else "")
                     + f"): the busiest period took {st['busy_max']:,} cycles of the {period:,}-cycle period"
                     + (f", the step with its I/O {st['latency_mean']:,.0f} on average"
                        if st["latency_mean"] >= period else ""))
    for name in st.get("faults", []):
        bit = frames.FLAG[name].bit_length() - 1 if name in frames.FLAG else None
        exact = name in st.get("fault_first", []) and st.get("fault_tick") is not None
        tick = st["fault_tick"] if exact else (_first_tick(r, bit) if bit is not None else None)
        faults.append({"fault": name, "tick": tick, "seconds": None if tick is None else round(tick * h, 6),
                       "tick_exact": exact})
        words.append(f"{name} latched " + ("at" if exact else "by") + f" tick {tick} ({tick * h:g} s)"
                     if tick is not None else f"{name} latched")
    if st.get("wdt_resets"):
        faults.append({"fault": "watchdog_reset", "count": st["wdt_resets"]})
        words.append(f"{st['wdt_resets']} watchdog resets")
    return faults, ("; ".join(words) if words else None)


def summarise(r: PilRun, sizes: dict | None = None, sil_mean_abs_error: float | None = None,
              sil_delayed_mean_abs_error: float | None = None) -> dict:
    h = r.fw.header.h_seconds
    t = r.frames.tick * h
    e = tracking_error(r)
    st = r.stats
    period = st["period_cycles"]
    faults, failure = board_faults(r)
    out = {
        "ok": not faults,
        "faults": faults,
        "board_failure": failure,
        "example": r.fw.example,
        "seconds": r.seconds,
        "plant": r.harness.get("plant"),
        "io": r.fw.io_line(),
        "units": _units(r.fw),
        "steps": st["steps"],
        "cycles_per_step": {"min": st["cycles_min"], "mean": round(st["cycles_mean"], 1), "max": st["cycles_max"]},
        "period_cycles": period,
        "cpu_load": round(st["cycles_mean"] / period, 4),
        "cpu_load_worst": round(st["cycles_max"] / period, 4),
        "overruns": st["overruns"],
        "busy_cycles_max": st["busy_max"],
        "latency_cycles": {"mean": round(st["latency_mean"], 1), "max": st["latency_max"]},
        "overrun_risk": st["busy_max"] >= period or st["overruns"] > 0,
        "achievable_rate_hz": round(build.F_CPU / max(st["busy_max"], 1), 1),
        "frames": len(r.frames),
        "frames_dropped": int(r.frames.dropped[-1]) if len(r.frames) else None,
        "flags_final": [n for b, n in frames.FLAG_NAMES.items() if len(r.frames) and int(r.frames.flags[-1]) >> b & 1],
        "max_abs_u": float(np.abs(r.frames.u).max()) if len(r.frames) else None,
        "tracking": tracking_measures(t, e, _final_window(r.fw), r.seconds),
        "sim_wall_seconds": r.harness["wall_seconds"],
    }
    if sizes:
        out.update({"flash_bytes": sizes["flash_bytes"], "static_ram_bytes": sizes["static_ram_bytes"],
                    "stack_bytes": sizes["stack_bytes"]})
    if out["tracking"] is None:
        return out
    if sil_mean_abs_error is not None:
        out["pil_vs_sil"] = {"mean_abs_error_ratio": out["tracking"]["mean_abs_error"] / sil_mean_abs_error,
                             "sil_mean_abs_error": sil_mean_abs_error}
    if sil_delayed_mean_abs_error is not None:
        out.setdefault("pil_vs_sil", {}).update({
            "sil_with_pil_delay_mean_abs_error": sil_delayed_mean_abs_error,
            "sil_with_pil_delay_ratio": out["tracking"]["mean_abs_error"] / sil_delayed_mean_abs_error,
            "pil_delay_seconds": st["latency_mean"] / build.F_CPU})
    return out


def rx_noise_summary(r: PilRun, noise: RxNoise) -> dict:
    """What the receive line carried (the harness's counts) against what the firmware did with it
    (its lnoc_params counters, from RAM): every delimited frame refused by reason or applied."""
    h = r.harness["rx_noise"]
    p = r.stats.get("params") or {"rejected": {}, "revision": 0}
    refused = sum(p["rejected"].values())
    return {"t0": noise.t0, "t1": noise.t1, "frame_bytes": noise.length, "seed": noise.seed,
            "bytes_per_second": round(build.F_CPU / build.byte_cycles(r.fw.baud), 1),
            "bytes": h["bytes"], "frames": h["frames"], "receiver_fifo_full": h["fifo_full"],
            "refused": dict(p["rejected"]), "refused_total": refused, "applied": p["revision"],
            "unaccounted": h["frames"] - refused - p["revision"],
            "telemetry_lost": int(r.frames.lost), "overrun_run_max": r.stats.get("overrun_run_max", 0)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("example", nargs="?", default="dc_motor")
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--gen-dir", type=pathlib.Path)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    fw = build.build_firmware(args.example, gen_dir=args.gen_dir)
    r = run_pil(args.example, args.seconds, fw=fw)
    s = summarise(r, build.sizes(fw.elf, fw.obj_dir))
    print(json.dumps(s, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
