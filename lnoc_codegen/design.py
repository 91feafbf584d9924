"""Design-time checks: the continuous-time conditions of the thesis, and what
survives sampling at h with the chosen discretisation.

- closed-loop error polynomial of (3.14), sum_j v_j s^j / kappa: Hurwitz for
  rho in 1..4 (Theorem 2).  Its roots scale as 1/T, so under explicit Euler at
  step h (z = 1 + h s) it is stable only for T above a bound T_min; the check
  prints T_min.  This is what the thesis's DC-motor setting T = h misses.
- sliding polynomial sum alpha_j s^j (3.7): Hurwitz, and its Euler image.
- auxiliary s-dynamics s' = -lambda s (3.10): |1 - h lambda| < 1.
- differentiator (3.16): its z2 can change by at most 1.1 C per second, so it
  cannot follow an output whose second derivative exceeds 1.1 C; the check
  compares with the reference's peak |y_d''| (the plant's own motion may
  need more).

Continuous-time failures are errors (nothing is emitted); discrete-time ones
are warnings.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from lnoc_codegen.model import Differentiator, LnocLaw, LnocModel, Setpoint, t
from lnoc_codegen.symbolic import error_polynomial


@dataclass
class Finding:
    level: str  # "error", "warning", "info"
    what: str
    message: str


@dataclass
class DesignReport:
    poles: dict = field(default_factory=dict)  # name -> {"continuous": [...], "discrete_abs": [...]}
    findings: list[Finding] = field(default_factory=list)

    def warn(self, what, msg):
        self.findings.append(Finding("warning", what, msg))

    def error(self, what, msg):
        self.findings.append(Finding("error", what, msg))

    def info(self, what, msg):
        self.findings.append(Finding("info", what, msg))

    @property
    def ok(self) -> bool:
        return not any(f.level == "error" for f in self.findings)

    def to_dict(self) -> dict:
        return {"poles": self.poles, "findings": [f.__dict__ for f in self.findings], "ok": self.ok}

    def text(self) -> str:
        lines = []
        for name, p in self.poles.items():
            cont = ", ".join(_c(z) for z in p["continuous"])
            disc = ", ".join(f"{a:.4f}" for a in p["discrete_abs"])
            lines.append(f"  {name}: s = {cont}; |z| {p.get('sampling', 'under Euler')} at h = {disc}")
        for f in self.findings:
            lines.append(f"  {f.level.upper()}: {f.what}: {f.message}")
        return "\n".join(lines)


def _c(z: complex) -> str:
    z = complex(z)
    return f"{z.real:.4g}" if abs(z.imag) < 1e-12 else f"{z.real:.4g}{z.imag:+.4g}j"


def _add_poles(rep: DesignReport, name: str, coeffs, h: float) -> np.ndarray:
    roots = np.roots(coeffs) if len(coeffs) > 1 else np.array([])
    rep.poles[name] = {"continuous": [complex(r) for r in roots], "discrete_abs": [abs(1 + h * r) for r in roots]}
    return roots


def check(model: LnocModel) -> DesignReport:
    """The design-time checks of the model's family (validating it first)."""
    from lnoc_codegen.families import family_of

    family = family_of(model)
    return family.check(model, family.validate(model))


