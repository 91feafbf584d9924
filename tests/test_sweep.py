"""lnoc sweep: the perturbed motor in C against its Python specification and the reference
motor, grids on a LocalCluster (started by the sweep, or by the test and attached to with
--scheduler), error rows, and a sweep killed and resumed."""
from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from host_tools.cli import main
from host_tools.scenario import scenario_of
from host_tools.sil.cloop import run_cloop
from host_tools.sil.run import run_closed_loop
from host_tools.sweep.motor import PerturbedDCMotor, Ranges, draw_motor
from host_tools.sweep.motor_plant import MotorLoop
from lnoc_codegen.loader import load

LNOC = [sys.executable, "-m", "host_tools.cli"]


@pytest.fixture(scope="module")
def dc_motor_loop(tmp_path_factory):
    from host_tools.sil.build import generate

    model = load("dc_motor")
    gen = generate(model, tmp_path_factory.mktemp("sweep_gen"))
    return model, gen, MotorLoop(model, "float", gen=gen)


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster the test starts itself: the sweeps attach to it by its address."""
    import logging

    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as lc, Client(lc) as client:
        yield lc.scheduler_address, set(client.run(os.getpid).values())


def read_rows(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def sweep(args, capsys) -> tuple[int, dict]:
    code = main(["sweep", *args, "--json", "--no-progress"])
    return code, json.loads(capsys.readouterr().out)


def test_nominal_draw_is_the_reference_motor(dc_motor_loop):
    """Draw 0 on the run-time-set C plant is the reference motor's run, bit for bit, over 8 s."""
    model, gen, loop = dc_motor_loop
    ref = run_cloop(model, 8.0, "float", record=True, gen=gen).trajectory
    nom = loop.run(draw_motor(0), 8.0).trajectory
    assert np.array_equal(nom.y, ref.y)
    assert np.mean(np.abs(nom.error)) == np.mean(np.abs(ref.error))
    assert 0.01 < np.mean(np.abs(ref.error)) < 0.04   # the designed dc_motor (0.02189 measured)


def test_perturbed_c_plant_is_the_python_plant(dc_motor_loop):
    """A perturbed draw without noise (inertia, friction, dead-zone, supply, a load step at
    1 s) in C against PerturbedDCMotor in the Python loop: the same trajectory within 1e-9;
    the load step is there (the same draw without it runs differently after 1 s only)."""
    model, gen, loop = dc_motor_loop
    draw = dataclasses.replace(draw_motor(5, seed=0), noise_counts=0.0)
    assert abs(draw.load0) > 10 and abs(draw.v_supply - 12) > 0.5 and abs(draw.inertia - 1) > 0.02
    c = loop.run(draw, 2.0).trajectory
    sc = scenario_of(model).replace(plant=lambda: PerturbedDCMotor(draw, model.h, 2.0))
    py = run_closed_loop(model, 2.0, controller="float", gen=gen, scenario=sc)
    assert np.max(np.abs(c.y - py.y)) <= 1e-9
    unloaded = loop.run(dataclasses.replace(draw, load0=0.0), 2.0).trajectory
    assert np.array_equal(unloaded.y[:1000], c.y[:1000])
    assert np.max(np.abs(unloaded.y[1000:] - c.y[1000:])) > 1e-3


def test_encoder_noise_has_the_drawn_std_in_counts(dc_motor_loop):
    """sigma = 2 counts: measured count - floor(true count) has a std of 2..2.05 counts
    (N(0, 4) plus the floor's rounding), mean ~0; the same seed gives the same run."""
    model, _, loop = dc_motor_loop
    draw = dataclasses.replace(draw_motor(0), noise_counts=2.0, noise_seed=7)
    traj = loop.run(draw, 8.0).trajectory
    cpr = 1040
    meas = np.array([r["theta"] for r in traj.inputs]) * cpr / (2 * np.pi)
    d = np.round(meas) - np.floor(traj.y * cpr / (2 * np.pi))
    assert 1.95 <= np.std(d) <= 2.1 and abs(np.mean(d)) < 0.1
    assert np.array_equal(loop.run(draw, 8.0).trajectory.y, traj.y)


