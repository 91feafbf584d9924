"""CSV sink for decoded frames: a `name [unit]` header, rows flushed at least once a second."""
from __future__ import annotations

import time
from pathlib import Path

from lnoc_codegen.telemetry import Schema


def _formatter(ctype: str, scale: float):
    if ctype == "f32" and scale == 1.0:
        return lambda v: format(v, ".9g")       # round-trips a binary32 exactly
    if scale != 1.0:
        return repr
    return str


def column_name(f) -> str:
    """`name [unit]`; a flags field lists its bit names, bit 0 first: `flags [bits:saturated|...]`,
    so a CSV can be reported on without its schema file."""
    unit = f"bits:{'|'.join(f.bits)}" if f.bits else f.unit
    return f"{f.name} [{unit}]"


class CsvSink:
    """Writes one row per frame.  `t` is tick * tick_period_s when the schema has both."""

    def __init__(self, path: str | Path, schema: Schema, flush_every_s: float = 1.0, clock=time.monotonic):
        self.path = Path(path)
        self.schema = schema
        self.period = schema.meta.get("tick_period_s") if any(f.name == "tick" for f in schema.fields) else None
        self._file = open(self.path, "w", newline="", encoding="utf-8")
        self._fmt = [(f.name, _formatter(f.ctype, f.scale)) for f in schema.fields]
        self._clock, self._every = clock, flush_every_s
        self._last_flush = clock()
        self.rows = 0
        header = ([] if self.period is None else ["t [s]"]) + ["seq [1]"] + [column_name(f) for f in schema.fields]
        self._file.write(",".join(header) + "\n")
        self._file.flush()

    def write(self, frame: dict) -> None:
        cells = [] if self.period is None else [repr(round(frame["tick"] * float(self.period), 9))]
        cells.append(str(frame["seq"]))
        cells += [fmt(frame[name]) for name, fmt in self._fmt]
        self._file.write(",".join(cells) + "\n")
        self.rows += 1

    def maybe_flush(self) -> bool:
        if self._clock() - self._last_flush >= self._every:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        if not self._file.closed:
            self._file.flush()
        self._last_flush = self._clock()

    def close(self) -> None:
        if not self._file.closed:
            self._file.flush()
            self._file.close()