def check_common(model: LnocModel, rho: int) -> DesignReport:
    """What every family shares: the law's error polynomial under sampling and the
    differentiator's reach."""
    rep = DesignReport()
    h = float(model.h)
    if isinstance(model.law, LnocLaw):  # (3.14) and (2.26) share the error polynomial
        T = float(model.law.T)
        roots = _add_poles(rep, "error dynamics (3.14)", error_polynomial(rho, T), h)
        if np.any(roots.real >= 0):
            rep.error("law.T", f"the error polynomial of (3.14) is not Hurwitz for rho = {rho}")
        mu = roots * T  # roots of the T = 1 polynomial
        ratio = float(np.min(-2 * mu.real / np.abs(mu) ** 2))
        t_min = h / ratio
        worst = max(abs(1 + h * r) for r in roots)
        if worst >= 1:
            rep.warn("law.T", f"T = {T:g} s with h = {h:g} s: the sampled error dynamics have |z| = {worst:.3f} >= 1, "
                              f"so the unsaturated law is unstable under sampling; it needs T > {t_min:.4g} s "
                              f"(T/h > {1 / ratio:.3f}); with saturation the loop becomes a relay and chatters")
        else:
            rep.info("law.T", f"T = {T:g} s is above the sampling bound T_min = {t_min:.4g} s (max |z| = {worst:.3f})")
    setpoint = model.reference if isinstance(model.reference, Setpoint) else None
    if setpoint is not None:
        from lnoc_codegen.blocks import prefilter

        rise = prefilter.rise_time(rho, setpoint.bandwidth)
        rep.info("reference.bandwidth", f"setpoint in [{setpoint.lo:g}, {setpoint.hi:g}] through the prefilter "
                                        f"(omega / (s + omega))^{rho}, omega = {setpoint.bandwidth:g} rad/s: "
                                        f"10-90 % rise time {rise:.4g} s")
    for j, src in model.derivatives.items():
        if isinstance(src, Differentiator):
            if setpoint is not None:
                from lnoc_codegen.blocks import prefilter

                peak = prefilter.peak_derivative(rho, setpoint.bandwidth, setpoint.hi - setpoint.lo,
                                                 min(2, rho))
            else:
                peak = _peak_second_derivative(model.reference)
            if peak > 1.1 * src.C:
                rep.warn(f"derivatives[{j}].C",
                         f"the reference's |y_d''| reaches {peak:.4g} but the differentiator's z2 can change by at "
                         f"most 1.1 C = {1.1 * src.C:.4g} per second: it cannot follow; use C > {peak / 1.1:.4g}")
            if src.scheme == "euler":
                rep.info(f"derivatives[{j}].scheme", f"explicit Euler chatters with amplitude ~1.1 C h = "
                                                     f"{1.1 * src.C * h:.3g} in the estimate; 'implicit' does not")
    return rep


def check_sliding(rep: DesignReport, alpha, lam, h: float) -> None:
    """The sliding polynomial (3.7) and the auxiliary s-dynamics (3.10) (chapters 3 and 4)."""
    if len(alpha) > 1:
        roots = _add_poles(rep, "sliding polynomial (3.7)", [float(c) for c in reversed(alpha)], h)
        if np.any(roots.real >= 0):
            rep.error("aux.alpha", "sum alpha_j s^j is not Hurwitz")
        elif max(abs(1 + h * r) for r in roots) >= 1:
            rep.warn("aux.alpha", "the sliding polynomial is unstable under Euler at h")
    lam = float(lam)
    rep.poles["auxiliary s-dynamics (3.10)"] = {"continuous": [complex(-lam)], "discrete_abs": [abs(1 - h * lam)]}
    if abs(1 - h * lam) >= 1:
        rep.warn("aux.lam", f"h lambda = {h * lam:g} >= 2: the auxiliary system's s-dynamics are unstable under Euler")


def check_state_aux(rep: DesignReport, Kx, h: float) -> None:
    """The observer rows of (2.23): x~' = -Kx x~ + ..., |1 - h Kx| < 1 under Euler."""
    ks = [float(k) for k in Kx]
    rep.poles["state estimate rows (2.23)"] = {"continuous": [complex(-k) for k in ks],
                                                "discrete_abs": [abs(1 - h * k) for k in ks]}
    bad = [i for i, k in enumerate(ks) if abs(1 - h * k) >= 1]
    if bad:
        rep.warn(f"aux.Kx[{bad[0]}]", f"h Kx = {h * ks[bad[0]]:g} >= 2: the estimate rows are unstable under Euler")


def _peak_second_derivative(reference, horizon: float = 20.0) -> float:
    d2 = sp.lambdify(t, sp.diff(sp.sympify(reference), t, 2), "numpy")
    ts = np.linspace(0.0, horizon, 20001)
    vals = np.broadcast_to(np.asarray(d2(ts), dtype=float), ts.shape)
    return float(np.max(np.abs(vals)))


