import json

import pytest

import sympy as sp

from host_tools.cli import main
from lnoc_codegen.flops import count

x, y, z = sp.symbols("x y z", real=True)


def test_count_rules():
    assert count(x + y + z).flops == 2
    assert count(x * y * z).flops == 2
    assert count(x / y).flops == 1
    assert count(-x * y).flops == 1  # negation is free
    assert count(x**2).flops == 1
    c = count(sp.sin(x) * sp.sqrt(y))
    assert c.flops == 1 and dict(c.functions) == {"sin": 1, "sqrt": 1}
    pw = count(sp.Piecewise((x * y * z, x > 0), (x, True)))
    assert pw.flops == 2 and pw.comparisons == 1


def test_flops_json_contract(capsys):
    assert main(["flops", "dc_motor", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    # learn: the filtered learning's update, every 2nd step (learn_every = 2), a block of its own
    assert set(out["blocks"]) == {"reference", "differentiator", "law", "saturation", "aux", "learn"}
    assert out["total"] == sum(out["blocks"].values())
    # sin/cos of the reference come from a table (4 pi at 1 kHz is an exact phase)
    assert out["functions"] == {"copysign": 3, "sqrt": 1}
    assert out["total"] == FLOPS["dc_motor"]


# FLOPs per step of every shipped example, pinned: a change of the lowering (or of a block's
# equations) that changes the count must change this table on purpose (`lnoc flops X --json`)
# (dc_motor 35 -> 31 and dc_motor_pid 19 -> 15: y_d and its derivatives read from their tables;
# vessel 209 -> 207: two products by 0.1 shared; dc_motor 31 -> 74, issue 25: the thesis's setting is
# dc_motor_thesis, the designed dc_motor learns five estimates from filtered regressors, its law
# inverts the dead-zone: law 10 -> 20, aux 15 -> 16, learn 32, counted on the steps it runs)
FLOPS = {"dc_motor": 74, "dc_motor_thesis": 31, "example1": 41, "example2": 52, "vanderpol": 49, "linear": 71, "vessel": 207,
         "vessel_noisy": 207, "dc_motor_nn": 291, "dc_motor_pid": 15, "ch4_sim": 6188}


@pytest.mark.parametrize("name", sorted(FLOPS))
def test_flop_totals_are_pinned(name, capsys):
    assert main(["flops", name, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["total"] == FLOPS[name] == sum(out["blocks"].values())
