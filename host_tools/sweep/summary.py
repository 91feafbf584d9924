"""What a sweep's rows say, per controller: the distributions of the measures and a figure.

Per controller: runs, failures (a run that diverged or raised), the failure rate, the
nominal draw's measures (draw 0, when the grid has it), the lost rate (runs that did
not fail but end with a final-window max |e| above LOST_RAD: the saturation keeps a loop
bounded, so a loop that has lost the reference rarely diverges), and over the runs that
did not fail the median, the 95th percentile and the worst (the largest: every measure
is better smaller) of each measure.  The rows are the CSV's (strings) or run_cell's dicts.
"""
from __future__ import annotations

import math

import numpy as np

from host_tools.sweep.engine import MEASURES
from lnoc_codegen.files import naming

UNITS = {"mean_abs_error": "rad", "std_error": "rad", "final_window_max_abs_error": "rad",
         "J_final": "Q rad² s", "saturation_fraction": "1", "estimate_error": "1"}
LOST_RAD = 1.0  # half the DC-motor reference's 2 rad amplitude
LABELS = {"mean_abs_error": "mean |e|", "std_error": "std e", "final_window_max_abs_error": "final-window max |e|",
          "J_final": "J_final (3.3)", "saturation_fraction": "saturated fraction",
          "estimate_error": "worst estimate's relative error at the end (vs the draw's true values)"}


def _float(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def failed(row) -> bool:
    return bool(row.get("error")) or str(row.get("diverged")) in ("1", "True")


def groups(rows) -> dict:
    """controller label -> its rows, in the order the labels first appear."""
    out: dict = {}
    for r in rows:
        out.setdefault(r["controller"], []).append(r)
    return out


def summarise(rows) -> dict:
    """controller -> {runs, failed, errors, failure_rate, nominal, measures: {m: {median, p95, worst}}}."""
    out = {}
    for label, rs in groups(rows).items():
        ok = [r for r in rs if not failed(r)]
        nominal = next((r for r in rs if str(r.get("draw")) == "0" and not r.get("error")), None)
        measures = {}
        for m in MEASURES:
            v = np.array([_float(r.get(m)) for r in ok])
            v = v[np.isfinite(v)]
            measures[m] = ({"median": float(np.median(v)), "p95": float(np.percentile(v, 95)), "worst": float(v.max())}
                           if len(v) else {"median": math.nan, "p95": math.nan, "worst": math.nan})
        lost = sum(_float(r.get("final_window_max_abs_error")) > LOST_RAD for r in ok)
        out[label] = {"runs": len(rs), "failed": len(rs) - len(ok), "errors": sum(bool(r.get("error")) for r in rs),
                      "failure_rate": (len(rs) - len(ok)) / len(rs) if rs else math.nan,
                      "lost_rate": lost / len(rs) if rs else math.nan,
                      "nominal": {m: _float(nominal.get(m)) for m in MEASURES} if nominal else None,
                      "measures": measures}
    return out


def _g(v) -> str:
    return "-" if not math.isfinite(v) else f"{v:.4g}"


def format_summary(summary: dict) -> str:
    """A block per measure: one line per controller, nominal / median / p95 / worst."""
    width = max([len(k) for k in summary] + [10])
    lines = [f"{'controller':<{width}}  {'runs':>5}  {'failed':>6}  {'failure rate':>12}  {'errors':>6}  "
             f"{f'lost (final max |e| > {LOST_RAD:g} rad)':>32}"]
    for label, s in summary.items():
        lines.append(f"{label:<{width}}  {s['runs']:>5}  {s['failed']:>6}  {100 * s['failure_rate']:>11.1f}%  "
                     f"{s['errors']:>6}  {100 * s['lost_rate']:>31.1f}%")
    for m in MEASURES:
        lines += ["", f"{LABELS[m]} [{UNITS[m]}]",
                  f"  {'':<{width}}  {'nominal':>10}  {'median':>10}  {'p95':>10}  {'worst':>10}"]
        for label, s in summary.items():
            d = s["measures"][m]
            nom = s["nominal"][m] if s["nominal"] else math.nan
            lines.append(f"  {label:<{width}}  {_g(nom):>10}  {_g(d['median']):>10}  {_g(d['p95']):>10}  "
                         f"{_g(d['worst']):>10}")
    return "\n".join(lines)


def _values(rs, m) -> np.ndarray:
    v = np.array([_float(r.get(m)) for r in rs if not failed(r)])
    return v[np.isfinite(v)]


def plot(rows, path, title: str = "") -> None:
    """ECDFs of mean |e| and J_final, boxes of the final-window max |e| and the saturated
    fraction, one colour per controller; the nominal draw's value dotted on the ECDFs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = groups(rows)
    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5))
    for k, (label, rs) in enumerate(g.items()):
        colour = f"C{k}"
        n_fail = sum(failed(r) for r in rs)
        nominal = next((r for r in rs if str(r.get("draw")) == "0" and not failed(r)), None)
        for ax, m in ((axes[0, 0], "mean_abs_error"), (axes[0, 1], "J_final")):
            v = np.sort(_values(rs, m))
            if len(v):
                ax.step(v, np.arange(1, len(v) + 1) / len(rs), where="post", color=colour,
                        label=f"{label} ({len(rs)} runs, {n_fail} failed)")
            if nominal is not None and math.isfinite(_float(nominal.get(m))) and _float(nominal.get(m)) > 0:
                ax.axvline(_float(nominal[m]), color=colour, ls=":", lw=1)
    labels = list(g)
    for ax, m, scale in ((axes[1, 0], "final_window_max_abs_error", 1.0), (axes[1, 1], "saturation_fraction", 100.0)):
        data = [scale * _values(g[label], m) for label in labels]
        boxes = ax.boxplot([d if len(d) else [np.nan] for d in data], whis=(5, 95), showfliers=True,
                           patch_artist=True)
        for k, box in enumerate(boxes["boxes"]):
            box.set(facecolor=f"C{k}", alpha=0.5)
        ax.set_xticks(range(1, len(labels) + 1), labels, rotation=15, fontsize=8)
    axes[0, 0].set(xscale="log", xlabel="mean |e| over the run [rad]", ylabel="fraction of runs ≤ x",
                   title="(a) mean |e|, ECDF (dotted: the nominal motor)")
    axes[0, 1].set(xscale="log", xlabel="J_final (3.3) [Q rad² s]", ylabel="fraction of runs ≤ x",
                   title="(b) J at the end of the run, ECDF")
    axes[1, 0].set(yscale="log", ylabel="final-window max |e| [rad]",
                   title="(c) final-window max |e| (box: quartiles, whiskers 5-95 %)")
    axes[1, 1].set(ylabel="saturated samples [%]", title="(d) saturated fraction")
    from matplotlib.ticker import NullFormatter

    for ax in axes.flat:
        ax.grid(True, alpha=0.3, which="both")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())
    axes[0, 0].legend(fontsize=8, loc="lower right")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    with naming(path):
        fig.savefig(path, dpi=100)
    plt.close(fig)
