"""What a control engineer writes: a plant and an LNOC controller, in sympy.

A model file (see `lnoc_codegen/examples/`) builds one `LnocModel`.  Nothing
here derives anything; `validate.py` checks a model and `compose.py` turns it
into a `StepProgram`.
"""
from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass, field, fields
from typing import Any, Callable, Optional, Sequence

import sympy as sp

t = sp.Symbol("t", real=True)
"""Time, the only free symbol a reference may use."""

# Symbols for the output y and its derivatives as the controller sees them
# (measured or estimated).  Basis functions may be written in these.
Y = sp.symbols("y dy1 dy2 dy3", real=True)


def _check_kwargs(cls, kwargs: dict) -> None:
    from lnoc_codegen.errors import ModelError

    names = {f.name for f in fields(cls)}
    for k in kwargs:
        if k not in names:
            raise ModelError(f"{cls.__name__}.{k}", "unknown option", f"use one of {sorted(names)}")


def strict(cls):
    """Wrap a dataclass so unknown keyword arguments name themselves."""
    init = cls.__init__

    def __init__(self, *args, **kwargs):
        _check_kwargs(cls, kwargs)
        init(self, *args, **kwargs)

    cls.__init__ = __init__
    return cls


@strict
@dataclass
class Plant:
    """x' = f(x) + g(x) u, y = h(x) (3.1).

    Single input: `input` a symbol, g a list of n entries, output an expression.
    Several (m): `input` a list of m symbols, g n rows of m entries, output a
    list of m expressions.

    units: optional, what the generated structs print beside each field: a state
    or input (its symbol or name) -> unit string, e.g. {theta: "rad", u: "V"}.
    An output that is a plain state carries that state's unit; another output is
    named by the model's output name ("y"; "y_0", "y_1", ... for several), e.g.
    {"y": "m"}.  References carry the output's unit, their derivatives unit/s^j.

    states: the state symbols x (sympy), in the order of f and x0.
    input: the input symbol u, or a list of m input symbols.
    f: n expressions in the states, the drift f(x) of (3.1).
    g: the input gain g(x): n entries (one input) or n rows of m entries.
    output: y = h(x), an expression in the states, or a list of m.
    x0: the plant's initial state (what the SIL simulates; the controller does not see it).
    doc: free text, printed in the generated C's header."""

    states: Sequence[sp.Symbol]
    input: Any
    f: Sequence[Any]
    g: Sequence[Any]
    output: Any
    x0: Sequence[float]
    doc: str = ""
    units: Optional[dict] = None

    @property
    def inputs(self) -> list:
        return list(self.input) if isinstance(self.input, (list, tuple)) else [self.input]

    @property
    def outputs(self) -> list:
        return list(self.output) if isinstance(self.output, (list, tuple)) else [self.output]

    def g_matrix(self) -> sp.Matrix:
        m = len(self.inputs)
        rows = [list(r) if isinstance(r, (list, tuple)) else [r] for r in self.g]
        if any(len(r) != m for r in rows):
            from lnoc_codegen.errors import ModelError

            raise ModelError("plant.g", f"rows must have {m} entries, one per input", "give g as n rows of m")
        return sp.Matrix(rows)


@strict
@dataclass
class Measured:
    """An output derivative that a sensor gives; `expr` is in the plant's states (for simulation).

    expr: the derivative's expression in the plant's states, e.g. omega for theta' (the SIL
    simulates the sensor with it; on the chip it is a controller input like y)."""

    expr: Any


@strict
@dataclass
class Setpoint:
    """A reference taken from outside while the controller runs: a setpoint r, written at run
    time (`lnoc tune --port ... setpoint=1.5`; it is the tunable "setpoint", in [lo, hi]),
    shaped by a prefilter of order rho, (omega / (s + omega))^rho, so that y_d and its rho
    derivatives exist and are bounded (y_d^(rho) jumps with a step of r, the lower ones are
    continuous).  The prefilter is discretised exactly (zero-order hold on r): its step response
    at the samples is the continuous one.  bandwidth: omega in rad/s; its 10-90 % rise time is
    printed by `lnoc check` (lnoc_codegen.blocks.prefilter.rise_time).  value: r at start (the
    prefilter starts at rest there).

    lo, hi: the range the setpoint may be set to at run time, in y's unit (a value outside is
    refused on the chip)."""

    value: float
    bandwidth: float
    lo: float
    hi: float


