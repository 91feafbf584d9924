"""The logging loop: serial port (any pyserial URL) -> decoder -> CSV (+ raw capture)."""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from lnoc_codegen.errors import ToolError
from lnoc_codegen.telemetry import Schema, StreamDecoder, dc_motor_schema
from host_tools.logger.csvlog import CsvSink

STATUS_EVERY_S = 0.5
_REASONS = {"seconds": "time limit reached", "frames": "frame limit reached", "device_gone": "device went away",
            "interrupted": "interrupted (Ctrl-C)", "end_of_input": "end of input"}


@dataclass
class LogSummary:
    out_csv: str
    raw_path: str | None
    frames: int                  # rows written
    elapsed_s: float             # wall-clock time of the run
    rate_hz: float
    stop_reason: str             # seconds | frames | device_gone | interrupted | end_of_input
    stats: dict                  # the decoder's counters (DecoderStats.as_dict())
    messages: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def default_schema() -> Schema:
    return dc_motor_schema()


def load_schema(path: str | Path | None) -> Schema:
    return default_schema() if path is None else Schema.load(path)


def status_line(stats: dict, elapsed: float) -> str:
    rate = stats["frames"] / elapsed if elapsed >= 0.05 else 0.0
    other = stats["cobs_errors"] + stats["bad_length"] + stats["bad_version"] + stats["unknown_schema"]
    return (f"{stats['frames']} frames  {rate:6.1f}/s  dropped {stats['dropped_frames']}  "
            f"crc errors {stats['crc_errors']}  other errors {other}  garbage {stats['garbage_bytes']} B  "
            f"{elapsed:6.1f} s")


def summary_text(s: LogSummary) -> str:
    st = s.stats
    lines = [
        f"lnoc log: {_REASONS.get(s.stop_reason, s.stop_reason)} after {s.elapsed_s:.1f} s: {s.frames} frames "
        f"({s.rate_hz:.1f}/s) -> {s.out_csv}" + (f", raw bytes -> {s.raw_path}" if s.raw_path else ""),
        f"  bytes {st['bytes_in']}, garbage {st['garbage_bytes']} B (of which {st['sync_bytes']} B before the "
        f"first delimiter)",
        f"  dropped frames {st['dropped_frames']} in {st['seq_gaps']} gaps, duplicates {st['duplicates']}, "
        f"restarts {st['seq_resets']}",
        f"  crc errors {st['crc_errors']}, cobs errors {st['cobs_errors']}, bad length {st['bad_length']}, "
        f"bad version {st['bad_version']}, unknown schema {st['unknown_schema']}",
    ]
    lines += [f"  note: {m}" for m in s.messages]
    return "\n".join(lines)


class _Status:
    def __init__(self, quiet: bool, stream: IO[str] | None):
        self.stream = None if quiet else (stream or sys.stderr)
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.every = STATUS_EVERY_S if self.tty else 5.0     # a log file gets a line every 5 s
        self.last = float("-inf")
        self.shown = False

    def show(self, stats: dict, elapsed: float, force: bool = False) -> None:
        if self.stream is None or (not force and elapsed - self.last < self.every):
            return
        self.last = elapsed
        if self.tty:
            self.stream.write("\r" + status_line(stats, elapsed) + "\x1b[K")
        else:
            self.stream.write(("\n" if self.shown else "") + status_line(stats, elapsed))
        self.stream.flush()
        self.shown = True

    def end(self, text: str) -> None:
        if self.stream is None:
            return
        if self.shown:
            self.stream.write("\n")
        self.stream.write(text + "\n")
        self.stream.flush()


