"""Read a telemetry CSV (`lnoc log`, SIL or PIL) into arrays."""
from __future__ import annotations

import csv
import io
import re
import warnings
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


# --- reading a CSV ---------------------------------------------------------------------------------
BLOCK_BYTES = 1 << 22        # the CSV is read 4 MiB at a time: memory does not grow with the log
TIME_BASE = ("t", "seq", "tick", "segment")   # the columns the segments are found from


@dataclass
class Header:
    path: Path
    names: list[str]
    units: dict[str, str]
    roles: dict
    flag_bits: tuple[str, ...]


def read_header(path: str | Path) -> Header:
    """The CSV's columns (`name [unit]`), checked: every name once, a tracked output and its
    reference (X and X_d), a time (t, or tick)."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            first = f.readline()
    except OSError as exc:
        raise ModelError(str(path), f"cannot read the log ({exc.strerror or exc})",
                         "pass a CSV written by lnoc log") from None
    except UnicodeDecodeError:
        raise ModelError(str(path), "is not UTF-8 text", "pass a CSV written by lnoc log, or save it as UTF-8") from None
    if not first.strip():
        raise ModelError(str(path), "the file is empty", "pass a CSV written by lnoc log")
    if "\x00" in first:
        raise ModelError(f"{path}: header", "has a NUL byte", "pass a CSV written by lnoc log")
    try:
        cells = next(csv.reader([first]))
    except csv.Error as exc:
        raise ModelError(str(path), f"is not a CSV file ({exc})", "pass a CSV written by lnoc log") from None
    names, units = [], {}
    for cell in cells:
        m = _HEADER.match(cell)
        name = m.group(1) if m else cell.strip()
        if name in units:
            raise ModelError(f"{path}: column {name!r}", f"appears twice (columns {names.index(name) + 1} and "
                             f"{len(names) + 1}): which one is meant cannot be known",
                             "give every column its own name")
        names.append(name)
        units[name] = (m.group(2) or "") if m else ""
    roles = roles_from_names(names)
    if not roles["tracking"]:
        raise ModelError(f"{path}: columns", f"no output and reference pair (a column X and X_d) in {names}",
                         "log the firmware's telemetry (it has y and y_d), or name the columns so")
    if "t" not in units and "tick" not in units:
        raise ModelError(f"{path}: column t", "missing (and no tick column)", "log with a schema that has tick")
    bits = FLAG_BITS
    if units.get("flags", "").startswith("bits:"):
        bits = tuple(units["flags"][5:].split("|"))
    return Header(path, names, units, roles, bits)


def iter_blocks(header: Header):
    """The CSV's data rows as float arrays (rows x columns), a few MiB of text at a time, with
    the file's line number of their first row.  A cell that is not a number, or a row with
    another number of cells than the header (except an unfinished last line: a logger stopped
    while writing it), is a ModelError naming the line and the column."""
    path, ncols = header.path, len(header.names)
    line = 2
    with open(path, "rb") as f:
        f.readline()
        rest = b""
        while True:
            chunk = f.read(BLOCK_BYTES)
            data = rest + chunk
            if not chunk:                                 # the end: what is left has no newline
                if data.strip():
                    block = _parse(header, data, line, last=True)
                    if block is not None and len(block):
                        yield line, block
                return
            cut = data.rfind(b"\n") + 1
            if cut == 0:
                rest = data
                continue
            body, rest = data[:cut], data[cut:]
            block = _parse(header, body, line)
            if len(block):
                yield line, block
            line += body.count(b"\n")


def _parse(header: Header, body: bytes, line: int, last: bool = False):
    ncols = len(header.names)
    if b"\x00" in body:
        k = body[:body.index(b"\x00")].count(b"\n")
        raise ModelError(f"{header.path}: line {line + k}", "has a NUL byte (the file is damaged)",
                         "pass the CSV lnoc log wrote, or remove that line")
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError:
        raise ModelError(str(header.path), "is not UTF-8 text", "pass a CSV written by lnoc log") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")       # an empty block: no rows, not a warning
            block = np.loadtxt(io.StringIO(text), delimiter=",", dtype=float, ndmin=2, comments=None,
                               quotechar='"')
        if block.size and block.shape[1] != ncols:
            raise ValueError("columns")
        return block.reshape(-1, ncols) if block.size else np.zeros((0, ncols))
    except ValueError:
        pass
    rows = []                                       # find the line at fault, or a last line cut short
    lines = text.split("\n")
    for k, raw in enumerate(lines):
        if not raw.strip():
            continue
        cells = next(csv.reader([raw]))
        if len(cells) != ncols:
            if last and k == len(lines) - 1:
                return np.array(rows, dtype=float).reshape(-1, ncols)   # an unfinished last line: left out
            raise ModelError(f"{header.path}: line {line + k}", f"has {len(cells)} cells, the header {ncols}",
                             "pass the CSV lnoc log wrote, or correct that line")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            bad = next(j for j, c in enumerate(cells) if not _is_float(c))
            raise ModelError(f"{header.path}: line {line + k}, column {header.names[bad]}",
                             f"{cells[bad]!r} is not a number", "pass the CSV lnoc log wrote, or correct that cell") \
                from None
    return np.array(rows, dtype=float).reshape(-1, ncols)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def check_time_base(header: Header, line: int, block: np.ndarray) -> None:
    """t, seq, tick and segment are the time base: finite, and seq, tick and segment whole
    numbers >= 0 (else the segments, the missing frames and J would be computed from garbage)."""
    for name in TIME_BASE:
        if name not in header.units:
            continue
        col = block[:, header.names.index(name)]
        bad = ~np.isfinite(col)
        what = "is not a finite number"
        if name != "t" and not bad.any():
            bad = (col < 0) | (col != np.floor(col))
            what = "is not a whole number >= 0"
        if bad.any():
            k = int(np.argmax(bad))
            raise ModelError(f"{header.path}: line {line + k}, column {name}", f"{col[k]!r} {what}",
                             f"the {name} of a sample must be one; pass the CSV lnoc log wrote, or remove that row")


def load_run(path: str | Path, tick_period_s: float = 0.001) -> Run:
    """Columns are `name [unit]`; time is `t`, else tick * tick_period_s.  The whole log in
    memory (for plots and the API); `lnoc report` computes its measures streaming."""
    header = read_header(path)
    blocks = []
    for line, block in iter_blocks(header):
        check_time_base(header, line, block)
        blocks.append(block)
    if not blocks:
        raise ModelError(str(header.path), "no data rows", "log for longer, or check that frames were decoded")
    data = np.concatenate(blocks)
    cols = {n: data[:, i] for i, n in enumerate(header.names)}
    t = cols["t"] if "t" in cols else cols["tick"] * tick_period_s
    return Run(name=header.path.stem, path=str(header.path), t=t, cols=cols, units=header.units,
               flag_bits=header.flag_bits, estimates=list(header.roles["estimates"]), roles=header.roles)
