"""The sliding-mode auxiliary system (3.6)/(3.8), m = 1.

It reconstructs the top r output derivatives y^(rho-r), ..., y^(rho-1)
(r = rho is (3.8); r = 1 is the DC-motor experiment of section 3.6, built on
the differentiator's omega_e with alpha = [1]):

    y~_j  = y^_j - y_j
    s     = sum_{i<r} alpha_i y~_(rho-r+i),               alpha_(r-1) = 1   (3.7)
    y^_(rho)' = W1^ phi1 + W2^ phi2 u - sum_{i<r-1} alpha_i y~_(rho-r+i+1) - lambda s
    W1^'  = -K1 s phi1^T,   W2^' = -K2 s u phi2^T                            (3.8)

K1, K2 are per element of W1^, W2^.  Elements marked known are not adapted.

Discretisation at step h:
euler     explicit Euler of every state (the thesis).  The learning loop is stable
          only while h G < lambda, G = sum K1 phi1^2 + sum K2 (phi2 u)^2 (design.py
          checks it along the SIL trajectory).
implicit  the learning takes a backward-Euler step in s.  The updates are rank one
          in s, so with s+ the sliding variable after the step (measurements held),
          W+ = W - h K s+ phi changes the top derivative by -h^2 G s+, and
              s+ (1 + h^2 G) = s_pred,   s_pred = s after an explicit step,
          one division; y^ and W then use s+.  Stable for any learning gain.

Robustness modifications (beyond the thesis; Ioannou & Sun, Robust Adaptive
Control, ch. 8; docs/robust-learning.md), applied to every learnt element w with
gain k and regressor p (phi1_i, or phi2_i u) when the spec carries them:

    s_l   = dz(s) under euler, dz(s_pred) / (1 + h^2 G) under implicit      dead zone
    w_g   = w - h k s_l p - k t (w - w0),  t = h (sigma + e_mod |s_l|) <= 1/k_max  leakage
    w+    = w0 + min(1, M0 / ||w_g - w0||) (w_g - w0)                          ball
    w+    = min(max(w_g, lo), hi)                                              box

dz(x) = x - delta sign(x) for |x| > delta, 0 inside (the continuous dead zone).
Under implicit the dead zone keeps the scheme exact: s+ + h^2 G dz(s+) = s_pred
has the solution dz(s+) = dz(s_pred) / (1 + h^2 G), so y^ takes -h^2 G s_l as
before and the step stays unconditionally stable.  The leakage is explicit
(stable for k t < 2; validation asks h k sigma < 1, and the e-modification's t is
saturated so that k t <= 1 for every element).  The projections are applied after
the step: they never move w away from any point of the box or ball, so they keep
the Lyapunov decrease, and the bound holds at every sample.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.blocks.common import num, real

SCHEMES = ("euler", "implicit")
ACTIVATIONS = ("linear", "bipolar")


@dataclass(frozen=True)
class Modifications:
    """The robustness modifications that are the same for every learnt element
    (Ioannou & Sun ch. 8, sections 8.4-8.5): sigma (the fixed sigma-modification,
    Ioannou & Kokotovic 1984), e_mod (the e-modification, Narendra & Annaswamy
    1987), dead_zone (the threshold delta of the continuous dead zone on the
    learning error, after Peterson & Narendra 1982; one per row for the
    state-feedback rows) and ball (the radius M0 of ||W - W0|| over the block's
    learnt elements, a parameter projection; None for none).  The per-element box
    and centre W0 are in Learning."""

    sigma: float = 0.0
    e_mod: float = 0.0
    dead_zone: object = 0.0
    ball: float | None = None

    def __post_init__(self):
        for name in ("sigma", "e_mod"):
            if not float(getattr(self, name)) >= 0.0:
                raise ValueError(f"Modifications: {name} must be >= 0 ({self})")
        if self.ball is not None and not float(self.ball) > 0.0:
            raise ValueError(f"Modifications: ball must be > 0 ({self})")

    @property
    def leaks(self) -> bool:
        return float(self.sigma) > 0.0 or float(self.e_mod) > 0.0

    @classmethod
    def of(cls, robust) -> "Modifications":
        """From a model's Robust(...) (or None: no modification)."""
        if robust is None:
            return NONE
        dz = robust.dead_zone
        return cls(sigma=float(robust.sigma), e_mod=float(robust.e_mod),
                   dead_zone=tuple(float(d) for d in dz) if isinstance(dz, (list, tuple)) else float(dz),
                   ball=None if robust.ball is None else float(robust.ball))


