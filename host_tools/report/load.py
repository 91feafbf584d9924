"""Read a telemetry CSV (`lnoc log`, SIL or PIL) into arrays."""
from __future__ import annotations

import csv
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lnoc_codegen.errors import ModelError
from lnoc_codegen.telemetry import FLAG_BITS, roles_from_names
from lnoc_codegen.telemetry.decoder import NEW_SEGMENT, SEQ_MOD, classify_step

_HEADER = re.compile(r"^\s*([^\[\]]+?)\s*(?:\[(.*)\])?\s*$")


@dataclass
class Segments:
    """Stretches of continuous time in a log.  `start[j]`/`stop[j]` index the rows of segment j;
    `cause[j]` is "start" (the first), "restart" (the device restarted: seq or time went back) or
    "tick_wrap" (the tick counter wrapped, same boot); `dropped[k]` is the frames missing just
    before row k by the sequence numbers (never across a segment boundary)."""
    start: np.ndarray
    stop: np.ndarray
    cause: list[str]
    dropped: np.ndarray

    def __len__(self) -> int:
        return len(self.start)

    def slices(self):
        return [slice(int(a), int(b)) for a, b in zip(self.start, self.stop)]


def find_segments(t: np.ndarray, seq: np.ndarray | None = None, tick: np.ndarray | None = None,
                  segment: np.ndarray | None = None) -> Segments:
    """The segments of a log by lnoc_codegen.telemetry.decoder.classify_step (the logger's own rules):
    seq or tick going back starts a new segment, a 16-bit sequence wrap does not; without seq and
    tick, time going back does.  A `segment` column (the logger's) adds its own boundaries; a CSV
    whose rows were joined or reordered by hand is still split wherever time goes back."""
    n = len(t)
    dropped = np.zeros(n, dtype=np.int64)
    new = np.zeros(n, dtype=bool)
    kinds: dict[int, str] = {}
    if n > 1:
        back = np.diff(t) < 0
        if seq is not None and np.all(np.isfinite(seq)):
            s = seq.astype(np.int64)
            d = (np.diff(s)) % SEQ_MOD
            ti = tick.astype(np.int64) if tick is not None and np.all(np.isfinite(tick)) else None
            tick_back = np.diff(ti) < 0 if ti is not None else back
            plain = (d == 1) & ~tick_back
            for k in np.nonzero(~plain)[0]:
                kind, lost = classify_step(int(s[k]), int(s[k + 1]),
                                           None if ti is None else int(ti[k]), None if ti is None else int(ti[k + 1]),
                                           time_back=ti is None and bool(back[k]))
                if kind in NEW_SEGMENT:
                    new[k + 1] = True
                    kinds[k + 1] = kind
                dropped[k + 1] = lost
        else:
            for k in np.nonzero(back)[0]:
                new[k + 1] = True
                kinds[k + 1] = "restart"
        if segment is not None and np.all(np.isfinite(segment)):
            new |= np.concatenate([[False], np.diff(segment) != 0])      # the logger's, and any time going back
    starts = np.concatenate([[0], np.nonzero(new)[0]]).astype(np.int64) if n else np.zeros(0, dtype=np.int64)
    stops = np.append(starts[1:], n).astype(np.int64)
    cause = ["start"] + [kinds.get(int(k), "restart") for k in starts[1:]]
    for j, k in enumerate(starts[1:], 1):
        if cause[j] == "restart":          # a restart is never a count of lost frames
            dropped[k] = 0
    return Segments(starts, stops, cause, dropped)


