"""The panels of Figs. 3.11/3.12/3.14 in one PNG; several runs are overlaid."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from host_tools.report.load import Run
from lnoc_codegen.files import naming
from host_tools.report.measures import performance_index_segments


def panels_of(runs: list[Run], T: float, Q: float, true_values: dict | None = None,
              units: dict | None = None) -> list[tuple[str, str]]:
    """(key, title) of the panels that have data, in order: a y and y_d, b u, c the estimates (their
    units; "dashed: true values" when known), d the rate estimate, e J(t), f |e|."""
    units = dict(units or {})
    r0 = runs[0]
    has = {"u": any(r.u in r.cols for r in runs), "estimates": any(r.estimates for r in runs),
           "rate": any(r.rate in r.cols for r in runs if r.rate)}
    est_units = sorted({units.get(n) or r.unit(n) for r in runs for n in r.estimates})
    panels = [("a", f"{r0.y} and {r0.y_d} [{r0.unit(r0.y)}]")]
    if has["u"]:
        panels.append(("b", f"{r0.u or 'u'} [{r0.unit(r0.u)}]"))
    if has["estimates"]:
        known = [n for r in runs for n in r.estimates if n in (true_values or {})]
        panels.append(("c", "parameter estimates" + (f" [{', '.join(est_units)}]" if est_units else "")
                       + ("; dashed: true values" if known else "")))
    if has["rate"]:
        panels.append(("d", f"{r0.rate} [{r0.unit(r0.rate)}]"))
    return panels + [("e", f"J(t), T = {T:g} s, Q = {Q:g}"), ("f", f"|{r0.y} − {r0.y_d}| [{r0.unit(r0.y)}]")]


def plot_runs(runs: list[Run], path: str | Path, T: float = 0.001, Q: float = 1000.0,
              true_values: dict | None = None, units: dict | None = None) -> Path:
    """The panels that have data (a run without estimates, rate or u logged has no such panel);
    estimates with their units and, dashed, their true values where the scenario knows them
    (`true_values`, the report's settings); J(t) on a log axis of its positive values."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    true_values = dict(true_values or {})
    r0 = runs[0]
    panels = panels_of(runs, T, Q, true_values, units)
    rows = (len(panels) + 1) // 2
    fig, grid = plt.subplots(rows, 2, figsize=(12, 3.4 * rows), sharex=True, squeeze=False)
    flat = list(grid.flat)
    ax = {key: flat[k] for k, (key, _) in enumerate(panels)}
    for extra in flat[len(panels):]:
        extra.set_visible(False)
    restarted = False
    for k, run in enumerate(runs):
        label = run.name if len(runs) > 1 else None
        color = f"C{k}"
        x = run.continuous_time()         # segments (device restarts) laid end to end
        ax["a"].plot(x, run.cols[run.y], color=color, label=f"{run.y} {run.name}" if label else run.y)
        ax["a"].plot(x, run.cols[run.y_d], "--", color="k" if k == 0 else color, lw=1,
                     label=f"{run.y_d} {run.name}" if label else run.y_d)
        if run.u in run.cols:
            ax["b"].plot(x, run.cols[run.u], color=color, label=label)
        for j, name in enumerate(run.estimates):
            c = f"C{(k * 4 + j) % 10}"
            ax["c"].plot(x, run.cols[name], color=c, label=f"{name} {run.name}" if label else name)
            if name in true_values and k == 0:
                ax["c"].axhline(float(true_values[name]), color=c, ls="--", lw=1,
                                label=f"{name} true {float(true_values[name]):g}")
        if run.rate and run.rate in run.cols:
            ax["d"].plot(x, run.cols[run.rate], color=color, label=label)
        J, idx = performance_index_segments(run, T, Q)
        ax["e"].plot(x[idx], np.where(J > 0, J, np.nan), color=color, label=label)   # a log axis has no 0
        ax["f"].plot(x, np.abs(run.e), color=color, label=label)
        for start in run.segments.start[1:]:
            restarted = True
            for a in ax.values():
                a.axvline(x[start], color=color, ls=":", lw=1)
    for k, (key, title) in enumerate(panels):
        a = ax[key]
        a.set_title(f"({chr(ord('a') + k)}) {title}", fontsize=10)
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8, loc="best")
    for a in flat[max(0, len(panels) - 2):len(panels)]:
        a.set_xlabel("t [s]" + (", segments end to end (dotted: a restart)" if restarted else ""))
        a.xaxis.set_tick_params(labelbottom=True)
    ax["e"].set_yscale("log")
    fig.suptitle(" vs ".join(r.name for r in runs))
    fig.tight_layout()
    path = Path(path)
    with naming(path):
        fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