NONE = Modifications()


def dead_zone(x, delta):
    """dz(x) = x - delta sign(x) for |x| > delta, 0 for |x| <= delta (two comparisons);
    x itself for delta = 0."""
    if not float(delta) > 0.0:
        return x
    d = num(delta)
    return sp.Piecewise((x - d, x > d), (x + d, x < -d), (0, True))


def clamp_box(x, box):
    """min(max(x, lo), hi): the projection onto [lo, hi] (two comparisons); x for no box."""
    if box is None:
        return x
    lo, hi = num(box[0]), num(box[1])
    return sp.Piecewise((lo, x < lo), (hi, x > hi), (x, True))


def leak_rate(mods: Modifications, s_l, h: float, k_max: float, block: ir.Block | None = None, name: str = ""):
    """t = h (sigma + e_mod |s_l|) of the explicit leakage step w -= k t (w - w0) of an
    element of gain k.  With the e-modification t depends on s_l: it is saturated at
    1 / k_max (so k t <= 1: at most a full return to w0) and, given a block, assigned
    once there as the signal `name` (one multiplication and one comparison a step)."""
    sigma, nu = float(mods.sigma), float(mods.e_mod)
    if nu <= 0:
        return num(h * sigma)
    t = num(h * nu) * sp.Abs(s_l) + (num(h * sigma) if sigma > 0 else 0)
    t = sp.Piecewise((num(1.0 / k_max), t > num(1.0 / k_max)), (t, True))
    return block.assign(real(name), t) if block is not None else t


def robust_updates(block: ir.Block, items, h: float, mods: Modifications, prefix: str) -> list:
    """The next values of learnt elements under the modifications: items are
    (w, k, p, box, w0, s_l) with gain k, regressor p, box (lo, hi) or None, centre w0
    (a number or an expression, e.g. a table element) and the learning error s_l
    (dead zone already applied).  Returns [(w, w+)]; a ball is over all items."""
    rates = {}
    if mods.leaks:  # one leak rate per learning error (the state-feedback rows have one each)
        for *_, s_l in items:
            if s_l not in rates:
                k_max = max(float(it[1]) for it in items if it[5] == s_l)
                rates[s_l] = leak_rate(mods, s_l, h, k_max, block, f"{prefix}_leak{len(rates) if len(rates) else ''}")
    out = []
    for w, k, p, box, w0, s_l in items:
        nxt = w - num(h * float(k)) * s_l * p
        if mods.leaks:
            nxt = nxt - num(k) * rates[s_l] * (w - _value(w0))
        out.append(nxt)
    if mods.ball is not None and items:
        d = [block.assign(real(f"{prefix}_ball_d{i}"), n - _value(it[4])) for i, (n, it) in enumerate(zip(out, items))]
        n2 = block.assign(real(f"{prefix}_ball_n2"), sum(x * x for x in d))
        M0 = float(mods.ball)
        scale = block.assign(real(f"{prefix}_ball_scale"),
                             sp.Piecewise((num(M0) / sp.sqrt(n2), n2 > num(M0 * M0)), (1, True)))
        out = [_value(it[4]) + scale * x for x, it in zip(d, items)]
    return [(it[0], clamp_box(n, it[3])) for n, it in zip(out, items)]


def _value(w0):
    return num(w0) if isinstance(w0, (int, float)) else w0


