"""The measures of Table 3.1, the performance index J(t) of (3.3), saturation and status.

They are computed in one pass over the log, a block of rows at a time (`MeasureStream`), so
a day at 100 Hz (8.6e6 rows) needs the memory of a block, not of the log (`lnoc report`
reads the CSV so; `measures(run)` feeds a Run already in memory as one block).  What the
pass keeps grows only with the number of segments, of parameter revisions and of distinct
sample periods (the median is exact: a count of each distinct step), and with the window T
of J (the samples of the last T seconds).

A log whose numbers cannot be right is refused in one line (ModelError): a time that does
not advance, or that goes back while the sequence goes on; rows out of the order they were
logged.  Values that are not finite are counted per column and left out of what they would
corrupt; each such fact is a named warning (`warnings`) carrying its count.
"""
from __future__ import annotations

import math

import numpy as np

from host_tools.report.load import Run, find_segments
from lnoc_codegen.errors import ModelError
from lnoc_codegen.telemetry.decoder import SEQ_MOD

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
    "nonfinite_samples": "rows with a value that is not finite in any column (per column: nonfinite_by_column); e, "
                         "u, the cycle counts and the counters are measured over their finite values, and a flags "
                         "value that is not a whole number >= 0 makes that row's bits unknown, not 'no fault'",
}

RESTART_SEQ_MAX = 255        # a restarted device counts seq from 0: a step back to a seq above this is no restart
RESTART_T_MAX = 2.56         # without seq: a step back to more than this after the log's first t is no restart
OUT_OF_ORDER_MAX = 3         # steps back that are no restart: more than this and than 1 % of the steps is refused
FAULT_WORDS = ("fault", "watchdog", "wdt", "stall", "error")
ERROR_KEYS = ("max_abs_error", "min_abs_error", "mean_error", "mean_abs_error", "std_error", "rms_error")


# --- J of (3.3) -------------------------------------------------------------------------------------
def performance_index(t: np.ndarray, e: np.ndarray, T: float = 0.001, Q: float = 1000.0) -> np.ndarray:
    """J(t_k) of (3.3) at every sample of one stretch of continuous time (t non-decreasing; a
    whole log may have several: see performance_index_segments)."""
    t, e = np.asarray(t, dtype=float), np.asarray(e, dtype=float)
    if len(t) == 0:
        return np.zeros(0)
    last = float(np.median(np.diff(t))) if len(t) > 1 else T
    return _J_known(t, e, T, Q, last)[0]


def _J_known(t: np.ndarray, e: np.ndarray, T: float, Q: float, last_dt: float | None):
    """J of (3.3) at the samples of one stretch of time whose window is known: every one when
    `last_dt` (the width of the last sample: the stretch has ended) is given, else those with a
    later sample at or after t_k + T (a prefix).  Returns (J, how many)."""
    n = len(t)
    dt = np.diff(t)
    end = np.searchsorted(t, t + T, side="left")          # first sample at or after t_k + T
    if last_dt is not None:
        dt, m = np.append(dt, last_dt), n
    else:
        m = int(np.searchsorted(end, n, side="left"))     # end is non-decreasing
    if m == 0:
        return np.zeros(0), 0
    k = np.arange(m)
    ew = e[:len(dt)]
    S = np.concatenate([[0.0], np.cumsum(Q * ew * ew * dt)])
    j = np.maximum(end[:m] - 1, k)                         # last sample inside the window
    full = S[j] - S[k]                                     # samples k .. j-1 contribute their whole dt
    part = Q * e[j] ** 2 * np.minimum(dt[j], t[:m] + T - t[j])
    return full + part, m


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