@strict
@dataclass
class Differentiator:
    """Levant's robust exact differentiator (3.16) on y, parameter C.

    scheme: "implicit" (default; backward Euler solved in closed form) or
    "euler" (explicit, as in the thesis).

    C: the Lipschitz bound of the differentiated signal's top derivative, in y's unit/s^(j+1)
    for derivative j (the robust differentiator follows |y^(j+1)| <= C; lnoc check warns when
    the reference's needs more: C > 3 |y_d''|max / 1.1 is its rule)."""

    C: float
    scheme: str = "implicit"


@strict
@dataclass
class Robust:
    """Robustness modifications of the learning laws, beyond the thesis (Ioannou &
    Sun, Robust Adaptive Control, 1996, ch. 8; docs/robust-learning.md).  For an
    estimate W with gain K, regressor phi and learning error s (the sliding
    variable, or the row error x^_i - x_i of (2.23)):

        W' = -K dz(s) phi - K (sigma + e_mod |dz(s)|) (W - W0),   W in the box / ball

    box: {estimate name: (lo, hi)} -- parameter projection: after every update W is
        clamped into [lo, hi] (two comparisons).  Names as in the state struct:
        W1_0_0, W2_0_0 (chapter 3), Wf_i_j, Wg_i_k (chapter 2), net_wo, net_wpo (a
        bound for every neuron's weight, chapter 4).  Estimates not named are free.
    ball: radius M0: ||W - W0|| <= M0 over all learnt estimates (chapters 2 and 3),
        by a radial projection (a square root and a division, only when outside).
    sigma: fixed sigma-modification (leakage towards W0), 1/s per unit gain.
    e_mod: e-modification (Narendra & Annaswamy): leakage nu |s|.
    nominal: {estimate name: W0}, the centre of the leakage and the ball; default
        the initial estimate (for net_wo / net_wpo: one number, or one per neuron).
    dead_zone: threshold delta: no adaptation while |s| <= delta, and
        dz(s) = s - delta sign(s) beyond (the continuous dead zone); for StateAux
        one number or one per state row.
    """

    box: Optional[dict] = None
    ball: Optional[float] = None
    sigma: float = 0.0
    e_mod: float = 0.0
    nominal: Optional[dict] = None
    dead_zone: Any = 0.0


@strict
@dataclass
class DeadZoneInverse:
    """An input dead-zone of width d and its inverse in the law (beyond the thesis; Tao &
    Kokotovic, "Adaptive control of plants with unknown dead-zones", IEEE TAC 39(1), 1994).
    The plant sees dz(u) = u - d sgn(u) for |u| > d (0 inside), so its input term of (3.5)
    is W2 phi2 u - Wd phi2 sgn(u) with Wd = W2 d: the auxiliary system learns Wd^ (the state
    `Wd_0_0`) on the regressor -phi2 sgn~(u), and the law (3.13) inverts both terms,

        u = (n + Wd^ phi2 sgn~(n / M0)) / (W2^ phi2),   M0 = |W2(0) phi2(x0)|,

    so that the plant receives the input the law asked for, the dead-zone's width d^ =
    Wd^ / W2^ added in the direction of u.  sgn~(x) = min(max(x / width, -1), 1): the smooth
    sign, linear within +-width (input units: n / M0 is the input the law asks for, scaled by
    the initial input gain, so the sign does not move with the learnt W2^) so that u stays
    continuous through zero.  W0: the initial Wd^ (0: no dead-zone assumed); K: its learning
    gain."""

    W0: float = 0.0
    K: float = 0.0
    width: float = 0.05



def smooth_sign(x, width: float):
    """sgn~(x) = min(max(x / width, -1), 1) as a sympy expression (a basis function for
    Coulomb friction: a sign that is linear within +-width, so the model stays continuous)."""
    z = sp.sympify(x) / sp.Float(width, 17)
    return sp.Piecewise((-1, z < -1), (1, z > 1), (z, True))