def test_draws_are_seeded_and_in_their_ranges():
    r = Ranges()
    a, b = draw_motor(3, r, seed=1), draw_motor(3, r, seed=1)
    assert a == b and a != draw_motor(3, r, seed=2) and draw_motor(0, r, 9).nominal
    draws = [draw_motor(i, r, 0) for i in range(1, 200)]
    for name, field in (("inertia", "inertia"), ("viscous", "viscous"), ("tau_c", "tau_c0"), ("u_dz", "u_dz"),
                        ("v_supply", "v_supply"), ("load", "load0"), ("noise_counts", "noise_counts")):
        lo, hi = getattr(r, name)
        v = np.array([getattr(d, field) for d in draws])
        assert lo <= v.min() and v.max() <= hi and v.max() - v.min() > 0.8 * (hi - lo), name
    m = draws[0].motor()
    assert m["c2"] == pytest.approx(100.0 / draws[0].inertia) and m["c1"] == pytest.approx(
        5.0 * draws[0].viscous / draws[0].inertia)


def test_grid_on_the_local_cluster(tmp_path, capsys, dc_motor_loop):
    """2 controllers x (nominal + 5 draws) x 1 s on the sweep's own LocalCluster: 12 rows,
    one per cell, from the worker processes; a row's mean |e| is the serial run's."""
    out = tmp_path / "grid.csv"
    code, r = sweep(["dc_motor", "dc_motor_pid", "--draws", "5", "--seconds", "1", "--workers", "2",
                     "--out", str(out)], capsys)
    assert code == 0 and r["runs"] == r["computed"] == 12 and r["skipped"] == 0 and r["workers"] == 2
    rows = read_rows(out)
    assert len(rows) == 12 and len({row["key"] for row in rows}) == 12
    assert str(os.getpid()) not in {row["worker"].split(":")[1] for row in rows}
    _, _, loop = dc_motor_loop
    for draw in (0, 3):
        row = next(x for x in rows if x["controller"] == "dc_motor" and x["draw"] == str(draw))
        serial = loop.run(draw_motor(draw, seed=0), 1.0).trajectory
        assert float(row["mean_abs_error"]) == pytest.approx(np.mean(np.abs(serial.error)), rel=1e-12)
    s = r["summary"]
    assert set(s) == {"dc_motor", "dc_motor_pid"} and s["dc_motor"]["runs"] == 6
    assert s["dc_motor"]["nominal"]["mean_abs_error"] == pytest.approx(
        float(next(x for x in rows if x["controller"] == "dc_motor" and x["draw"] == "0")["mean_abs_error"]))
    assert all(row["error"] == "" and float(row["saturation_fraction"]) > 0 for row in rows)


def test_attached_cluster_and_an_error_row(tmp_path, capsys, cluster):
    """--scheduler: the sweep runs on the test's own cluster (the rows name its workers'
    pids); a grid point whose override the generator refuses (law.T = -1) gives error rows
    naming the field, the other point's rows are measured, exit 1."""
    address, pids = cluster
    out = tmp_path / "attached.csv"
    code, r = sweep(["dc_motor", "--grid", "law.T=0.001,-1", "--draws", "2", "--seconds", "1",
                     "--scheduler", address, "--out", str(out)], capsys)
    assert code == 1 and r["scheduler"] == address and r["runs"] == 6 and r["errors"] == 3
    rows = read_rows(out)
    assert {int(row["worker"].split(":")[1]) for row in rows} <= pids
    bad = [row for row in rows if row["sets"] == "law.T=-1"]
    assert len(bad) == 3 and all("law.T" in row["error"] and row["mean_abs_error"] == "" for row in bad)
    good = [row for row in rows if row["sets"] == "law.T=0.001"]
    assert all(row["error"] == "" and float(row["mean_abs_error"]) > 0 for row in good)
    assert r["summary"]["dc_motor law.T=-1"]["failure_rate"] == 1.0


