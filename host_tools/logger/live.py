"""`lnoc log --live`: the signals drawn while they are logged, without slowing the logger.

    view = LiveView("auto" | "terminal" | "window", stream=sys.stdout)
    log_stream(ser, out_csv, live=view)      # or log_run(..., live=view)

Who does what (docs/telemetry.md, "--live"):

- the logging loop keeps reading, decoding and writing the CSV; per decoded frame it only calls
  `LiveView.add(frame, segment)`, which keeps one frame per `window_s / max_points` seconds of
  the frame's own time (t = tick x h; arrival time for a frame without a tick) in a bounded
  ring (the last `window_s` seconds): a dict look-up, a comparison, and for a kept frame one
  short tuple appended under a lock that is never held longer than a copy of the ring;
- a thread of the view redraws at a fixed low rate (REDRAW_HZ) from a copy of the ring; a draw
  that takes long keeps the view's duty cycle under MAX_DUTY by skipping the next slots (counted
  as `skipped`), never by making the logger wait; a renderer that fails stops the view only;
- the terminal renderer is plotext's (its kernel is compiled and called through ctypes, which
  releases the GIL while it draws), onto any text stream: on a terminal it redraws in place,
  elsewhere (a file, a pipe, a test's StringIO) it appends each frame as plain text;
- the window renderer is matplotlib's, in a child process (a GUI wants the main thread of its
  process, and the logger's main thread is the reading loop and its signal handlers): the
  thread sends it a copy of the ring per redraw through a pipe; a window that cannot open falls
  back to the terminal renderer in `auto` mode; closing it stops the view, not the logging.

What is plotted comes from the frame's roles (lnoc_codegen.telemetry.roles_of): the tracked
outputs y with their references y_d, the actuators u, the estimates, by the schema's own names
and units; no plant name is known here.
"""
from __future__ import annotations

import importlib.util
import math
import os
import re
import sys
import threading
import time
from collections import deque
from typing import IO

from lnoc_codegen.errors import ModelError
from lnoc_codegen.telemetry import Schema, roles_of

MODES = ("auto", "terminal", "window")
REDRAW_HZ = 5.0              # redraws per second
WINDOW_S = 10.0              # seconds of signal on screen
MAX_POINTS = 500             # samples kept per series over WINDOW_S (the decimation)
MAX_DUTY = 0.25              # longest share of the time the view spends drawing
MAX_SERIES = 6               # per panel (a frame with more estimates plots the first ones)
CLOSE_WAIT_S = 2.0           # longest close() waits for the view's thread or the window process
WINDOW_START_S = 15.0        # longest the window process may take to say it is ready
_BACKGROUND = re.compile(r"\x1b\[48;5;\d+m")
_NON_GUI = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}


# --- what to plot ----------------------------------------------------------------------------------
def panels_of(schema: Schema) -> list[tuple[str, list[str]]]:
    """(title, field names) of each panel: tracked outputs and their references, actuators,
    estimates; empty panels are left out.  Names come from the schema's roles."""
    names = [f.name for f in schema.fields]
    have = set(names)
    roles = roles_of(schema)
    tracked = [n for pair in roles.get("tracking") or [] for n in pair if n in have]
    if not tracked:
        tracked = [n for n in roles.get("inputs") or [] if n in have]
    tracked = list(dict.fromkeys(tracked))
    actuators = [n for n in roles.get("actuators") or [] if n in have]
    estimates = [n for n in roles.get("estimates") or [] if n in have and n not in tracked and n not in actuators]
    panels = [("output y and reference y_d", tracked), ("actuator u", actuators), ("estimates", estimates)]
    return [(title, series[:MAX_SERIES]) for title, series in panels if series]


def series_label(schema: Schema, name: str) -> str:
    unit = schema.field(name).unit
    return f"{name} [{unit}]" if unit and unit != "1" else name