@dataclass(frozen=True)
class Learning:
    """One learnt term W^ phi of the top derivative and its law W^' = -K s phi^T (3.8).

    basis: phi, one expression (or shared signal) per element; estimates: the
    W^ symbols; gains: K per element; adapt: per element, learnt (True) or
    known and kept (False).  All four have one entry per element; the empty
    default is no such term (the model-free family passes F_nn, F'_nn instead).
    box: per element (lo, hi) or None (the parameter projection); nominal: per
    element the centre w0 of the leakage and the ball.  Both optional (empty:
    no box; w0 needed only when the spec's Modifications leak or have a ball)."""

    basis: tuple = ()
    estimates: tuple = ()
    gains: tuple = ()
    adapt: tuple = ()
    box: tuple = ()
    nominal: tuple = ()

    def __post_init__(self):
        for name in ("basis", "estimates", "gains", "adapt", "box", "nominal"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        sizes = {len(self.basis), len(self.estimates), len(self.gains), len(self.adapt)}
        if len(sizes) > 1:
            raise ValueError(f"Learning: basis, estimates, gains and adapt differ in length ({self})")
        for name in ("box", "nominal"):
            if getattr(self, name) and len(getattr(self, name)) != len(self.estimates):
                raise ValueError(f"Learning: {name} needs one entry per element ({self})")
        for b in self.box:
            if b is not None and not float(b[0]) < float(b[1]):
                raise ValueError(f"Learning: box {b} needs lo < hi")

    def items(self, factor=1) -> list:
        """(w, k, p * factor, box, w0) of the learnt elements."""
        n = len(self.estimates)
        box = self.box or (None,) * n
        nominal = self.nominal or (None,) * n
        return [(w, k, p * factor, b, w0) for w, k, p, a, b, w0
                in zip(self.estimates, self.gains, self.basis, self.adapt, box, nominal) if a]

    @property
    def boxed(self) -> bool:
        return any(b is not None for b, a in zip(self.box, self.adapt) if a)

    def drift(self):
        """W^ phi."""
        return sum(w * p for w, p in zip(self.estimates, self.basis))


@dataclass(frozen=True)
class SlidingAuxSpec:
    """The design of the auxiliary system (3.8).

    rho: relative degree; order: r, how many top derivatives it reconstructs
    (1 <= r <= rho); alpha: [alpha_0 .. alpha_(r-1)] of (3.7); lam: lambda;
    h: the sampling step; scheme: one of SCHEMES; activation: phi(s), "linear"
    (s) or "bipolar" (tanh(3 s / 2), (4.13)); W1, W2: the learnt drift W1^ phi1
    and input gain W2^ phi2."""

    rho: int
    order: int
    alpha: tuple
    lam: float
    h: float
    scheme: str
    activation: str = "linear"
    W1: Learning = field(default_factory=Learning)
    W2: Learning = field(default_factory=Learning)
    robust: Modifications = NONE
    # beyond the thesis (build_extended; model.SlidingModeAux's fields of the same names):
    Wd: Learning = field(default_factory=Learning)   # the dead-zone's Wd^ on -phi2 sgn~(u)
    dead_zone_width: float = 0.0                     # of sgn~, input units
    delay: float = 0.0                               # input_delay / h, in [0, 1)
    filter: float | None = None                      # a, rad/s: learn from the filtered prediction error
    composite: float = 0.0                           # gamma of the tracking-error term
    observer: bool = True                            # with filter: (3.8) still runs (model.SlidingModeAux.observe)
    learn_every: int = 1                             # N: the estimates update every N-th step, N times as much

    @property
    def extended(self) -> bool:
        """Uses build_extended (any of the fields beyond the thesis)."""
        return (bool(self.Wd.estimates) or self.delay > 0 or self.filter is not None or self.composite > 0
                or self.learn_every > 1)

    def __post_init__(self):
        object.__setattr__(self, "alpha", tuple(float(a) for a in self.alpha))
        if not 1 <= self.order <= self.rho:
            raise ValueError(f"SlidingAuxSpec: order {self.order} is outside 1..{self.rho}")
        if len(self.alpha) != self.order:
            raise ValueError(f"SlidingAuxSpec: {len(self.alpha)} alpha coefficients for order {self.order}")
        if self.scheme not in SCHEMES:
            raise ValueError(f"SlidingAuxSpec: unknown scheme {self.scheme!r}, use one of {SCHEMES}")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"SlidingAuxSpec: unknown activation {self.activation!r}, use one of {ACTIVATIONS}")
        if not isinstance(self.robust, Modifications):
            raise ValueError(f"SlidingAuxSpec: robust must be a Modifications, got {self.robust!r}")
        mods = self.robust
        if (mods.leaks or mods.ball is not None) and any(
                w0 is None for L in (self.W1, self.W2) for *_, w0 in L.items()):
            raise ValueError("SlidingAuxSpec: leakage and the ball need a nominal value for every learnt element")

    @property
    def modified(self) -> bool:
        """Any robustness modification (then the learnt elements' updates are written here)."""
        m = self.robust
        return (m.leaks or m.ball is not None or float(m.dead_zone) > 0 or self.W1.boxed or self.W2.boxed
                or self.Wd.boxed)


