"""The measures of Table 3.1, the performance index J(t) of (3.3), saturation and status."""
from __future__ import annotations

import math

import numpy as np

from host_tools.report.load import Run

CONVENTIONS = {
    "error": "e = y_d - y of the first tracked output (the log's X_d and X columns), in its unit",
    "max_abs_error / min_abs_error": "max and min of |e| over the run (Table 3.1's maximum and minimum)",
    "mean_error": "signed average of e",
    "mean_abs_error": "average of |e|",
    "std_error": "population standard deviation of e (ddof = 0)",
    "J": "(3.3) J(t) = sum over logged samples t_j in [t, t+T) of Q e_j^2 dt_j, each dt_j (the gap to the next "
         "sample) clipped to the window, so a window shorter than the log period gives Q e(t)^2 T",
    "saturation_fraction": "fraction of samples with |u| >= u_max - 1e-6 or the saturated flag",
    "segments": "stretches of continuous time: seq or tick going back (a device restart, a watchdog reset) or a "
                "tick wrap starts a new one, a 16-bit sequence wrap does not; J is computed within each segment, "
                "duration_s is the sum of their durations, frames are counted missing only within a segment, and "
                "the since-boot counters (overruns, frames dropped on the device) add up over boots",
}


def performance_index(t: np.ndarray, e: np.ndarray, T: float = 0.001, Q: float = 1000.0) -> np.ndarray:
    """J(t_k) of (3.3) at every sample of one stretch of continuous time (t non-decreasing; a
    whole log may have several: see performance_index_segments)."""
    n = len(t)
    if n == 0:
        return np.zeros(0)
    dt = np.diff(t)
    last = float(np.median(dt)) if n > 1 else T
    dt = np.append(dt, last)
    w = Q * e * e * dt
    S = np.concatenate([[0.0], np.cumsum(w)])
    end = np.searchsorted(t, t + T, side="left")          # first sample at or after t_k + T
    j = np.maximum(end - 1, np.arange(n))                  # last sample inside the window
    full = S[j] - S[np.arange(n)]                          # samples k .. j-1 contribute their whole dt
    part = Q * e[j] ** 2 * np.minimum(dt[j], t + T - t[j])
    return full + part


