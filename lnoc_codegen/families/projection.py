"""Chapter 6: the adaptive projection neural network (6.9) for a redundant manipulator, and
the nominal one (6.8), as one StepProgram (lnoc_codegen/manipulator.py is the model).

Inputs: the joint angles theta_0..theta_{n-1} (rad) and the measured end-effector position
r_0..r_2 (m; Remark 5).  Blocks, in order:

  reference   r_d(t), r_d'(t) on phases, and the exciting signal rho(t) of (6.9d)
  kinematics  s_i, c_i = sin, cos theta_i and the rotations R_i along the chain; their columns
              are the g_j(theta) of f = const + sum p_j g_j (lnoc_codegen/kinematics.py)
  learning    backward Euler of (6.9c) on the step's displacement (blocks/projection_net.py)
  jacobian    J^ = W^ phi(theta) (Property 1), factored: J[:, q] = z_q x w_q
  network     the projection iteration (or explicit Euler of (6.9a,b)): u-check, lambda
  output      u = P_Omega(u-check + rho), the joint-velocity command

States: lambda (and u-check for the "euler" scheme), the last g_j and r (for the displacement)
and the estimates W_<param> (estimate=True).
"""
from __future__ import annotations

import math

import numpy as np
import sympy as sp

from lnoc_codegen import __version__, design, ir, kinematics
from lnoc_codegen.blocks import projection_net as net
from lnoc_codegen.blocks import reference
from lnoc_codegen.blocks.common import num, real
from lnoc_codegen.errors import ModelError
from lnoc_codegen.families.common import finish, order_states
from lnoc_codegen.manipulator import EXCITATIONS, SCHEMES, ManipulatorModel
from lnoc_codegen.model import t
from lnoc_codegen.names import check_c_identifier
from lnoc_codegen.symbolic import ReferenceError_, reference_derivatives, reference_derivatives_multi
from lnoc_codegen.validate import Facts

NAME = "projection"
AUX_TYPES = ()
M_TASK = 3  # the end-effector position
# the exciting signal of (6.9d): with f_q = NOISE_HZ sqrt(q), q the primes (4.2, 5.2, 6.7 Hz, ...),
# joint i gets sigma sqrt(2) sin(2 pi f t) of the (i // 2)-th frequency, joint i + 1 its cos: n
# linearly independent sinusoids (persistently exciting), zero mean, deviation sigma, from n / 2
# phases (each phase's sin and cos are computed together); fast, so that the position ripple
# they leave (~ |J| sigma / (2 pi f)) stays small
NOISE_PRIMES = (2, 3, 5, 7, 11, 13, 17, 19, 23)
NOISE_HZ = 3


# -- validation --------------------------------------------------------------------------


