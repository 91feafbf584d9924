"""The receding-horizon optimum that the LNOC law (3.13) approximates, solved numerically.

At every sample t_k = k h the controller solves (3.3) on the TRUE plant,

    min_u  J = int_0^T Q (y_d(t_k + tau) - y(t_k + tau))^2 dtau,   |u| <= u_max,

by direct multiple shooting with CasADi and Ipopt, and applies the first move.  The
horizon [0, T] is cut into N shooting intervals of T / N with u held on each (the
zero-order hold of the chip, at h when T / N = h); each interval is integrated by
classical RK4 with the running cost Q e^2 as a quadrature state, so J is integrated
by the same RK4 as the state.  The initial guess is the previous solution shifted by
one sample (and its multipliers: Ipopt's warm start) when an interval is one sample, the
previous solution as it is otherwise.

The prediction model is the plant the SIL closes the loop around:
- the reference motor (host_tools.sil.plants.ReferenceDCMotor, docs/reference-motor.md):
  theta' = omega, omega' = -c1 omega + c2 dz(u) + c3 - tau_c tanh(omega / omega_s), with
  the driver's dead-zone dz(u) = sign(u) max(|u| - u_dz, 0) smoothed for Ipopt (its
  kinks at +-u_dz are not differentiable) as
      dz_eps(u) = u + (sqrt((u - u_dz)^2 + eps^2) - sqrt((u + u_dz)^2 + eps^2)) / 2,
  a hyperbolic smoothing of the two ramps, within eps / 2 of dz everywhere (eps = 0.01 V);
  tanh is smooth and kept.  Not modelled: the 8-bit PWM's truncation (< 12/255 V) and the
  encoder's quantisation (the controller is given the true state, below).
- otherwise the model's own sympy plant x' = f(x) + g(x) u (example1, vanderpol), exact.
The firmware's actuation latency (the scenario's) is in the prediction: over the first
`latency` seconds of the horizon the previous input still acts.

J is scaled by the inverse of its Hessian in U (`_cost_scale`) before Ipopt sees it: J of
a 1 ms horizon is ~1e-7 and Ipopt's tolerances are absolute, so unscaled it stops far from
the optimum (measured, dc_motor's first second at T = h: unscaled, a mean |e| of 0.73 or
3.2 rad depending on Ipopt's warm-start options; scaled, 0.707 at tol 1e-8 and 1e-12 alike).

Estimator (`estimator=`): "true state" (the default), the true plant state (theta, omega):
with the true model, the true state and the exact optimum of (3.3) at every step, the row is
an upper bound on what the receding-horizon problem that the law approximates can give with
that horizon, box and sampling (not on every controller: a short horizon is myopic, and a
well-tuned PID can beat it).  "encoder": what the embedded controllers are given, the
sensor's reading (the encoder's count, plant.measure) and its rate from the same Levant
differentiator (3.16), explicit Euler at h with the model's C (`LevantEstimator`, equal to
the generated block's dy1): the optimum with the chip's information, its model still exact.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
import sympy as sp

from host_tools.scenario import scenario_of
from host_tools.sil.plants import ReferenceDCMotor
from host_tools.sil.run import Trajectory, _advance
from lnoc_codegen.errors import ModelError
from lnoc_codegen.model import t as t_sym

SUPPORTED = ("dc_motor", "dc_motor_thesis", "example1", "vanderpol")
"""The examples whose plant the NMPC predicts with (the reference motor, or the model's own plant)."""

DEAD_ZONE_SMOOTHING = 0.01  # V: eps of dz_eps (module docstring)

IPOPT_OPTIONS = {"print_level": 0, "sb": "yes", "tol": 1e-8, "bound_relax_factor": 0.0,
                 # the warm start: the shifted primal-dual guess, taken nearly as it is
                 "warm_start_init_point": "yes", "mu_init": 1e-6, "warm_start_bound_push": 1e-9,
                 "warm_start_mult_bound_push": 1e-9, "warm_start_slack_bound_push": 1e-9}


ESTIMATORS = ("true state", "encoder")


class LevantEstimator:
    """The state (y, y') of a rho = 2 plant from its measured output: the output as measured and
    the Levant differentiator (3.16) under explicit Euler at h, as lnoc_codegen/blocks/
    differentiator.py's "euler" block: e = z1 - w, z3 = z2 - sqrt(C) |e|^(1/2) sign(e),
    z1 += h z3, z2 -= h 1.1 C sign(e); z3 is the rate (z1, z2 start at 0)."""

    def __init__(self, C: float, h: float):
        self.C, self.h = float(C), float(h)
        self.reset()

    def reset(self) -> None:
        self.z1 = self.z2 = 0.0

    def __call__(self, w: float) -> list[float]:
        e = self.z1 - w
        sign = math.copysign(1.0, e) if e != 0.0 else 0.0
        z3 = self.z2 - math.copysign(math.sqrt(self.C) * math.sqrt(abs(e)), e)
        self.z1 += self.h * z3
        self.z2 -= self.h * 1.1 * self.C * sign
        return [w, z3]


@dataclass(frozen=True)
class Horizon:
    """The receding-horizon problem: T and Q of (3.3), N shooting intervals of T / N,
    RK4 sub-steps per interval, the box |u| <= u_max (None: unconstrained)."""

    T: float
    Q: float
    intervals: int
    u_max: float | None
    rk4_steps: int = 4


def motor_rhs(motor=ReferenceDCMotor, eps: float = DEAD_ZONE_SMOOTHING):
    """The reference motor's equations as CasADi expressions, the dead-zone smoothed."""
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u")
    a = motor.u_dz
    dz = u + (ca.sqrt((u - a) ** 2 + eps**2) - ca.sqrt((u + a) ** 2 + eps**2)) / 2
    w = x[1]
    wdot = -motor.c1 * w + motor.c2 * dz + motor.c3 - motor.tau_c * ca.tanh(w / motor.omega_s)
    return ca.Function("f", [x, u], [ca.vertcat(w, wdot)]), ca.Function("y", [x], [x[0]])


def sympy_rhs(model):
    """x' = f(x) + g(x) u and y = h(x) of the model's own plant, as CasADi functions."""
    p = model.plant
    xs, us = list(p.states), list(p.inputs)
    rhs = sp.Matrix([sp.sympify(f) for f in p.f]) + p.g_matrix() * sp.Matrix(us)
    x, u = ca.SX.sym("x", len(xs)), ca.SX.sym("u", len(us))
    env = {"sin": ca.sin, "cos": ca.cos, "exp": ca.exp, "sqrt": ca.sqrt, "tanh": ca.tanh, "Abs": ca.fabs,
           "log": ca.log, "atan": ca.atan}
    f = sp.lambdify([xs, us], list(rhs), [env, "math"])
    h = sp.lambdify([xs], [sp.sympify(e) for e in p.outputs], [env, "math"])
    xl, ul = [x[i] for i in range(len(xs))], [u[i] for i in range(len(us))]
    return ca.Function("f", [x, u], [ca.vertcat(*f(xl, ul))]), ca.Function("y", [x], [ca.vertcat(*h(xl))[0]])


def prediction_model(model, scenario):
    """(f, y) for the plant the scenario closes the loop around; ModelError if unsupported."""
    if scenario.plant == "reference_dc_motor":
        return motor_rhs()
    if scenario.plant is None:
        if len(model.plant.inputs) != 1 or len(model.plant.outputs) != 1:
            raise ModelError("--vs", "the NMPC reference handles one input and one output",
                             f"use one of {', '.join(SUPPORTED)}")
        return sympy_rhs(model)
    raise ModelError("--vs", f"no NMPC prediction model for the plant {scenario.plant!r}",
                     f"use one of {', '.join(SUPPORTED)}")


class ShootingProblem:
    """(3.3) by multiple shooting, built once; `solve` takes the state, the previous
    input (acting for `latency` s) and y_d at the RK4 nodes (`node_times`).  h: the
    sampling step; when an interval is one step, the warm start shifts the previous
    solution by an interval, otherwise it starts from the previous solution as it is."""

    def __init__(self, f, y, n: int, horizon: Horizon, latency: float = 0.0, h: float | None = None):
        self.n, self.horizon, self.latency = n, horizon, float(latency)
        N, M = horizon.intervals, horizon.rk4_steps
        self.dt_interval = horizon.T / N
        self.shift = h is not None and abs(self.dt_interval - h) <= 1e-9 * h
        # the sub-steps: (duration, which input acts: -1 the previous one, else the interval)
        steps = []
        for i in range(N):
            if i == 0 and self.latency > 0.0:
                m0 = max(1, int(round(M * self.latency / self.dt_interval)))
                steps += [(self.latency / m0, -1)] * m0
                rest = self.dt_interval - self.latency
                steps += [(rest / max(1, M - m0), 0)] * max(1, M - m0)
            else:
                steps += [(self.dt_interval / M, i)] * M
        ends = np.cumsum([d for d, _ in steps])
        starts = ends - [d for d, _ in steps]
        self.node_times = np.concatenate([np.ravel(np.column_stack([starts, starts + [d / 2 for d, _ in steps]])),
                                          [ends[-1]]])
        X0, Uprev = ca.SX.sym("x0", n), ca.SX.sym("u_prev")
        Yd = ca.SX.sym("yd", len(self.node_times))
        U = ca.SX.sym("U", N)
        X = ca.SX.sym("X", n, N)
        Q = horizon.Q
        xk, cost, gaps, j, interval = X0, 0, [], 0, 0
        for dt, which in steps:
            if which >= 0 and which != interval:  # a shooting node: the next interval starts at X
                gaps.append(X[:, interval] - xk)
                xk, interval = X[:, interval], which
            u = Uprev if which < 0 else U[which]
            ya, ym, yb = Yd[2 * j], Yd[2 * j + 1], Yd[2 * j + 2]
            xk, dq = _rk4_with_cost(f, y, xk, u, dt, ya, ym, yb, Q)
            cost += dq
            j += 1
        gaps.append(X[:, N - 1] - xk)
        self.cost_scale = _cost_scale(cost, U, X, X0, Uprev, Yd, horizon)
        self._solver = ca.nlpsol("nmpc", "ipopt", {"x": ca.vertcat(U, ca.vec(X)), "p": ca.vertcat(X0, Uprev, Yd),
                                                   "f": cost * self.cost_scale, "g": ca.vertcat(*gaps)},
                                 {"print_time": False, "ipopt": dict(IPOPT_OPTIONS)})
        big = horizon.u_max if horizon.u_max is not None else math.inf
        self.lbx = np.concatenate([np.full(N, -big), np.full(n * N, -math.inf)])
        self.ubx = -self.lbx
        self.n_g = n * N
        self.guess = None

    def solve(self, x0, u_prev: float, yd_nodes) -> dict:
        """One solve from `x0`; warm-started from the previous solution shifted by
        one sample.  Returns u (the first move), the whole U, J and the time taken."""
        N = self.horizon.intervals
        p = np.concatenate([np.asarray(x0, float), [u_prev], np.asarray(yd_nodes, float)])
        args = dict(p=p, lbx=self.lbx, ubx=self.ubx, lbg=0.0, ubg=0.0)
        if self.guess is None:
            args["x0"] = np.concatenate([np.zeros(N), np.tile(np.asarray(x0, float), N)])
        else:
            args.update(self.guess)
        t0 = time.perf_counter()
        sol = self._solver(**args)
        elapsed = time.perf_counter() - t0
        z, lx, lg = (np.asarray(sol[k]).ravel() for k in ("x", "lam_x", "lam_g"))
        self.guess = {"x0": self._shift(z), "lam_x0": self._shift(lx), "lam_g0": self._shift_g(lg)}
        stats = self._solver.stats()
        return {"u": float(z[0]), "U": z[:N].copy(), "J": float(sol["f"]) / self.cost_scale, "seconds": elapsed,
                "success": bool(stats["success"]), "status": stats["return_status"]}

    def _shift(self, z):
        if not self.shift:
            return z
        N, n = self.horizon.intervals, self.n
        U, X = z[:N], z[N:].reshape(N, n)
        return np.concatenate([np.append(U[1:], U[-1]), np.vstack([X[1:], X[-1:]]).ravel()])

    def _shift_g(self, lg):
        if not self.shift:
            return lg
        G = lg.reshape(-1, self.n)
        return np.vstack([G[1:], G[-1:]]).ravel()


def _cost_scale(cost, U, X, X0, Uprev, Yd, horizon: Horizon) -> float:
    """1 / the mean diagonal of the Hessian of J in U, from rest with U at half the box
    (1 without one) and y_d = 0: Ipopt's tolerances are absolute, and J of a short
    horizon is tiny (its Hessian ~ Q T^5 for a relative degree of 2), so the unscaled
    problem stops far from its optimum.  The scaled one has the same minimiser."""
    u_ref = 0.5 * horizon.u_max if horizon.u_max is not None else 1.0
    hess = ca.Function("cost_hessian", [U, X, X0, Uprev, Yd], [ca.hessian(cost, U)[0]])
    H = np.asarray(hess(np.full(U.shape[0], u_ref), 0.0, 0.0, 0.0, 0.0))
    return 1.0 / max(float(np.mean(np.diag(H))), 1e-300)


def _rk4_with_cost(f, y, x, u, dt, ya, ym, yb, Q):
    """One RK4 step of x' = f(x, u) and q' = Q (y_d - y(x))^2, y_d at the step's start,
    midpoint and end."""
    def q(xx, yd):
        return Q * (yd - y(xx)) ** 2

    k1 = f(x, u)
    x2 = x + 0.5 * dt * k1
    k2 = f(x2, u)
    x3 = x + 0.5 * dt * k2
    k3 = f(x3, u)
    x4 = x + dt * k3
    k4 = f(x4, u)
    dq = dt / 6.0 * (q(x, ya) + 2 * q(x2, ym) + 2 * q(x3, ym) + q(x4, yb))
    return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), dq