def build(spec: SlidingAuxSpec, *, ys, yhat, u, f1=None, M=None, energy=None):
    """ys: [y .. y^(rho-1)] as the controller has them; yhat: the state symbols
    [y^_(rho-r) .. y^_(rho-1)]; u: the applied input.  f1, M: the drift and the
    input gain (default W1^ phi1, W2^ phi2 of spec; the law's shared signals when
    given).  energy: G when the learnt weights are not W1, W2 (the model-free
    network passes gamma ||sigma||^2 (1 + u^2)).

    Returns (block, s, s_learn): s_learn is the s the learning laws use (s, or s+
    under the implicit scheme; with a dead zone dz(s), or dz(s+))."""
    rho, order, alpha, lam, h = spec.rho, spec.order, spec.alpha, spec.lam, spec.h
    block = ir.Block("aux", f"sliding-mode auxiliary system (3.8), order {order}, lambda = {lam:g}, {spec.scheme}")
    lo = rho - order
    yt = [yhat[i] - ys[lo + i] for i in range(order)]
    s = block.assign(real("s"), sum(num(alpha[i]) * yt[i] for i in range(order)))
    f1 = f1 if f1 is not None else spec.W1.drift()
    M = M if M is not None else spec.W2.drift()
    # phi(s) of (4.13): the bipolar sigmoid (1 - e^(-3s)) / (1 + e^(-3s)) = tanh(3 s / 2)
    phi_s = sp.tanh(sp.Rational(3, 2) * s) if spec.activation == "bipolar" else s
    top = f1 + M * u - sum(num(alpha[i]) * yt[i + 1] for i in range(order - 1)) - num(lam) * phi_s
    top = block.assign(real("aux_rate"), top)
    W1, W2 = spec.W1, spec.W2
    items = W1.items() + W2.items(u)
    learnt = [(w, num(k), p) for w, k, p, _, _ in items]
    mods, delta = spec.robust, float(spec.robust.dead_zone)
    if spec.scheme == "euler":
        for i in range(order - 1):
            block.rates.append((yhat[i], yhat[i + 1]))
        block.rates.append((yhat[order - 1], top))
        if not spec.modified:
            block.rates += [(w, -k * s * p) for w, k, p in learnt]
            return block, s, s
        s_l = block.assign(real("s_learn"), dead_zone(s, delta)) if delta > 0 else s
        block.updates += robust_updates(block, [it + (s_l,) for it in items], h, mods, "aux")
        return block, s, s_l
    hh = num(h)
    G = energy if energy is not None else sum(k * p * p for _, k, p in learnt)
    G = block.assign(real("aux_G"), G)
    nxt = [yhat[i] + hh * yhat[i + 1] for i in range(order - 1)] + [yhat[order - 1] + hh * top]
    s_pred = sum(num(alpha[i]) * (nxt[i] - ys[lo + i]) for i in range(order))
    if delta > 0:  # s+ + h^2 G dz(s+) = s_pred  <=>  dz(s+) = dz(s_pred) / (1 + h^2 G)
        s_pred = block.assign(real("s_pred"), s_pred)
        s_next = block.assign(real("s_learn"), dead_zone(s_pred, delta) / (1 + num(h * h) * G))
    else:
        s_next = block.assign(real("s_next"), s_pred / (1 + num(h * h) * G))
    block.updates += [(yhat[i], nxt[i]) for i in range(order - 1)]
    block.updates.append((yhat[order - 1], nxt[order - 1] - num(h * h) * G * s_next))
    if spec.modified:
        block.updates += robust_updates(block, [it + (s_next,) for it in items], h, mods, "aux")
    else:
        block.updates += [(w, w - hh * k * s_next * p) for w, k, p in learnt]
    return block, s, s_next