def gui_backend() -> str | None:
    """The matplotlib GUI backend a window would use, or None when there is no display or no GUI
    toolkit: $MPLBACKEND when it names an interactive one; else Qt, then Tk, when importable (on
    Linux only with $DISPLAY or $WAYLAND_DISPLAY set)."""
    env = os.environ.get("MPLBACKEND", "").strip()
    if env and (env.lower() in _NON_GUI or env.lower().startswith("module://")):
        return None
    if sys.platform == "darwin":
        return env or "macosx"
    if sys.platform != "win32" and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return None
    if env:
        return env
    for module, backend in (("PyQt6", "QtAgg"), ("PySide6", "QtAgg"), ("PyQt5", "QtAgg"), ("PySide2", "QtAgg"),
                            ("_tkinter", "TkAgg")):
        try:
            if importlib.util.find_spec(module) is not None:
                return backend
        except (ImportError, ValueError):
            continue
    return None


def choose_mode(mode: str) -> tuple[str, str | None]:
    """('terminal' | 'window', backend) for `--live MODE`; `window` without a display or GUI
    toolkit is refused (ModelError), `auto` then takes the terminal."""
    if mode not in MODES:
        raise ModelError("--live", f"{mode!r} is not one of {', '.join(MODES)}", "use --live auto|terminal|window")
    if mode == "terminal":
        return "terminal", None
    backend = gui_backend()
    if backend is None and mode == "window":
        raise ModelError("--live window", "no display ($DISPLAY / $WAYLAND_DISPLAY unset) or no GUI toolkit for "
                                          "matplotlib (Qt or Tk)",
                         "use --live terminal, or install python3-tk (or PyQt6) and run under a display")
    return ("window", backend) if backend else ("terminal", None)


# --- the snapshot a renderer draws -----------------------------------------------------------------
class Snapshot:
    """What one redraw shows: the panels, the rows in the window (x first), the counters."""

    __slots__ = ("name", "x_label", "panels", "labels", "columns", "rows", "frames", "rate", "dropped", "crc",
                 "elapsed", "notes", "final")

    def __init__(self, **kw):
        for k in self.__slots__:
            setattr(self, k, kw.get(k))

    def title(self) -> str:
        text = (f"{self.name or 'waiting for frames'}   {self.rate:6.1f} frames/s   dropped {self.dropped}   "
                f"crc errors {self.crc}   {self.frames} frames   {self.elapsed:6.1f} s")
        return text + ("   (ended)" if self.final else "")

    def series(self, name: str) -> tuple[list[float], list[float]]:
        """x and values of one column, non-finite values left out."""
        k = self.columns.index(name) + 1
        xs, ys = [], []
        for row in self.rows:
            v = row[k]
            if isinstance(v, (int, float)) and math.isfinite(v):
                xs.append(row[0])
                ys.append(float(v))
        return xs, ys

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__slots__}


class FallBack(Exception):
    """The renderer cannot go on (the window did not open): the view falls back or stops."""


