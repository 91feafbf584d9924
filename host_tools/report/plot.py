"""The panels of Figs. 3.11/3.12/3.14 in one PNG; several runs are overlaid."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from host_tools.report.load import Run
from lnoc_codegen.files import naming
from host_tools.report.measures import performance_index_segments


def plot_runs(runs: list[Run], path: str | Path, T: float = 0.001, Q: float = 1000.0) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 2, figsize=(12, 10), sharex=True)
    (a, b), (c, d), (e_ax, f) = axes
    restarted = False
    for k, run in enumerate(runs):
        label = run.name if len(runs) > 1 else None
        color = f"C{k}"
        x = run.continuous_time()         # segments (device restarts) laid end to end
        a.plot(x, run.cols[run.y], color=color, label=f"{run.y} {run.name}" if label else run.y)
        a.plot(x, run.cols[run.y_d], "--", color="k" if k == 0 else color, lw=1,
               label=f"{run.y_d} {run.name}" if label else run.y_d)
        if run.u in run.cols:
            b.plot(x, run.cols[run.u], color=color, label=label)
        for j, name in enumerate(run.estimates):
            c.plot(x, run.cols[name], color=f"C{(k * 4 + j) % 10}", label=f"{name} {run.name}" if label else name)
        if run.rate in run.cols:
            d.plot(x, run.cols[run.rate], color=color, label=label)
        e = run.e
        J, rows = performance_index_segments(run, T, Q)
        e_ax.plot(x[rows], J, color=color, label=label)
        f.plot(x, np.abs(e), color=color, label=label)
        for start in run.segments.start[1:]:
            restarted = True
            for ax in axes.flat:
                ax.axvline(x[start], color=color, ls=":", lw=1)
    r0 = runs[0]
    titles = [f"(a) {r0.y} and {r0.y_d} [{r0.unit(r0.y)}]", f"(b) {r0.u or 'u'} [{r0.unit(r0.u)}]",
              "(c) parameter estimates",
              f"(d) {r0.rate} [{r0.unit(r0.rate)}]" if r0.rate else "(d) rate estimate (none logged)",
              f"(e) J(t), T = {T:g} s, Q = {Q:g}", f"(f) |{r0.y} − {r0.y_d}| [{r0.unit(r0.y)}]"]
    for ax, title in zip(axes.flat, titles):
        ax.set_title(title, fontsize=10)
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]" + (", segments end to end (dotted: a restart)" if restarted else ""))
    e_ax.set_yscale("symlog", linthresh=1e-6)
    fig.suptitle(" vs ".join(r.name for r in runs))
    fig.tight_layout()
    path = Path(path)
    with naming(path):
        fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
