"""Run reports: `lnoc report RUN.csv [more.csv ...] [--plot RUN.png] [--json]`.

    load_run(path) -> Run
    measures(run, T=0.001, Q=1000, u_max=7) -> dict      (Table 3.1, J of (3.3), saturation, status,
                                                          per segment in `segment_measures`)
    performance_index(t, e, T, Q) -> array               (one stretch of continuous time)
    find_segments(t, seq, tick, segment) -> Segments     (restarts, tick wraps; the logger's rules)
    report(paths, T=0.001, Q=1000, u_max=7, plot=None) -> dict   (measures_of_file: streaming)
    format_table(result) -> str
"""
from __future__ import annotations

from pathlib import Path

from host_tools.report.load import (  # noqa: F401
    Run, Segments, check_time_base, find_segments, iter_blocks, load_run, read_header,
)
from host_tools.report.measures import (  # noqa: F401
    CONVENTIONS, MeasureStream, measures, performance_index, performance_index_segments,
)
from host_tools.report.plot import plot_runs  # noqa: F401
from lnoc_codegen.errors import ModelError

ROWS = [
    ("samples", "samples", "{:d}"),
    ("segments", "segments (restarts)", "segments"),
    ("duration_s", "duration [s]", "{:.3f}"),
    ("sample_period_s", "sample period [s]", "{:.4g}"),
    ("max_abs_error", "max |e| [{y}]", "{:.4f}"),
    ("min_abs_error", "min |e| [{y}]", "{:.4f}"),
    ("mean_error", "average e, signed [{y}]", "{:.4f}"),
    ("mean_abs_error", "average |e| [{y}]", "{:.4f}"),
    ("std_error", "std of e [{y}]", "{:.4f}"),
    ("rms_error", "rms of e [{y}]", "{:.4f}"),
    ("J_mean", "J mean", "{:.4g}"),
    ("J_max", "J max", "{:.4g}"),
    ("J_final", "J final", "{:.4g}"),
    ("saturation_fraction", "saturated samples [%]", "pct"),
    ("saturation_time_s", "saturation time [s]", "{:.3f}"),
    ("max_abs_u", "max |u| [{u}]", "{:.3f}"),
    ("overruns", "overruns (since boot)", "{:d}"),
    ("device_dropped_frames", "frames dropped on the device", "{:d}"),
    ("log_dropped_frames", "frames missing in the log", "{:d}"),
    ("cycles_max", "cycles per step, max", "{:d}"),
    ("cycles_last_mean", "cycles per step, mean", "{:.0f}"),
    ("nonfinite_samples", "non-finite samples", "{:d}"),
]


def measures_of_file(path: str | Path, T: float = 0.001, Q: float = 1000.0, u_max: float = 7.0,
                     tick_period_s: float = 0.001) -> dict:
    """The measures of a CSV log, read a block at a time (host_tools.report.measures): the
    memory of a block, not of the log."""
    header = read_header(path)
    stream = MeasureStream(header.names, header.roles, header.flag_bits, T, Q, u_max, where=str(header.path))
    for line, block in iter_blocks(header):
        check_time_base(header, line, block)
        cols = {n: block[:, i] for i, n in enumerate(header.names)}
        stream.feed(cols["t"] if "t" in cols else cols["tick"] * tick_period_s, cols, line)
    m = stream.result()
    u = m["signals"]["u"]
    m["signals"].update(y_unit=header.units.get(m["signals"]["y"]) or "1",
                        u_unit=(header.units.get(u) or "1") if u else "1")
    return m


def check_plot_path(plot) -> Path:
    """--plot: a .png file name whose directory exists (refused before any log is read)."""
    p = Path(plot)
    if p.is_dir() or str(plot).endswith(("/", "\\")):
        raise ModelError("--plot", f"{plot} is a directory", f"give a file name, e.g. {p / 'run.png'}")
    if p.suffix.lower() != ".png":
        raise ModelError("--plot", f"{plot} does not end in .png (the plot is a PNG)", f"give e.g. {p.with_suffix('.png')}")
    if not (p.parent if str(p.parent) else Path(".")).is_dir():
        raise ModelError("--plot", f"the directory {p.parent} does not exist", "create it or give another path")
    return p


