"""Tunable parameters (LnocModel.tunable): state fields the step reads, everything else folded;
<model>_tune checks range and finiteness, sets all or nothing, recomputes the derived constants.
The C (double and float) equals the Python reference through a change mid-run."""
from __future__ import annotations

import math

import numpy as np
import pytest

from host_tools.sil.build import CController, generate
from lnoc_codegen.compose import compose
from lnoc_codegen.errors import ModelError
from lnoc_codegen.loader import load
from lnoc_codegen.pyref import ReferenceStep

TUNE = {"law.T": (0.001, 0.05), "law.nu": (1e-7, 1e-3), "saturation": (1.0, 12.0)}


@pytest.fixture(scope="module")
def gen(tmp_path_factory):
    return generate(load("dc_motor_thesis", tunable=TUNE), tmp_path_factory.mktemp("tun"))


def test_tunables_are_states_and_the_gains_derived(gen):
    p = gen.program
    assert [t.path for t in p.tunables] == ["law.T", "law.nu", "saturation"]
    derived = dict((str(s), e) for s, e in p.derived())
    assert set(derived) == {"law_g0", "law_g1"}
    init = {s.name: s.init for s in p.states}
    # (3.13), rho = 2: gains 10 / (3 T^2) and 5 / (2 T)
    assert math.isclose(init["law_g0"], 10 / (3 * 0.001 ** 2)) and math.isclose(init["law_g1"], 5 / (2 * 0.001))
    c = gen.c_file.read_text()
    assert "state->law_g0" in c and "3333333" not in c.split("_retune_(")[0].split("default_params")[0]
    iface = __import__("json").loads((gen.out_dir / "dc_motor_thesis.interface.json").read_text())
    assert [(t["id"], t["path"], t["field"]) for t in iface["tunables"]] == [
        (0, "law.T", "tune_law_T"), (1, "law.nu", "tune_law_nu"), (2, "saturation", "tune_saturation")]


def test_a_model_without_tunables_is_unchanged():
    assert not compose(load("dc_motor_thesis")).tunables
    assert load("dc_motor_thesis").fingerprint() == load("dc_motor_thesis", tunable=None).fingerprint()
    assert load("dc_motor_thesis").fingerprint() != load("dc_motor_thesis", tunable=TUNE).fingerprint()


@pytest.mark.parametrize("real,tol", [("double", 1e-12), ("float", 2e-3)])
def test_c_equals_the_reference_through_a_change_mid_run(gen, real, tol):
    c, py = CController(gen, real), ReferenceStep(gen.program)
    k = np.arange(3000)
    theta = 1 + 2 * np.sin(4 * np.pi * k * 1e-3) - 0.05
    us_c, us_p = [], []
    for j, th in enumerate(theta):
        if j == 1500:
            assert c.tune({"law.T": 0.02, "saturation": 5.0}) == 0 == py.tune({"law.T": 0.02, "saturation": 5.0})
        us_c.append(c.step({"theta": th})["u"])
        us_p.append(py.step({"theta": th})["u"])
    a, b = np.array(us_c), np.array(us_p)
    assert np.max(np.abs(a - b)) / np.max(np.abs(b)) <= tol
    assert np.abs(b[1500:]).max() <= 5.0 + 1e-9 and np.abs(b[:1500]).max() > 5.0   # the new bound holds
    st = c.state_by_name()
    assert math.isclose(st["law_g1"], 5 / (2 * 0.02), rel_tol=1e-6)


def test_tune_refuses_out_of_range_and_non_finite_and_changes_nothing(gen):
    c = CController(gen, "float")
    before = c.state_by_name()
    assert c.tune({"law.T": 0.5}) == 1                      # id 0 refused
    assert c.tune({"saturation": float("nan")}) == 3        # id 2 refused
    assert c.tune({"law.T": 0.01, "law.nu": float("inf")}) == 2
    assert c.state_by_name() == before                      # all or nothing
    py = ReferenceStep(gen.program)
    assert py.tune({"law.T": 0.5}) == 1 and py.tune({"saturation": float("nan")}) == 3


BAD = [
    ({"aux.lam": (0.1, 1.0)}, "tunable.aux.lam", "is not a tunable field"),
    ({"law.T": (0.05, 0.01)}, "tunable.law.T", "lo < hi"),
    ({"law.T": (0.002, 0.05)}, "tunable.law.T", "outside [0.002, 0.05]"),
    ({"law.T": (0.0, 0.05)}, "tunable.law.T", "must be > 0"),
    ({"law.T": ("a", 1)}, "tunable.law.T", "lo < hi"),
]


@pytest.mark.parametrize("tunable,field,words", BAD)
def test_bad_tunables_name_the_field(tunable, field, words):
    with pytest.raises(ModelError) as exc:
        compose(load("dc_motor_thesis", tunable=tunable))
    assert exc.value.field == field and words in str(exc.value)


def test_pid_has_no_tunable_law():
    with pytest.raises(ModelError, match="tunable.law.T"):
        compose(load("dc_motor_pid", tunable={"law.T": (0.001, 0.1)}))
