"""The measures of Table 3.1, the performance index J(t) of (3.3), saturation and status."""
from __future__ import annotations

import math

import numpy as np

from host_tools.report.load import Run

CONVENTIONS = {
    "error": "e = theta_d - theta, rad",
    "max_abs_error / min_abs_error": "max and min of |e| over the run (Table 3.1's maximum and minimum)",
    "mean_error": "signed average of e",
    "mean_abs_error": "average of |e|",
    "std_error": "population standard deviation of e (ddof = 0)",
    "J": "(3.3) J(t) = sum over logged samples t_j in [t, t+T) of Q e_j^2 dt_j, each dt_j (the gap to the next "
         "sample) clipped to the window, so a window shorter than the log period gives Q e(t)^2 T",
    "saturation_fraction": "fraction of samples with |u| >= u_max - 1e-6 or the saturated flag",
}


def performance_index(t: np.ndarray, e: np.ndarray, T: float = 0.001, Q: float = 1000.0) -> np.ndarray:
    """J(t_k) of (3.3) at every sample from a (possibly non-uniform) log."""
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


def _bit(run: Run, name: str) -> np.ndarray:
    if "flags" not in run.cols or name not in run.flag_bits:
        return np.zeros(len(run.t), dtype=bool)
    return (run.cols["flags"].astype(np.int64) >> run.flag_bits.index(name)) & 1 == 1


def measures(run: Run, T: float = 0.001, Q: float = 1000.0, u_max: float = 7.0) -> dict:
    e, t = run.e, run.t
    finite = np.isfinite(e)
    ef = e[finite] if finite.any() else np.array([math.nan])
    J = performance_index(t[finite], ef, T, Q) if finite.any() else np.array([math.nan])
    m = {
        "samples": int(len(t)),
        "duration_s": float(t[-1] - t[0]) if len(t) > 1 else 0.0,
        "sample_period_s": float(np.median(np.diff(t))) if len(t) > 1 else math.nan,
        "max_abs_error": float(np.max(np.abs(ef))),
        "min_abs_error": float(np.min(np.abs(ef))),
        "mean_error": float(np.mean(ef)),
        "mean_abs_error": float(np.mean(np.abs(ef))),
        "std_error": float(np.std(ef)),
        "rms_error": float(np.sqrt(np.mean(ef ** 2))),
        "J_mean": float(np.mean(J)),
        "J_max": float(np.max(J)),
        "J_final": float(J[-1]),
        "nonfinite_samples": int((~finite).sum()),
        "T": T, "Q": Q, "u_max": u_max,
    }
    if "u" in run.cols:
        sat = (np.abs(run.cols["u"]) >= u_max - 1e-6) | _bit(run, "saturated")
        m["saturation_fraction"] = float(np.mean(sat))
        m["saturation_time_s"] = float(np.mean(sat) * m["duration_s"])
        m["max_abs_u"] = float(np.max(np.abs(run.cols["u"])))
    for name in ("overruns", "dropped_frames"):
        if name in run.cols:
            key = "overruns" if name == "overruns" else "device_dropped_frames"
            m[key] = int(np.max(run.cols[name]))       # the firmware's counters are cumulative since boot
    if "seq" in run.cols and len(t) > 1:
        gaps = (np.diff(run.cols["seq"].astype(np.int64)) - 1) % 65536
        m["log_dropped_frames"] = int(gaps[gaps < 32768].sum())
    if "cycles_max" in run.cols:
        m["cycles_max"] = int(np.max(run.cols["cycles_max"]))
        m["cycles_last_mean"] = float(np.mean(run.cols["cycles_last"])) if "cycles_last" in run.cols else math.nan
    faults = {}
    for name in run.flag_bits:
        if "fault" in name or "watchdog" in name or "wdt" in name or "stall" in name or "error" in name:
            hit = _bit(run, name)
            faults[name] = {"samples": int(hit.sum()),
                            "first_t": float(t[hit][0]) if hit.any() else None}
    m["faults"] = faults
    return m