@strict
@dataclass
class SlidingModeAux:
    """The sliding-mode auxiliary system (3.6)/(3.8).

    phi1: N1 basis functions; phi2: N2 basis functions (m = 1), written in the
    plant states (mapped through `LnocModel.state_map`) and in `Y`.
    alpha: [alpha_0, ..., alpha_{r-1}] with alpha_{r-1} = 1, r = order.
    order: how many of the top output derivatives the auxiliary system
    reconstructs (default rho).  The DC-motor experiment uses order 1: the
    auxiliary system runs on the differentiator's omega_e and alpha = [1].
    W1_0, W2_0: initial estimates; W1_adapt / W2_adapt: which elements are
    learnt (the others are known and kept).
    scheme: "euler" (as in the thesis) or "implicit".
    robust: optional Robust(...) modifications of the learning laws (beyond the thesis).

    alpha: for order 1 (a plant of relative degree rho = 1, or order=1 as the DC motor) it is
    [1]: the sliding variable is the error itself and there is nothing to choose.
    lam: lambda > 0, the damping of the s-dynamics (3.10), 1/s: s' = -lambda s + ...
    K1, K2: the learning gains of W1 and W2 (one per basis function).
    yhat0: the auxiliary system's initial output derivatives (default: zero).

    Beyond the thesis (docs/learning.md):
    dead_zone: DeadZoneInverse(...): the input dead-zone, learnt, and its inverse in the law.
    input_delay: the target's input-to-actuation delay d (s, 0 <= d < h): the input
        regressors phi2 u (and the dead-zone's) are the input the plant receives over the
        sample, (1 - d/h) u_k + (d/h) u_(k-1) (the previous step's input acts for d).
    filter: a (rad/s): learn from the prediction error of the auxiliary system run on the
        output and on every regressor through the same filter a / (s + a) (the filtered
        parametric model of Ioannou & Sun 1996, section 4.3; the prediction error of Slotine &
        Li's composite adaptive control, 1989), instead of from s (3.10).  The filtered
        system's error is lambda_f = a; its derivative F[y^(rho-1)] comes from the output
        itself (a (y - F[y]) for rho = 2), not from a differentiator, so that the learning is
        not biased by the differentiator's lag and transients.  The auxiliary system (3.8)
        itself still runs, without learning: it is then an observer of y^(rho-1).  rho <= 2.
    observe: the law and the basis functions take y^(rho-1) from the auxiliary system's
        y^ (3.8) (its value at the start of the step) instead of the measurement or the
        differentiator: a model-based estimate, smoother than the differentiator's.
    composite: gamma >= 0: add the tracking error to the learning (Slotine & Li's composite
        adaptation): W^' -= gamma K r psi, r = e^(rho-1) + (g_(rho-2) / g_(rho-1)) e^(rho-2), the
        law's errors and gains (r = e for rho = 1).
    learn_every: N >= 1: the estimates take their update every N-th step, N times as large (the
        same rate per second), so that N - 1 steps in N are lighter (on the chip, a telemetry
        frame fits beside them); the auxiliary system and its filters still run every step.
    """

    phi1: Sequence[Any]
    phi2: Sequence[Any]
    lam: float
    alpha: Sequence[float]
    K1: Sequence[float]
    K2: Sequence[float]
    W1_0: Sequence[float]
    W2_0: Sequence[float]
    W1_adapt: Optional[Sequence[bool]] = None
    W2_adapt: Optional[Sequence[bool]] = None
    order: Optional[int] = None
    yhat0: Optional[Sequence[float]] = None
    scheme: str = "euler"
    robust: Optional[Robust] = None
    dead_zone: Optional[DeadZoneInverse] = None
    input_delay: float = 0.0
    filter: Optional[float] = None
    observe: bool = False
    composite: float = 0.0
    learn_every: int = 1


@strict
@dataclass
class StateAux:
    """The state-feedback auxiliary system (2.23) (chapter 2), x measured:

        x^' = Wf^ phi_f(x) + Wg^ phi_g(x) u - Kx (x^ - x)
        Wf^' = -Kf (x^ - x) phi_f^T,   Wg^' = -Kg (x^ - x) u^T phi_g^T

    phi_f: N_f expressions in the plant states; phi_g: N_g rows of m entries.
    Wf_0 (n x N_f), Wg_0 (n x N_g): initial estimates.  Wf_adapt / Wg_adapt:
    masks of the learnt elements (default all); an element neither learnt nor
    non-zero is structurally absent.  Kx, Kf, Kg: one gain per state row.
    scheme: "implicit" (default: backward Euler of each row, one division)
    or "euler" (the thesis's section 2.4.4).
    robust: optional Robust(...) modifications of the learning laws (beyond the thesis).

    Wf_0, Wg_0: the initial estimates Wf^(0) (n x N_f) and Wg^(0) (n x N_g).
    xhat0: the initial state estimate x^(0) (default: the plant's x0)."""

    phi_f: Sequence[Any]
    phi_g: Sequence[Sequence[Any]]
    Kx: Sequence[float]
    Kf: Sequence[float]
    Kg: Sequence[float]
    Wf_0: Sequence[Sequence[float]]
    Wg_0: Sequence[Sequence[float]]
    Wf_adapt: Optional[Sequence[Sequence[bool]]] = None
    Wg_adapt: Optional[Sequence[Sequence[bool]]] = None
    xhat0: Optional[Sequence[float]] = None
    scheme: str = "implicit"
    robust: Optional[Robust] = None


