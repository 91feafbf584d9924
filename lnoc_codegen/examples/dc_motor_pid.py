"""The PID baseline of section 3.6 on the same motor (the thesis's setting, dc_motor_thesis): Kp = 45, Ki = 0.01, Kd = 7,
e' = theta_d' - omega_e with omega_e from the same differentiator, +-7 V.

Beside the thesis's gains, gains tuned for the reference motor (`tuned`, `tuned_designed`;
the VARIANTS of `lnoc sil dc_motor_pid`): the host tools' PID tuner (sil/pid_tuning.py)
minimises the mean |e| of the 8 s SIL run on the nominal reference motor (seed 0, the float
build) over (Kp, Ki, Kd), by a logarithmic grid and then Nelder-Mead on the log-gains, with
the same sensor path (encoder, differentiator) and the same +-7 V saturation.  The gains are
recorded here so that a run needs no re-tuning; re-derive them by running that module with
the venv's python (`-m` on the host tools' package, sil.pid_tuning; the generator does not
name the host tools): without options for TUNED (C = 100, explicit Euler), with `--C 1000`
for TUNED_C1000 (C = 1000, implicit).
"""
from __future__ import annotations

from lnoc_codegen.examples import dc_motor_thesis
from lnoc_codegen.model import Differentiator, Pid

# mean |e| 0.1218 rad over 8 s (the thesis's gains: 1.207); 180 closed loops
TUNED = Pid(Kp=34.18, Ki=0.01066, Kd=0.1231)
# mean |e| 0.02315 rad over 8 s on the sensor path C = 1000 (the "LNOC T=10ms C=1000"
# variant of the thesis's model; the thesis's gains there: 0.0525); 188 closed loops
TUNED_C1000 = Pid(Kp=992.6, Ki=0.01206, Kd=29.08)
DESIGNED_DIFFERENTIATOR = Differentiator(C=1000)

VARIANTS = {
    "PID tuned": {"overrides": {"law": TUNED}},
    "PID tuned C=1000": {"overrides": {"law": TUNED_C1000, "derivatives": {1: DESIGNED_DIFFERENTIATOR}}},
}

# its step is ~2,300 cycles shorter than dc_motor's (lnoc bench): ~0.33 ms to the PWM
SCENARIO = dict(dc_motor_thesis.SCENARIO, latency=0.33e-3, performance=(0.001, 1000.0), true_values={})


def build(seed: int = 0, **overrides):
    args = dict(name="dc_motor_pid", law=Pid(Kp=45, Ki=0.01, Kd=7), aux=None, doc=__doc__)
    args.update(overrides)
    return dc_motor_thesis.build(seed=seed, **args)


def tuned(seed: int = 0, **overrides):
    """The PID with the TUNED gains on the thesis's sensor path (C = 100)."""
    return build(seed=seed, **{"law": TUNED, **overrides})


def tuned_designed(seed: int = 0, **overrides):
    """The PID with the TUNED_C1000 gains on the designed LNOC's sensor path (C = 1000)."""
    return build(seed=seed, **{"law": TUNED_C1000, "derivatives": {1: DESIGNED_DIFFERENTIATOR}, **overrides})