def test_killed_sweep_resumes_without_recomputing(tmp_path, capsys, cluster):
    """A sweep of 400 cells killed (SIGKILL) once rows are written, a partial last line
    added as a kill mid-write would leave it, then rerun: every cell exactly once, the
    rows written before the kill unchanged (same worker and finish time), and the rerun
    computed only the others."""
    address, _ = cluster
    out = tmp_path / "killed.csv"
    args = ["sweep", "dc_motor", "--draws", "399", "--seconds", "8", "--scheduler", address, "--out", str(out),
            "--no-progress"]
    proc = subprocess.Popen([*LNOC, *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and (not out.exists() or out.read_text().count("\n") < 21):
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = read_rows(out)
    assert 20 <= len(before) < 400, "the sweep was not killed mid-run"
    text = out.read_text()
    out.write_text(text + text.splitlines()[-1][:60])   # a partial last line, no newline
    code, r = sweep(args[1:-1], capsys)
    assert code == 0 and r["runs"] == 400 and r["skipped"] == len(before) and r["computed"] == 400 - len(before)
    after = read_rows(out)
    assert len(after) == 400 and len({row["key"] for row in after}) == 400
    by_key = {row["key"]: row for row in after}
    assert all(by_key[row["key"]] == row for row in before)


@pytest.mark.parametrize("args, field", [
    (["dc_motor-study", "--grid", "law.T=0.001,0.01"], "--grid"),
    (["dc_motor", "--grid", "law.T"], "--grid"),
    (["dc_motor", "--scheduler", "localhost:8786"], "--scheduler"),
    (["dc_motor", "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"], "--workers"),
    (["dc_motor", "--target", "pil", "--draws", "3"], "--draws"),
    (["dc_motor", "--seeds", "a,b"], "--seeds"),
    (["dc_motor", "--set", "law.nosuch=1"], "law.nosuch"),
    (["vanderpol", "--draws", "3"], "--draws"),
    (["consensus10", "--seconds", "0.2"], "consensus10"),       # a traceback (no legacy_scenario) before
    (["puma_repetitive", "--seconds", "0.2"], "puma_repetitive"),
    (["dc_motor", "--reference", "gentle"], "--reference"),
])
def test_bad_options_are_refused_in_one_line(tmp_path, capsys, args, field):
    code = main(["sweep", *args, "--out", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and field in err, err
    assert not (tmp_path / "x.csv").exists()


def test_results_table_header_is_the_columns(tmp_path, capsys):
    """A file that is not a sweep's table is refused, not appended to."""
    out = tmp_path / "other.csv"
    out.write_text("a,b\n1,2\n")
    code = main(["sweep", "dc_motor", "--out", str(out)])
    assert code == 2 and "--out" in capsys.readouterr().err and out.read_text() == "a,b\n1,2\n"


def test_nmpc_on_the_nominal_draw_is_the_nominal_nmpc():
    # draw 0 is the reference motor: the NMPC closed around it, predicting with the draw's own
    # motor, is the nominal NMPC at dc_motor's T = 40 ms (the scenario's reference motor and its
    # own prediction model, host_tools.sil.nmpc; 1 s: mean |e| 0.1451); a draw's motor changes it
    # (mutation caught: the loop closed around the reference motor whatever the draw)
    from host_tools.sil.nmpc import Horizon, NmpcController, run_nmpc
    from host_tools.sil.run import tracking_measures
    from host_tools.sweep.nmpc_draws import INTERVALS, RK4_STEPS, nmpc_draw

    r0 = nmpc_draw(0, seconds=1.0)
    model = load("dc_motor")
    sc = scenario_of(model)
    horizon = Horizon(T=float(model.law.T), Q=1000.0, intervals=INTERVALS, u_max=float(model.saturation),
                      rk4_steps=RK4_STEPS)
    nominal = tracking_measures(run_nmpc(model, NmpcController(model, horizon, sc), 1.0, sc), sc.final_window,
                                0.001, 1000.0)["mean_abs_error"]
    assert r0["mean_abs_error"] == pytest.approx(nominal, rel=1e-3) and r0["solve_ms"]["failed"] == 0
    assert r0["mean_abs_error"] == pytest.approx(0.1451, rel=0.02)
    r3 = nmpc_draw(3, seconds=1.0)
    assert abs(r3["mean_abs_error"] - r0["mean_abs_error"]) > 0.01


def test_nmpc_option_is_for_the_study_only(capsys):
    from host_tools.cli import main

    assert main(["sweep", "dc_motor", "--nmpc", "2", "--no-progress"]) == 2
    assert "--nmpc" in capsys.readouterr().err
    assert main(["sweep", "dc_motor-study", "--draws", "3", "--nmpc", "9", "--no-progress"]) == 2
    assert "--nmpc 4 or fewer" in capsys.readouterr().err


def test_another_file_is_refused_untouched(tmp_path, capsys):
    # mutation caught: the partial last line cut before the header is checked (the user's file
    # lost its last line)
    from host_tools.cli import main

    other = tmp_path / "notmine.csv"
    other.write_bytes(b"key,a\nlast line no newline")
    assert main(["sweep", "dc_motor", "--out", str(other), "--no-progress"]) == 2
    assert "not a results table" in capsys.readouterr().err
    assert other.read_bytes() == b"key,a\nlast line no newline"


def test_an_edited_model_file_is_a_new_cell(tmp_path):
    # a rerun after editing the model must not return the old file's results (mutation caught:
    # the key without the model file's hash)
    from host_tools.sweep.engine import Cell, Controller, source_hash

    model = tmp_path / "m.py"
    model.write_text("from lnoc_codegen.examples.dc_motor import build\n")
    before = Cell(Controller("m", str(model)), None).key
    source_hash.cache_clear()
    model.write_text("from lnoc_codegen.examples.dc_motor import build  # edited\n")
    after = Cell(Controller("m", str(model)), None).key
    assert before != after and Controller("x", "dc_motor").source != ""


HANGS = '''"""dc_motor, except that build() never returns {where}."""
import multiprocessing

from lnoc_codegen.examples import dc_motor

SCENARIO = dc_motor.SCENARIO


def build(seed: int = 0, **overrides):
    if {condition}:
        while True:          # a loop that never ends
            pass
    return dc_motor.build(seed, **overrides)
'''


def test_a_cell_past_its_timeout_is_an_error_row(tmp_path, capsys, cluster):
    """A model whose build() never returns in a worker process: with --cell-timeout 2 the cell
    is a row whose error names the timeout (before, the sweep hung), the sweep ends, exit 1."""
    address, _ = cluster
    model = tmp_path / "hangs_on_workers.py"
    model.write_text(HANGS.format(where="in a worker process",
                                  condition='multiprocessing.current_process().name != "MainProcess"'))
    out = tmp_path / "t.csv"
    code, r = sweep([str(model), "--seconds", "0.5", "--cell-timeout", "2", "--scheduler", address,
                     "--out", str(out)], capsys)
    rows = read_rows(out)
    assert code == 1 and r["runs"] == 1 and r["errors"] == 1 and len(rows) == 1
    assert rows[0]["error"].startswith("CellTimeout: the cell ran longer than its timeout (2 s, --cell-timeout)")
    assert rows[0]["mean_abs_error"] == ""


def test_a_build_that_never_returns_is_refused_before_the_cluster(tmp_path, capsys):
    model = tmp_path / "hangs.py"
    model.write_text(HANGS.format(where="", condition="True"))
    code = main(["sweep", str(model), "--cell-timeout", "0.5", "--out", str(tmp_path / "x.csv"), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "hangs.py" in err and "did not return within 0.5 s (--cell-timeout)" in err
    assert not (tmp_path / "x.csv").exists()


def test_the_cell_timeout_has_a_finite_default():
    import inspect

    from host_tools.cli import build_parser
    from host_tools.cli.cmd_sweep import _timeout
    from host_tools.sweep.engine import CELL_TIMEOUT_S, run_sweep

    args = build_parser("sweep").parse_args(["sweep", "dc_motor"])
    assert _timeout(args) == CELL_TIMEOUT_S == 600.0
    assert inspect.signature(run_sweep).parameters["cell_timeout"].default == CELL_TIMEOUT_S


def test_two_seeds_are_two_runs(tmp_path):
    """example1 draws its initial weights from the seed: --seeds 0,1 are two cells, both run,
    and a table holding seed 0's row still runs seed 1 (what run_sweep does with them: the
    unique cells, then those whose key is not in the table).  Mutation caught: Cell.key without
    `seed` (the cells share a key: the second is dropped as a duplicate, or found "already
    there").  Two seeds also load two different models (their rows differ)."""
    from host_tools.sweep.engine import COLUMNS, Cell, Controller, ResultsTable, unique_cells

    c = Controller("example1", "example1")
    cells = [Cell(c, None, seed=s, seconds=1.0) for s in (0, 1)]
    assert len(unique_cells(cells)) == 2 and cells[0].key != cells[1].key
    with ResultsTable(tmp_path / "t.csv") as table:
        table.append({**dict.fromkeys(COLUMNS, ""), **cells[0].columns()})
        todo = [x for x in unique_cells(cells) if x.key not in table.keys]
    assert [x.seed for x in todo] == [1]
    assert c.load(0).aux.W1_0 != c.load(1).aux.W1_0


def test_the_studys_gentle_reference_reaches_every_controller():
    """--reference gentle (1 - cos 2 pi t) replaces each controller's reference, gains kept: the PID
    tuned at C = 100 tracks the nominal motor to mean |e| 0.02063 rad on it (0.122 on the thesis's
    2 sin 4 pi t + 1) and never saturates (inside the actuator's capacity: 0.1076 on the thesis's)."""
    from host_tools.sweep import study
    from host_tools.sweep.engine import run_cell

    def nominal(reference):
        cells, _ = study.cells(0, 8.0, reference=reference)
        return run_cell(next(c for c in cells if c.controller.label == "PID tuned C=100"))

    gentle, thesis = nominal("gentle"), nominal("thesis")
    assert gentle["mean_abs_error"] == pytest.approx(0.02063, rel=0.02) and gentle["saturation_fraction"] < 0.2
    assert thesis["mean_abs_error"] == pytest.approx(0.122, rel=0.02) and thesis["saturation_fraction"] > 0.1
    assert gentle["estimate_error"] == ""   # a PID learns nothing


def test_estimate_error_is_against_the_draws_own_motor():
    """The sweep's estimate_error: the worst estimate's relative error at the end against the draw's
    own true values (dc_motor.true_values of the draw's terms, c3 less the load once the step is on);
    on the nominal motor the 10.6 % of docs/learning.md (mutation caught: the nominal motor's true
    values on every draw; the load step left out of c3)."""
    from host_tools.sweep import engine, study
    from lnoc_codegen.examples import dc_motor

    cells, _ = study.cells(2, 8.0)
    nominal, drawn = (next(c for c in cells if c.controller.label == study.SHIPPED and c.draw.index == i)
                      for i in (0, 2))
    entry = engine._Entry(drawn)
    traj = entry.loop.run(drawn.draw, drawn.seconds, record=True).trajectory
    p = drawn.draw.params(float(entry.model.h), drawn.seconds)
    assert p["load_time"] < drawn.seconds and p["load"] != 0
    true = dc_motor.true_values(**{k: p[k] for k in engine.MOTOR_TERMS if k != "c3"}, c3=p["c3"] - p["load"])
    want = max(abs(float(traj.states[n][-1]) - v) / abs(v) for n, v in true.items())
    assert engine.estimate_error(entry, drawn, traj) == pytest.approx(want, rel=1e-12)
    assert engine.run_cell(nominal)["estimate_error"] == pytest.approx(0.1062, abs=0.002)


def test_the_study_pairs_the_shipped_lnoc_with_each_pid_draw_by_draw():
    """study.paired: the share of drawn motors where the shipped LNOC's mean |e| is the smaller and
    the median ratio, overall and on each half of a drawn factor; goal_lines: the issue's goal
    (nominal and 95th percentile both at most the PID's).  Rows as the sweep writes them."""
    from host_tools.sweep import study, summary

    def row(ctrl, draw, e, inertia):
        return {"controller": ctrl, "draw": str(draw), "mean_abs_error": str(e), "error": "", "diverged": "0",
                "final_window_max_abs_error": "0.01", **{f: "1" for f in study.FACTORS}, "inertia": str(inertia)}

    pid = study.PID_BASELINES[0]
    lnoc_e = [0.01, 0.01, 0.03, 0.01, 0.05]      # draw 0 (nominal) .. 4
    pid_e = [0.02, 0.02, 0.02, 0.04, 0.10]
    rows = [row(study.SHIPPED, d, e, 1.0 + d / 10) for d, e in enumerate(lnoc_e)]
    rows += [row(pid, d, e, 1.0 + d / 10) for d, e in enumerate(pid_e)]
    p = study.paired(rows, study.SHIPPED, pid)
    assert p["draws"] == 4 and p["wins"] == 0.75                     # draw 3 lost, draw 0 left out
    assert p["median_ratio"] == pytest.approx(np.median([0.5, 1.5, 0.25, 0.5]))
    heavy = p["factors"]["inertia"]["high"]                          # draws 3, 4 (inertia 1.3, 1.4)
    assert heavy["draws"] == 2 and heavy["wins"] == 1.0 and heavy["median_ratio"] == pytest.approx(0.375)
    s = summary.summarise(rows)
    (line,) = study.goal_lines(s)
    assert "nominal 0.01 vs 0.02 rad" in line and line.endswith("goal met")
    rows[0]["mean_abs_error"] = "0.03"                               # nominal now above the PID's
    assert study.goal_lines(summary.summarise(rows))[0].endswith("goal not met")
