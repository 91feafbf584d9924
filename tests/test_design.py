import pytest

from host_tools.cli import main
from lnoc_codegen.design import check
from lnoc_codegen.examples import load
from lnoc_codegen.model import Differentiator, LnocLaw


def test_dc_motor_thesis_setting_warns_on_sampling():
    rep = check(load("dc_motor_thesis"))
    assert rep.ok
    warn = {f.what: f.message for f in rep.findings if f.level == "warning"}
    assert "law.T" in warn and "1.354" in warn["law.T"] and "0.001333" in warn["law.T"]
    assert "derivatives[1].C" in warn and "287.1" in warn["derivatives[1].C"]
    poles = rep.poles["error dynamics (3.14)"]
    assert all(abs(z) > 1.3 for z in poles["discrete_abs"])


def test_larger_horizon_removes_the_warning():
    rep = check(load("dc_motor_thesis", law=LnocLaw(T=0.01, Q=1000), derivatives={1: Differentiator(C=1000)}))
    assert not [f for f in rep.findings if f.level == "warning"]


@pytest.mark.parametrize("name", ["example1", "example2", "vanderpol"])
def test_thesis_examples_are_sampling_stable(name):
    rep = check(load(name))
    assert rep.ok and not [f for f in rep.findings if f.level == "warning"]
    assert max(rep.poles["error dynamics (3.14)"]["discrete_abs"]) < 1


def test_check_cli_prints_poles(capsys):
    assert main(["check", "dc_motor_thesis"]) == 0
    out = capsys.readouterr().out
    assert "-1250+1331j" in out and "WARNING" in out


def test_dc_motor_is_the_design_procedures_choice_without_a_warning():
    """Issue 25: the shipped dc_motor is what `lnoc check dc_motor --design` designs (a fixed
    point: no --set to use) and `lnoc check dc_motor` prints no WARNING."""
    from host_tools.sil.sampled_design import design

    rep = check(load("dc_motor"))
    assert rep.ok and not [f for f in rep.findings if f.level == "warning"], rep.findings
    assert design("dc_motor")["sets"] == []
