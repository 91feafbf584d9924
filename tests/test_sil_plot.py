"""The SIL plot (host_tools/sil/report.py sil_figure/plot): every column of the printed table
has its own run drawn, named as the table names it, and every axis carries the plant's units
(bare names for a model that declares none).  The figure is inspected, not a PNG."""
from __future__ import annotations

import json

import numpy as np
import pytest

from host_tools.sil.report import format_report, sil_figure, sil_report
from lnoc_codegen.examples.dc_motor import VARIANTS

SECONDS = 1.0  # short runs: the plot's content, not the loop's quality, is under test


@pytest.fixture(scope="module")
def dc_motor():
    r, traj = sil_report("dc_motor", SECONDS)
    return r, traj, sil_figure(traj, r)


def _table_header(r) -> str:
    return next(line for line in format_report(r).splitlines() if line.strip().startswith("measure"))


def _labels(ax) -> list[str]:
    return [line.get_label() for line in ax.lines]


def test_every_table_column_is_a_line_on_the_output_error_and_input_axes(dc_motor):
    # mutation: drawing the main run only (the old plot) leaves PID and the two C=1000 columns out
    r, _, fig = dc_motor
    columns = ["LNOC", *VARIANTS]
    header = _table_header(r)
    assert all(c in header for c in columns), header
    y_ax, e_ax, *u_axes, _ = fig.axes
    assert _labels(y_ax) == ["reference", *columns]
    assert _labels(e_ax) == columns
    # five columns: one u axis each (a saturating law's traces over each other are unreadable), one range
    assert [_labels(a) for a in u_axes] == [[c] for c in columns]
    assert len({a.get_ylim() for a in u_axes}) == 1
    assert [t.get_text() for t in y_ax.get_legend().get_texts()] == ["reference", *columns]


def test_each_line_is_its_own_columns_run(dc_motor):
    # mutation: runs[label] = (traj, gen.program) in sil_report (every column the main run)
    r, _, fig = dc_motor
    y_ax, e_ax = fig.axes[:2]
    y_lines = dict(zip(_labels(y_ax), y_ax.lines))
    for line in e_ax.lines:
        label = line.get_label()
        column = r if label == "LNOC" else r["variants"][label]
        # the |e| line's mean is the table's mean |e| (the line adds 1e-12 to stay on the log axis)
        assert np.mean(line.get_ydata()) - 1e-12 == pytest.approx(column["tracking"]["mean_abs_error"], rel=1e-9)
        assert len(line.get_xdata()) == r["steps"]
    # the columns are different runs: PID's angle is not LNOC's (they part by 3.5 rad in this second)
    gap = np.max(np.abs(y_lines["PID"].get_ydata() - y_lines["LNOC"].get_ydata()))
    assert gap > 0.5


def test_axes_carry_the_plants_units(dc_motor):
    # mutation: _with_unit returning the bare name (the old labels "output", "|e|", "u")
    _, _, fig = dc_motor
    assert [a.get_ylabel() for a in fig.axes] == ["theta [rad]", "|e| [rad]", *(f"u [V]\n{c}" for c in ["LNOC", *VARIANTS]),
                                                "estimates (LNOC)"]
    assert fig.axes[-1].get_xlabel() == "t [s]"
    # the estimates, and dashed the scenario's true values of them
    assert _labels(fig.axes[-1]) == ["W1_0_0", "W1_0_0 true -5", "W1_0_1", "W1_0_1 true -17", "W1_0_2",
                                     "W1_0_2 true 13", "W2_0_0", "W2_0_0 true 100", "Wd_0_0", "Wd_0_0 true 32.3529"]


def test_a_model_without_units_gets_bare_names():
    # example1's plant declares no units; mutation: _with_unit always writing f"{name} [{unit}]" ("y []")
    r, traj = sil_report("example1", SECONDS)
    fig = sil_figure(traj, r)
    assert [a.get_ylabel() for a in fig.axes] == ["y", "|e|", "u", "estimates (example1)"]
    assert _labels(fig.axes[0]) == ["reference", "example1"]  # no variants: the table's one column


def test_cli_plot_and_json_together(tmp_path, capsys):
    # cmd_sil's own call plot_png(traj, r, path) then print_json(r): the runs must not reach the JSON;
    # mutation: storing them as report["runs"] (print_json raises TypeError on a Trajectory)
    import matplotlib.image

    from host_tools.cli import main

    png = tmp_path / "sil.png"
    assert main(["sil", "dc_motor", "--seconds", str(SECONDS), "--plot", str(png), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert list(out["variants"]) == list(VARIANTS)
    assert "runs" not in out
    # 9 x (10 + 1.2 for each u axis past the first) in at 90 dpi: LNOC and the variants, one u axis each
    assert matplotlib.image.imread(png).shape[:2] == (round(90 * (10 + 1.2 * len(VARIANTS))), 810)


def test_a_model_free_controller_has_no_empty_estimates_panel():
    # dc_motor_nn learns its network's weights, no named estimate (r["estimates"] == {});
    # mutation: the fourth axis drawn anyway (issue 26: "the estimates panel is empty")
    r, traj = sil_report("dc_motor_nn", 0.2, variants=False)
    assert r["estimates"] == {}
    fig = sil_figure(traj, r)
    assert [a.get_ylabel() for a in fig.axes] == ["theta [rad]", "|e| [rad]", "u [V]"]
    assert fig.axes[-1].get_xlabel() == "t [s]"
    assert all(a.lines for a in fig.axes)