@dataclass
class Run:
    name: str
    path: str
    t: np.ndarray
    cols: dict[str, np.ndarray]
    units: dict[str, str]
    flag_bits: tuple[str, ...] = FLAG_BITS
    estimates: list[str] = field(default_factory=list)
    segments: Segments | None = None
    # what the columns are, by the telemetry's naming (lnoc_codegen.telemetry.roles_from_names):
    # the tracked output y and its reference y_d, the rate estimate, the actuator u
    roles: dict = field(default_factory=dict)

    @property
    def y(self) -> str:
        return self.roles["tracking"][0][0]

    @property
    def y_d(self) -> str:
        return self.roles["tracking"][0][1]

    @property
    def u(self) -> str | None:
        return (self.roles.get("actuators") or [None])[0]

    @property
    def rate(self) -> str | None:
        return (self.roles.get("rates") or [None])[0]

    def unit(self, name: str | None) -> str:
        return (self.units.get(name) or "1") if name else "1"

    def __post_init__(self):
        if not self.roles:
            self.roles = roles_from_names(list(self.cols))
        if self.segments is None:
            self.segments = find_segments(self.t, self.cols.get("seq"), self.cols.get("tick"), self.cols.get("segment"))

    @property
    def e(self) -> np.ndarray:
        """Tracking error e = y_d - y (the thesis's sign, section 3.6), of the first tracked output."""
        return self.cols[self.y_d] - self.cols[self.y]

    def continuous_time(self) -> np.ndarray:
        """Time with the segments laid end to end (one sample period apart), for plots: a restarted
        device's time starts again at 0, which would draw the run back over itself."""
        x = np.array(self.t, dtype=float)
        if len(self.segments) <= 1:
            return x
        diffs = np.concatenate([np.diff(self.t[sl]) for sl in self.segments.slices()] + [np.zeros(0)])
        gap = float(np.median(diffs)) if len(diffs) else 0.0
        offset = 0.0
        for sl in self.segments.slices():
            seg_t = self.t[sl]
            x[sl] = seg_t - seg_t[0] + offset
            offset = x[sl][-1] + gap
        return x


def load_run(path: str | Path, tick_period_s: float = 0.001) -> Run:
    """Columns are `name [unit]`; time is `t`, else tick * tick_period_s."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except OSError as exc:
        raise ModelError(str(path), f"cannot read the log ({exc.strerror or exc})",
                         "pass a CSV written by lnoc log") from None
    except UnicodeDecodeError:
        raise ModelError(str(path), "is not UTF-8 text", "pass a CSV written by lnoc log, or save it as UTF-8") from None
    except csv.Error as exc:
        raise ModelError(str(path), f"is not a CSV file ({exc})", "pass a CSV written by lnoc log") from None
    if not rows:
        raise ModelError(str(path), "the file is empty", "pass a CSV written by lnoc log")
    names, units = [], {}
    for cell in rows[0]:
        m = _HEADER.match(cell)
        name = m.group(1) if m else cell.strip()
        names.append(name)
        units[name] = (m.group(2) or "") if m else ""
    body = [r for r in rows[1:] if len(r) == len(names)]
    if not body:
        raise ModelError(str(path), "no data rows", "log for longer, or check that frames were decoded")
    try:
        data = np.array(body, dtype=float)
    except ValueError as exc:
        raise ModelError(str(path), f"a cell is not a number ({exc})", "pass a CSV written by lnoc log") from exc
    cols = {n: data[:, i] for i, n in enumerate(names)}
    roles = roles_from_names(names)
    if not roles["tracking"]:
        raise ModelError(f"{path}: columns", f"no output and reference pair (a column X and X_d) in {names}",
                         "log the firmware's telemetry (it has y and y_d), or name the columns so")
    if "t" in cols:
        t = cols["t"]
    elif "tick" in cols:
        t = cols["tick"] * tick_period_s
    else:
        raise ModelError(f"{path}: column t", "missing (and no tick column)", "log with a schema that has tick")
    bits = FLAG_BITS
    if units.get("flags", "").startswith("bits:"):
        bits = tuple(units["flags"][5:].split("|"))
    return Run(name=path.stem, path=str(path), t=t, cols=cols, units=units, flag_bits=bits,
               estimates=list(roles["estimates"]), roles=roles)
