"""Messages that tell the truth (issue 26): no advice the model already follows, and the I/O
map's numbers with their signals' units."""
from __future__ import annotations

import json
import pathlib

from host_tools.cli import main
from lnoc_codegen.design import learning_advice
from lnoc_codegen.iomap import Analog, DigitalIn, Encoder, HBridge, IoMap, UnipolarPWM

HEATER = str(pathlib.Path(__file__).resolve().parent / "plants" / "heater.py")   # xdist workers run elsewhere
OVER = [{"loop": "s (3.10)", "max_ratio": 1.9, "fraction_over": 0.116, "damping": 0.1}]


def test_learning_advice_under_euler_advises_implicit():
    (f,) = learning_advice(OVER, "euler")
    assert f.level == "warning" and "use scheme='implicit'" in f.message


def test_learning_advice_under_implicit_gives_no_advice_it_follows():
    # mutation: the old message (the same for both schemes) says "use scheme='implicit'"
    (f,) = learning_advice(OVER, "implicit")
    assert f.level == "info"
    assert "use scheme" not in f.message and "implicit scheme this model uses" in f.message


def test_sil_of_an_implicit_model_does_not_advise_implicit(capsys):
    assert main(["sil", "dc_motor_thesis", "--seconds", "2", "--no-variants", "--set", "aux.scheme=implicit",
                 "--json"]) == 0
    findings = json.loads(capsys.readouterr().out)["design"]["findings"]
    learning = [f for f in findings if f["what"].startswith("learning loop")]
    assert learning, findings   # h K ||phi||^2 passes its Euler bound on this run (1.9 x)
    assert not [f for f in findings if "use scheme='implicit'" in f["message"]]


def test_the_io_line_carries_the_signals_units():
    io = IoMap(inputs={"T": Analog(channel="A0", gain=25.0, oversample=4), "theta": Encoder(cpr=1000),
                       "door": DigitalIn(pin="D4", low=0.0, high=1.0)},
               outputs={"u": UnipolarPWM(pin="D6", full_scale=12.0), "v": HBridge()})
    line = io.describe({"T": "degC", "theta": "rad", "door": "1", "u": "V"})
    assert "T <- ADC A0 (25 degC per V + 0 degC, x4)" in line
    assert "theta <- encoder D2/D3 (1000 counts/rev, 0.00628319 rad per count)" in line
    assert "door <- pin D4 (0/1)" in line          # dimensionless: no unit word
    assert "u -> PWM D6 (0..12 V)" in line
    assert "ADC A0 (25 per V + 0, x4)" in io.describe()   # no units known: the bare numbers


def test_build_prints_the_io_line_with_units(capsys, tmp_path):
    # the heater of tests/plants declares T in degC; mutation: api.build_firmware calling describe()
    assert main(["build", HEATER, "--build-dir", str(tmp_path), "--json"]) == 0
    b = json.loads(capsys.readouterr().out)
    assert "T <- ADC A0 (20 degC per V + 0 degC, x4)" in b["io"], b["io"]