def build_extended(spec: SlidingAuxSpec, *, measured, y, yhat, u, f1, M, D=None, tracking=None, y0: float = 0.0,
                   raw=None, rate=None):
    """The auxiliary system (3.8) with what the thesis's leaves out (docs/learning.md):

    - the input regressors as the plant receives them over the sample, u_d = u + delta (u_prev - u)
      (delta = input_delay / h; the previous input acts for the first input_delay seconds);
    - the dead-zone inverse's estimate Wd^ on the regressor -phi2 sgn~(u)_d (D = Wd^ phi2);
    - with spec.filter = a: learning from the prediction error of the same auxiliary system
      run on the output and on every regressor through F = a / (s + a) (exact zero-order-hold
      discretisation, alpha = 1 - exp(-a h)):

          y_f+   = y_f + alpha (y - y_f)                F[y]
          chi_i+ = chi_i + alpha (psi_i - chi_i)        F[psi_i]
          target = a (y - y_f)  (rho = 2: F[y'], from the output, no differentiator)
                 = y_f          (rho = 1: F[y])
          s_f    = yf^ - target,   yf^' = W^ chi - a s_f,   W^' = -K s_f chi

      For constant W, F[y^(rho)] = W F[psi] = W chi, so s_f' = W~ chi - a s_f: (3.10) on the
      filtered signals, the learning error free of the differentiator's lag and transients.
      The auxiliary system (3.8) on `measured` then runs without learning, as an observer of
      y^(rho-1), when spec.observer (model.SlidingModeAux.observe), and not at all otherwise
      (the block's s is then s_f);
    - composite (gamma > 0): W^' -= gamma K r psi with r = `tracking` (the law's error).

    measured: [y .. y^(rho-1)] as measured or differentiated; y: the output's symbol; yhat: the
    state symbols of (3.8); f1, M, D: the law's W1^ phi1, W2^ phi2 and Wd^ phi2; y0: the output at
    x(0) (the filter's start).  raw: the W1 basis as expressions (the law's phi1 are signals),
    so that a regressor affine in an earlier one shares its filter (see the loop below); rate:
    the symbols that stand for y' (the differentiator's, the observed y^), whose F is a d,
    exactly F[y'], from the output's filter.  Returns (block, s, s_learn, states, regressors): the new states (ir.State)
    and each learnt element's regressor in inputs, outputs and states (for the host tools)."""
    rho, order, alpha, lam, h = spec.rho, spec.order, spec.alpha, spec.lam, spec.h
    a = spec.filter
    what = [f"order {order}", f"lambda = {lam:g}", spec.scheme]
    if a is not None:
        what.append(f"learning from the prediction error through a / (s + a), a = {a:g} rad/s")
    if spec.Wd.estimates:
        what.append("dead-zone inverse")
    if spec.delay > 0:
        what.append(f"input delay {spec.delay:g} h")
    if spec.composite > 0:
        what.append(f"composite gamma = {spec.composite:g}")
    block = ir.Block("aux", "sliding-mode auxiliary system (3.8), " + ", ".join(what))
    states = []
    hh, delta = num(h), float(spec.delay)

    # the input as the plant receives it over the sample
    u_d = u
    if delta > 0:
        u_prev = real("aux_u_prev")
        states.append(ir.State("aux_u_prev", u_prev, 0.0, "the previous step's input (acts for input_delay)"))
        u_d = block.assign(real("aux_u_d"), u + num(delta) * (u_prev - u))
        block.updates.append((u_prev, u))
    sg_d = None
    if spec.Wd.estimates:
        sg = block.assign(real("aux_sgn_u"), smooth_sign(u, spec.dead_zone_width))
        sg_d = sg
        if delta > 0:   # sgn~ of the previous input, from its state (no second state)
            sg_prev = block.assign(real("aux_sgn_u_prev"), smooth_sign(real("aux_u_prev"), spec.dead_zone_width))
            sg_d = block.assign(real("aux_sgn_u_d"), sg + num(delta) * (sg_prev - sg))

    lo = rho - order
    items = spec.W1.items() + spec.W2.items(u_d) + (spec.Wd.items(-sg_d) if sg_d is not None else [])
    s = None
    if a is None or spec.observer:
        yt = [yhat[i] - measured[lo + i] for i in range(order)]
        s = block.assign(real("s"), sum(num(alpha[i]) * yt[i] for i in range(order)))
        drive = f1 + M * u_d - (D * sg_d if D is not None else 0)
        top = drive - sum(num(alpha[i]) * yt[i + 1] for i in range(order - 1)) - num(lam) * s
        top = block.assign(real("aux_rate"), top)

    if a is None:   # learning from s (3.10), as the thesis, on the regressors above
        return _learn(block, spec, items, s, top, yhat, measured, lo, tracking) + (
            states, [_resolved(block, p) for _, _, p, _, _ in items])

    if spec.observer:   # (3.8) as an observer of y^(rho-1): no learning from s
        for i in range(order - 1):
            block.rates.append((yhat[i], yhat[i + 1]))
        block.rates.append((yhat[order - 1], top))
    # the filtered auxiliary system and its learning
    alpha_f = 1.0 - math.exp(-float(a) * h)
    al = num(alpha_f)
    if rho == 2:
        s_f, z_next, dk = _filtered_error_rho2(block, states, y, float(a), alpha_f, float(y0))
    raws = list(raw or [])
    raws += [p for _, _, p, _, _ in items[len(raws):]]
    # one filter per regressor, except: the rate's is a d (exactly F[y']); a constant is its own
    # filtered value (after the filter's start-up, 5 / a s); a regressor affine in an earlier one
    # (c0 + c r_i: (1 - sgn~)/2 beside (1 + sgn~)/2) is c0 + c (F[r_i] - c0_i)
    chis, fitems, seen = [], [], []   # seen: (c0, terms, chi) of the filtered regressors
    for (w, k, p, box, w0), r in zip(items, raws):
        c0, parts = _terms(r)
        chi = None
        if not parts:
            chi = num(c0)
        elif rho == 2 and rate is not None and len(parts) == 1 and parts[0][0] in rate:
            chi = num(c0) + num(parts[0][1] * a) * dk          # F[y'] = a (y - F[y])
        else:
            for c0_i, parts_i, chi_i in seen:
                ratio = _proportional(parts, parts_i)
                if ratio is not None:
                    chi = num(c0 - ratio * c0_i) + num(ratio) * chi_i
                    break
        if chi is None:
            chi = real(f"aux_chi{len(seen)}")
            states.append(ir.State(chi.name, chi, 0.0, f"F[{r}], the filtered regressor of {w}"))
            block.updates.append((chi, chi + al * (p - chi)))
            seen.append((c0, parts, chi))
        chis.append(chi)
        fitems.append((w, k, chi, box, w0))
    pred = sum(w * chi for (w, *_), chi in zip(items, chis))
    if rho != 2:   # rho = 1: the filtered system tracks F[y] itself
        yf, yfh = real("aux_yf"), real("aux_yfhat")
        states += [ir.State("aux_yf", yf, float(y0), "F[y], the output through a / (s + a)"),
                   ir.State("aux_yfhat", yfh, float(y0), "the filtered auxiliary system's F[y]")]
        block.updates.append((yf, yf + al * (y - yf)))
        s_f = block.assign(real("s_f"), yfh - yf)
        z_next = (yfh, yfh)
    regressors = [_resolved(block, chi) for chi in chis]
    N = int(spec.learn_every)
    learn = block
    if N > 1:   # every N-th step, a gated block of its own (ir.Block.gate): N - 1 steps in N skip it
        counter = real(LEARN_COUNTER)
        states.append(ir.State(LEARN_COUNTER, counter, 0.0,
                               f"steps since the estimates' last update (they update at 0, every {N})"))
        block.updates.append((counter, sp.Piecewise((num(0.0), counter > num(N - 1.5)), (counter + 1, True))))
        learn = ir.Block("learn", f"the estimates' update, every {N} steps, by {N} h (learn_every)",
                         gate=counter < num(0.5), every=N)
        learn.else_updates.append(z_next)   # Z's own recursion goes on; the estimates hold
    hN = num(h * N)
    top_f = learn.assign(real("aux_rate_f"), pred - num(a) * s_f)
    z, base = z_next
    if spec.scheme == "euler":
        learn.updates.append((z, base + hN * top_f))
        s_l = s_f
    else:   # implicit in s_f, as _learn's (the measurement held over the step)
        G = learn.assign(real("aux_G"), sum(num(k) * chi * chi for (_, k, chi, _, _) in fitems))
        s_l = learn.assign(real("s_next"), (s_f + hN * top_f) / (1 + num(h * h * N * N) * G))
        learn.updates.append((z, base + hN * top_f - num(h * h * N * N) * G * s_l))
    learn.updates += _updates(learn, spec, fitems, items, s_l, tracking)
    out = block if learn is block else [block, learn]
    return out, s if s is not None else s_f, s_l, states, regressors


