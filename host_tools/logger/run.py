"""The logging loop: serial port (any pyserial URL) -> decoder -> CSV (+ raw capture).

What it guarantees (docs/telemetry.md, "lnoc log"):

- the schema is found by the frames' id (host_tools.logger.registry) unless one is given;
- reads are buffered on every URL: a device path or socket:// is read straight from its file
  descriptor, up to 64 KiB a call, as soon as bytes are there (pyserial's socket `in_waiting` is
  only 0 or 1); other URLs (loop://, rfc2217://, ...) by their exact `in_waiting`;
- rows reach the operating system after every chunk and the disk once a second (csvlog);
- SIGTERM, SIGINT (and SIGHUP when not ignored) stop the run cleanly: what the port still holds is
  read and decoded, the files are closed, the summary is printed;
- when the stream ends, the bytes after the last delimiter are decoded and counted (`finish()`);
- `--out` is replaced only when the first valid frame arrives;
- a warning after 2 s without a valid frame; a device that closes the link is said so, with the
  frame count;
- `live` (host_tools.logger.live.LiveView, `--live`): each decoded frame is handed to the view
  after its row is written (a cheap, non-blocking call); the view draws from its own thread and
  is closed after the CSV and the raw capture.
"""
from __future__ import annotations

import errno
import os
import select
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from lnoc_codegen.errors import ModelError, ToolError
from lnoc_codegen.telemetry import Schema, StreamDecoder, dc_motor_schema
from host_tools.logger import registry, sidecar
from host_tools.logger.csvlog import CsvSink, RawSink
from host_tools.logger.share import Share

STATUS_EVERY_S = 0.5
READ_SIZE = 65536
READ_WAIT_S = 0.05           # longest a read waits for the first byte (how soon a stop is noticed)
NO_FRAME_WARN_S = 2.0        # warn when this long passes without a valid frame
SYNC_EVERY_S = 1.0           # fsync of the CSV and the raw capture
DRAIN_MAX_S = 0.5            # after a stop signal: read what the port still holds, for at most this long
_REASONS = {"seconds": "time limit reached", "frames": "frame limit reached",
            "device_gone": "device went away", "interrupted": "interrupted (Ctrl-C)",
            "terminated": "terminated (SIGTERM)", "hangup": "hung up (SIGHUP)", "end_of_input": "end of input",
            "port_error": "reading the port failed"}


@dataclass
class LogSummary:
    out_csv: str
    raw_path: str | None
    frames: int                  # rows written
    elapsed_s: float             # wall-clock time of the run
    rate_hz: float
    stop_reason: str             # seconds | frames | device_gone | interrupted | terminated | hangup |
    #                              end_of_input | port_error
    stats: dict                  # the decoder's counters (DecoderStats.as_dict())
    messages: list[str] = field(default_factory=list)
    schema_id: int | None = None         # of the frames in the CSV
    schema_source: str | None = None     # "--schema", a registry path, or "built-in"
    port_detail: str | None = None       # what the port said when it ended (pyserial's words)
    live: dict | None = None             # --live: the view's counters (redraws, skipped, draw times)
    shared: dict | None = None           # the port's socket for other clients (host_tools.logger.share)

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def default_schema() -> Schema:
    return dc_motor_schema()


def load_schema(path: str | Path | None) -> Schema | None:
    """The schema in `path`, or None: found by the frames' id (the registry, then built-in)."""
    return None if path is None else Schema.load(path)


def status_line(stats: dict, elapsed: float) -> str:
    rate = stats["frames"] / elapsed if elapsed >= 0.05 else 0.0
    other = stats["cobs_errors"] + stats["bad_length"] + stats["bad_version"] + stats["unknown_schema"]
    return (f"{stats['frames']} frames  {rate:6.1f}/s  dropped {stats['dropped_frames']}  "
            f"crc errors {stats['crc_errors']}  other errors {other}  garbage {stats['garbage_bytes']} B  "
            f"{elapsed:6.1f} s")