def learning_margin(program, inputs: list[dict], outputs: dict) -> list[dict]:
    """Explicit Euler of a learning loop (e' = -d e + phi^T W~, W~' = -K phi e)
    is stable only while h K ||phi||^2 < d (the product of its two roots is
    1 - h d + h^2 K ||phi||^2).  Evaluated along a simulated trajectory."""
    out = []
    for label, energy, damping in program.learning:
        syms = sorted(energy.free_symbols, key=str)
        fn = sp.lambdify(syms, energy, "math")
        names = {str(s) for s in syms}
        values = []
        for k, meas in enumerate(inputs):
            env = dict(meas)
            env.update({n: float(outputs[n][k]) for n in names if n in outputs})
            try:
                values.append(float(fn(*[env[str(s)] for s in syms])))
            except KeyError:
                break
        vals = np.asarray(values)
        vals = vals[np.isfinite(vals)]
        if vals.size:
            ratio = vals / damping
            out.append({"loop": label, "max_ratio": float(ratio.max()), "fraction_over": float(np.mean(ratio >= 1.0)),
                        "damping": damping})
    return out


def learning_advice(margins: list[dict], scheme: str) -> list[Finding]:
    """Where the sampled learning loop's gain passes its explicit-Euler bound: a warning advising
    scheme='implicit' under scheme='euler'; under 'implicit' (backward Euler, unconditionally
    stable: docs/discretisation.md) an information that says so, with no advice to follow."""
    found = []
    for m in margins:
        if m["max_ratio"] >= 1.0:
            where = (f"h K ||phi||^2 reaches {m['max_ratio']:.3g} x its damping {m['damping']:g} "
                     f"({100 * m['fraction_over']:.1f} % of the run)")
            if scheme == "euler":
                found.append(Finding("warning", f"learning loop {m['loop']}",
                                     f"{where}: explicit Euler is unstable there; use scheme='implicit'"))
            else:
                found.append(Finding("info", f"learning loop {m['loop']}",
                                     f"{where}: explicit Euler would be unstable there; the {scheme} scheme this "
                                     f"model uses has no such bound (docs/discretisation.md)"))
    return found


