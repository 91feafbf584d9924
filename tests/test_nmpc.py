"""The receding-horizon optimum (host_tools/sil/nmpc.py), the tuned PID and `lnoc sil --vs nmpc`."""
import json
import pathlib

import casadi as ca
import numpy as np
import pytest

from host_tools.cli import main
from host_tools.sil.nmpc import Horizon, NmpcController, ShootingProblem, run_nmpc
from host_tools.sil.report import closed_loop_summary
from host_tools.sil.run import performance_index
from lnoc_codegen.loader import load

C1, C2, C3 = 5.0, 100.0, -2.0  # (3.18) without friction or dead-zone: theta'' = -c1 omega + c2 u + c3


def _linear_motor():
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u")
    return (ca.Function("f", [x, u], [ca.vertcat(x[1], -C1 * x[1] + C2 * u + C3)]),
            ca.Function("y", [x], [x[0]]))


def _theta(x0, us, dt, tau):
    """theta(tau) of the linear motor in closed form, u piecewise constant on intervals dt."""
    th, w, t0, out = x0[0], x0[1], 0.0, np.empty_like(tau)
    for i, u in enumerate(us):
        a = C2 * u + C3
        seg = (tau >= t0) & ((tau <= t0 + dt) if i == len(us) - 1 else (tau < t0 + dt))
        s = tau[seg] - t0
        out[seg] = th + a / C1 * s + (w - a / C1) * (1 - np.exp(-C1 * s)) / C1
        th, w = th + a / C1 * dt + (w - a / C1) * (1 - np.exp(-C1 * dt)) / C1, a / C1 + (w - a / C1) * np.exp(-C1 * dt)
        t0 += dt
    return out


def _exact_optimum(x0, yd, T, N, Q):
    """The unconstrained minimiser of (3.3) for the linear motor, independently of CasADi: theta is
    affine in U, so J is a least-squares problem on a fine Simpson grid."""
    tau = np.linspace(0.0, T, 20 * N * 50 + 1)
    w = np.ones_like(tau)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    w *= (tau[1] - tau[0]) / 3.0 * Q
    free = _theta(x0, np.zeros(N), T / N, tau)
    S = np.stack([_theta(np.zeros(2), np.eye(N)[j], T / N, tau) - _theta(np.zeros(2), np.zeros(N), T / N, tau)
                  for j in range(N)], axis=1)
    r = yd(tau) - free
    sw = np.sqrt(w)
    U = np.linalg.lstsq(S * sw[:, None], r * sw, rcond=None)[0]
    return U, float(np.sum(w * (r - S @ U) ** 2))


def _yd_from(t0):
    return lambda tau: 2 * np.sin(4 * np.pi * (t0 + tau)) + 1


def test_one_step_optimum_of_a_linear_plant_matches_least_squares():
    f, y = _linear_motor()
    x0, T, N, Q = np.array([2.85, 7.0]), 0.05, 5, 1000.0  # near y_d(0.1) = 2.90, y_d'(0.1) = 7.77
    # 32 RK4 steps an interval: the discretisation's error (fourth order) is below the tolerance
    prob = ShootingProblem(f, y, 2, Horizon(T=T, Q=Q, intervals=N, u_max=None, rk4_steps=32))
    yd = _yd_from(0.1)
    sol = prob.solve(x0, 0.0, yd(prob.node_times))
    U, J = _exact_optimum(x0, yd, T, N, Q)
    np.testing.assert_allclose(sol["U"], U, rtol=0.0, atol=3e-5)  # |U| 1.2 .. 15 V
    assert sol["J"] == pytest.approx(J, rel=1e-5)


def test_one_step_optimum_with_latency_and_the_box_is_the_clipped_scalar_optimum():
    """T = h, one interval, 0.46 ms of the previous input first: J is a convex quadratic in u,
    so the boxed optimum is the unconstrained one clipped to the box."""
    f, y = _linear_motor()
    x0, yd = np.array([0.2, -1.0]), _yd_from(0.3)
    free = ShootingProblem(f, y, 2, Horizon(T=1e-3, Q=1000.0, intervals=1, u_max=None), latency=0.46e-3)
    u_star = free.solve(x0, 2.0, yd(free.node_times))["u"]
    assert abs(u_star) > 20.0  # the receding-horizon optimum of a 1 ms horizon asks for a lot
    boxed = ShootingProblem(f, y, 2, Horizon(T=1e-3, Q=1000.0, intervals=1, u_max=7.0), latency=0.46e-3)
    sol = boxed.solve(x0, 2.0, yd(boxed.node_times))
    assert sol["u"] == pytest.approx(np.sign(u_star) * 7.0, abs=1e-6)
    assert abs(sol["u"]) <= 7.0  # Ipopt's solution itself, not clipped afterwards


def _j_mean(traj, T=1e-3, Q=1000.0):
    return float(np.mean(performance_index(traj.error, traj.h, T, Q)))