def _number(field: str, v, fix: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ModelError(field, f"{v!r} is not a finite number", fix)
    return float(v)


def _positive(field: str, v, fix: str) -> float:
    v = _number(field, v, fix)
    if v <= 0:
        raise ModelError(field, f"{v:g} must be > 0", fix)
    return v


def _vector(field: str, v, n: int, fix: str) -> list[float]:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise ModelError(field, f"{v!r} is not a list of {n} numbers, one per joint", fix)
    return [_number(f"{field}[{i}]", x, fix) for i, x in enumerate(v)]


def _dh_entry(field: str, v, params: dict):
    if isinstance(v, str):
        if v not in params:
            raise ModelError(field, f"names {v!r}, which is not in params", f"add {v!r}: VALUE to params")
        return sp.Symbol(v, real=True)
    return _number(field, v, "give a number (m) or the name of a parameter")


def dh_table(model: ManipulatorModel) -> list[tuple]:
    """The D-H rows as (a, alpha, d) with the parameters as symbols; checked."""
    if not isinstance(model.dh, (list, tuple)) or len(model.dh) <= M_TASK:
        raise ModelError("dh", f"has {len(model.dh) if isinstance(model.dh, (list, tuple)) else 0} rows: a "
                         f"redundant arm needs more joints than the task's {M_TASK} coordinates",
                         "give one (a, alpha, d) row per joint, at least 4")
    rows = []
    for i, row in enumerate(model.dh):
        if not isinstance(row, (list, tuple)) or len(row) != len(kinematics.DH_COLUMNS):
            raise ModelError(f"dh[{i}]", f"{row!r} has {len(row) if isinstance(row, (list, tuple)) else 1} "
                             f"columns, not 3", "write each row as (a, alpha, d); theta_i is the joint variable")
        a = _dh_entry(f"dh[{i}].a", row[0], model.params)
        alpha = _number(f"dh[{i}].alpha", row[1], "give the twist angle in rad (a number)")
        d = _dh_entry(f"dh[{i}].d", row[2], model.params)
        rows.append((a, alpha, d))
    return rows


def validate(model: ManipulatorModel) -> Facts:
    """Every check of a manipulator model; ModelError naming the field and the fix."""
    if not isinstance(model, ManipulatorModel):
        raise ModelError("model", f"{type(model).__name__} is not a ManipulatorModel", "build a ManipulatorModel")
    check_c_identifier("name", model.name, "puma_minnorm", lower=True)
    h = _positive("h", model.h, "give the step in s, e.g. 0.01")
    if not isinstance(model.params, dict):
        raise ModelError("params", f"{model.params!r} is not a dict", "give {name: value in m}")
    for k, v in model.params.items():
        _number(f"params.{k}", v, "give the parameter's true value in m")
    rows = dh_table(model)
    n = len(rows)
    unknown = _validate_unknown(model, rows)
    _vector("theta0", model.theta0, n, "give theta(0) in rad, one per joint")
    lo = _vector("qdot_min", model.qdot_min, n, "give eta^- in rad/s")
    hi = _vector("qdot_max", model.qdot_max, n, "give eta^+ in rad/s")
    for i in range(n):
        if not lo[i] < 0 < hi[i]:
            raise ModelError(f"qdot_min[{i}]", f"the velocity box [{lo[i]:g}, {hi[i]:g}] must hold 0",
                             "give qdot_min < 0 < qdot_max (the arm must be able to stop)")
    _validate_limits(model, n)
    _validate_network(model, h)
    if model.A is not None:
        for i, a in enumerate(_vector("A", model.A, n, "give the diagonal of A, positive")):
            _positive(f"A[{i}]", a, "A must be positive definite: every diagonal entry > 0")
    if model.lambda0 is not None:
        _vector("lambda0", model.lambda0, M_TASK, "give lambda(0), three numbers")
    path = _validate_path(model)
    kin = linear_of(model, rows)
    return Facts(family=NAME, rho=1, n=n, m=M_TASK, data={"kin": kin, "unknown": unknown, "path": path})


def _validate_unknown(model, rows) -> list[str]:
    if not isinstance(model.unknown, (list, tuple)) or not model.unknown:
        raise ModelError("unknown", f"{model.unknown!r} names no parameter", "list the learnt parameters, e.g. ['a2']")
    used = {str(e) for r in rows for e in (r[0], r[2]) if isinstance(e, sp.Symbol)}
    for name in model.unknown:
        if name not in used:
            raise ModelError("unknown", f"{name!r} is not an a or d of the D-H table",
                             f"learn parameters of the table: {sorted(used)}")
    if not isinstance(model.nominal, dict):
        raise ModelError("nominal", f"{model.nominal!r} is not a dict", "give {name: initial estimate}")
    for name in model.unknown:
        if name not in model.nominal:
            raise ModelError(f"nominal.{name}", "is missing", f"give the nominal value of {name} (Remark 9)")
        _number(f"nominal.{name}", model.nominal[name], "give the initial estimate in m")
    return list(model.unknown)


def _validate_limits(model, n: int) -> None:
    if model.theta_limits is None:
        return
    if not isinstance(model.theta_limits, (list, tuple)) or len(model.theta_limits) != n:
        raise ModelError("theta_limits", f"is not {n} (lo, hi) pairs", "give one (lo, hi) pair per joint, in rad")
    for i, pair in enumerate(model.theta_limits):
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise ModelError(f"theta_limits[{i}]", f"{pair!r} is not (lo, hi)", "give (lo, hi) in rad")
        lo = _number(f"theta_limits[{i}]", pair[0], "give (lo, hi) in rad")
        hi = _number(f"theta_limits[{i}]", pair[1], "give (lo, hi) in rad")
        if lo > hi:
            raise ModelError(f"theta_limits[{i}]", f"lower {lo:g} > upper {hi:g}", "give (lo, hi) with lo <= hi")
        if not lo <= model.theta0[i] <= hi:
            raise ModelError(f"theta_limits[{i}]", f"theta0[{i}] = {model.theta0[i]:g} is outside [{lo:g}, {hi:g}]",
                             "start the arm inside its joint limits")
    _positive("k_limit", model.k_limit, "give the gain of Remark 3, k > 0")


def _validate_network(model, h: float) -> None:
    _positive("zeta", model.zeta, "give zeta > 0 (Remark 2)")
    if model.zeta * h >= 1:
        raise ModelError("zeta", f"zeta h = {model.zeta * h:g} >= 1: the sampled position loop e+ = (1 - zeta h) e "
                         "overshoots", f"give zeta < {1 / h:g} (1/h)")
    g = _number("gamma", model.gamma, "give gamma >= 0 (0: minimum velocity norm)")
    if g < 0:
        raise ModelError("gamma", f"{g:g} < 0", "give gamma >= 0 (Remark 1: gamma > 0 for repetitive motion)")
    eps = _positive("epsilon", model.epsilon, "give the network's time constant in s, e.g. 1e-4")
    if model.scheme not in SCHEMES:
        raise ModelError("scheme", f"unknown {model.scheme!r}", f"use one of {', '.join(SCHEMES)}")
    if model.scheme == "euler":
        alpha_max = euler_alpha_max(model)
        if h / eps >= alpha_max:
            raise ModelError("epsilon", f"explicit Euler of (6.9) at h = {h:g} s needs h / epsilon < {alpha_max:.3g}, "
                             f"it is {h / eps:.3g}", f"give epsilon > {h / alpha_max:.3g} s, h < {eps * alpha_max:.3g} s, "
                             "or scheme='iteration'")
    else:
        sweeps = model.iterations
        if isinstance(sweeps, bool) or not isinstance(sweeps, int) or not 1 <= sweeps <= 20:
            raise ModelError("iterations", f"{model.iterations!r} is not an integer in 1..20",
                             "give the sweeps per step, e.g. 2")
        w = _number("relax", model.relax, "give the relaxation in (0, 2), e.g. 1")
        if not 0 < w < 2:
            raise ModelError("relax", f"{w:g} is outside (0, 2): the projection iteration diverges",
                             "give a relaxation in (0, 2), e.g. 1")
        _positive("delta", model.delta, "give the preconditioner's regularisation, e.g. 1e-6")
    _positive("nu", model.nu, "give the learning gain nu > 0")
    s = _number("sigma", model.sigma, "give the excitation's deviation in rad/s, e.g. 0.01")
    if s < 0:
        raise ModelError("sigma", f"{s:g} < 0", "give sigma >= 0")
    if model.excitation not in EXCITATIONS:
        raise ModelError("excitation", f"unknown {model.excitation!r}", f"use one of {', '.join(EXCITATIONS)}")


def _validate_path(model):
    if not isinstance(model.path, (list, tuple)) or len(model.path) != M_TASK:
        raise ModelError("path", f"is not {M_TASK} expressions", "give r_d(t) as [x(t), y(t), z(t)]")
    try:
        # numeric constants as floats (sqrt(3) of (6.17) would otherwise be a sqrt call each step)
        exprs = [sp.N(sp.sympify(e), 17) for e in model.path]
        return reference_derivatives_multi(exprs, 1, float(model.h), real("k"))
    except ReferenceError_ as exc:
        raise ModelError("path", str(exc), "give smooth expressions in t (lnoc_codegen.model.t)") from None


# -- the explicit-Euler bound ----------------------------------------------------------------


def network_matrix(A, J) -> np.ndarray:
    """(6.9a,b) linearised with no bound active: eps z' = M z, z = (u, lambda)."""
    m = J.shape[0]
    return np.block([[-np.diag(A), J.T], [-J, np.zeros((m, m))]])


def alpha_max_of(M: np.ndarray) -> float:
    """The largest alpha with |1 + alpha mu| < 1 for every eigenvalue mu of M (Re mu < 0)."""
    mu = np.linalg.eigvals(M)
    mu = mu[np.abs(mu) > 1e-12]
    return float(np.min(-2 * mu.real / np.abs(mu) ** 2))


def euler_alpha_max(model: ManipulatorModel, theta=None) -> float:
    """h / eps below which explicit Euler of (6.9a,b) is stable at theta (default theta(0)),
    with the true Jacobian and the initial estimates' (the smaller)."""
    kin = linear_of(model, dh_table(model))
    th = model.theta0 if theta is None else theta
    out = []
    for values in (model.params, model.nominal):
        J = jacobian_numeric(kin, {sp.Symbol(p, real=True): float(values[p]) for p in model.unknown})(th)
        out.append(alpha_max_of(network_matrix(np.array(model.weights()), J)))
    return min(out)


def linear_of(model: ManipulatorModel, rows) -> kinematics.LinearKinematics:
    """The table's kinematics split by the learnt parameters (the known ones given values)."""
    return kinematics.linear_kinematics(rows, [sp.Symbol(p, real=True) for p in model.unknown],
                                        {sp.Symbol(k, real=True): float(v) for k, v in model.params.items()
                                         if k not in model.unknown})


def jacobian_numeric(kin, values: dict):
    """A numpy function theta -> J with the parameters at `values`."""
    expr = kin.Jc + sum((values[p] * G for p, G in zip(kin.params, kin.G)), sp.zeros(*kin.Jc.shape))
    return kinematics.numeric(expr, kin.n)


# -- the program ---------------------------------------------------------------------------


def programs(model: ManipulatorModel) -> list[ir.StepProgram]:
    return [program(model, validate(model))]


def _reference(model, facts, k):
    """r_d, r_d' (ref0_i, ref1_i) and rho_i, on phases; returns (block, rd, rd', rho, phases)."""
    derivs, ph = facts.data["path"]
    phases = [two_level_phase(f"phase{i}", sym, w, model.h) for i, (sym, w) in enumerate(ph)]
    n = facts.n
    rho = [0] * n
    if model.adaptive and model.sigma > 0:
        amp = sp.Float(model.sigma * math.sqrt(2.0), 17)
        w = [2 * sp.pi * NOISE_HZ * sp.sqrt(NOISE_PRIMES[(i // 2) % len(NOISE_PRIMES)]) for i in range(n)]
        exprs = sp.Matrix([amp * (sp.cos if i % 2 else sp.sin)(w[i] * t) for i in range(n)])
        noise = reference_derivatives(exprs, 0, model.h, k)
        rename = {sym: real(f"theta_x{i}") for i, (sym, _) in enumerate(noise.phases)}
        phases += [two_level_phase(f"phase_x{i}", rename[sym], w, model.h) for i, (sym, w) in enumerate(noise.phases)]
        rho = [e.xreplace(rename) for e in noise.derivatives[0]]
    block, refs = reference.build_vector(derivs, phases)
    rho = [block.assign(real(f"rho_{i}"), reference.on_tables(e, phases)) if e != 0 else 0
           for i, e in enumerate(rho)]
    return block, [r[0] for r in refs], [r[1] for r in refs], rho, phases


def two_level_phase(name: str, symbol, omega, h: float) -> ir.Phase:
    """A 2**-32-turn phase on the shared two-level tables (ir.TWO_LEVEL_DOC), which the
    kinematics' sin/cos use anyway: an exact phase of (6.17) at 100 Hz would bring its own
    1000-entry table, 4 KB of flash the UNO does not have beside this step."""
    s_, c_ = real(f"sin_{symbol.name}"), real(f"cos_{symbol.name}")
    return ir.Phase(name, symbol, ir.phase_increment(float(omega), h), float(omega), ir.TURN, s_, c_, two_level=True)


def program(model: ManipulatorModel, facts: Facts) -> ir.StepProgram:
    """The step of the network (the module doc lists its blocks)."""
    n, m = facts.n, M_TASK
    k = real("k")
    theta = [real(f"theta_{i}") for i in range(n)]
    r_meas = [real(f"r_{i}") for i in range(m)]
    inputs = [ir.Signal(f"theta_{i}", theta[i], f"joint angle {i + 1}", "rad") for i in range(n)]
    inputs += [ir.Signal(f"r_{i}", r_meas[i], f"measured end-effector position, axis {i}", "m") for i in range(m)]
    rblock, rd, rd1, rho, phases = _reference(model, facts, k)

    kblock = ir.Block("kinematics", "sin, cos of the joint angles; the frames' rotations R_i along the chain")
    sn = [kblock.assign(real(f"s_{i}"), sp.sin(theta[i])) for i in range(n)]
    cs = [kblock.assign(real(f"c_{i}"), sp.cos(theta[i])) for i in range(n)]
    frames, jac = kinematics.Lazy(), kinematics.Lazy()
    R = kinematics.rotation_chain(dh_table(model), sn, cs, frames)
    terms = kinematics.chain_terms(dh_table(model), R)
    unknown = [sp.Symbol(name, real=True) for name in facts.data["unknown"]]
    g_now = [[sum(tm.vector[r] for tm in terms if tm.value == pj) for r in range(m)] for pj in unknown]
    states, blocks = [], [rblock, kblock]
    p_use = [num(model.nominal[name]) for name in facts.data["unknown"]]
    if model.adaptive:
        lblock, p_use, lstates = _learning(model, facts, g_now, r_meas, k)
        states += lstates
        blocks.append(lblock)
    known = {sp.Symbol(k_, real=True): num(v) for k_, v in model.params.items()}
    J = kinematics.chain_jacobian(R, terms, {**known, **dict(zip(unknown, p_use))}, jac, n)
    jblock = ir.Block("jacobian", "J^ = [z_q x w_q], w_q = sum of p^ v over the terms joint q carries "
                                  "(Property 1, J = W phi, factored along the chain)")
    jac.emit(jblock.assign, list(J))
    learnt_from = [e for row in g_now for e in row] if model.adaptive else []
    frames.emit(kblock.assign, [e for _, e in jblock.assigns] + learnt_from)
    blocks.append(jblock)

    null = model.excitation == "null"
    nblock = ir.Block("network", f"the projection network, scheme {model.scheme}")
    lo, hi = net.joint_bounds(nblock, theta, model.qdot_min, model.qdot_max, model.theta_limits, model.k_limit)
    u_check, nstates = _network(model, facts, nblock, J, theta, (lo, hi), rd, rd1, r_meas, rho if null else None)
    states += nstates
    blocks.append(nblock)

    oblock = ir.Block("output", "u = P_Omega(u-check + rho) (6.9d), within the joint-velocity bounds")
    u_raw = [oblock.assign(real(f"u_raw_{i}"), u_check[i] + (0 if null else rho[i])) for i in range(n)]
    u = [oblock.assign(real(f"u_{i}"), net.clip(u_raw[i], lo[i], hi[i])) for i in range(n)]
    blocks.append(oblock)

    outputs = [ir.Signal(f"u_{i}", u[i], f"joint velocity command {i + 1}", "rad/s") for i in range(n)]
    outputs += [ir.Signal(f"u_raw_{i}", u_raw[i], f"u-check + rho, joint {i + 1}", "rad/s") for i in range(n)]
    outputs += [ir.Signal(f"ref0_{i}", rd[i], f"r_d, axis {i}", "m") for i in range(m)]
    outputs += [ir.Signal(f"ref1_{i}", rd1[i], f"r_d', axis {i}", "m/s") for i in range(m)]
    prog = ir.StepProgram(
        name=model.name, h=float(model.h), inputs=inputs, outputs=outputs, states=order_states(states), phases=phases,
        blocks=blocks, tick=k, u_max=float(max(max(map(abs, model.qdot_min)), max(map(abs, model.qdot_max)))),
        meta={"model": model.name, "hash": model.fingerprint(), "version": __version__, "rho": 1,
              "law": "projection network (6.9)" if model.adaptive else "nominal projection network (6.8)",
              "family": NAME, "u": [f"u_{i}" for i in range(n)], "u_raw": [f"u_raw_{i}" for i in range(n)],
              "ref0": [f"ref0_{i}" for i in range(m)], "scheme": model.scheme},
    )
    return finish(prog)


def outlier_bound(model) -> float:
    """The largest end-effector displacement a step can make: h max|qdot| times the arm's
    reach (the sum of |a_i| and |d_i|, nominal values for the learnt ones), as a bound of
    the learning's prediction error |Phi p - y| (blocks/projection_net.learning)."""
    values = {**model.params, **model.nominal}
    reach = sum(abs(float(values[e])) if isinstance(e, str) else abs(float(e))
                for row in model.dh for e in (row[0], row[2]))
    speed = max(max(map(abs, model.qdot_min)), max(map(abs, model.qdot_max)))
    return float(model.h) * speed * reach


def _learning(model, facts, g_now, r_meas, k):
    """The learning block: g_now[j] = g_j(theta_k) (expressions of the kinematics block)."""
    kin, unknown, m = facts.data["kin"], facts.data["unknown"], M_TASK
    g0 = [kinematics.numeric(gj, kin.n)(model.theta0).ravel() for gj in kin.g]
    states = []
    lblock = ir.Block("learning", "backward Euler of (6.9c) on the step's displacement: "
                                  "p+ = p - Phi^T ((h/nu) I + Phi Phi^T)^-1 (Phi p - (r_k - r_{k-1}))")
    gprev = [[real(f"gprev{j}_{r}") for r in range(m)] for j in range(len(unknown))]
    rprev = [real(f"rprev_{r}") for r in range(m)]
    dg = [[lblock.assign(real(f"dg{j}_{r}"), g_now[j][r] - gprev[j][r]) for r in range(m)] for j in range(len(unknown))]
    y = [lblock.assign(real(f"dr_{r}"), r_meas[r] - rprev[r]) for r in range(m)]
    gate = lblock.assign(real("learn_gate"), sp.Piecewise((0, k < 0.5), (1, True)))
    p = [real(f"W_{name}") for name in unknown]
    p_next = net.learning(lblock, dg, y, p, float(model.h), float(model.nu), gate, outlier_bound(model))
    for j in range(len(unknown)):
        for r in range(m):
            lblock.updates.append((gprev[j][r], g_now[j][r]))
            states.append(ir.State(f"gprev{j}_{r}", gprev[j][r], float(g0[j][r]), f"g_{unknown[j]} at the last step"))
    for r in range(m):
        lblock.updates.append((rprev[r], r_meas[r]))
        states.append(ir.State(f"rprev_{r}", rprev[r], 0.0, f"r_{r} at the last step"))
    for j, name in enumerate(unknown):
        lblock.updates.append((p[j], p_next[j]))
        states.append(ir.State(f"W_{name}", p[j], float(model.nominal[name]), f"estimate of {name} (W of (6.2))",
                               estimate=True))
    return lblock, p_next, states


def _network(model, facts, block, J, theta, bounds, rd, rd1, r_meas, rho_null):
    """The network's assignments into `block`, on the box `bounds` = (eta^-, eta^+) (with the
    joint limits, Remark 3's, moving with theta); rho_null: the excitation entered through the
    index's linear term (b - rho), which the QP's solution carries only in the null space of J^
    (excitation "null").  Returns (u-check, the network's states)."""
    n, m = facts.n, M_TASK
    lo, hi = bounds
    lam = [real(f"lam_{r}") for r in range(m)]
    lam0 = list(model.lambda0) if model.lambda0 is not None else [0.0] * m
    states = [ir.State(f"lam_{r}", lam[r], float(lam0[r]), f"lambda_{r} (6.9b)") for r in range(m)]
    cvec = [block.assign(real(f"c_task_{r}"), rd1[r] + num(model.zeta) * (rd[r] - r_meas[r])) for r in range(m)]
    b = [num(model.gamma) * (theta[i] - num(model.theta0[i])) for i in range(n)] if model.gamma else [0] * n
    if rho_null is not None:
        b = [b[i] - rho_null[i] for i in range(n)]
    b = [block.assign(real(f"b_{i}"), e) if e != 0 else 0 for i, e in enumerate(b)]
    A = model.weights()
    if model.scheme == "euler":
        uc = [real(f"uc_{i}") for i in range(n)]
        states += [ir.State(f"uc_{i}", uc[i], 0.0, f"u-check_{i} (6.9a)") for i in range(n)]
        uc_next, lam_next = net.euler(block, J, uc, lam, A, b, lo, hi, cvec, float(model.h) / float(model.epsilon))
        block.updates += list(zip(uc, uc_next)) + list(zip(lam, lam_next))
        return uc, states
    u, lam_next = net.iteration(block, J, lam, b, [1.0 / a for a in A], lo, hi, cvec, model.iterations,
                                float(model.relax), float(model.delta))
    block.updates += list(zip(lam, lam_next))
    return u, states


# -- the design report ---------------------------------------------------------------------


def check(model: ManipulatorModel, facts: Facts | None = None) -> design.DesignReport:
    """What survives sampling at h: the network's explicit-Euler bound for the model's epsilon,
    the iteration used instead, the learning's explicit-Euler gain, the position loop."""
    facts = facts or validate(model)
    h, eps = float(model.h), float(model.epsilon)
    rep = design.DesignReport()
    alpha = euler_alpha_max(model)
    h_need = eps * alpha
    msg = (f"explicit Euler of (6.9a,b) with epsilon = {eps:g} s is stable for h < {h_need:.3g} s "
           f"({1 / h_need:,.0f} Hz; h / epsilon < {alpha:.3g} at theta(0)); h = {h:g} s gives "
           f"h / epsilon = {h / eps:.3g}")
    if model.scheme == "euler":
        rep.info("epsilon", msg + ": the thesis's scheme runs as it is")
    else:
        rep.info("epsilon", msg + f": lnoc runs {model.iterations} sweep(s) per step of the preconditioned projection "
                 f"iteration (relaxation {model.relax:g}) that the network converges to, stable for any h "
                 "(blocks/projection_net.py)")
    kin = facts.data["kin"]
    J = jacobian_numeric(kin, {sp.Symbol(p, real=True): float(model.params[p]) for p in model.unknown})(model.theta0)
    gain = h * float(model.nu) * float(np.max(np.abs(model.qdot_max))) ** 2 * float(np.linalg.norm(J, 2)) ** 2
    if model.adaptive:
        rep.info("nu", f"explicit Euler of (6.9c) would need h nu |phi u|^2 < 2; at |u| = {np.max(model.qdot_max):g} "
                 f"rad/s it is up to {gain:.3g}: lnoc takes its backward-Euler step, stable for any nu")
    rep.poles["position error e+ = (1 - zeta h) e (Remark 2)"] = {
        "continuous": [complex(-model.zeta)], "discrete_abs": [abs(1 - model.zeta * h)]}
    svals = np.linalg.svd(J, compute_uv=False)
    rep.info("jacobian", f"singular values of J(theta(0)) = {', '.join(f'{v:.3g}' for v in svals)} m")
    return rep