def _resolved(block, expr):
    """expr with the block's own signals replaced by what they are assigned (so that it reads
    in inputs, outputs and states)."""
    defs = dict(block.assigns)
    for _ in range(len(defs) + 1):
        nxt = sp.sympify(expr).xreplace(defs)
        if nxt == expr:
            return expr
        expr = nxt
    return expr


def _filtered_error_rho2(block, states, y, a: float, alpha_f: float, y0: float):
    """s_f = yf^ - F[y'] for rho = 2 without the cancellation of two large numbers.

    F[y'] = a d with d = y - F[y]; in float, y - F[y] (both ~y) and yf^ - a d (both ~y') would
    lose most of their digits, and the learning integrates that error.  So the filter is kept
    as d and the filtered system as Z = yf^ - a (1 - alpha) d_(k-1), both small:

        Delta = y_k - y_(k-1)                        (exact for nearby samples, Sterbenz)
        d_k   = Delta + (1 - alpha) d_(k-1)          (= y_k - F[y]_k)
        s_f   = Z_k - a Delta                        (= yf^_k - a d_k)
        Z_(k+1) = Z_k + (yf^_(k+1) - yf^_k) - a (1 - alpha) (Delta - alpha d_(k-1))

    Returns (s_f, (Z, Z - a (1 - alpha) (Delta - alpha d_(k-1)))): the caller adds the step of
    yf^ to the second to make Z's next value."""
    prev, dd, Z = real("aux_y_prev"), real("aux_d"), real("aux_Z")
    states += [ir.State("aux_y_prev", prev, y0, "the previous sample of y (the filter's difference)"),
               ir.State("aux_d", dd, 0.0, "d = y - F[y] at the previous sample, F = a / (s + a)"),
               ir.State("aux_Z", Z, 0.0, "Z = yf^ - a (1 - alpha) d_(k-1): the filtered auxiliary system")]
    delta = block.assign(real("aux_dy"), y - prev)
    d = block.assign(real("aux_dk"), delta + num(1.0 - alpha_f) * dd)
    s_f = block.assign(real("s_f"), Z - num(a) * delta)
    block.updates += [(prev, y), (dd, d)]
    return s_f, (Z, Z - num(a * (1.0 - alpha_f)) * (delta - num(alpha_f) * dd)), d