# --- terminal --------------------------------------------------------------------------------------
class TerminalRenderer:
    """plotext onto a text stream.  A terminal is redrawn in place (cursor home, each line
    cleared, the rest of the screen cleared; the cursor hidden until close); any other stream
    gets each frame appended as plain text, `width` x `height` characters."""

    kind = "terminal"

    def __init__(self, stream: IO[str] | None = None, width: int | None = None, height: int | None = None,
                 color: bool | None = None):
        importlib.import_module("plotext")               # a missing plotext fails here, not in the thread

        self.stream = stream if stream is not None else sys.stdout
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.color = self.tty if color is None else color
        self.width, self.height = width, height
        self.started = False
        self.chars = 0

    def _size(self) -> tuple[int, int]:
        if self.width and self.height:
            return self.width, self.height
        w, h = 100, 30
        if self.tty:
            try:
                w, h = os.get_terminal_size(self.stream.fileno())
            except (OSError, ValueError, AttributeError):
                pass
            h -= 2                                       # the notes line and the prompt
        return max(self.width or w, 40), max(self.height or h, 12)

    def render(self, snap: Snapshot) -> str:
        import plotext as plt

        fig = plt.figure
        width, height = self._size()
        text = snap.title().center(width).rstrip()
        panels = snap.panels or []
        if not panels or not snap.rows:
            text += "\n  (no frame yet)"
        else:
            plt.terminal.limit(False, False)
            fig.clear()
            fig.plot_size(width, height - 1)
            if self.color:
                fig.theme("simple")                      # the terminal's own background, coloured lines
            fig.subplots(len(panels), 1)
            rows = (height - 1) // len(panels) - 5        # the canvas of a panel: less title, frame, ticks
            for k, (title, names) in enumerate(panels, start=1):
                sub = fig.subplot(k, 1)
                # the names are in the title; a legend (which tells the colours apart) only where it fits
                sub.title(f"{title}: " + ", ".join(snap.labels.get(n, n) for n in names))
                for name in names:
                    xs, ys = snap.series(name)
                    sub.draw(sub.signal(xs, ys).label(snap.labels.get(name, name)).lines())
                sub.legend(self.color and rows >= 2 * len(names) + 2)
                if k == len(panels):
                    sub.label(snap.x_label, axis="x")
            plot = fig.build().string(colorless=not self.color)
            # the terminal's own background: plotext 6.1 paints the canvas white even in "simple"
            text += "\n" + (_BACKGROUND.sub("", plot) if self.color else plot)
        if snap.notes:
            text += "\n" + "  " + snap.notes[-1]
        return text

    def draw(self, snap: Snapshot) -> None:
        text = self.render(snap)
        enc = getattr(self.stream, "encoding", None)
        if enc and enc.lower().replace("-", "") not in ("utf8", "utf16", "utf32"):
            text = text.encode(enc, "replace").decode(enc, "replace")
        if self.tty:
            head = "\x1b[?25l\x1b[H\x1b[2J" if not self.started else "\x1b[H"
            out = head + "\x1b[K\n".join(text.split("\n")) + "\x1b[K\x1b[J"
        else:
            out = text + "\n\n"
        self.started = True
        self.stream.write(out)
        self.stream.flush()
        self.chars += len(out)

    def close(self) -> dict:
        if self.tty and self.started:
            try:
                self.stream.write("\n\x1b[?25h")
                self.stream.flush()
            except (OSError, ValueError):
                pass
        return {"chars": self.chars}


# --- window (a child process) ----------------------------------------------------------------------
def _window_main(conn, backend: str, save: str | None) -> None:     # pragma: no cover - in the child
    """The window process: draws the snapshots it is sent; ('close',) ends it."""
    try:
        import matplotlib

        matplotlib.use(backend)
        import matplotlib.pyplot as plt

        interactive = backend.lower() not in _NON_GUI
        fig = plt.figure(figsize=(10, 8))                # a display that cannot be opened fails here
        try:
            fig.canvas.manager.set_window_title("lnoc log --live")
        except Exception:  # noqa: BLE001 - a backend without window titles
            pass
        if interactive:
            plt.show(block=False)
        draws = 0
        conn.send(("ready", backend))
    except Exception as exc:  # noqa: BLE001 - any failure to open is told to the parent
        try:
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
        finally:
            return
    lines: dict = {}
    axes: list = []
    try:
        while True:
            if interactive:
                fig.canvas.start_event_loop(0.02)        # the window's events, 20 ms at a time
                if not plt.fignum_exists(fig.number):
                    conn.send(("closed", draws))
                    return
            if not conn.poll(0 if interactive else 0.05):
                continue
            snap, closing = None, False
            while conn.poll(0):                          # only the newest snapshot is drawn
                msg = conn.recv()
                if msg[0] == "close":
                    closing = True
                    break
                snap = msg[1]
            if snap is not None:
                axes, lines = _window_draw(fig, axes, lines, snap, interactive)
                draws += 1
            if closing:
                if save:
                    fig.savefig(save)
                conn.send(("done", draws))
                return
    except (EOFError, BrokenPipeError, OSError, KeyboardInterrupt):
        return


