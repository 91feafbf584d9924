"""The C closed loop (host_tools/sil/cloop.py, cloop.c) against the Python one (run.py)."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from host_tools.scenario import scenario_of
from host_tools.sil import cloop
from host_tools.sil.cloop import CLoop, estimate_names, run_c_closed_loop, run_cloop, trajectory_windows
from host_tools.sil.plants import ReferenceDCMotor
from host_tools.sil.run import run_closed_loop
from lnoc_codegen.errors import ModelError


def rel(a, b) -> float:
    """max |a - b| / peak |b| over the finite samples (0 when both are 0); the non-finite
    samples (after a run stopped) must be the same in both."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    fa, fb = np.isfinite(a), np.isfinite(b)
    assert np.array_equal(fa, fb) and np.array_equal(np.isnan(a), np.isnan(b))
    a, b = a[fb], b[fb]
    peak = float(np.max(np.abs(b))) if b.size else 0.0
    err = float(np.max(np.abs(a - b))) if b.size else 0.0
    return err / peak if peak > 0 else err


def assert_same_trajectory(c, py, tol):
    assert len(c.inputs) == len(py.inputs)
    assert rel(c.t, py.t) == 0.0
    assert rel(c.y, py.y) <= tol
    for name in py.outputs:
        assert rel(c.outputs[name], py.outputs[name]) <= tol, name
    for name in py.states:
        assert rel(c.states[name], py.states[name]) <= tol, name
    for name in py.inputs[0]:
        assert rel([r[name] for r in c.inputs], [r[name] for r in py.inputs]) <= tol, name
    assert np.array_equal(c.status, py.status)


def assert_same_windows(c, py, tol=1e-12):
    assert np.array_equal(c.steps, py.steps)
    for field in ("mean_abs_error", "max_abs_error", "saturated_fraction", "estimate_end", "estimate_min",
                  "estimate_max"):
        assert rel(getattr(c, field), getattr(py, field)) <= tol, field
    assert c.estimate_names == py.estimate_names


@pytest.fixture(scope="module")
def dc_motor_float(gen_cache):
    model, gen = gen_cache("dc_motor_thesis")   # the thesis's relay-like loop (saturated almost always)
    py = run_closed_loop(model, 8.0, controller="float", gen=gen)
    c = run_cloop(model, 8.0, "float", window_s=1.0, record=True, gen=gen)
    return model, gen, py, c


def test_example1_double_reproduces_the_python_trajectory(gen_cache):
    """The model's own sympy plant printed as C: the same trajectory over 20 s within 1e-9."""
    model, gen = gen_cache("example1")
    py = run_closed_loop(model, 20.0, controller="double", gen=gen)
    c = run_c_closed_loop(model, 20.0, controller="double", gen=gen)
    assert_same_trajectory(c, py, 1e-9)
    assert abs(np.mean(np.abs(c.error)) - np.mean(np.abs(py.error))) <= 1e-9 * np.mean(np.abs(py.error))


def test_dc_motor_float_reproduces_the_python_mean_error(dc_motor_float):
    """The reference motor from host_tools/pil/motor.c, with the scenario's latency and the
    float build: mean |e| over 8 s within 1 % (it is in fact the same trajectory)."""
    model, _, py, c = dc_motor_float
    assert scenario_of(model).latency > 0 and scenario_of(model).plant == "reference_dc_motor"
    e_py, e_c = np.mean(np.abs(py.error)), np.mean(np.abs(c.trajectory.error))
    assert abs(e_c - e_py) <= 0.01 * e_py
    assert abs(np.mean(c.windows.mean_abs_error) - e_py) <= 0.01 * e_py
    assert rel(c.trajectory.y, py.y) <= 1e-9
    assert c.windows.diverged_at is None


def test_c_windows_are_the_python_trajectory_windows(dc_motor_float):
    model, gen, py, c = dc_motor_float
    names = estimate_names(gen.program)
    assert names == ["W1_0_0", "W1_0_1", "W2_0_0"]
    ref = trajectory_windows(py, 1000, names)
    assert len(c.windows) == 8
    assert_same_windows(c.windows, ref)
    assert np.all(c.windows.saturated_fraction > 0.9)  # the relay-like loop: saturated almost always
    assert np.allclose(c.windows.t_end, np.arange(1, 9))


def test_motor_plant_matches_the_python_motor_step_by_step(dc_motor_float):
    """PWM, dead-zone, RK4 and encoder of motor.c against ReferenceDCMotor on the recorded inputs."""
    _, _, py, c = dc_motor_float
    motor = ReferenceDCMotor()
    theta = c.trajectory.y
    meas = np.array([r["theta"] for r in c.trajectory.inputs])
    assert np.array_equal(meas, [motor.measure([th, 0.0])["theta"] for th in theta])


