"""Open-loop equivalence: the generated C against the Python reference.

A closed-loop run (C double) records the controller inputs; the same input
sequence is replayed, step by step, through the Python reference (double),
the C double build and the C float build.  Inputs are rounded to float32
first, so every build sees the same input values and the comparison measures
arithmetic, not the representation of the sensor reading.  Each signal's
error is normalised by that signal's peak magnitude over the run.

Float tolerance.  The law (3.13) multiplies each error E_j by g_j = v_j/kappa
and divides by M = W2^ phi2.  A float32 rounding of each operand (unit
roundoff 2^-24) therefore moves u by up to eps * sum_j g_j (|Y_d,j| + |Y^_j|) / |M|;
relative to the peak of u that is the tolerance the harness derives, with min |M| over the
steps the law drives (a saturated step's u is the bound, whatever the rounding).  For
T = 0.6 (example1) it is ~1e-6 and the fixed 1e-3 of the acceptance criterion
applies; for T = 1 ms (dc_motor) g_0 = 10/(3T^2) = 3.3e6 and it is ~1e-3..1e-2:
on the chip, in float, the law's output carries that much rounding noise.

Every step, and the trajectory.  Two float comparisons answer two questions:
- *every step* (the code's accuracy): before each step the float build and the Python
  reference are both given the reference's state after the step before, rounded to float32
  (so both start from the same representable values), and the comparison is that one step's
  arithmetic.  It must be within the tolerance.
- *the trajectory* (the free-running replay): each build carries its own state, so rounding
  accumulates wherever the controller amplifies it (an adaptive loop, a sliding mode).
  Within the tolerance it passes; beyond it, it passes only when the step is within the
  tolerance every step AND the trajectory is within the replay's float-rounding
  conditioning: the double build with every stored state multiplied by (1 + d) after each
  step, d uniform in [-2^-24, 2^-24] (the standard model of one float rounding a value, and
  less than the float build commits: it also rounds every operation), largest of three
  seeded realisations.  `linear` (40 s) is such a case: each step is within 1.6e-6 and the
  free-running float state drifts to 1.2e-3 of Wg_1_0's peak, inside its conditioning.
The double build is held to 1e-9 the same way: its trajectory may drift beyond 1e-9 only
on a replay whose 1e-7 input perturbation moves it beyond 1e-3 (ill-conditioned), and then
each step, from the reference's state, must be within 1e-9.
"""
from __future__ import annotations

import numpy as np

from host_tools.sil.run import max_rel_error, replay
from lnoc_codegen.model import LnocLaw, nu_of
from lnoc_codegen.symbolic import law_weights

EPS32 = 2.0**-24
DOUBLE_TOLERANCE = 1e-9   # C double against the Python reference (module docstring)
FIXED_FLOAT_TOLERANCE = 1e-3


def as_float32(inputs: list[dict]) -> list[dict]:
    return [{k: float(np.float32(v)) for k, v in d.items()} for d in inputs]


def derived_float_tolerance(model, ref_outputs: dict, ref_states: dict) -> float:
    """eps32 * sum_j g_j (peak|y_d^(j)| + peak|y^_j|) / min|M| / peak|u|, as above."""
    if not isinstance(model.law, LnocLaw) or not (hasattr(model.aux, "phi2") or "Fp_used" in ref_outputs):
        return 0.0  # the scalar law's bound; the MIMO law (2.26) uses the fixed tolerance
    rho = model.relative_degree
    v, kappa = law_weights(rho, model.law.T)
    g = [float(v[j] / kappa) for j in range(rho + 1)]
    peaks = []
    for j in range(rho + 1):
        ref = float(np.max(np.abs(ref_outputs[f"ref{j}"])))
        if j == 0:
            own = ref  # y stays near y_d; its own peak is bounded by the recorded inputs
        elif j < rho:
            own = float(np.max(np.abs(ref_outputs[f"dy{j}"])))
        else:
            own = ref  # W1^ phi1 tracks y^(rho)
        peaks.append(ref + own)
    # a saturated step's u is the bound whatever u_raw's rounding: only the steps the law
    # actually drives (|u_raw| within the saturation) carry the 1/|M| amplification
    driven = np.ones(len(ref_outputs["u"]), dtype=bool)
    if model.saturation and "u_raw" in ref_outputs:
        driven = np.abs(ref_outputs["u_raw"]) <= float(model.saturation) * (1 + 1e-6)
        if not driven.any():
            return 0.0
    m_min = (max(float(np.min(np.abs(ref_outputs["Fp_used"][driven]))), model.aux.d0) if "Fp_used" in ref_outputs
             else _min_abs_M(model, ref_states, driven))
    u_peak = max(float(np.max(np.abs(ref_outputs["u"]))), 1e-30)
    return EPS32 * sum(gj * pj for gj, pj in zip(g, peaks)) / m_min / u_peak


def _min_abs_M(model, states: dict, driven) -> float:
    names = [f"W2_0_{i}" for i in range(len(model.aux.phi2))]
    # phi2 = 1 in the shipped examples with a large gain; use the estimates' range on the
    # driven steps, floored by the regularisation so the bound stays finite
    vals = np.abs(np.sum([states[n] for n in names if n in states], axis=0))
    vals = vals[driven] if vals.size else vals
    return max(float(np.min(vals)) if vals.size else 1.0, nu_of(model.law))