@strict
@dataclass
class SigmoidNetworkAux:
    """Chapter 4: the model-free auxiliary system (4.13) on a single-hidden-layer
    sigmoid network (4.4)/(4.5) shared by F_nn and F'_nn (4.16):

        sigma_j = 1 / (1 + exp(-c_j (w_ij . z - b_j))),  F = w_o . sigma,  F' = w'_o . sigma
        y^^(rho) = F + F' u - sum_{j<rho-1} alpha_j y~^(j+1) - lambda phi(s)
        w_o' = -gamma s sigma,   w'_o' = -gamma s sigma u - p   (p: projection keeping F' >= d0)

    inputs: the network input z, in the plant states (mapped through state_map) and Y.
    w_in: neurons x len(inputs); bias, sharpness: one per neuron.  activation: phi,
    "bipolar" = (1 - e^(-3s)) / (1 + e^(-3s)) as in section 4.5, or "linear".
    robust: optional Robust(...) modifications of the learning laws (beyond the thesis;
    box on net_wo / net_wpo, sigma, e_mod, dead_zone; no ball).

    sharpness: c_j, the slope of neuron j's sigmoid: it moves from 0.12 to 0.88 over
    w_ij . z - b_j in [-2/c_j, 2/c_j], so a larger c_j makes a narrower, steeper neuron.
    bias: b_j, the neuron's centre: sigma_j = 1/2 where w_ij . z = b_j (in the units of z).
    wo_0, wpo_0: the initial output weights of F (w_o) and of F' (w'_o), one per neuron.
    lam: lambda > 0 of the s-dynamics, 1/s, as in SlidingModeAux.
    gamma: the learning gain of both output layers.
    alpha: the sliding polynomial's coefficients [alpha_0 .. alpha_(rho-1)], alpha_(rho-1) = 1
    ([1] for rho = 1).
    d0: the floor the projection keeps F' (the input gain's estimate) above, > 0 (same sign as
    the true gain).
    yhat0: the auxiliary system's initial output derivatives (default zero).
    scheme: of the learning: "implicit" (default, backward Euler in s) or "euler"."""

    inputs: Sequence[Any]
    w_in: Sequence[Sequence[float]]
    bias: Sequence[float]
    sharpness: Sequence[float]
    wo_0: Sequence[float]
    wpo_0: Sequence[float]
    lam: float
    gamma: float
    alpha: Sequence[float]
    d0: float
    activation: str = "bipolar"
    yhat0: Optional[Sequence[float]] = None
    scheme: str = "implicit"  # of the learning: "implicit" (backward Euler in s) or "euler"
    robust: Optional[Robust] = None

    @property
    def neurons(self) -> int:
        return len(self.bias)