def test_model_free_network_estimates_and_trajectory(gen_cache):
    """Learnt layer arrays (net_wo_j, net_wpo_j) as estimates; the float build over 2 s."""
    model, gen = gen_cache("dc_motor_nn")
    py = run_closed_loop(model, 2.0, controller="float", gen=gen)
    c = run_cloop(model, 2.0, "float", window_s=0.5, record=True, gen=gen)
    names = estimate_names(gen.program)
    assert len(names) == 20 and names[0] == "net_wo_0" and names[-1] == "net_wpo_9"
    assert_same_trajectory(c.trajectory, py, 1e-9)
    assert_same_windows(c.windows, trajectory_windows(py, 500, names))


def test_two_outputs_two_inputs_double(gen_cache):
    """vessel: m = 2, |e| the Euclidean norm, two RK4 sub-steps."""
    model, gen = gen_cache("vessel")
    py = run_closed_loop(model, 2.0, controller="double", gen=gen)
    c = run_cloop(model, 2.0, "double", window_s=1.0, record=True, gen=gen)
    assert_same_trajectory(c.trajectory, py, 1e-9)
    assert_same_windows(c.windows, trajectory_windows(py, 1000, estimate_names(gen.program)))


def test_sensor_noise_is_seeded_gaussian(gen_cache):
    """vessel_noisy: N(0, 0.01^2) on every sensor from the C generator (not Python's sequence):
    reproducible per seed, different across seeds."""
    model, gen = gen_cache("vessel_noisy")
    sigma = scenario_of(model).sensor_noise
    assert sigma == 0.01
    a = run_cloop(model, 1.0, "double", record=True, gen=gen, seed=0).trajectory
    b = run_cloop(model, 1.0, "double", record=True, gen=gen, seed=0).trajectory
    d = run_cloop(model, 1.0, "double", record=True, gen=gen, seed=1).trajectory
    noise = np.array([r["y_0"] for r in a.inputs]) - a.y[:, 0]
    assert abs(np.std(noise) - sigma) <= 0.05 * sigma
    assert abs(np.mean(noise)) <= 4 * sigma / np.sqrt(len(noise))
    assert [r["y_0"] for r in a.inputs] == [r["y_0"] for r in b.inputs]
    assert [r["y_0"] for r in a.inputs] != [r["y_0"] for r in d.inputs]


def test_a_diverging_run_stops_at_the_same_sample_as_python(gen_cache):
    """y_d with a 100 t^6 term: |x| passes 1e6 and both loops stop at the same sample."""
    from lnoc_codegen.model import t

    ref = sp.Rational(1, 2) * sp.cos(t / 2) + sp.Rational(7, 2) + 100 * t**6
    model, gen = gen_cache("example1", reference=ref)
    py = run_closed_loop(model, 3.0, controller="float", gen=gen)
    c = run_cloop(model, 3.0, "float", window_s=0.5, record=True, gen=gen)
    k = len(py.inputs)
    assert k < 3000
    assert c.windows.samples == k and len(c.trajectory.inputs) == k
    assert c.windows.diverged_at == pytest.approx((k - 1) * 1e-3)
    assert len(c.windows) == -(-k // 500)  # the window it stopped in is the last
    assert np.all(np.isnan(c.trajectory.outputs["u"][k:]))
    assert_same_trajectory(c.trajectory, py, 1e-9)


def test_long_runs_in_chunks_keep_the_window_statistics(gen_cache, monkeypatch):
    """The C context carries the windows across calls: 97-sample chunks give the same rows."""
    model, gen = gen_cache("example1")
    whole = run_cloop(model, 3.0, "float", window_s=0.25, gen=gen)
    monkeypatch.setattr(cloop, "CHUNK", 97)
    pieces = run_cloop(model, 3.0, "float", window_s=0.25, gen=gen)
    assert whole.trajectory is None and len(whole.windows) == 12
    assert_same_windows(pieces.windows, whole.windows, 0.0)


def test_symbol_names_that_clash_with_c(gen_cache):
    """Plant states named like libm functions (gamma) or the loop's own prefix (cl_v) are renamed."""
    from lnoc_codegen.examples import example1
    from lnoc_codegen.model import Measured, Plant, Y

    g, v, u = sp.symbols("gamma cl_v u", real=True)
    plant = Plant(states=[g, v], input=u, f=[2 * v, 4 * g * v], g=[0, 7 * (sp.sin(v) + sp.Rational(11, 10))],
                  output=g, x0=[0.0, 0.0])
    aux = example1.aux(0, phi1=[g * v], phi2=[sp.sin(v) + sp.Rational(11, 10)])
    model, gen = gen_cache("example1", plant=plant, aux=aux, derivatives={1: Measured(2 * v)}, state_map={g: Y[0]})
    py = run_closed_loop(model, 1.0, controller="double", gen=gen)
    c = run_c_closed_loop(model, 1.0, controller="double", gen=gen)
    assert_same_trajectory(c, py, 1e-9)


def test_a_python_plant_factory_has_no_c_loop(gen_cache):
    model, gen = gen_cache("example1")
    sc = scenario_of(model).replace(plant=ReferenceDCMotor)
    with pytest.raises(ModelError) as err:
        CLoop(model, "float", gen=gen, scenario=sc)
    assert err.value.field == "scenario.plant"
    with pytest.raises(ModelError) as err:
        CLoop(model, "half", gen=gen)
    assert err.value.field == "controller"