# --- accumulators -----------------------------------------------------------------------------------
class _Errors:
    """Table 3.1's error measures over the finite e fed so far (the variance by Chan's update)."""

    def __init__(self):
        self.n, self.mean, self.m2, self.abs_sum, self.sq_sum = 0, 0.0, 0.0, 0.0, 0.0
        self.max_abs, self.min_abs = -math.inf, math.inf

    def feed(self, e: np.ndarray) -> None:
        e = e[np.isfinite(e)]
        if not len(e):
            return
        nb, mb = len(e), float(np.mean(e))
        m2b = float(np.sum((e - mb) ** 2))
        if self.n == 0:
            self.mean, self.m2 = mb, m2b
        else:
            n, delta = self.n + nb, mb - self.mean
            self.mean += delta * nb / n
            self.m2 += m2b + delta * delta * self.n * nb / n
        self.n += nb
        a = np.abs(e)
        self.abs_sum += float(np.sum(a))
        self.sq_sum += float(np.sum(e ** 2))
        self.max_abs, self.min_abs = max(self.max_abs, float(np.max(a))), min(self.min_abs, float(np.min(a)))

    def result(self) -> dict:
        if self.n == 0:
            return dict.fromkeys(ERROR_KEYS, math.nan)
        return {"max_abs_error": self.max_abs, "min_abs_error": self.min_abs, "mean_error": self.mean,
                "mean_abs_error": self.abs_sum / self.n, "std_error": math.sqrt(self.m2 / self.n),
                "rms_error": math.sqrt(self.sq_sum / self.n)}


