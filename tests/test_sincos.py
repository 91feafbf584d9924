"""sin and cos of one measured angle computed once (lnoc_codegen/ir.py SINCOS_DOC): the float
build's lnoc_sincos_ against the exact values, within the stated bound, on the host (the same C
as the chip's; tests/test_fastpaths.py shows the building blocks bit-identical there)."""
from __future__ import annotations

import math
import struct
import subprocess

import numpy as np
import pytest

from host_tools.sil.build import generate
from lnoc_codegen.loader import load

HARNESS = r"""
#include <stdio.h>
#include "vessel.c"
int main(void)
{
    float a;
    while (fread(&a, sizeof a, 1, stdin) == 1) {
        lnoc_sincos_t r = lnoc_sincos_(a);
        fwrite(&r.s, sizeof r.s, 1, stdout);
        fwrite(&r.c, sizeof r.c, 1, stdout);
    }
    return 0;
}
"""


@pytest.fixture(scope="module")
def sincos(tmp_path_factory):
    gen = generate(load("vessel"))
    assert "lnoc_sincos_(in->x3)" in gen.c_file.read_text()   # vessel's law needs sin x3 and cos x3
    d = tmp_path_factory.mktemp("sincos")
    (d / "t.c").write_text(HARNESS)
    exe = d / "t"
    subprocess.run(["gcc", "-std=c99", "-O2", "-DLNOC_REAL=float", "-I", str(gen.out_dir), str(d / "t.c"), "-o",
                    str(exe), "-lm"], check=True)

    def run(angles):
        a = np.asarray(angles, dtype=np.float32)
        out = subprocess.run([str(exe)], input=a.tobytes(), capture_output=True, check=True).stdout
        sc = np.frombuffer(out, dtype=np.float32).reshape(-1, 2)
        return a.astype(np.float64), sc[:, 0].astype(np.float64), sc[:, 1].astype(np.float64)

    return run


def test_within_the_stated_bound(sincos):
    # mutations caught: the r_ term dropped from the sine; the fraction computed wrongly
    # (turns - floor(turns) / 2)
    rng = np.random.default_rng(5)
    angles = np.concatenate([rng.uniform(-7, 7, 20000), rng.uniform(-200, 200, 5000),
                             [0.0, -0.0, math.pi, -math.pi, math.pi / 2, 1e-30, -1e-3, 6.283185, 2 ** 22 + 0.5]])
    a, s, c = sincos(angles)
    bound = 3.1e-7 + 1.2e-7 * np.abs(a) + 2 ** -24
    assert np.all(np.abs(s - np.sin(a)) <= bound)
    assert np.all(np.abs(c - np.cos(a)) <= bound)


def test_beyond_the_table_range_and_non_finite(sincos):
    a, s, c = sincos([2.0 ** 23, -3e9, float("inf"), float("nan")])
    f32 = lambda v: struct.unpack("f", struct.pack("f", v))[0]
    assert s[0] == pytest.approx(f32(math.sin(2.0 ** 23)), abs=1e-6) and c[1] == pytest.approx(math.cos(-3e9), abs=1e-3)
    assert math.isnan(s[2]) and math.isnan(c[2]) and math.isnan(s[3]) and math.isnan(c[3])


def test_a_pair_is_printed_only_in_its_own_block(monkeypatch, tmp_path):
    # vessel's law pairs sin x3 and cos x3; a later block (the auxiliary system, in another C
    # function) that takes sin x3 must call LNOC_SIN itself, not read the law's pair (mutation
    # caught: the printer's pairs kept from one block to the next: 'law_sc0' undeclared)
    import importlib

    import sympy as sp

    from lnoc_codegen.lower import Line, lower

    emit = importlib.import_module("lnoc_codegen.backends.c.emit")

    def with_probe(program, cse=True):
        blocks = lower(program, cse)
        x3 = next(i.symbol for i in program.inputs if i.name == "x3")
        next(b for b in blocks if b.name == "aux").lines.insert(0, Line(sp.Symbol("aux_probe", real=True),
                                                                        sp.sin(x3), "signal"))
        return blocks

    monkeypatch.setattr(emit, "lowered", with_probe)
    gen = generate(load("vessel"), tmp_path / "gen")
    text = gen.c_file.read_text()
    assert "aux_probe = LNOC_SIN(in->x3)" in text and "lnoc_sincos_(in->x3)" in text
    for real in ("float", "double"):
        subprocess.run(["gcc", "-std=c99", "-O0", f"-DLNOC_REAL={real}", "-c", str(gen.c_file), "-o",
                        str(tmp_path / f"v_{real}.o")], check=True)


def test_a_measured_angle_without_a_periodic_reference_builds_in_double(tmp_path):
    """vessel with a constant reference: lnoc_sincos_ of x3 but no two-level phase.  The tables
    only lnoc_sincos_'s float path reads must not be emitted into the double build, which
    -Werror (unused variable) refuses; mutation caught: the #if around them removed."""
    from host_tools.sil.build import compile_host

    gen = generate(load("vessel", reference=[3.0, 1.0]), tmp_path)
    text = gen.c_file.read_text()
    assert "lnoc_sincos_(in->x3)" in text and not gen.program.phases
    for real in ("double", "float"):
        assert compile_host(gen, real).exists()