def test_nmpc_on_the_reference_motor_beats_the_thesis_lnoc_within_the_box():
    seconds = 1.0
    model = load("dc_motor_thesis")
    _, lnoc, _ = closed_loop_summary(model, seconds)
    ctrl = NmpcController(model, Horizon(T=0.01, Q=1000.0, intervals=10, u_max=7.0))
    traj = run_nmpc(model, ctrl, seconds)
    u = traj.outputs["u"]
    assert np.max(np.abs(u)) <= 7.0 and np.mean(np.abs(u) >= 7.0 * (1 - 1e-6)) > 0.5  # the box binds (80 %), holds
    assert ctrl.solve_time_ms()["failed"] == 0
    # J of (3.3) with the thesis's T = 1 ms, Q = 1000 for both; mean J(t) measured: NMPC 0.392, LNOC 1.053
    assert _j_mean(traj) <= 0.5 * _j_mean(lnoc)
    assert np.mean(np.abs(traj.error)) == pytest.approx(0.3407, rel=0.05)
    assert np.max(np.abs(traj.error[-250:])) < 0.006  # measured 0.0009: within the encoder's 2 pi / 1040 after 0.75 s


def test_tuned_pid_beats_the_thesis_gains_on_the_nominal_motor():
    _, _, thesis = closed_loop_summary(load("dc_motor_pid"), 8.0)
    _, _, tuned = closed_loop_summary(load("lnoc_codegen.examples.dc_motor_pid:tuned"), 8.0)
    assert thesis["tracking"]["mean_abs_error"] == pytest.approx(1.207, rel=0.05)
    assert tuned["tracking"]["mean_abs_error"] == pytest.approx(0.1218, rel=0.05)
    assert tuned["tracking"]["mean_abs_error"] < 0.2 * thesis["tracking"]["mean_abs_error"]


def test_sil_vs_nmpc_json_has_the_comparison(capsys):
    assert main(["sil", "dc_motor", "--vs", "nmpc", "--json", "--seconds", "0.3", "--no-variants"]) == 0
    rows = json.loads(capsys.readouterr().out)["comparison"]
    names = [r["controller"] for r in rows]
    assert names[0].startswith("LNOC (dc_motor: T=40ms") and names[1] == "LNOC (thesis: T=1ms)"
    assert names[2].startswith("LNOC (thesis designed: T=15ms")
    assert {"PID (thesis gains)", "PID (tuned, C=100)", "PID (tuned, C=1000)", "NMPC T=40ms", "NMPC T=40ms (encoder)",
            "NMPC T=1ms"} <= set(names)
    estimators = {r["controller"]: r["config"]["estimator"] for r in rows if r["controller"].startswith("NMPC")}
    assert estimators == {"NMPC T=40ms": "true state", "NMPC T=40ms (encoder)": "encoder", "NMPC T=1ms": "true state"}
    for r in rows:
        assert {"controller", "mean_abs_error", "J_final", "saturation_fraction"} <= set(r)
        assert r["J_T"] == 0.001 and r["J_Q"] == 1000.0  # one J for every row
        assert 0.0 <= r["saturation_fraction"] <= 1.0 and r["mean_abs_error"] > 0.0
    nmpc = [r for r in rows if r["controller"].startswith("NMPC")]
    assert all(r["solve_ms"]["steps"] == 300 and r["solve_ms"]["mean"] > 0.0 for r in nmpc)
    thesis = next(r for r in rows if r["controller"].startswith("LNOC (thesis"))
    near = thesis["near_optimal"]
    assert near["nmpc"] == "NMPC T=1ms" and near["ratio"] > 0.0 and near["ratio_final_window"] > 0.0
    assert near["J_mean"] / near["J_mean_nmpc"] == pytest.approx(near["ratio"], rel=1e-12)
    assert rows[0]["near_optimal"]["nmpc"] == "NMPC T=40ms"   # against the bound, not the encoder's row


def test_the_encoder_estimator_is_the_embedded_differentiator(gen_cache):
    """The NMPC row "(encoder)" gets the state the embedded controllers get: the encoder's angle
    and the Levant differentiator's rate, equal to the generated block's dy1 on dc_motor's run
    (C = 1000, explicit Euler; mutation caught: sqrt(C) -> C**0.25, or z2 updated before z1)."""
    from host_tools.sil.nmpc import LevantEstimator
    from host_tools.sil.run import run_closed_loop

    model, gen = gen_cache("dc_motor")
    traj = run_closed_loop(model, 1.0, controller="double", gen=gen)
    est = LevantEstimator(model.derivatives[1].C, model.h)
    rate = np.array([est(m["theta"])[1] for m in traj.inputs])
    dy1 = np.asarray(traj.outputs["dy1"], dtype=float)
    assert np.max(np.abs(rate - dy1)) <= 1e-9 * np.max(np.abs(dy1))


def test_sil_vs_nmpc_refuses_an_unsupported_model(capsys):
    assert main(["sil", "vessel", "--vs", "nmpc"]) == 2
    err = capsys.readouterr().err
    assert "--vs" in err and "dc_motor" in err and "example1" in err and "vanderpol" in err


def test_sil_vs_nmpc_on_a_users_own_model(capsys):
    # a model file of the user's (tests/plants/pendulum.py: its own sympy plant and an I/O map)
    # compares like a shipped one: its LNOC and the NMPC at its own T (mutation caught: the
    # comparison limited to the shipped names again)
    pendulum = pathlib.Path(__file__).parent / "plants" / "pendulum.py"   # absolute: xdist workers run elsewhere
    assert main(["sil", str(pendulum), "--vs", "nmpc", "--seconds", "1.0", "--no-variants", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["comparison"]
    assert [r["controller"] for r in rows] == ["LNOC (the model: T=300ms)", "NMPC T=300ms"]
    assert rows[1]["solve_ms"]["failed"] == 0 and rows[1]["J_mean"] < rows[0]["J_mean"]