class _Median:
    """The exact median of values fed in blocks, kept as a count of each distinct value."""

    def __init__(self):
        self.values, self.counts, self.pending = np.zeros(0), np.zeros(0, dtype=np.int64), []

    def add(self, x: np.ndarray) -> None:
        if len(x):
            self.pending.append(np.unique(x, return_counts=True))
            if len(self.pending) >= 16:
                self._merge()

    def _merge(self) -> None:
        if self.pending:
            v = np.concatenate([self.values] + [p[0] for p in self.pending])
            c = np.concatenate([self.counts] + [p[1] for p in self.pending])
            self.pending = []
            self.values, inverse = np.unique(v, return_inverse=True)
            self.counts = np.bincount(inverse, weights=c).astype(np.int64)

    @property
    def n(self) -> int:
        self._merge()
        return int(self.counts.sum())

    def median(self) -> float:
        n = self.n
        if n == 0:
            return math.nan
        cum = np.cumsum(self.counts)
        lo, hi = (self.values[np.searchsorted(cum, i, side="right")] for i in ((n - 1) // 2, n // 2))
        return float(np.mean([lo, hi]))


class _Stat:
    """Count, sum, max and last value of a series (J within a segment, or over the run)."""

    def __init__(self):
        self.n, self.total, self.max, self.last = 0, 0.0, -math.inf, math.nan

    def feed(self, x: np.ndarray) -> None:
        if len(x):
            self.n += len(x)
            self.total += float(np.sum(x))
            self.max = max(self.max, float(np.max(x)))
            self.last = float(x[-1])

    def result(self) -> dict:
        if not self.n:
            return {"J_mean": math.nan, "J_max": math.nan, "J_final": math.nan}
        return {"J_mean": self.total / self.n, "J_max": self.max, "J_final": self.last}


class _Segment:
    """The segment being read: its measures so far, and its finite samples of e whose J window
    is not complete yet (jt, je)."""

    def __init__(self, index: int, cause: str, t0: float):
        self.index, self.cause, self.t_start, self.t_end = index, cause, t0, t0
        self.samples, self.dropped, self.saturated = 0, 0, 0
        self.errors, self.J, self.steps = _Errors(), _Stat(), _Median()
        self.jt, self.je = np.zeros(0), np.zeros(0)
        self.last_finite_t: float | None = None


class _Revision:
    def __init__(self, revision: int, t0: float):
        self.revision, self.t_start, self.t_end, self.samples, self.errors = revision, t0, t0, 0, _Errors()


# --- the pass over a log ----------------------------------------------------------------------------
class MeasureStream:
    """feed(t, cols, line) block after block (cols: every column of the log by name; line: the
    file's line of the block's first row, for the messages), then result(): what `measures`
    returns.  names, roles, flag_bits: the log's (host_tools.report.load.Header or Run)."""

    def __init__(self, names, roles: dict, flag_bits, T: float = 0.001, Q: float = 1000.0, u_max: float = 7.0,
                 where: str = "the log"):
        self.names, self.roles, self.bits = list(names), roles, tuple(flag_bits)
        self.T, self.Q, self.u_max, self.where = T, Q, u_max, where
        self.y, self.y_d = roles["tracking"][0]
        self.u = (roles.get("actuators") or [None])[0]
        self.has = set(self.names)
        self.faults = [b for b in self.bits if any(w in b for w in FAULT_WORDS)] if "flags" in self.has else []
        self.n = 0
        self.prev: dict | None = None              # the previous row's t, seq, tick, segment
        self.cur: _Segment | None = None
        self.segments: list[dict] = []
        self.errors, self.J, self.periods = _Errors(), _Stat(), _Median()
        self.t_first, self.t_min, self.t_max = None, math.inf, -math.inf
        self.nonfinite_rows, self.nonfinite = 0, dict.fromkeys(self.names, 0)
        self.saturated, self.max_abs_u = 0, -math.inf
        self.fault = {b: {"samples": 0, "first_t": None, "first_segment": None} for b in self.faults}
        self.flags_unknown = 0
        self.cycles_max, self.cycles_last = -math.inf, [0.0, 0]
        self.boot = {k: [0, None] for k in ("overruns", "dropped_frames") if k in self.has}   # [total, best]
        self.out_of_order, self.first_out_of_order = 0, None
        self.revisions: list[dict] = []
        self.rev: _Revision | None = None

    # -- a block -------------------------------------------------------------------------------------
    def feed(self, t: np.ndarray, cols: dict, line: int | None = None) -> None:
        n = len(t)
        if n == 0:
            return
        line = self.n + 2 if line is None else line
        finite = {name: np.isfinite(cols[name]) for name in self.names}
        for name, ok in finite.items():
            self.nonfinite[name] += int(n - ok.sum())
        all_ok = np.logical_and.reduce([finite[name] for name in self.names])
        self.nonfinite_rows += int(n - all_ok.sum())
        if self.t_first is None:
            self.t_first = float(t[0])
        self.t_min, self.t_max = min(self.t_min, float(np.min(t))), max(self.t_max, float(np.max(t)))
        starts, causes, dropped = self._segments(t, cols, line)
        e = cols[self.y_d] - cols[self.y]
        sat = self._saturation(cols)
        self._status(t, cols, starts, causes)
        bounds = list(starts) + [n]
        for a, b, cause in zip(bounds[:-1], bounds[1:], causes):
            if cause is not None or self.cur is None:
                self._end_segment()
                self._start_segment(cause or "start", float(t[a]))
            self._piece(t[a:b], e[a:b], dropped[a:b], None if sat is None else sat[a:b], cols, a, b)
        self._revisions(t, e, cols)
        self.n += n

    def _segments(self, t, cols, line):
        """The rows of this block that start a segment, their causes (None: the block goes on with
        the current segment), and the frames missing before each row; checks the rows' order."""
        cur = {k: cols.get(k) for k in ("seq", "tick", "segment")}
        if self.prev is None:
            ext = {"t": t, **cur}
        else:
            ext = {k: None if v is None else np.concatenate([[self.prev[k]], v]) for k, v in {"t": t, **cur}.items()}
        s = find_segments(ext["t"], ext["seq"], ext["tick"], ext["segment"])
        off = 0 if self.prev is None else 1
        starts = [int(k) - off for k in s.start[off:]]
        causes = list(s.cause[off:])
        if self.prev is not None and (not starts or starts[0] != 0):
            starts, causes = [0] + starts, [None] + causes
        dropped = s.dropped[off:]
        self._check_order(ext, off, line, starts, causes, t, cur["seq"])
        self.prev = {"t": float(t[-1]), **{k: None if v is None else float(v[-1]) for k, v in cur.items()}}
        return starts, causes, dropped

    def _check_order(self, ext, off, line, starts, causes, t, seq):
        """t going back while seq goes on (and tick, if logged, does not go back): the time is
        not the device's, refused.  A step back that is no restart (seq not from near 0) is
        counted; too many of them and the rows are not in the order they were logged."""
        et, es, ek = ext["t"], ext["seq"], ext["tick"]
        if es is not None and len(et) > 1:
            d = (es[1:].astype(np.int64) - es[:-1].astype(np.int64)) % SEQ_MOD
            bad = (et[1:] < et[:-1]) & (d == 1)
            if ek is not None:
                bad &= ~(ek[1:] < ek[:-1])               # a tick wrap or a restart takes t back with it
            if bad.any():
                k = int(np.argmax(bad))                  # the step from ext row k to k + 1
                raise ModelError(f"{self.where}: column t",
                                 f"goes back at line {line + k + 1 - off} (from {et[k]:.6g} to {et[k + 1]:.6g} s) while "
                                 f"seq goes on ({int(es[k])} -> {int(es[k + 1])}): t is not the device's time, or the "
                                 "rows were edited", "report the CSV lnoc log wrote (t = tick x h), or correct its t")
        for k, cause in zip(starts, causes):
            if cause != "restart":
                continue
            restart_like = seq[k] <= RESTART_SEQ_MAX if seq is not None else t[k] - self.t_first <= RESTART_T_MAX
            if not restart_like:
                self.out_of_order += 1
                if self.first_out_of_order is None:
                    self.first_out_of_order = (line + k, None if seq is None else int(seq[k]))

    def _start_segment(self, cause: str, t0: float) -> None:
        if cause == "restart":                   # the since-boot counters start again
            for b in self.boot.values():
                if b[1] is not None:
                    b[0], b[1] = b[0] + b[1], None
        self.cur = _Segment(len(self.segments), cause, t0)

    def _piece(self, t, e, dropped, sat, cols, a, b):
        """Rows a..b of the block, all in the current segment."""
        seg = self.cur
        steps = np.diff(t) if seg.samples == 0 else np.diff(np.concatenate([[seg.t_end], t]))
        self.periods.add(steps)
        seg.samples += len(t)
        seg.t_end = float(t[-1])
        seg.dropped += int(dropped.sum())
        if sat is not None:
            seg.saturated += int(sat.sum())
        seg.errors.feed(e)
        self.errors.feed(e)
        for name, b_ in self.boot.items():
            v = cols[name][a:b]
            v = v[np.isfinite(v)]
            if len(v):
                b_[1] = max(int(np.max(v)), b_[1] if b_[1] is not None else 0)
        fin = np.isfinite(e)
        ft, fe = t[fin], e[fin]
        if len(ft):
            prior = [] if seg.last_finite_t is None else [seg.last_finite_t]
            seg.steps.add(np.diff(np.concatenate([prior, ft])))
            seg.last_finite_t = float(ft[-1])
            seg.jt, seg.je = np.concatenate([seg.jt, ft]), np.concatenate([seg.je, fe])
            J, m = _J_known(seg.jt, seg.je, self.T, self.Q, None)
            seg.J.feed(J)
            self.J.feed(J)
            seg.jt, seg.je = seg.jt[m:], seg.je[m:]

    def _end_segment(self) -> None:
        seg = self.cur
        if seg is None:
            return
        if len(seg.jt):                          # the samples within T of the end: the last width is the median
            last = seg.steps.median() if seg.steps.n else self.T
            J, _ = _J_known(seg.jt, seg.je, self.T, self.Q, last)
            seg.J.feed(J)
            self.J.feed(J)
        rec = {"segment": seg.index, "cause": seg.cause, "samples": seg.samples, "t_start": seg.t_start,
               "t_end": seg.t_end, "duration_s": seg.t_end - seg.t_start, **seg.errors.result(), **seg.J.result()}
        if "seq" in self.has:
            rec["log_dropped_frames"] = seg.dropped
        if self.u in self.has:
            rec["saturation_fraction"] = seg.saturated / seg.samples
        self.segments.append(rec)
        self.cur = None

    def _flags(self, cols):
        """The flags as integers, and whether each row's value is one (else its bits are unknown)."""
        f = cols["flags"]
        known = np.isfinite(f) & (f >= 0) & (f == np.floor(f)) & (f < 2.0 ** 62)
        return np.where(known, f, 0).astype(np.int64), known

    def _bit(self, cols, name):
        if "flags" not in self.has or name not in self.bits:
            return np.zeros(len(cols[self.y]), dtype=bool)
        flags, known = self._flags(cols)
        return known & ((flags >> self.bits.index(name)) & 1 == 1)

    def _saturation(self, cols):
        if self.u not in self.has:
            return None
        u = cols[self.u]
        sat = (np.abs(u) >= self.u_max - 1e-6) | self._bit(cols, "saturated")
        self.saturated += int(sat.sum())
        fu = np.abs(u[np.isfinite(u)])
        if len(fu):
            self.max_abs_u = max(self.max_abs_u, float(np.max(fu)))
        return sat

    def _status(self, t, cols, starts, causes):
        if "flags" in self.has:
            self.flags_unknown += int((~self._flags(cols)[1]).sum())
            for name in self.faults:
                hit = self._bit(cols, name)
                f = self.fault[name]
                f["samples"] += int(hit.sum())
                if f["first_t"] is None and hit.any():
                    k = int(np.argmax(hit))
                    f["first_t"] = float(t[k])
                    new = sum(1 for s, c in zip(starts, causes) if s <= k and c is not None)
                    f["first_segment"] = (self.cur.index if self.cur is not None else -1) + new
        if "cycles_max" in self.has:
            c = cols["cycles_max"][np.isfinite(cols["cycles_max"])]
            if len(c):
                self.cycles_max = max(self.cycles_max, float(np.max(c)))
        if "cycles_last" in self.has:
            c = cols["cycles_last"][np.isfinite(cols["cycles_last"])]
            self.cycles_last[0] += float(np.sum(c))
            self.cycles_last[1] += len(c)

    def _revisions(self, t, e, cols):
        """The run split where param_rev changes (lnoc tune): the measures per revision.  A row
        whose param_rev is not finite stays in the revision before it (counted as non-finite)."""
        if "param_rev" not in self.has:
            return
        rev = np.array(cols["param_rev"], dtype=float)
        ok = np.isfinite(rev)
        if not ok.all():                         # carry the last finite value forward
            fill = self.rev.revision if self.rev is not None else (rev[ok][0] if ok.any() else 0.0)
            idx = np.where(ok, np.arange(len(rev)), -1)
            np.maximum.accumulate(idx, out=idx)
            rev = np.where(idx >= 0, rev[np.maximum(idx, 0)], fill)
        bounds = [0] + [int(k) + 1 for k in np.nonzero(np.diff(rev))[0]] + [len(t)]
        for a, b in zip(bounds[:-1], bounds[1:]):
            if self.rev is None or rev[a] != self.rev.revision:
                self._end_revision()
                self.rev = _Revision(int(rev[a]), float(t[a]))
            r = self.rev
            r.samples += b - a
            r.t_end = float(t[b - 1])
            r.errors.feed(e[a:b])

    def _end_revision(self):
        r = self.rev
        if r is not None:
            self.revisions.append({"revision": r.revision, "t_start": r.t_start, "t_end": r.t_end,
                                   "samples": r.samples, **r.errors.result()})
        self.rev = None

    # -- the end -------------------------------------------------------------------------------------
    def result(self) -> dict:
        if self.n == 0:
            raise ModelError(self.where, "no data rows", "log for longer, or check that frames were decoded")
        self._end_segment()
        self._end_revision()
        if self.n > 1 and self.t_min == self.t_max:
            raise ModelError(f"{self.where}: column t", f"every one of its {self.n} rows has t = {self.t_min:g} s: "
                             "time does not advance, so no duration, sample period or J can be measured",
                             "report the CSV lnoc log wrote (t = tick x h), or give a tick column and --tick-period")
        if self.out_of_order > max(OUT_OF_ORDER_MAX, 0.01 * (self.n - 1)):
            line, seq = self.first_out_of_order
            where = f"seq {seq}" if seq is not None else "its t"
            raise ModelError(self.where, f"the rows are not in the order they were logged: {self.out_of_order} times "
                             f"{'seq' if seq is not None else 't'} goes back to a value that is not a device restart "
                             f"(the first at line {line}, {where})",
                             "sort the rows by time (or seq), or report the CSV lnoc log wrote")
        segs = self.segments
        duration = float(sum(s["duration_s"] for s in segs))
        m = {
            "samples": self.n,
            "duration_s": duration,
            "sample_period_s": self.periods.median(),
            **self.errors.result(),
            **self.J.result(),
            "nonfinite_samples": self.nonfinite_rows,
            "nonfinite_by_column": {k: v for k, v in self.nonfinite.items() if v},
            "segments": len(segs),
            "restarts": sum(s["cause"] == "restart" for s in segs),
            "T": self.T, "Q": self.Q, "u_max": self.u_max,
        }
        rate = (self.roles.get("rates") or [None])[0]
        m["signals"] = {"y": self.y, "y_d": self.y_d, "u": self.u, "rate": rate}
        if self.u in self.has:
            m["saturation_fraction"] = self.saturated / self.n
            m["saturation_time_s"] = m["saturation_fraction"] * duration
            m["max_abs_u"] = self.max_abs_u if self.max_abs_u > -math.inf else math.nan
        for name, (total, best) in self.boot.items():
            m["overruns" if name == "overruns" else "device_dropped_frames"] = total + (best or 0)
        if "seq" in self.has and self.n > 1:
            m["log_dropped_frames"] = int(sum(s["log_dropped_frames"] for s in segs))
        if "cycles_max" in self.has:
            m["cycles_max"] = int(self.cycles_max) if self.cycles_max > -math.inf else None
            n_last = self.cycles_last[1]
            m["cycles_last_mean"] = self.cycles_last[0] / n_last if n_last else math.nan
        faults = {}
        for name, f in self.fault.items():
            faults[name] = {"samples": f["samples"], "first_t": f["first_t"]}
            if len(segs) > 1:
                faults[name]["first_segment"] = f["first_segment"]
            if self.flags_unknown:
                faults[name]["unknown"] = self.flags_unknown
        m["faults"] = faults
        m["segment_measures"] = segs
        if "param_rev" in self.has:
            m["revisions"] = self.revisions
        m["warnings"] = self._warnings()
        return m

    def _warnings(self) -> list[str]:
        out = []
        bad_e = {k: self.nonfinite[k] for k in (self.y, self.y_d) if self.nonfinite[k]}
        if bad_e:
            left = self.n - self.errors.n
            out.append(f"e: {left} of {self.n} samples are not finite ({', '.join(f'{k} {v}' for k, v in bad_e.items())}"
                       f"): the error measures and J are over the other {self.errors.n}")
        if self.u in self.has and self.nonfinite[self.u]:
            out.append(f"{self.u}: {self.nonfinite[self.u]} samples are not finite: max |{self.u}| is over the others "
                       f"(an infinite {self.u} counts as saturated, a nan does not)")
        if self.flags_unknown:
            out.append(f"flags: {self.flags_unknown} samples are not a whole number >= 0: their fault and saturated "
                       "bits are unknown, counted as neither fault nor no fault")
        for name in ("cycles_max", "cycles_last", "overruns", "dropped_frames", "param_rev"):
            if name in self.has and self.nonfinite[name]:
                out.append(f"{name}: {self.nonfinite[name]} samples are not finite: left out")
        others = {k: v for k, v in self.nonfinite.items() if v and k not in
                  (self.y, self.y_d, self.u, "flags", "cycles_max", "cycles_last", "overruns", "dropped_frames",
                   "param_rev")}
        if others:
            out.append("not finite: " + ", ".join(f"{k} {v} samples" for k, v in others.items()))
        if self.out_of_order:
            line, seq = self.first_out_of_order
            out.append(f"{self.out_of_order} times the log goes back to a value that is not a device restart (first at "
                       f"line {line}): logs joined by hand? Each is a segment of its own")
        return out


def measures(run: Run, T: float = 0.001, Q: float = 1000.0, u_max: float = 7.0) -> dict:
    """Measures over the whole log (J within each segment) and, in `segment_measures`, per segment."""
    stream = MeasureStream(list(run.cols), run.roles, run.flag_bits, T, Q, u_max, where=run.path)
    stream.feed(run.t, run.cols)
    m = stream.result()
    m["signals"].update(y_unit=run.unit(run.y), u_unit=run.unit(run.u))
    return m