def _proportional(parts, other):
    """c with parts = c other (both [(term, coefficient)]), or None."""
    a, b = dict(parts), dict(other)
    if set(a) != set(b):
        return None
    ratios = {round(a[g] / b[g], 12) for g in a}
    return float(next(iter(ratios))) if len(ratios) == 1 else None


def _terms(expr):
    """expr = c0 + sum c_j g_j: (c0, [(g_j, c_j)]) with the g_j distinct and non-constant."""
    c0, parts = 0.0, {}
    for term in sp.Add.make_args(sp.expand(sp.sympify(expr))):
        c, rest = term.as_coeff_Mul()
        if rest == 1:
            c0 += float(c)
        else:
            parts[rest] = parts.get(rest, 0.0) + float(c)
    return c0, [(g, c) for g, c in parts.items() if c != 0.0]


def _learn(block, spec, items, s, top, yhat, measured, lo, tracking):
    """Learning from s (3.10) on `items` (the thesis's law, with build's schemes)."""
    order, alpha, h = spec.order, spec.alpha, spec.h
    hh = num(h)
    if spec.scheme == "euler":
        for i in range(order - 1):
            block.rates.append((yhat[i], yhat[i + 1]))
        block.rates.append((yhat[order - 1], top))
        block.updates += _updates(block, spec, items, items, s, tracking)
        return block, s, s
    G = block.assign(real("aux_G"), sum(num(k) * p * p for _, k, p, _, _ in items))
    nxt = [yhat[i] + hh * yhat[i + 1] for i in range(order - 1)] + [yhat[order - 1] + hh * top]
    s_pred = sum(num(alpha[i]) * (nxt[i] - measured[lo + i]) for i in range(order))
    s_next = block.assign(real("s_next"), s_pred / (1 + num(h * h) * G))
    block.updates += [(yhat[i], nxt[i]) for i in range(order - 1)]
    block.updates.append((yhat[order - 1], nxt[order - 1] - num(h * h) * G * s_next))
    block.updates += _updates(block, spec, items, items, s_next, tracking)
    return block, s, s_next