def _window_draw(fig, axes: list, lines: dict, snap: dict, interactive: bool):   # pragma: no cover - in the child
    """One redraw of the window; the axes are made (again) when the columns change."""
    panels = snap["panels"] or []
    if not axes or list(lines) != list(snap["columns"]):
        fig.clear()
        axes = fig.subplots(max(len(panels), 1), 1, sharex=True, squeeze=False)[:, 0].tolist()
        lines = {}
        for ax, (title, names) in zip(axes, panels):
            for name in names:
                (lines[name],) = ax.plot([], [], label=snap["labels"].get(name, name))
            ax.set_title(title, fontsize=9, loc="left")
            ax.legend(loc="upper left", fontsize=8)
            ax.grid(True, alpha=0.3)
        axes[-1].set_xlabel(snap["x_label"])
    cols = snap["columns"]
    rows = snap["rows"]
    xs = [r[0] for r in rows]
    for name, line in lines.items():
        k = cols.index(name) + 1
        line.set_data(xs, [r[k] if isinstance(r[k], (int, float)) and math.isfinite(r[k]) else float("nan")
                           for r in rows])
    for ax in axes:
        ax.relim()
        ax.autoscale_view()
    fig.suptitle(Snapshot(**snap).title(), fontsize=10)
    if interactive:
        fig.canvas.draw_idle()
    else:
        fig.canvas.draw()
    return axes, lines


class WindowRenderer:
    """A matplotlib window in a child process, fed a snapshot per redraw through a pipe.
    `backend` "agg" with `save` draws without a display and saves the last frame (tests)."""

    kind = "window"

    def __init__(self, backend: str, save: str | None = None):
        import multiprocessing as mp

        ctx = mp.get_context("spawn")                  # no fork of a process with threads
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_window_main, args=(child, backend, save), daemon=True,
                                name="lnoc-live-window")
        self.proc.start()
        child.close()
        self.backend = backend
        self.ready = False
        self.sent = 0
        self.child_draws = None
        self.closed_by_user = False
        self.started_at = time.monotonic()

    def _messages(self) -> None:
        while self.conn.poll(0):
            msg = self.conn.recv()
            if msg[0] == "ready":
                self.ready = True
            elif msg[0] == "error":
                raise FallBack(f"the window did not open ({msg[1]})")
            elif msg[0] == "closed":
                self.closed_by_user, self.child_draws = True, msg[1]
                raise FallBack("the window was closed")

    def wait_ready(self, timeout: float) -> bool:
        """Wait up to `timeout` s for the child's "ready" (its matplotlib imported and the figure
        made); True when it came."""
        deadline = time.monotonic() + timeout
        while not self.ready and self.proc.is_alive() and time.monotonic() < deadline:
            if self.conn.poll(0.05):
                self._messages()
        return self.ready

    def draw(self, snap: Snapshot) -> bool:
        try:
            self._messages()
        except (EOFError, OSError) as exc:
            raise FallBack(f"the window process ended ({exc or type(exc).__name__})") from exc
        if not self.ready:
            if not self.proc.is_alive():
                raise FallBack(f"the window process ended (exit {self.proc.exitcode})")
            if time.monotonic() - self.started_at > WINDOW_START_S:
                raise FallBack(f"the window did not open in {WINDOW_START_S:.0f} s")
            return False                                 # not drawn: not a redraw
        try:
            self.conn.send(("snap", snap.as_dict()))
        except (OSError, EOFError) as exc:
            raise FallBack(f"the window process ended ({exc})") from exc
        self.sent += 1
        return True

    def close(self) -> dict:
        try:
            if self.proc.is_alive() and not self.closed_by_user:
                self.conn.send(("close",))
                deadline = time.monotonic() + CLOSE_WAIT_S
                while time.monotonic() < deadline and self.conn.poll(max(0.0, deadline - time.monotonic())):
                    msg = self.conn.recv()
                    if msg[0] in ("done", "closed"):
                        self.child_draws = msg[1]
                        break
        except (OSError, EOFError):
            pass
        self.proc.join(CLOSE_WAIT_S)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(1.0)
        try:
            self.conn.close()
        except OSError:
            pass
        return {"backend": self.backend, "sent": self.sent, "window_draws": self.child_draws}