def summary_text(s: LogSummary) -> str:
    st = s.stats
    reason = _REASONS.get(s.stop_reason, s.stop_reason)
    where = f"-> {s.out_csv}" if s.frames else f"{s.out_csv} not written (no valid frame)"
    head = f"lnoc log: {reason} after {s.elapsed_s:.1f} s: {s.frames} frames ({s.rate_hz:.1f}/s) {where}"
    lines = [
        head + (f", raw bytes -> {s.raw_path}" if s.raw_path else ""),
        f"  bytes {st['bytes_in']}, garbage {st['garbage_bytes']} B (of which {st['sync_bytes']} B before the "
        f"first delimiter)",
        f"  dropped frames {st['dropped_frames']} in {st['seq_gaps']} gaps, duplicates {st['duplicates']}, "
        f"restarts {st['seq_resets']}" + (f", segments {st['segments']}" if st.get("segments", 0) > 1 else ""),
        f"  crc errors {st['crc_errors']}, cobs errors {st['cobs_errors']}, bad length {st['bad_length']}, "
        f"bad version {st['bad_version']}, unknown schema {st['unknown_schema']}"
        + (f", truncated {st['truncated']}" if st.get("truncated") else ""),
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

    def due(self, elapsed: float) -> bool:
        return self.stream is not None and elapsed - self.last >= self.every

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

    def warn(self, text: str) -> None:
        if self.stream is None:
            return
        if self.shown:
            self.stream.write("\n")
        self.stream.write(f"lnoc log: warning: {text}\n")
        self.stream.flush()
        self.shown = False

    def end(self, text: str) -> None:
        if self.stream is None:
            return
        if self.shown:
            self.stream.write("\n")
        self.stream.write(text + "\n")
        self.stream.flush()


# --- reading ---------------------------------------------------------------------------------------
class PortClosed(Exception):
    """The device closed the link (end of file, hang-up, connection closed or reset)."""


class PortFailed(Exception):
    """Reading failed for another reason."""


_CLOSED_ERRNO = {errno.EIO, errno.ENXIO, errno.ENODEV, errno.ECONNRESET, errno.EPIPE, errno.EBADF,
                 errno.ENOTCONN, errno.ESHUTDOWN}
_CLOSED_WORDS = ("returned no data", "disconnected", "input/output error", "reader thread died", "not open",
                 "device reports error", "connection", "bad file descriptor", "no such device")


class _Reader:
    """Buffered reads from a pyserial port.  Ports with a file descriptor (device paths, socket://)
    are read with select + one read of up to READ_SIZE bytes, which returns as soon as bytes are
    there and never loses what it read when the link closes (pyserial's own read(n) throws away the
    bytes it had gathered when the peer closes half-way through); the others with their exact
    `in_waiting`."""

    def __init__(self, ser):
        self.ser = ser
        self.fd, self.recv = None, None
        try:
            import serial.serialposix as sp
        except ImportError:                      # not a POSIX system
            sp = None
        try:
            from serial.urlhandler import protocol_socket as ps
        except ImportError:
            ps = None
        cls = type(ser)
        if sp is not None and isinstance(ser, sp.Serial) and cls.read is sp.Serial.read \
                and getattr(ser, "fd", None) is not None:
            fd = ser.fd
            self.fd, self.recv = fd, lambda: os.read(fd, READ_SIZE)
        elif ps is not None and isinstance(ser, ps.Serial) and cls.read is ps.Serial.read \
                and getattr(ser, "_socket", None) is not None:
            sock = ser._socket
            self.fd, self.recv = sock.fileno(), lambda: sock.recv(READ_SIZE)
        elif getattr(ser, "timeout", 0) is None:   # a blocking port would never let the loop look up
            try:
                ser.timeout = READ_WAIT_S
            except Exception:  # noqa: BLE001 - a port object that refuses: keep its own behaviour
                pass

    def read(self, wait: float = READ_WAIT_S) -> bytes:
        if self.fd is not None:
            try:
                ready, _, _ = select.select([self.fd], [], [], wait)
            except (OSError, ValueError) as exc:
                raise PortClosed(str(exc)) from exc
            if not ready:
                return b""
            try:
                data = self.recv()
            except (BlockingIOError, InterruptedError):
                return b""
            except OSError as exc:
                if exc.errno in _CLOSED_ERRNO:
                    raise PortClosed(str(exc)) from exc
                raise PortFailed(str(exc)) from exc
            if not data:
                raise PortClosed("end of file on the port")
            return data
        import serial  # pyserial

        try:
            n = self.ser.in_waiting
            if wait == 0 and not n:
                return b""
            return self.ser.read(max(1, min(n, READ_SIZE)))
        except (serial.SerialException, OSError, ValueError, TypeError, AttributeError) as exc:
            # pyserial raises TypeError/ValueError/AttributeError when the port object is closed under it
            text = str(exc)
            if isinstance(exc, (TypeError, ValueError, AttributeError)) or getattr(exc, "errno", None) in \
                    _CLOSED_ERRNO or any(w in text.lower() for w in _CLOSED_WORDS):
                raise PortClosed(text) from exc
            raise PortFailed(text) from exc


class _Stop:
    """SIGINT, SIGTERM and SIGHUP set a flag the loop looks at (installed in the main thread only,
    and only over the default handlers); restored afterwards."""

    SIGNALS = [("SIGINT", "interrupted"), ("SIGTERM", "terminated"), ("SIGHUP", "hangup")]

    def __init__(self):
        self.reason: str | None = None
        self._old: list = []

    def install(self) -> "_Stop":
        if threading.current_thread() is not threading.main_thread():
            return self
        for name, reason in self.SIGNALS:
            sig = getattr(signal, name, None)
            if sig is None:
                continue
            try:
                old = signal.getsignal(sig)
                if old not in (signal.SIG_DFL, signal.default_int_handler):
                    continue                # the caller's own handler, or ignored (nohup): leave it
                signal.signal(sig, lambda signum, frame, r=reason: self._hit(r))
                self._old.append((sig, old))
            except (ValueError, OSError):
                continue
        return self

    def _hit(self, reason: str) -> None:
        if self.reason is None:
            self.reason = reason

    def restore(self) -> None:
        for sig, old in self._old:
            try:
                signal.signal(sig, old)
            except (ValueError, OSError):
                pass
        self._old = []


# --- decoding into the CSV -------------------------------------------------------------------------
def check_out_path(out_csv: str | Path, option: str = "--out") -> Path:
    """Refuse an --out that cannot be written before any port is opened."""
    out = Path(out_csv)
    if out.is_dir():
        raise ModelError(option, f"{out} is a directory", "give a file name, e.g. run.csv")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise ModelError(option, f"the directory {parent} does not exist", "create it or choose another path")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ModelError(option, f"the directory {parent} is not writable", "choose a writable directory")
    return out


class _Writer:
    """Decoder + lazily created CSV: the first valid frame fixes the CSV's schema (the decoder is
    then locked to it) and replaces `out`."""

    def __init__(self, out_csv, decoder: StreamDecoder, clock, live=None):
        self.out, self.decoder, self.clock = Path(out_csv), decoder, clock
        self.sink: CsvSink | None = None
        self.live = live

    @property
    def rows(self) -> int:
        return self.sink.rows if self.sink else 0

    def frames(self, frames, max_frames: int | None = None) -> int:
        n = 0
        for frame in frames:
            if max_frames is not None and self.rows >= max_frames:
                break
            if self.sink is None:
                schema = self.decoder.last_schema
                if self.decoder.resolver is not None or len(self.decoder.schemas) > 1:
                    self.decoder.lock(schema)       # one CSV, one set of columns
                self.sink = CsvSink(self.out, schema, sync_every_s=SYNC_EVERY_S, clock=self.clock)
                if self.live is not None:
                    self.live.bind(schema)
            self.sink.write(frame, self.decoder.segment)
            if self.live is not None:
                self.live.add(frame, self.decoder.segment)
            n += 1
        return n

    def feed(self, data: bytes, max_frames: int | None = None) -> int:
        return self.frames(self.decoder.iter_feed(data), max_frames)

    def flush(self):
        if self.sink:
            self.sink.flush()

    def maybe_sync(self):
        if self.sink:
            self.sink.maybe_sync()

    def close(self):
        if self.sink:
            self.sink.close()


def _decoder(schema: Schema | None, extra_dirs=None) -> tuple[StreamDecoder, registry.Resolver | None]:
    if schema is not None:
        return StreamDecoder(schema), None
    resolver = registry.Resolver(extra_dirs)
    return StreamDecoder((), resolver=resolver), resolver


def _schema_source(decoder: StreamDecoder, resolver, explicit: bool) -> tuple[int | None, str | None]:
    s = decoder.last_schema
    if s is None:
        return None, None
    if explicit:
        return s.schema_id, "--schema"
    found = resolver.found.get(s.schema_id) if resolver else None
    return s.schema_id, (found.source if found else None)


def _silence_warning(stats: dict, since_bytes: int, seconds: float, had_frames: bool) -> str:
    got = stats["bytes_in"] - since_bytes
    what = "since the last one" if had_frames else "since the start"
    if got == 0:
        return (f"no byte received for {seconds:.1f} s {what}: is the device running and sending, and is this "
                f"its port?")
    problems = [f"{k.replace('_', ' ')} {stats[k]}" for k in ("crc_errors", "cobs_errors", "bad_length",
                                                              "unknown_schema", "bad_version") if stats[k]]
    hint = "check --baud" if not stats["unknown_schema"] else \
        "the frames' schema is unknown: see the notes, or pass --schema"
    return (f"{got} bytes but no valid frame for {seconds:.1f} s {what}"
            + (f" ({', '.join(problems)})" if problems else "") + f": {hint}")


def log_stream(ser, out_csv: str | Path, schema: Schema | None = None, seconds: float | None = None,
               max_frames: int | None = None, raw_path: str | Path | None = None, quiet: bool = True,
               status_stream: IO[str] | None = None, clock=time.monotonic, live=None, share=None) -> LogSummary:
    """Log from an already open pyserial object until `seconds` (wall clock), `max_frames`, the
    device closing the link, SIGINT/SIGTERM/SIGHUP or Ctrl-C.  `schema` None: found by the frames'
    schema id (registry).  Rows reach the OS after every chunk and the disk once a second.
    `live`: a host_tools.logger.live.LiveView, started here and closed after the files.  `share`: a
    host_tools.logger.share.Share listening: what its clients send is written to the port between
    two reads, and every byte read is copied to them."""
    decoder, resolver = _decoder(schema)
    writer = _Writer(out_csv, decoder, clock, live)
    raw = RawSink(raw_path, clock=clock, sync_every_s=SYNC_EVERY_S)
    status = _Status(quiet, status_stream)
    reader = _Reader(ser)
    stop = _Stop().install()
    notes: list[str] = []
    start = clock()
    last_frame_at, bytes_at_frame, warned = start, 0, False
    reason, detail = "end_of_input", None
    live_info = None
    # a view redrawing the status line's terminal in place shows the counters itself
    show_status = not (live is not None and live.owns_terminal and status.tty)
    if live is not None:
        live.start(lambda: decoder.stats, start)
    try:
        try:
            while True:
                now = clock()
                elapsed = now - start
                if stop.reason:
                    reason = stop.reason
                    break
                if seconds is not None and elapsed >= seconds:
                    reason = "seconds"
                    break
                if max_frames is not None and writer.rows >= max_frames:
                    reason = "frames"
                    break
                try:
                    if share is not None:
                        _write_for_clients(ser, share.poll())
                    data = reader.read(READ_WAIT_S)
                except PortClosed as exc:
                    reason, detail = "device_gone", str(exc)
                    break
                except PortFailed as exc:
                    reason, detail = "port_error", str(exc)
                    break
                if data:
                    if share is not None:
                        share.broadcast(data)
                    raw.write(data)
                    if writer.feed(data, max_frames):
                        if warned:
                            notes.append(f"valid frames again after {clock() - last_frame_at:.1f} s without")
                        last_frame_at, bytes_at_frame, warned = clock(), decoder.stats.bytes_in, False
                    writer.flush()
                    raw.flush()
                writer.maybe_sync()
                raw.maybe_sync()
                if not warned and clock() - last_frame_at >= NO_FRAME_WARN_S:
                    text = _silence_warning(decoder.stats.as_dict(), bytes_at_frame, clock() - last_frame_at,
                                            writer.rows > 0)
                    notes.append(text)
                    status.warn(text)
                    if live is not None:
                        live.note(text)
                    warned = True
                if show_status and status.due(elapsed):
                    status.show(decoder.stats.as_dict(), elapsed)
        except KeyboardInterrupt:
            reason = "interrupted"
        if reason in ("interrupted", "terminated", "hangup") and stop.reason:
            # what the port already holds was sent before the stop: read and decode it
            t_end = clock() + DRAIN_MAX_S
            while clock() < t_end:
                try:
                    data = reader.read(0)
                except (PortClosed, PortFailed):
                    break
                if not data:
                    break
                raw.write(data)
                writer.feed(data, max_frames)
        if reason != "frames":
            writer.frames(decoder.finish(), max_frames)     # the bytes after the last delimiter
    finally:                 # each closed even when another fails (a full disk: the error names the file)
        stop.restore()
        try:
            writer.close()
        finally:
            try:
                raw.close()
            finally:
                if live is not None:
                    live_info = live.close()
    elapsed = clock() - start
    if writer.rows and decoder.last_schema is not None:   # the report's settings beside the CSV
        sidecar.write(out_csv, decoder.last_schema)
    status.show(decoder.stats.as_dict(), elapsed, force=True)
    if reason == "device_gone":
        notes.append(f"the serial port went away: the device closed it after {writer.rows} frames; every byte "
                     f"received was decoded")
    elif reason == "port_error":
        notes.append(f"reading the port failed after {writer.rows} frames: {detail}")
    sid, source = _schema_source(decoder, resolver, schema is not None)
    summary = LogSummary(out_csv=str(out_csv), raw_path=str(raw_path) if raw_path and raw.bytes else None,
                         frames=writer.rows, elapsed_s=elapsed,
                         rate_hz=writer.rows / elapsed if elapsed > 0 else 0.0, stop_reason=reason,
                         stats=decoder.stats.as_dict(),
                         messages=list(decoder.messages) + (resolver.notes if resolver else []) + notes
                         + (list(live.notes) if live is not None else []),
                         schema_id=sid, schema_source=source, port_detail=detail, live=live_info,
                         shared=share.as_dict() if share is not None and share.server is not None else None)
    status.end(summary_text(summary))
    return summary


def _write_for_clients(ser, data: bytes) -> None:
    """A client's bytes (lnoc tune's parameter frame) to the device."""
    if not data:
        return
    import serial  # pyserial

    try:
        ser.write(data)
    except (serial.SerialException, OSError) as exc:
        raise PortFailed(f"writing a client's {len(data)} bytes to the port: {exc}") from exc


def open_keeping_input(port_url: str, baud: int = 115200, timeout: float = READ_WAIT_S, exclusive: bool = False):
    """A pyserial port opened without discarding what has already arrived.  pyserial's open()
    flushes the input (a device path: tcflush; socket://: recv until the socket is briefly
    empty, so a device that sends a burst and closes at once is logged as 0 bytes, and a
    streaming one loses its first frames); here every byte from the first one is the caller's.
    `exclusive`: an advisory lock on a device path (flock, as pyserial's exclusive=True), held
    until close; a second holder gets serial.SerialException (EWOULDBLOCK)."""
    import serial

    ser = serial.serial_for_url(port_url, baudrate=baud, timeout=timeout, do_not_open=True)
    if exclusive and hasattr(ser, "exclusive"):
        try:
            ser.exclusive = True
        except (ValueError, AttributeError):      # a URL kind without locks (socket://, loop://)
            pass
    # instance attributes over the class's flush methods, for the open() call only
    ser.reset_input_buffer = ser._reset_input_buffer = lambda: None
    try:
        ser.open()
    finally:
        for name in ("reset_input_buffer", "_reset_input_buffer"):
            ser.__dict__.pop(name, None)
    return ser


HELD_BY_ANOTHER = "another program has the port"


def port_held(exc: BaseException) -> bool:
    """The open failed because another program holds the port's lock."""
    return getattr(exc, "errno", None) in (errno.EAGAIN, errno.EWOULDBLOCK) or "exclusively lock" in str(exc)


def open_port(port_url: str, baud: int = 115200, timeout: float = READ_WAIT_S, exclusive: bool = True):
    """The port, locked against a second lnoc log or lnoc tune on the same device (their reads
    would take each other's bytes); ToolError saying so when another program holds it."""
    import serial

    try:
        return open_keeping_input(port_url, baud, timeout, exclusive=exclusive)
    except (serial.SerialException, OSError, ValueError) as exc:
        if port_held(exc):
            raise ToolError(f"--port {port_url}: {HELD_BY_ANOTHER} (another lnoc log or lnoc tune holds its lock). "
                            f"Fix: stop that program first, or wait until it has finished") from exc
        raise ToolError(f"--port {port_url}: cannot open the serial port ({exc}). Fix: check the device path or "
                        f"URL (e.g. /dev/ttyACM0, loop://, socket://host:port) and that nothing else holds it") from exc


def _as_schema(schema: Schema | str | Path | None) -> Schema | None:
    return schema if isinstance(schema, Schema) or schema is None else load_schema(schema)


def log_run(port_url: str, out_csv: str | Path, seconds: float | None = None, raw_path: str | Path | None = None,
            schema: Schema | str | Path | None = None, quiet: bool = True, baud: int = 115200,
            max_frames: int | None = None, status_stream: IO[str] | None = None, live=None) -> LogSummary:
    """Open `port_url` (device path or pyserial URL) and log it to `out_csv`.  `schema` is a
    Schema, a path to `<prefix>_telemetry.json`, or None: found by the frames' schema id.
    `live`: a LiveView (host_tools.logger.live) or a callable making one, called once the port
    is open (so a refused option or port opens no window)."""
    schema = _as_schema(schema)
    check_out_path(out_csv)
    if raw_path:
        check_out_path(raw_path, "--raw")
    ser = open_port(port_url, baud)
    shared = None
    try:
        shared = Share(port_url).listen()   # lnoc tune from another terminal goes through this run
        view = live() if callable(live) and not hasattr(live, "add") else live
        return log_stream(ser, out_csv, schema, seconds=seconds, max_frames=max_frames, raw_path=raw_path,
                          quiet=quiet, status_stream=status_stream, live=view, share=shared)
    finally:
        if shared is not None:
            shared.close()
        try:
            ser.close()
        except Exception:  # noqa: BLE001 - the device may already be gone
            pass


def replay(raw_path: str | Path, out_csv: str | Path, schema: Schema | str | Path | None = None,
           quiet: bool = True, status_stream: IO[str] | None = None) -> LogSummary:
    """Re-decode a raw capture into a CSV identical to the one written live.  Without `schema`,
    the capture's own directory is searched first (its *_telemetry.json), then the registry."""
    schema = _as_schema(schema)
    check_out_path(out_csv)
    try:
        data = Path(raw_path).read_bytes()
    except OSError as exc:
        raise ToolError(f"--replay {raw_path}: cannot read the capture ({exc})") from exc
    start = time.monotonic()
    decoder, resolver = _decoder(schema, [Path(raw_path).resolve().parent])
    writer = _Writer(out_csv, decoder, time.monotonic)
    try:
        for k in range(0, len(data), 4096):
            writer.feed(data[k:k + 4096])
        writer.frames(decoder.finish())
    finally:
        writer.close()
    elapsed = time.monotonic() - start
    if writer.rows and decoder.last_schema is not None:
        sidecar.write(out_csv, decoder.last_schema)
    sid, source = _schema_source(decoder, resolver, schema is not None)
    summary = LogSummary(out_csv=str(out_csv), raw_path=str(raw_path), frames=writer.rows, elapsed_s=elapsed,
                         rate_hz=writer.rows / elapsed if elapsed > 0 else 0.0, stop_reason="end_of_input",
                         stats=decoder.stats.as_dict(),
                         messages=list(decoder.messages) + (resolver.notes if resolver else []),
                         schema_id=sid, schema_source=source)
    _Status(quiet, status_stream).end(summary_text(summary))
    return summary