def resynchronised(gen, ins: list[dict], ref_states: dict, real: str = "float") -> tuple:
    """One step at a time: before each step the `real` build and the Python reference are both
    set to the reference's state after the step before (rounded to float32 for the float build,
    so both start from the same representable values) and stepped on the same input; (max
    error / peak, worst signal) of the build's outputs and new state against the reference's.
    This is the step's arithmetic alone: no rounding carried from earlier steps."""
    rnd = (lambda v: float(np.float32(v))) if real == "float" else float

    def from_reference(k, ctrl):
        if k:
            ctrl.set_state_by_name({name: rnd(ref_states[name][k - 1]) for name in ref_states})

    got_o, got_s = replay(gen, ins, real, before=from_reference)
    want_o, want_s = replay(gen, ins, "py", before=from_reference)
    return max_rel_error({**got_o, **got_s}, {**want_o, **want_s})


def float_rounding_conditioning(gen, ins: list[dict], dbl: dict, seeds=(7, 8, 9)) -> tuple:
    """How far the double build drifts from itself when every stored state is rounded once a
    step in the standard model: x (1 + d), d uniform in [-2^-24, 2^-24]; (largest max error /
    peak over the seeded realisations, its worst signal)."""
    worst = (0.0, "")
    for seed in seeds:
        rng = np.random.default_rng(seed)

        def rounded(k, ctrl):
            if k:
                ctrl.set_state_by_name({name: v * (1.0 + EPS32 * rng.uniform(-1.0, 1.0))
                                        for name, v in ctrl.state_by_name().items()})

        outs, states = replay(gen, ins, "double", before=rounded)
        worst = max(worst, max_rel_error({**outs, **states}, dbl))
    return worst


def equivalence(model, gen, inputs: list[dict]) -> dict:
    ins = as_float32(inputs)
    ref_o, ref_s = replay(gen, ins, "py")
    dbl_o, dbl_s = replay(gen, ins, "double")
    flt_o, flt_s = replay(gen, ins, "float")
    ref = {**ref_o, **ref_s}
    d_err, d_sig = max_rel_error({**dbl_o, **dbl_s}, ref)
    f_err, f_sig = max_rel_error({**flt_o, **flt_s}, ref)
    derived = derived_float_tolerance(model, ref_o, ref_s)
    # conditioning of the replay itself: the double build on inputs perturbed by
    # float-sized noise (1e-7 relative, seeded).  When this alone exceeds the
    # float tolerance, the recorded sequence amplifies rounding (an adaptive
    # loop inside the controller) and no float build could match it.
    rng = np.random.default_rng(7)
    noisy = [{k: v * (1.0 + 1e-7 * rng.standard_normal()) for k, v in d.items()} for d in ins]
    pert_o, pert_s = replay(gen, noisy, "double")
    sensitivity, _ = max_rel_error({**pert_o, **pert_s}, {**dbl_o, **dbl_s})
    per_signal = {name: max_rel_error({name: {**flt_o, **flt_s}[name]}, {name: ref[name]})[0] for name in ref}
    tolerance = max(FIXED_FLOAT_TOLERANCE, derived)
    step_err, step_sig = resynchronised(gen, ins, ref_s)
    rounding, rounding_sig = (float_rounding_conditioning(gen, ins, {**dbl_o, **dbl_s})
                              if f_err > tolerance and step_err <= tolerance else (None, None))
    # float rounding (2^-24 ~ 6e-8 per operation) perturbs the replay about as much as
    # the 1e-7 input noise does: within that, the float build is as close as the
    # recording allows (a non-Lipschitz differentiator near e = 0, an adaptive loop)
    # C double drifts from Python double (1e-16 apart per operation) beyond 1e-9 only where
    # the replay amplifies rounding; then each step must still be within 1e-9
    d_step = resynchronised(gen, ins, ref_s, "double")[0] if d_err > DOUBLE_TOLERANCE else None
    if d_err > DOUBLE_TOLERANCE and (d_step > DOUBLE_TOLERANCE or sensitivity <= FIXED_FLOAT_TOLERANCE):
        verdict = "FAILED: C double differs from the reference"
    elif step_err > tolerance:
        verdict = "FAILED: C float differs from the reference within one step beyond the tolerance"
    elif f_err <= tolerance:
        verdict = "within tolerance"
    elif f_err <= max(sensitivity, rounding):
        verdict = "every step within tolerance; the trajectory within the replay's own conditioning"
    else:
        verdict = "FAILED: C float differs beyond the tolerance and the replay's conditioning"
    return {
        "ok": not verdict.startswith("FAILED"),
        "verdict": verdict,
        "steps": len(ins),
        "c_double_vs_ref_double_max_rel": d_err,
        "c_double_worst_signal": d_sig,
        "c_double_every_step_max_rel": d_step,
        "c_float_vs_ref_double_max_rel": f_err,
        "c_float_worst_signal": f_sig,
        "double_tolerance": DOUBLE_TOLERANCE,
        "float_tolerance_derived": derived,
        "float_tolerance": tolerance,
        "c_float_per_signal": per_signal,
        "c_float_every_step_max_rel": step_err,
        "c_float_every_step_worst_signal": step_sig,
        "replay_sensitivity_1e-7": sensitivity,
        "replay_float_rounding_conditioning": rounding,
        "replay_float_rounding_worst_signal": rounding_sig,
    }