# --- the view --------------------------------------------------------------------------------------
class LiveView:
    """The logger's side (`bind`, `add`, `note`, `start`, `close`) and the redraw thread.

    mode: "auto" (a window when there is a display and a GUI toolkit, else the terminal),
    "terminal" or "window"; or `renderer=` an object with draw(Snapshot) and close().
    stream: where the terminal renderer writes (default stdout)."""

    def __init__(self, mode: str = "auto", stream: IO[str] | None = None, rate_hz: float = REDRAW_HZ,
                 window_s: float = WINDOW_S, max_points: int = MAX_POINTS, renderer=None,
                 clock=time.monotonic):
        self.mode = mode
        self.stream = stream
        self.period = 1.0 / rate_hz
        self.window_s, self.dx = float(window_s), float(window_s) / max_points
        self.clock = clock
        if renderer is None:
            kind, backend = choose_mode(mode)
            renderer = WindowRenderer(backend) if kind == "window" else TerminalRenderer(stream)
        self.renderer = renderer
        # the ring (written by the logging loop, copied by the thread)
        self._lock = threading.Lock()
        self._ring: deque = deque(maxlen=max_points + 2)
        self._schema: Schema | None = None
        self._cols: list[str] = []
        self._panels: list = []
        self._labels: dict = {}
        self._x_label = "t [s]"
        self._period: float | None = None
        self._segment = None
        self._last_x = -math.inf
        self._t0 = clock()
        self.kept = 0
        # the thread
        self._stats = None
        self._start = self._t0
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._final = False
        self._rates: deque = deque(maxlen=int(rate_hz * 2) + 2)
        self.notes: list[str] = []
        self._shown_notes: list[str] = []
        self.redraws = 0
        self.skipped = 0
        self.draw_s_total = 0.0
        self.draw_s_max = 0.0
        self.stopped: str | None = None

    @property
    def owns_terminal(self) -> bool:
        """The view redraws a terminal in place: a status line there would be overwritten."""
        return isinstance(self.renderer, TerminalRenderer) and self.renderer.tty

    # --- the logging loop's side (cheap, never waits for the view) ---------------------------------
    def bind(self, schema: Schema) -> None:
        panels = panels_of(schema)
        cols = [n for _, names in panels for n in names]
        timed = schema.meta.get("tick_period_s") is not None and any(f.name == "tick" for f in schema.fields)
        labels = {n: series_label(schema, n) for n in cols}
        with self._lock:
            self._schema, self._cols, self._panels, self._labels = schema, cols, panels, labels
            self._period = float(schema.meta["tick_period_s"]) if timed else None
            self._x_label = "t [s]" if timed else "time since the start [s]"

    def add(self, frame: dict, segment: int = 0) -> None:
        if not self._cols:
            return
        x = frame["tick"] * self._period if self._period is not None else self.clock() - self._t0
        if segment != self._segment or x < self._last_x:      # a restart, a wrap: a new stretch of time
            with self._lock:
                self._ring.clear()
            self._segment, self._last_x = segment, -math.inf
        if x - self._last_x < self.dx:
            return
        self._last_x = x
        row = (x,) + tuple(frame[c] for c in self._cols)
        with self._lock:
            self._ring.append(row)
        self.kept += 1

    def note(self, text: str) -> None:
        self._shown_notes.append(text)

    def start(self, stats=None, start: float | None = None) -> "LiveView":
        """`stats`: a callable giving the decoder's counters (an object with frames,
        dropped_frames, crc_errors); `start`: the run's start on `clock`."""
        self._stats = stats
        self._start = self.clock() if start is None else start
        self._thread = threading.Thread(target=self._run, name="lnoc-live", daemon=True)
        self._thread.start()
        return self

    def close(self) -> dict:
        """Stop the thread (after one last redraw, within CLOSE_WAIT_S) and the renderer; never
        raises.  Returns the view's counters."""
        self._final = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(CLOSE_WAIT_S)
            if self._thread.is_alive():
                self.notes.append(f"live view: the last redraw did not end within {CLOSE_WAIT_S:.0f} s")
        try:
            extra = self.renderer.close() or {}
        except Exception as exc:  # noqa: BLE001 - the view never fails the run
            extra = {"close_error": str(exc)}
        return self.as_dict(extra)

    def as_dict(self, extra: dict | None = None) -> dict:
        elapsed = max(self.clock() - self._start, 1e-9)
        return {"renderer": getattr(self.renderer, "kind", type(self.renderer).__name__), "redraws": self.redraws,
                "redraw_hz": self.redraws / elapsed, "skipped": self.skipped,
                "draw_ms_mean": 1000 * self.draw_s_total / self.redraws if self.redraws else 0.0,
                "draw_ms_max": 1000 * self.draw_s_max, "kept_samples": self.kept, "stopped": self.stopped,
                **(extra or {})}

    # --- the thread ----------------------------------------------------------------------------------
    def snapshot(self) -> Snapshot:
        with self._lock:
            rows = list(self._ring)
            schema = self._schema
        if rows:
            x_end = rows[-1][0]
            lo = 0
            while lo < len(rows) and rows[lo][0] < x_end - self.window_s:
                lo += 1
            rows = rows[lo:]
        now = self.clock()
        st = self._stats() if self._stats else None
        frames = getattr(st, "frames", 0)
        self._rates.append((now, frames))
        t_a, f_a = self._rates[0]
        rate = (frames - f_a) / (now - t_a) if now - t_a >= 0.2 else (frames / max(now - self._start, 1e-9)
                                                                      if now - self._start >= 0.2 else 0.0)
        return Snapshot(name=schema.name if schema else None, x_label=self._x_label,
                        panels=list(self._panels), labels=dict(self._labels),
                        columns=list(self._cols), rows=rows, frames=frames, rate=rate,
                        dropped=getattr(st, "dropped_frames", 0), crc=getattr(st, "crc_errors", 0),
                        elapsed=now - self._start, notes=list(self._shown_notes), final=self._final)

    def _draw_once(self) -> bool:
        t0 = self.clock()
        try:
            drawn = self.renderer.draw(self.snapshot())
        except FallBack as exc:
            if self.mode == "auto" and not isinstance(self.renderer, TerminalRenderer):
                try:
                    self.renderer.close()
                except Exception:  # noqa: BLE001
                    pass
                self.renderer = TerminalRenderer(self.stream)
                self.notes.append(f"live view: {exc}; drawing in the terminal instead")
                return True
            self.stopped = str(exc)
            self.notes.append(f"live view stopped: {exc} (the logging went on)")
            return False
        except Exception as exc:  # noqa: BLE001 - the view never fails the run
            self.stopped = f"{type(exc).__name__}: {exc}"
            self.notes.append(f"live view stopped: {self.stopped} (the logging went on)")
            return False
        dt = self.clock() - t0
        if drawn is not False:
            self.redraws += 1
            self.draw_s_total += dt
            self.draw_s_max = max(self.draw_s_max, dt)
        return True

    def _run(self) -> None:
        next_t = self.clock()
        while True:
            if self._stop.wait(max(0.0, next_t - self.clock())):
                self._draw_once()                        # the last frame, with the final counters
                return
            t0 = self.clock()
            if not self._draw_once():
                return
            dt = self.clock() - t0
            # the next slot; a slow draw waits until its duty cycle is MAX_DUTY: the slots it
            # overran are skipped, never queued
            next_t += self.period
            earliest = max(self.clock(), t0 + dt / MAX_DUTY)
            if next_t < earliest:
                missed = math.ceil((earliest - next_t) / self.period)
                self.skipped += missed
                next_t += missed * self.period