def report(paths: list[str | Path], T: float = 0.001, Q: float = 1000.0, u_max: float = 7.0,
           plot: str | Path | None = None, tick_period_s: float = 0.001, settings: dict | None = None) -> dict:
    """settings: host_tools.report.settings.resolve's (under "settings" in the result; the plot's
    true values and units)."""
    plot = check_plot_path(plot) if plot else None
    stems = [Path(p).stem for p in paths]
    names = [f"{n}#{k + 1}" if stems.count(n) > 1 else n for k, n in enumerate(stems)]   # unique column names
    out = {"conventions": CONVENTIONS, "T": T, "Q": Q, "u_max": u_max,
           "runs": [{"file": str(p), "name": name, "measures": measures_of_file(p, T, Q, u_max, tick_period_s)}
                    for p, name in zip(paths, names)]}
    if plot:
        runs = [load_run(p, tick_period_s) for p in paths]
        for r, name in zip(runs, names):
            r.name = name
        out["plot"] = str(plot_runs(runs, plot, T, Q, (settings or {}).get("true_values"),
                                    (settings or {}).get("units")))
    if settings is not None:
        out["settings"] = settings
    return out


def _cell(value, fmt: str, m: dict | None = None) -> str:
    if value is None:
        return "-"
    if fmt == "segments":
        return f"{value} ({m.get('restarts', 0)})" if m else str(value)
    if fmt == "pct":
        return f"{100 * value:.2f}"
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def format_table(result: dict) -> str:
    runs = result["runs"]
    width = max(12, *(len(r["name"]) for r in runs))
    lines = [f"{'measure':<32}" + "".join(f"{r['name']:>{width + 2}}" for r in runs)]
    sig = runs[0]["measures"].get("signals") or {}
    units = {"y": sig.get("y_unit", "1"), "u": sig.get("u_unit", "1")}
    for key, label, fmt in ROWS:
        label = label.replace("{y}", units["y"]).replace("{u}", units["u"])
        if not any(key in r["measures"] for r in runs):
            continue
        if key == "segments" and not any(r["measures"].get("segments", 1) > 1 for r in runs):
            continue                          # one stretch of time each: nothing to say
        lines.append(f"{label:<32}" + "".join(f"{_cell(r['measures'].get(key), fmt, r['measures']):>{width + 2}}"
                                              for r in runs))
    fault_names = sorted({n for r in runs for n in r["measures"]["faults"]})
    for n in fault_names:
        cells = []
        for r in runs:
            fault = r["measures"]["faults"].get(n)
            cell = "-" if fault is None else (f"{fault['samples']} from {fault['first_t']:.3f}s"
                                              if fault["samples"] else "0")
            cells.append(cell + (f" ({fault['unknown']} unknown)" if fault and fault.get("unknown") else ""))
        lines.append(f"{'fault ' + n + ' [samples]':<32}" + "".join(f"{c:>{width + 2}}" for c in cells))
    for r in runs:
        for v in r["measures"].get("revisions") or []:
            if len(r["measures"]["revisions"]) > 1:
                lines.append(f"{r['name']}: parameter revision {v['revision']} from {v['t_start']:.3f} s: "
                             f"{v['samples']} samples, average |e| {v['mean_abs_error']:.4f} [{units['y']}]")
    if any(r["measures"].get("segments", 1) > 1 for r in runs):
        lines.append("a new segment starts where seq or tick goes back (a device restart) or the tick wraps: J is "
                     "computed within segments, duration is their sum, restarts are not missing frames")
    y, yd = sig.get("y", "y"), sig.get("y_d", "y_d")
    lines.append(f"e = {yd} − {y}; average e is signed, average |e| absolute; std with ddof = 0; "
                 f"J of (3.3) with T = {result['T']:g} s, Q = {result['Q']:g}; u_max = {result['u_max']:g} {units['u']}")
    for r in runs:
        lines += [f"warning: {r['name']}: {w}" for w in r["measures"].get("warnings", [])]
    if "plot" in result:
        lines.append(f"plot: {result['plot']}")
    return "\n".join(lines)