@strict
@dataclass
class LnocLaw:
    """The near-optimal law (3.13) with horizon T and weight Q.

    regularisation: "tikhonov" (default) solves (M^T Q M + nu I) u = M^T Q E v^T / kappa,
    which never divides by zero for nu > 0; "shift" is Remark 1 literally
    (nu I + M in place of M), which still divides by zero at M = -nu I.

    T: the horizon of (3.3), s; it sets the law's gains, v_j / kappa ~ T^(j - rho): a larger T
    is gentler; under sampling it needs T > T_min, which lnoc check prints for the model's h.
    Q: the weight of the tracking error in (3.3), a scalar or one per output.
    nu: the Tikhonov weight.  None (the default) is the family's: NU_DEFAULT = 1e-6 for the
    sliding-mode and model-free laws (Remark 1), u = M n / (M^2 + nu / Q) with M the input
    gain's estimate W2^ phi2, whose n is already divided by kappa: there it does not interact
    with T (the factor M^2 / (M^2 + nu / Q) is the same at every T) and matters only where |M|
    nears sqrt(nu / Q), e.g. an estimate crossing zero.  For the state-feedback law (2.26), whose
    nu enters as (T R + nu I) / kappa beside M^T Q M, it does interact with T: nu = NU_DEFAULT
    kappa(T) max(Q) max(1, ||M0||^2) (M0 = L_g^ L_f^^(rho-1) h at x(0) and the initial
    estimates), the same relative regularisation at every T.  Left at 1e-6 instead, nu / kappa
    grows as T^-(2 rho + 1): at rho = 2 and T = 0.02 s it is 6,250 times M^T Q M = 1, and u ~ 0
    (docs/discretisation.md section 5).
    R: the control weight of (2.4) (state feedback), a scalar or one per input."""

    T: float
    Q: Any = 1.0  # scalar or per-output diagonal
    nu: Optional[float] = None
    regularisation: str = "tikhonov"
    R: Any = 0.0  # control weight of (2.4), scalar or per-input diagonal (state-feedback family)


NU_DEFAULT = 1e-6
"""Remark 1's nu, the sliding-mode and model-free laws' default (LnocLaw.nu = None)."""


def nu_of(law) -> float:
    """The law's nu, NU_DEFAULT where the model leaves it to the family (the state-feedback
    family scales its own: lnoc_codegen.families.state_feedback.effective_nu)."""
    return NU_DEFAULT if law.nu is None else law.nu


@strict
@dataclass
class Pid:
    """u = Kp e + Ki int(e) + Kd e', e = y_d - y (the baseline of section 3.6).

    Kp: proportional gain, u's unit per y's unit.  Ki: integral gain, per second.
    Kd: derivative gain, seconds (on the differentiator's e')."""

    Kp: float
    Ki: float
    Kd: float


class SystemModel:
    """A model that is not one plant under one controller: the consensus of several agents
    (lnoc_codegen/multiagent.py, one controller per agent) or the kinematic control of a
    manipulator (lnoc_codegen/manipulator.py).  Its class names its family (`family`, a
    module of lnoc_codegen/families/), which the host tools' SIL of that family is named after.  Subclasses are
    dataclasses with at least `name`, `h` and `source` (set by the loader)."""

    family: str = ""