def _updates(block, spec, items, raw, s_l, tracking):
    """The next values of the learnt elements: items (w, k, regressor, box, w0) learn from s_l;
    with composite gamma, W^ -= h gamma k r psi too (psi from `raw`, the unfiltered regressors).
    With learn_every N > 1 a counter state takes them every N-th step, by N h (the update a
    ternary in C, so the other steps skip its arithmetic; the box still clamps every step)."""
    mods = spec.robust
    delta = float(mods.dead_zone)
    N = int(spec.learn_every)   # the caller's block is gated to every N-th step: each update is N h
    if delta > 0:
        s_l = block.assign(real("s_learn"), dead_zone(s_l, delta))
    h = spec.h * N
    if spec.composite > 0 and tracking is not None:
        r = block.assign(real("aux_r"), tracking)
        gam, hh = num(spec.composite), num(h)
        out = []
        for (w, k, p, box, _), (_, _, psi, _, _) in zip(items, raw):
            out.append((w, clamp_box(w - hh * num(k) * (s_l * p + gam * r * psi), box)))
        return out
    if spec.modified or delta > 0:
        return robust_updates(block, [it + (s_l,) for it in items], h, mods, "aux")
    return [(w, w - num(h * float(k)) * s_l * p) for w, k, p, _, _ in items]


LEARN_COUNTER = "aux_learn_k"


def smooth_sign(x, width: float):
    """min(max(x / width, -1), 1) (model.DeadZoneInverse)."""
    z = num(1.0 / float(width)) * x
    return sp.Piecewise((-1, z < -1), (1, z > 1), (z, True))