def check_robust(rep: DesignReport, robust, estimates: dict, h: float, damping, sup_phi: dict | None = None) -> None:
    """The bound each robustness modification of aux.robust guarantees (docs/robust-learning.md).

    estimates: name -> (initial value or list, gain, learnt); damping: lambda of the
    s-dynamics (one number) or Kx per row (state feedback); sup_phi: name -> a bound
    of |phi| where the model fixes one (a constant basis function, times the
    saturation for an input gain), for the e-modification's numbers.  Nothing is
    reported for a model without aux.robust."""
    if robust is None:
        return
    learnt = {k: v for k, v in estimates.items() if v[2]}
    bounds = declared_bounds(robust, estimates)
    if robust.box:
        rep.info("aux.robust.box", "parameter projection onto the box: "
                 + ", ".join(f"{k} in [{lo:g}, {hi:g}]" for k, (lo, hi) in sorted(robust_box(robust).items()))
                 + " at every sample (a clamp after each update, two comparisons an estimate)")
    if robust.ball is not None:
        rep.info("aux.robust.ball", f"parameter projection onto the ball: ||W - W0|| <= {float(robust.ball):g} over "
                 f"{', '.join(sorted(learnt))} at every sample (a square root and a division only when outside)")
    sigma, nu = float(robust.sigma), float(robust.e_mod)
    gains = sorted({float(v[1]) for v in learnt.values()})
    if sigma > 0:
        taus = [1.0 / (k * sigma) for k in gains if k > 0]
        rep.info("aux.robust.sigma", f"sigma-modification sigma = {sigma:g}: |W - W0| <= max(|W(0) - W0|, "
                 f"sup |s phi| / sigma) for every estimate, whatever the excitation; it forgets towards W0 with time "
                 f"constant 1/(K sigma) = {_span(taus)} s (and an estimate settles short of the true value by a "
                 f"fraction that grows as the excitation falls)")
    if nu > 0:
        known = {k: v / nu for k, v in sorted((sup_phi or {}).items()) if k in learnt and v is not None}
        rep.info("aux.robust.e_mod", f"e-modification nu = {nu:g}: |W - W0| <= max(|W(0) - W0|, sup |phi| / nu) "
                 f"for every estimate, bounded whenever the regressor is; the leakage vanishes with s"
                 + ("; here " + ", ".join(f"|{k} - W0| <= {b:.4g}" for k, b in known.items()) if known else ""))
    dz = robust.dead_zone
    deltas = [float(d) for d in dz] if isinstance(dz, (list, tuple)) else [float(dz)]
    if any(d > 0 for d in deltas):
        damp = list(damping) if isinstance(damping, (list, tuple)) else [float(damping)] * len(deltas)
        stop = [d * l for d, l in zip(deltas if len(deltas) > 1 else deltas * len(damp), damp)]
        rep.info("aux.robust.dead_zone", f"dead zone delta = {_span(deltas)}: no adaptation while |s| <= delta, so a "
                 f"disturbance of the learning error below lambda delta = {_span(stop)} causes no drift; s is "
                 f"left anywhere within +-delta")
    for name, (lo, hi) in sorted(robust_box(robust).items()):
        init = learnt[name][0] if name in learnt else []
        outside = [v for v in (init if isinstance(init, (list, tuple)) else [init]) if not lo <= v <= hi]
        if outside:
            rep.warn(f"aux.robust.box[{name}]", f"the initial estimate {outside[0]:g} is outside [{lo:g}, {hi:g}]: "
                     f"the first update projects it onto the box")
    if robust.ball is not None:
        nominal = {(k.name if isinstance(k, sp.Symbol) else str(k)): v for k, v in (robust.nominal or {}).items()}
        dist = math.sqrt(sum((float(v[0]) - float(nominal.get(k, v[0]))) ** 2 for k, v in learnt.items()
                             if not isinstance(v[0], (list, tuple))))
        if dist > float(robust.ball):
            rep.warn("aux.robust.ball", f"the initial estimates are {dist:.4g} from the nominal values, outside the "
                     f"ball of radius {float(robust.ball):g}: the first update projects them onto it")
    free = sorted(k for k in learnt if k not in bounds)
    if free and (sigma > 0 or nu > 0):
        rep.info("aux.robust", f"no hard bound on {', '.join(free)}: only the leakage's, as far as s phi stays bounded")
    elif free:
        rep.warn("aux.robust", f"nothing bounds {', '.join(free)}: a dead zone alone does not stop a drift driven by "
                 f"errors beyond it; add a box, a ball or a leakage (sigma or e_mod)")


def robust_box(robust) -> dict:
    """aux.robust.box with names as strings and bounds as floats."""
    return {(k.name if isinstance(k, sp.Symbol) else str(k)): (float(v[0]), float(v[1]))
            for k, v in (robust.box or {}).items()} if robust is not None else {}


def declared_bounds(robust, estimates: dict) -> dict:
    """name -> (lo, hi) that the projections of aux.robust guarantee for each learnt
    estimate at every sample: the box, and the ball's W0 +- M0 per element (intersected).
    Estimates without either are left out.  estimates: name -> (initial, gain, learnt)."""
    if robust is None:
        return {}
    out = dict(robust_box(robust))
    if robust.ball is not None:
        M0 = float(robust.ball)
        nominal = {(k.name if isinstance(k, sp.Symbol) else str(k)): v for k, v in (robust.nominal or {}).items()}
        for name, (init, _, on) in estimates.items():
            if not on or isinstance(init, (list, tuple)):
                continue
            c = float(nominal.get(name, init))
            lo, hi = out.get(name, (-math.inf, math.inf))
            out[name] = (max(lo, c - M0), min(hi, c + M0))
    return out


def _span(values) -> str:
    values = sorted(values)
    return f"{values[0]:.4g}" if values[0] == values[-1] else f"{values[0]:.4g} .. {values[-1]:.4g}"


def estimate_bounds(model: LnocModel) -> dict:
    """declared_bounds of a model: name -> (lo, hi) that its aux.robust guarantees."""
    from lnoc_codegen.families import family_of

    family = family_of(model)
    facts = family.validate(model)
    robust = getattr(model.aux, "robust", None)
    if robust is None or not isinstance(model.law, LnocLaw):
        return {}
    return declared_bounds(robust, family.estimate_table(model, facts))