class NmpcController:
    """The receding-horizon optimum as a SIL controller: reset / step / state_by_name /
    status / tune like the generated step's wrappers (host_tools.sil.run.make_controller).
    step(meas) reads the true state from meas["state"] (the estimator: module docstring)
    and returns {"ref0": y_d(t_k), "u": u_k}."""

    status = 0

    def __init__(self, model, horizon: Horizon, scenario=None, predict=None, estimator: str = "true state"):
        """predict: (f, y) CasADi functions of the plant to predict with (default: the
        scenario's plant, prediction_model); estimator: one of ESTIMATORS (module docstring)."""
        sc = scenario or scenario_of(model)
        f, y = predict or prediction_model(model, sc)
        self.h, self.horizon = float(model.h), horizon
        self.problem = ShootingProblem(f, y, len(model.plant.states), horizon, sc.latency, self.h)
        self._yd = sp.lambdify(t_sym, sp.sympify(model.reference), "numpy")
        self.estimator = estimator
        self._levant = None
        if estimator == "encoder":
            src = (getattr(model, "derivatives", None) or {}).get(1)
            if len(model.plant.states) != 2 or src is None or not hasattr(src, "C"):
                raise ModelError("--vs", f"{model.name}: the encoder estimator needs two states and a differentiator "
                                         "(derivatives[1])", "compare with the true state")
            self._levant = LevantEstimator(float(src.C), self.h)
            self._output = model.output_name or str(model.plant.states[0])
        elif estimator not in ESTIMATORS:
            raise ModelError("--vs", f"unknown NMPC estimator {estimator!r}", f"use one of {', '.join(ESTIMATORS)}")
        self.reset()

    def reset(self, init: dict | None = None) -> None:
        self.k, self.u_prev, self.problem.guess = 0, 0.0, None
        self.solves: list[dict] = []
        if self._levant is not None:
            self._levant.reset()

    def step(self, meas: dict) -> dict:
        tk = self.k * self.h
        nodes = np.broadcast_to(np.asarray(self._yd(tk + self.problem.node_times), float), self.problem.node_times.shape)
        x0 = meas["state"] if self._levant is None else self._levant(float(meas[self._output]))
        sol = self.problem.solve(x0, self.u_prev, nodes)
        self.solves.append({k: sol[k] for k in ("seconds", "success", "J")})
        self.k, self.u_prev = self.k + 1, sol["u"]
        return {"ref0": float(self._yd(tk)), "u": sol["u"]}

    def state_by_name(self) -> dict:
        return {}

    def tune(self, values: dict) -> int:
        """No tunables: refuses the first (returns its id + 1, as the generated step does)."""
        return 1 if values else 0

    def solve_time_ms(self) -> dict:
        s = np.array([v["seconds"] for v in self.solves]) * 1e3
        return {"mean": float(s.mean()), "max": float(s.max()), "steps": len(s),
                "failed": int(sum(not v["success"] for v in self.solves))}