def performance_index_segments(run: Run, T: float = 0.001, Q: float = 1000.0,
                               finite: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """J of (3.3) segment by segment, so that time going back never enters a window; returns
    (J, rows): J at the rows `rows` (those with a finite e), in row order."""
    e = run.e
    finite = np.isfinite(e) if finite is None else finite
    parts, rows = [], []
    for sl in run.segments.slices():
        idx = np.arange(sl.start, sl.stop)[finite[sl]]
        if len(idx):
            parts.append(performance_index(run.t[idx], e[idx], T, Q))
            rows.append(idx)
    if not parts:
        return np.zeros(0), np.zeros(0, dtype=np.int64)
    return np.concatenate(parts), np.concatenate(rows)


def _bit(run: Run, name: str) -> np.ndarray:
    if "flags" not in run.cols or name not in run.flag_bits:
        return np.zeros(len(run.t), dtype=bool)
    return (run.cols["flags"].astype(np.int64) >> run.flag_bits.index(name)) & 1 == 1


def _since_boot(run: Run, name: str) -> int:
    """A firmware counter that is cumulative since boot, added up over boots (a restart resets
    it; a tick wrap does not)."""
    col = run.cols[name]
    total, best = 0, None
    for sl, cause in zip(run.segments.slices(), run.segments.cause):
        if cause == "restart" and best is not None:
            total, best = total + best, None
        v = col[sl][np.isfinite(col[sl])]
        if len(v):
            best = max(int(np.max(v)), best if best is not None else 0)
    return total + (best or 0)


def _error_measures(e: np.ndarray) -> dict:
    ef = e[np.isfinite(e)]
    if not len(ef):
        ef = np.array([math.nan])
    return {"max_abs_error": float(np.max(np.abs(ef))), "min_abs_error": float(np.min(np.abs(ef))),
            "mean_error": float(np.mean(ef)), "mean_abs_error": float(np.mean(np.abs(ef))),
            "std_error": float(np.std(ef)), "rms_error": float(np.sqrt(np.mean(ef ** 2)))}


def measures(run: Run, T: float = 0.001, Q: float = 1000.0, u_max: float = 7.0) -> dict:
    """Measures over the whole log (J within each segment) and, in `segment_measures`, per segment."""
    e, t = run.e, run.t
    finite = np.isfinite(e)
    segs = run.segments
    J, J_rows = performance_index_segments(run, T, Q, finite)
    J_all = J if len(J) else np.array([math.nan])
    durations = [float(t[sl.stop - 1] - t[sl.start]) for sl in segs.slices()]
    diffs = np.concatenate([np.diff(t[sl]) for sl in segs.slices()] + [np.zeros(0)])
    m = {
        "samples": int(len(t)),
        "duration_s": float(sum(durations)),
        "sample_period_s": float(np.median(diffs)) if len(diffs) else math.nan,
        **_error_measures(e),
        "J_mean": float(np.mean(J_all)),
        "J_max": float(np.max(J_all)),
        "J_final": float(J_all[-1]),
        "nonfinite_samples": int((~finite).sum()),
        "segments": len(segs),
        "restarts": sum(c == "restart" for c in segs.cause),
        "T": T, "Q": Q, "u_max": u_max,
    }
    sat = None
    m["signals"] = {"y": run.y, "y_d": run.y_d, "u": run.u, "rate": run.rate,
                    "y_unit": run.unit(run.y), "u_unit": run.unit(run.u)}
    if run.u in run.cols:
        u = run.cols[run.u]
        sat = (np.abs(u) >= u_max - 1e-6) | _bit(run, "saturated")
        m["saturation_fraction"] = float(np.mean(sat))
        m["saturation_time_s"] = float(np.mean(sat) * m["duration_s"])
        m["max_abs_u"] = float(np.max(np.abs(u)))
    for name in ("overruns", "dropped_frames"):
        if name in run.cols:
            key = "overruns" if name == "overruns" else "device_dropped_frames"
            m[key] = _since_boot(run, name)       # the firmware's counters are cumulative since boot
    if "seq" in run.cols and len(t) > 1:
        m["log_dropped_frames"] = int(segs.dropped.sum())
    if "cycles_max" in run.cols:
        m["cycles_max"] = int(np.max(run.cols["cycles_max"]))
        m["cycles_last_mean"] = float(np.mean(run.cols["cycles_last"])) if "cycles_last" in run.cols else math.nan
    faults = {}
    seg_of_row = np.repeat(np.arange(len(segs)), segs.stop - segs.start)
    for name in run.flag_bits:
        if "fault" in name or "watchdog" in name or "wdt" in name or "stall" in name or "error" in name:
            hit = _bit(run, name)
            faults[name] = {"samples": int(hit.sum()),
                            "first_t": float(t[hit][0]) if hit.any() else None}
            if len(segs) > 1:
                faults[name]["first_segment"] = int(seg_of_row[hit][0]) if hit.any() else None
    m["faults"] = faults
    J_row = np.full(len(t), np.nan)
    J_row[J_rows] = J
    per = []
    for j, (sl, cause, dur) in enumerate(zip(segs.slices(), segs.cause, durations)):
        Js = J_row[sl][np.isfinite(J_row[sl])]
        per.append({"segment": j, "cause": cause, "samples": sl.stop - sl.start, "t_start": float(t[sl.start]),
                    "t_end": float(t[sl.stop - 1]), "duration_s": dur, **_error_measures(e[sl]),
                    "J_mean": float(np.mean(Js)) if len(Js) else math.nan,
                    "J_max": float(np.max(Js)) if len(Js) else math.nan,
                    "J_final": float(Js[-1]) if len(Js) else math.nan,
                    **({"log_dropped_frames": int(segs.dropped[sl].sum())}
                       if "seq" in run.cols else {}),
                    **({"saturation_fraction": float(np.mean(sat[sl]))} if sat is not None else {})})
    m["segment_measures"] = per
    if "param_rev" in run.cols:   # a run split at each parameter change (lnoc tune): the measures per revision
        rev = run.cols["param_rev"]
        starts = [0] + [int(k) + 1 for k in np.nonzero(np.diff(rev))[0]]
        stops = starts[1:] + [len(t)]
        m["revisions"] = [{"revision": int(rev[a]), "t_start": float(t[a]), "t_end": float(t[b - 1]),
                           "samples": b - a, **_error_measures(e[a:b])} for a, b in zip(starts, stops)]
    return m
