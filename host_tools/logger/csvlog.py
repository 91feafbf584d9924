"""CSV sink for decoded frames: a `name [unit]` header, one row per frame.

Durability (the logger's policy): rows go to the operating system after every decoded chunk
(`flush()`, so a killed logger loses nothing it had decoded), and to the disk with `os.fsync`
at most once a second (`sync()`, and at close), so a power cut loses at most about a second.

A write that fails (a full disk) raises OSError naming the file; the sink then closes without
writing again.

The file appears under its name only with its first row: the header and that row are written
to a temporary file in the same directory, which then replaces `path` (a run that decodes no
frame leaves an existing file untouched, and no temporary behind).
"""
from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

from lnoc_codegen.files import naming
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


def header(schema: Schema) -> list[str]:
    """`t [s]` (when the schema has tick and tick_period_s), `seq [1]`, `segment [1]`, the fields."""
    timed = schema.meta.get("tick_period_s") is not None and any(f.name == "tick" for f in schema.fields)
    return (["t [s]"] if timed else []) + ["seq [1]", "segment [1]"] + [column_name(f) for f in schema.fields]


def _open_new(path: Path):
    """A new temporary file next to `path`, created with the usual permissions (0666 & ~umask)."""
    for k in range(100):
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{k}.part")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        return tmp, os.fdopen(fd, "w", newline="", encoding="utf-8")
    raise FileExistsError(f"cannot create a temporary file next to {path}")


def _cut_to_last_line(path: Path) -> None:
    with open(path, "r+b") as f:
        size = f.seek(0, os.SEEK_END)
        end = size
        while end > 0:
            f.seek(max(0, end - 65536))
            chunk = f.read(end - max(0, end - 65536))
            k = chunk.rfind(b"\n")
            if k >= 0:
                end = max(0, end - 65536) + k + 1
                break
            end = max(0, end - 65536)
        if end < size:
            f.truncate(end)


class CsvSink:
    """Writes one row per frame.  `t` is tick * tick_period_s when the schema has both; `segment`
    numbers the stretches of continuous time (a device restart starts a new one)."""

    def __init__(self, path: str | Path, schema: Schema, sync_every_s: float = 1.0, clock=time.monotonic):
        self.path = Path(path)
        self.schema = schema
        self.period = schema.meta.get("tick_period_s") if any(f.name == "tick" for f in schema.fields) else None
        self._tmp, self._file = _open_new(self.path)
        self._fmt = [(f.name, _formatter(f.ctype, f.scale)) for f in schema.fields]
        self._clock, self._every = clock, sync_every_s
        self._last_sync = clock()
        self.rows = 0
        self.failed = False
        with self._named():
            self._file.write(",".join(header(schema)) + "\n")

    @contextlib.contextmanager
    def _named(self):
        try:
            with naming(self.path):
                yield
        except OSError:
            self.failed = True
            raise

    @property
    def committed(self) -> bool:
        return self._tmp is None

    def write(self, frame: dict, segment: int = 0) -> None:
        cells = [] if self.period is None else [repr(round(frame["tick"] * float(self.period), 9))]
        cells.append(str(frame["seq"]))
        cells.append(str(max(segment, 0)))
        cells += [fmt(frame[name]) for name, fmt in self._fmt]
        with self._named():
            self._file.write(",".join(cells) + "\n")
            self.rows += 1
            if self._tmp is not None:           # the first row: now the file may replace `path`
                self._file.flush()
                os.replace(self._tmp, self.path)
                self._tmp = None

    def flush(self) -> None:
        """Hand the rows to the operating system (they survive the logger being killed)."""
        if not self._file.closed:
            with self._named():
                self._file.flush()

    def maybe_sync(self) -> bool:
        """fsync at most once every `sync_every_s`; True when it did."""
        if self._clock() - self._last_sync >= self._every:
            self.sync()
            return True
        return False

    def sync(self) -> None:
        if not self._file.closed:
            with self._named():
                self._file.flush()
            if self._tmp is None:
                try:
                    os.fsync(self._file.fileno())
                except OSError:
                    pass
        self._last_sync = self._clock()

    # kept for callers of the old name
    maybe_flush = maybe_sync

    def close(self) -> None:
        """Close; a file that never got a row is removed (the existing `path`, if any, is untouched)."""
        if self._file.closed:
            return
        if self.failed:                     # after a failed write: close, write nothing more, and cut
            with contextlib.suppress(OSError):  # a half-written last row (a cut number still parses)
                self._file.close()
            with contextlib.suppress(OSError):
                _cut_to_last_line(self._tmp or self.path)
            return
        if self._tmp is None:
            try:
                self.sync()
            finally:
                with self._named():
                    self._file.close()
        else:
            self._file.close()
            try:
                os.unlink(self._tmp)
            except OSError:
                pass


class RawSink:
    """The raw capture (`--raw`): created with the first byte received, flushed like the CSV."""

    def __init__(self, path: str | Path | None, clock=time.monotonic, sync_every_s: float = 1.0):
        self.path = Path(path) if path else None
        self._file = None
        self._clock, self._every = clock, sync_every_s
        self._last_sync = clock()
        self.bytes = 0

    def write(self, data: bytes) -> None:
        if self.path is None or not data:
            return
        with naming(self.path):
            if self._file is None:
                self._file = open(self.path, "wb")
            self._file.write(data)
        self.bytes += len(data)

    def flush(self) -> None:
        if self._file is not None and not self._file.closed:
            with naming(self.path):
                self._file.flush()

    def maybe_sync(self) -> None:
        if self._clock() - self._last_sync >= self._every:
            self.sync()

    def sync(self) -> None:
        if self._file is not None and not self._file.closed:
            with naming(self.path):
                self._file.flush()
            try:
                os.fsync(self._file.fileno())
            except OSError:
                pass
        self._last_sync = self._clock()

    def close(self) -> None:
        if self._file is not None and not self._file.closed:
            try:
                self.sync()
            finally:
                with contextlib.suppress(OSError):
                    self._file.close()