@strict
@dataclass
class LnocModel:
    """One plant under one controller: what a model file's build() returns (docs/tutorial.md,
    docs/families.md).  The family is the auxiliary system's class (aux).

    name: the C prefix of the generated controller (name_step, name_state), a C identifier.
    h: the sampling period, s (the board's control tick must make it: lnoc check names the
    nearest periods it can).
    plant: the Plant (3.1).
    relative_degree: rho, how often y must be differentiated before u appears (1 for a first-order
    plant such as a heater, 2 for a motor's angle).
    reference: y_d(t), a sympy expression in lnoc_codegen.model.t (a list of m for several
    outputs), or a Setpoint taken at run time.
    law: LnocLaw (the near-optimal law (3.13)) or Pid (the baseline).
    aux: the auxiliary system, which names the family: SlidingModeAux (chapter 3, output
    feedback), StateAux (chapter 2, every state measured) or SigmoidNetworkAux (chapter 4,
    model-free); None: nothing learnt (the Pid baseline).
    derivatives: order j -> Measured (a sensor gives y^(j)) or Differentiator (estimated from
    y), for j = 1 .. rho - 1 (state feedback: {} -- every state is a controller input).
    state_map: plant state -> its expression in Y = (y, dy1, ...) (output feedback), so the
    basis functions written in the states can run on the controller's signals.
    saturation: |u| <= saturation, in u's unit (None: none).
    output_name: the controller's name of y in the generated C and telemetry ("y").
    doc: free text, printed in the generated C's header.
    true_values, sil_plant, sil_substeps, sil_latency, sensor_noise, performance, sil_seconds,
    final_window: deprecated (a DeprecationWarning): the scenario's, given as SCENARIO = dict(...)
    beside build() (the Scenario, below; docs/tutorial.md).
    input_ranges: input name (or its symbol) -> (lower, upper), in the input's unit: an input
    outside it (or NaN, inf) does not enter the state; the step holds, outputs u = 0 and sets
    the bad_input status bit (docs/generated-c.md).  None: the finite check only.
    io: the IoMap: how the controller's inputs and outputs meet the UNO (docs/io-map.md).  Its
    keys are the controller's input names: y's name for output feedback (theta, T, ...); for
    state feedback the state names, every state wired to a sensor.  None: the thesis's DC-motor
    rig for a one-input, one-output controller.  Not part of the hash.
    tunable: field -> (lo, hi), the parameters that can change while the controller runs
    ("law.T", "law.Q", "law.nu", "saturation"; docs/tuning.md).  None: nothing is tunable.
    source: set by the loader (where the model came from); not part of the hash.
    """

    name: str
    h: float
    plant: Plant
    relative_degree: int
    reference: Any  # y_d(t); a list of m expressions for several outputs
    law: Any  # LnocLaw or Pid
    aux: Optional[SlidingModeAux] = None
    derivatives: dict = field(default_factory=dict)  # order j -> Measured | Differentiator
    state_map: dict = field(default_factory=dict)  # plant state -> expression in Y
    saturation: Optional[float] = None
    output_name: str = "y"
    doc: str = ""
    # Simulation, not controller: these moved to the host tools' Scenario
    # (the host tools' Scenario; a model file gives it as SCENARIO = {...} beside build()).
    # The old spellings still work, with a DeprecationWarning.
    true_values: Optional[dict] = None
    sil_plant: Optional[Callable[[], Any]] = None
    sil_substeps: Optional[int] = None
    sil_latency: Optional[float] = None
    sensor_noise: Optional[float] = None
    performance: Optional[tuple] = None
    sil_seconds: Optional[float] = None
    final_window: Optional[float] = None
    # input name (or its symbol) -> (lower, upper): the range each controller input may take.
    # An input outside it -- like a NaN, an inf or a value beyond the float range, which every
    # input is checked for -- does not enter the state: the step holds its state, outputs u = 0
    # and returns the bad_input status bit (docs/generated-c.md).  None: the finite check only.
    input_ranges: Optional[dict] = None
    # how the controller's inputs and outputs meet the Arduino UNO (lnoc_codegen.iomap.IoMap):
    # sensors, actuators, pins, units, limits and safe values.  The firmware's adapter, the PIL's
    # peripherals and the SIL's sensor and actuator models follow it.  None: the thesis's DC-motor
    # rig for a one-input, one-output controller (iomap.dc_motor_rig).  Not part of the hash: the
    # generated controller does not depend on it.
    io: Any = field(default=None, compare=False)
    # field -> (lo, hi): parameters that can change while the controller runs ("law.T", "law.Q",
    # "law.nu", "saturation"; lnoc_codegen.families.common.TUNABLE).  They become fields of the
    # state (everything else stays a folded constant), set by <model>_tune, which refuses a value
    # that is not finite or outside [lo, hi]; constants derived from them (the law's gains) are
    # recomputed there, not in the step.  None: nothing is tunable.
    tunable: Optional[dict] = None
    # where the model came from (lnoc_codegen.loader.ModelSource); not part of the hash
    source: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        given = [n for n in LEGACY_SCENARIO_FIELDS if getattr(self, n) is not None]
        if given:
            warnings.warn(f"LnocModel({', '.join(given)}=...) is deprecated: simulation settings belong to the "
                          f"scenario; define SCENARIO = dict(...) beside build() in the model file "
                          f"(see docs/tutorial.md)", DeprecationWarning, stacklevel=4)

    def legacy_scenario(self) -> dict:
        """The simulation settings given the old way, by their Scenario names."""
        return {LEGACY_SCENARIO_FIELDS[n]: getattr(self, n) for n in LEGACY_SCENARIO_FIELDS
                if getattr(self, n) is not None}

    def fingerprint(self) -> str:
        """A short hash of everything that shapes the generated code."""
        text = repr(
            (
                self.name, self.h, self.relative_degree,
                _plain(self.reference) if isinstance(self.reference, Setpoint) else sp.srepr(sp.sympify(self.reference)),
                _plain(self.plant), _plain(self._hashed_law()), _plain(self.aux),
                sorted((k, _plain(v)) for k, v in self.derivatives.items()),
                sorted((str(k), str(v)) for k, v in self.state_map.items()),
                self.saturation, self.output_name,
            )
            # optional fields left at None do not change the hash of models without them
            + ((("input_ranges", sorted((str(k), repr(v)) for k, v in self.input_ranges.items())),)
               if isinstance(self.input_ranges, dict) and self.input_ranges else ())
            + ((("tunable", sorted((str(k), repr(v)) for k, v in self.tunable.items())),)
               if isinstance(self.tunable, dict) and self.tunable else ())
        )
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def _hashed_law(self):
        """The law as the hash sees it: a nu left to a family whose default is the constant
        NU_DEFAULT is that constant (so those models keep the hash they had when it was the
        field's default); the state-feedback family's scaled default stays None (its value
        follows T, Q and the estimates, which the hash has)."""
        law = self.law
        if isinstance(law, LnocLaw) and law.nu is None and not isinstance(self.aux, StateAux):
            import dataclasses as _dc

            return _dc.replace(law, nu=NU_DEFAULT)
        return law

    def declared_input_ranges(self, inputs: Sequence[str]) -> dict:
        """`input_ranges` checked against the controller's inputs (their names, in order):
        name -> (lower, upper) as floats, in input order; {} when none is declared.
        Raises ModelError naming the field: not a dict, an unknown input, a bound that is not a
        finite number within the float range, lower > upper."""
        from lnoc_codegen.errors import ModelError
        from lnoc_codegen.ir import FLOAT_MAX

        if self.input_ranges is None:
            return {}
        if not isinstance(self.input_ranges, dict):
            raise ModelError("input_ranges", f"{type(self.input_ranges).__name__} is not a dict",
                             "give {input name: (lower, upper)}, e.g. {\"theta\": (-100.0, 100.0)}")
        names = list(inputs)
        given = {}
        for key, bounds in self.input_ranges.items():
            name = key.name if isinstance(key, sp.Symbol) else key
            field_ = f"input_ranges.{name}"
            if not isinstance(name, str) or name not in names:
                raise ModelError(field_, f"{name!r} is not an input of the controller",
                                 f"use one of {', '.join(names)}")
            if name in given:
                raise ModelError(field_, "given twice (as a name and as a symbol)", "give each input once")
            if isinstance(bounds, (str, bytes)) or not hasattr(bounds, "__len__") or len(bounds) != 2:
                raise ModelError(field_, f"{bounds!r} is not a pair (lower, upper)", "give (lower, upper)")
            pair = []
            for which, b in zip(("lower", "upper"), bounds):
                try:
                    v = float(b) if not isinstance(b, bool) else None
                except (TypeError, ValueError):
                    v = None
                if v is None or not abs(v) <= FLOAT_MAX:
                    raise ModelError(field_, f"{which} bound {b!r} is not a finite number within the float range",
                                     f"give a real {which} bound with |bound| <= {FLOAT_MAX:.6g}")
                pair.append(v)
            lower, upper = pair
            if lower > upper:
                raise ModelError(field_, f"lower {lower!r} > upper {upper!r}", "give (lower, upper) with lower <= upper")
            given[name] = (lower, upper)
        return {n: given[n] for n in names if n in given}


LEGACY_SCENARIO_FIELDS = {"true_values": "true_values", "sil_plant": "plant", "sil_substeps": "substeps",
                          "sil_latency": "latency", "sensor_noise": "sensor_noise", "performance": "performance",
                          "sil_seconds": "seconds", "final_window": "final_window"}


# fields added after the hash was defined, left out of it at these values, so that a model
# without them keeps its hash (and its generated files their header)
_HASH_DEFAULTS = {"dead_zone": None, "input_delay": 0.0, "filter": None, "observe": False, "composite": 0.0,
                  "learn_every": 1}


def _plain(obj) -> str:
    if obj is None:
        return "None"
    if hasattr(obj, "__dataclass_fields__"):
        # optional fields left at None (units) do not change the hash of models without them
        return repr({f.name: _plain(getattr(obj, f.name)) for f in fields(obj)
                     if f.name != "doc" and not (f.name in ("units", "robust") and getattr(obj, f.name) is None)
                     and not (f.name in _HASH_DEFAULTS and getattr(obj, f.name) == _HASH_DEFAULTS[f.name])})
    if isinstance(obj, (list, tuple)):
        return repr([_plain(o) for o in obj])
    return sp.srepr(obj) if isinstance(obj, sp.Basic) else repr(obj)
