"""The PIL's C motor (host_tools/pil/motor.c, RK4 at 10 us) agrees with the SIL's
Python ReferenceDCMotor (RK4 at 100 us) on an open-loop voltage profile."""
from __future__ import annotations

import subprocess

import numpy as np

from host_tools.pil import build
from host_tools.sil.plants import ReferenceDCMotor, rk4

THETA_ATOL = 1e-5      # rad; measured 4e-7 (the two step sizes), one count is 6e-3


def profile() -> np.ndarray:
    t = np.arange(3000) * 1e-3
    # inside the dead-zone, a step, a reversal at -6.5 V, then a sine through zero
    return np.where(t < 0.5, 0.2, np.where(t < 1.0, 4.0, np.where(t < 1.5, -6.5, 7 * np.sin(2 * np.pi * 1.3 * t))))


def test_c_motor_matches_python_reference_motor():
    u = profile()
    pil = build.build_harness()
    p = subprocess.run([str(pil), "--openloop"], input="\n".join(repr(float(v)) for v in u),
                       capture_output=True, text=True, check=True)
    c = np.loadtxt(p.stdout.splitlines())
    assert c.shape == (len(u) + 1, 4)

    m = ReferenceDCMotor()
    x = list(m.x0)
    theta, omega = [x[0]], [x[1]]
    for uk in u:
        x = rk4(m.rhs, x, m.apply(float(uk)), 1e-3, m.substeps)
        theta.append(x[0])
        omega.append(x[1])
    theta = np.array(theta)
    assert np.abs(theta).max() > 10            # the profile really moves the motor
    assert abs(theta[500]) < 0.01              # 0.2 V is inside the 0.3 V dead-zone: only a slow creep
    np.testing.assert_allclose(c[:, 1], theta, rtol=0, atol=THETA_ATOL)
    np.testing.assert_allclose(c[:, 2], omega, rtol=0, atol=1e-3)
    counts = np.array([m.counts(v) for v in theta])
    assert np.count_nonzero(counts != c[:, 3]) <= 1