def log_stream(ser, out_csv: str | Path, schema: Schema | None = None, seconds: float | None = None,
               max_frames: int | None = None, raw_path: str | Path | None = None, quiet: bool = True,
               status_stream: IO[str] | None = None, clock=time.monotonic) -> LogSummary:
    """Log from an already open pyserial object until `seconds` (wall clock), `max_frames`,
    the device going away, or Ctrl-C.  Files are flushed at least once a second and closed."""
    import serial  # pyserial

    schema = schema or default_schema()
    decoder = StreamDecoder(schema)
    sink = CsvSink(out_csv, schema, clock=clock)
    raw = open(raw_path, "wb") if raw_path else None
    status = _Status(quiet, status_stream)
    start = clock()
    reason = "end_of_input"
    try:
        while True:
            elapsed = clock() - start
            if seconds is not None and elapsed >= seconds:
                reason = "seconds"
                break
            if max_frames is not None and sink.rows >= max_frames:
                reason = "frames"
                break
            try:
                data = ser.read(max(1, min(ser.in_waiting, 65536)))
            except (serial.SerialException, OSError, ValueError, TypeError) as exc:
                # pyserial raises TypeError/ValueError when the port object is closed under it
                reason = "device_gone"
                decoder._note(f"the serial port went away: {exc}")
                break
            if data:
                if raw:
                    raw.write(data)
                for frame in decoder.iter_feed(data):
                    sink.write(frame)
                    if max_frames is not None and sink.rows >= max_frames:
                        break
            if sink.maybe_flush() and raw:
                raw.flush()
            status.show(decoder.stats.as_dict(), elapsed)
    except KeyboardInterrupt:
        reason = "interrupted"
    finally:
        sink.close()
        if raw:
            raw.close()
    elapsed = clock() - start
    status.show(decoder.stats.as_dict(), elapsed, force=True)
    summary = LogSummary(out_csv=str(out_csv), raw_path=str(raw_path) if raw_path else None, frames=sink.rows,
                         elapsed_s=elapsed, rate_hz=sink.rows / elapsed if elapsed > 0 else 0.0,
                         stop_reason=reason, stats=decoder.stats.as_dict(), messages=list(decoder.messages))
    status.end(summary_text(summary))
    return summary


def open_port(port_url: str, baud: int = 115200, timeout: float = 0.05):
    import serial

    try:
        return serial.serial_for_url(port_url, baudrate=baud, timeout=timeout)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise ToolError(f"--port {port_url}: cannot open the serial port ({exc}). Fix: check the device path or "
                        f"URL (e.g. /dev/ttyACM0, loop://, socket://host:port) and that nothing else holds it") from exc


def log_run(port_url: str, out_csv: str | Path, seconds: float | None = None, raw_path: str | Path | None = None,
            schema: Schema | str | Path | None = None, quiet: bool = True, baud: int = 115200,
            max_frames: int | None = None, status_stream: IO[str] | None = None) -> LogSummary:
    """Open `port_url` (device path or pyserial URL) and log it to `out_csv`.  `schema` is a
    Schema, a path to `<prefix>_telemetry.json`, or None for the built-in DC-motor schema."""
    if not isinstance(schema, Schema):
        schema = load_schema(schema)
    ser = open_port(port_url, baud)
    try:
        return log_stream(ser, out_csv, schema, seconds=seconds, max_frames=max_frames, raw_path=raw_path,
                          quiet=quiet, status_stream=status_stream)
    finally:
        try:
            ser.close()
        except Exception:  # noqa: BLE001 - the device may already be gone
            pass


def replay(raw_path: str | Path, out_csv: str | Path, schema: Schema | str | Path | None = None,
           quiet: bool = True, status_stream: IO[str] | None = None) -> LogSummary:
    """Re-decode a raw capture into a CSV identical to the one written live."""
    if not isinstance(schema, Schema):
        schema = load_schema(schema)
    try:
        data = Path(raw_path).read_bytes()
    except OSError as exc:
        raise ToolError(f"--replay {raw_path}: cannot read the capture ({exc})") from exc
    start = time.monotonic()
    decoder = StreamDecoder(schema)
    sink = CsvSink(out_csv, schema)
    try:
        for k in range(0, len(data), 4096):
            for frame in decoder.iter_feed(data[k:k + 4096]):
                sink.write(frame)
    finally:
        sink.close()
    elapsed = time.monotonic() - start
    summary = LogSummary(out_csv=str(out_csv), raw_path=str(raw_path), frames=sink.rows, elapsed_s=elapsed,
                         rate_hz=sink.rows / elapsed if elapsed > 0 else 0.0, stop_reason="end_of_input",
                         stats=decoder.stats.as_dict(), messages=list(decoder.messages))
    _Status(quiet, status_stream).end(summary_text(summary))
    return summary
