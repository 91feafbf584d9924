"""`lnoc check` always prints the step's estimated cycles against the period: with the board's
budget when the model has an I/O map, the step alone (saying why the I/O is not counted) when it
has none or is a consensus or manipulator model -- not only as a warning above 80 %."""
from __future__ import annotations

import json
import re

import pytest

from host_tools.cli import main
from lnoc_codegen import budget
from lnoc_codegen.compose import programs
from lnoc_codegen.loader import load

STEP = re.compile(r"step\s+(?:(\S+)\s+)?([\d,]+) / ([\d,]+) cycles \((\d+)% of the period")


@pytest.mark.parametrize("name", ["example1", "dc_motor", "consensus10"])
def test_check_prints_the_step_cycles_of_every_controller(name, capsys):
    main(["check", name])
    out = capsys.readouterr().out
    found = STEP.findall(out)
    progs = programs(load(name))
    assert len(found) == len(progs), out
    for prog, (_, cycles, period, share) in zip(progs, found):
        est = budget.estimate_cycles(prog)
        assert int(cycles.replace(",", "")) == int(est["step"])
        assert int(period.replace(",", "")) == est["period_cycles"]
        assert int(share) == round(100 * est["load"])
    if name != "dc_motor":   # no board budget: the I/O is said not to be counted, and why
        assert "the I/O is not counted" in out


def test_check_json_has_the_step_estimates(capsys):
    main(["check", "example1", "--json"])
    d = json.loads(capsys.readouterr().out)
    est = budget.estimate_cycles(programs(load("example1"))[0])
    assert d["budget"] is None
    assert [s["cycles_estimate"] for s in d["step_estimates"]] == [int(est["step"])]
    assert d["step_estimates"][0]["period_cycles"] == 16_000