def run_nmpc(model, controller: NmpcController, seconds: float, scenario=None, plant=None) -> Trajectory:
    """The closed loop of host_tools.sil.run.run_closed_loop with an NMPC controller:
    the same plant (or `plant`, e.g. a perturbed motor), RK4 sub-steps and actuation
    latency (run.py's `_advance`)."""
    sc = scenario or scenario_of(model)
    if plant is None:
        plant = sc.make_plant(model, None, 0) if sc.plant is not None else _symbolic_plant(model, sc)
    h = float(model.h)
    n = max(1, int(round(seconds / h)))
    controller.reset()
    x, previous = list(plant.x0), None
    t, y = np.zeros(n), np.zeros(n)
    outs = {"ref0": np.zeros(n), "u": np.zeros(n)}
    ins = []
    for k in range(n):
        meas = {**plant.measure(x), "state": list(x)}
        out = controller.step(meas)
        t[k], y[k] = k * h, plant.output(x)[0]
        ins.append(meas)
        for name, v in out.items():
            outs[name][k] = v
        if not math.isfinite(out["u"]) or not all(map(math.isfinite, x)) or max(map(abs, x)) > 1e6:
            y[k + 1:], outs["u"][k + 1:], t[k + 1:] = np.nan, np.nan, np.arange(k + 1, n) * h
            break  # diverged: the measures see the NaN (as run_closed_loop marks it)
        applied = plant.apply([out["u"]])
        try:
            x = _advance(plant, x, applied, previous, h, float(sc.latency), k, 1)
        except (OverflowError, ValueError, ZeroDivisionError):
            x = [math.nan] * len(x)
        previous = applied
    return Trajectory(h, t, y, ins, outs, {}, np.zeros(n, dtype=int), ["ref0"])


def _symbolic_plant(model, sc):
    """The model's own plant as the SIL simulates it: its sensors and, when the model declares
    an I/O map, its actuators (PWM, limits) as the embedded controllers meet them (the NMPC
    reads the true state, not the sensors)."""
    from host_tools.sil.plants import SymbolicPlant
    from lnoc_codegen.api import compose

    return SymbolicPlant(model, compose(model), substeps=sc.substeps, noise=0.0)
