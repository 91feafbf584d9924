"""The float build's fast paths (templates/_fastpaths.j2) against the plain C operators.

A comparison with a constant reads the bit pattern of x, a product with +-2^k moves the
exponent field: both must give exactly what `x < c` and `c * x` give, for every float
(NaNs of both signs, -0.0, infinities, subnormals, the constants' neighbours, the edges of
the exponent range).  The harness is the template itself compiled by the host gcc with
the project's strict flags, the calls printed by the generator's own printer; the chip
half is a dc_motor replay on the simulated ATmega328P against the host float build, bit
for bit."""
from __future__ import annotations

import struct
import subprocess

import numpy as np
import pytest
import sympy as sp

from lnoc_codegen.backends.c.emit import _env
from lnoc_codegen.backends.c.printer import LnocCPrinter, float32_bits

SEED = 20240613
RANDOM_PATTERNS = 20000
STRICT = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion", "-Wfloat-conversion", "-pedantic"]
X = sp.Symbol("x")
PRINTER = LnocCPrinter({X: "x"})

# the prelude model.c.j2 gives the template: the scalar-kind test and LNOC_INLINE
PRELUDE = """#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <math.h>
#define LNOC_REAL float
#define LNOC_KIND_float 1
#define LNOC_KIND_double 2
#define LNOC_CAT_(a, b) a##b
#define LNOC_CAT(a, b) LNOC_CAT_(a, b)
#define LNOC_F(x) x##f
#define LNOC_INLINE static inline __attribute__((always_inline))
"""

CONSTANTS = ["0.0", "-0.0", "1e-06", "-1e-06", "0.03125", "0.0078125", "7.0", "-7.0", "100.0", "-100.0",
             "10.0", "1000.0", "0.00010000000474974513", "0.1", "-0.1", "1.0", "-1.0",
             "3.4028234663852886e+38", "-3.4028234663852886e+38",     # +-FLT_MAX
             "1e-45", "-1e-45", "1.1754943508222875e-38", "-5.877471754111438e-39",  # subnormals, FLT_MIN
             "9.57541715251864e-06", "14.309787273406982"]            # a double on a float midpoint
OPS = {"<": sp.StrictLessThan, "<=": sp.LessThan, ">": sp.StrictGreaterThan, ">=": sp.GreaterThan,
       "==": sp.Eq, "!=": sp.Ne}
SCALE_EXPONENTS = [1, 2, 3, 5, 24, 64, -1, -2, -3, -5, -24, -64]
MAGNITUDE = 0x7FFFFFFF
SIGN = 0x80000000


def _random_constants(rng, n=12) -> list[str]:
    """Finite floats from random bit patterns, printed as the generator prints a double."""
    out = []
    while len(out) < n:
        bits = int(rng.integers(0, 2**32))
        if bits & 0x7F800000 != 0x7F800000:
            out.append(repr(struct.unpack("<f", struct.pack("<I", bits))[0]))
    return out


def _neighbours(bits: int) -> list[int]:
    """bits and the floats next to it on both sides (through zero), with their negations."""
    m, s = bits & MAGNITUDE, bits & SIGN
    near = [bits, s | (m + 1)] + ([s | (m - 1)] if m else [SIGN ^ s | 1])
    return near + [b ^ SIGN for b in near]


def _inputs(constants: list[str], rng) -> np.ndarray:
    specials = [0, SIGN, 0x7F800000, 0xFF800000,                                  # zeros, infinities
                0x7FC00000, 0x7F800001, 0x7FFFFFFF, 0xFFC00000, 0xFF800001, 0xFFFFFFFF,  # NaNs, both signs
                1, 2, 0x00400000, 0x007FFFFF, 0x00800000, 0x7F7FFFFF]             # subnormals, FLT_MIN, FLT_MAX
    edges = [s | e << 23 | m for s in (0, SIGN) for e in range(256) for m in (0, 1, 0x400000, 0x7FFFFF)]
    near = [b for c in constants for b in _neighbours(float32_bits(c))]
    pool = specials + [b ^ SIGN for b in specials] + edges + near
    return np.concatenate([np.array(pool, dtype=np.uint32),
                           rng.integers(0, 2**32, RANDOM_PATTERNS, dtype=np.uint64).astype(np.uint32)])


def _harness(cases: list[tuple[str, str, str]]) -> str:
    """A C program reading floats from stdin; per case (kind, fast, plain) it prints the number
    of inputs where the two differ and the first such input.  kind "bool" compares truth
    values, "bits" the bit patterns of the results."""
    lines = [PRELUDE, _env().get_template("_fastpaths.j2").render(),
             "static uint32_t bits_of(float f) { uint32_t u; memcpy(&u, &f, 4); return u; }",
             "static float xs[65536];",
             "int main(void) {",
             "    size_t n = fread(xs, 4, 65536, stdin);"]
    for i, (kind, fast, plain) in enumerate(cases):
        same = "(((FAST) != 0) == ((PLAIN) != 0))" if kind == "bool" else "(bits_of(FAST) == bits_of(PLAIN))"
        lines.append(f"    {{ size_t bad = 0; uint32_t first = 0;\n"
                     f"      for (size_t i = 0; i < n; ++i) {{ const float x = xs[i];\n"
                     f"        if (!{same.replace('FAST', fast).replace('PLAIN', plain)}) "
                     f"{{ if (!bad) first = bits_of(x); ++bad; }} }}\n"
                     f"      printf(\"{i} %lu %08lx\\n\", (unsigned long)bad, (unsigned long)first); }}")
    lines += ["    return 0;", "}"]
    return "\n".join(lines)


def _run(cases, xs: np.ndarray, tmp_path) -> list[str]:
    """Compile and run the harness; the cases that differ somewhere, described."""
    src, exe = tmp_path / "fastpaths.c", tmp_path / "fastpaths"
    src.write_text(_harness(cases))
    subprocess.run(["gcc", *STRICT, str(src), "-o", str(exe), "-lm"], check=True, capture_output=True)
    out = subprocess.run([str(exe)], input=xs.astype("<u4").tobytes(), check=True, capture_output=True).stdout
    rows = [line.split() for line in out.decode().splitlines()]
    assert len(rows) == len(cases)
    return [f"{cases[int(i)][1]}: {bad} inputs differ, first 0x{first}" for i, bad, first in rows if bad != "0"]


def _comparison_cases(constants: list[str]) -> list[tuple[str, str, str]]:
    cases = []
    for text in constants:
        c = sp.Float(float(text))
        for op, rel in OPS.items():
            for lhs, plain_lhs in ((X, "x"), (sp.Abs(X), "fabsf(x)")):
                fast = PRINTER._print(rel(lhs, c, evaluate=False))
                if text.startswith("-0.0"):   # sympy has no -0.0: the generator's call with the literal's text
                    fast = fast.replace("LNOC_F(0.0)", "LNOC_F(-0.0)")
                assert fast.startswith("LNOC_"), fast
                cases.append(("bool", fast, f"{plain_lhs} {op} LNOC_F({text})"))
    return cases


def test_comparisons_give_the_c_operators_truth_value_on_every_float(tmp_path):
    rng = np.random.default_rng(SEED)
    constants = CONSTANTS + _random_constants(rng)
    cases = _comparison_cases(constants)
    assert len(cases) == 12 * len(constants)
    assert _run(cases, _inputs(constants, rng), tmp_path) == []


def test_products_by_a_power_of_two_give_the_product_bit_for_bit(tmp_path):
    rng = np.random.default_rng(SEED)
    cases = []
    for k in SCALE_EXPONENTS:
        for c in (2.0**k, -(2.0**k)):
            fast = PRINTER._print(sp.Mul(sp.Float(c), X))
            assert fast == f"LNOC_MUL2K(LNOC_F({c!r}), x, {k})"
            cases.append(("bits", fast, f"LNOC_F({c!r})*x"))
    assert _run(cases, _inputs([], rng), tmp_path) == []


def test_constant_bits_are_those_of_the_compiled_literal(tmp_path):
    """The generator rounds the literal's decimal text once, as gcc does: rounding through
    the double would be one ulp off for the last two constants (a double on a midpoint)."""
    rng = np.random.default_rng(SEED)
    texts = CONSTANTS + _random_constants(rng, 50) + ["3.4028235e+38", "3.4028235677973366e+38",  # FLT_MAX
                                                      "3.4028235677973367e+38", "-1e39",      # inf
                                                      "1e-50", "-1e-50"]                       # zeros
    src, exe = tmp_path / "bits.c", tmp_path / "bits"
    body = "\n".join(f'    {{ const float f = {t}f; memcpy(&u, &f, 4); printf("%08lx\\n", (unsigned long)u); }}'
                     for t in texts)
    src.write_text(f"#include <stdio.h>\n#include <string.h>\n#include <stdint.h>\n"
                   f"int main(void) {{\n    uint32_t u;\n{body}\n    return 0;\n}}\n")
    subprocess.run(["gcc", "-std=c99", str(src), "-o", str(exe)], check=True, capture_output=True)
    compiled = [int(line, 16) for line in subprocess.run([str(exe)], check=True, capture_output=True,
                                                         text=True).stdout.split()]
    # either zero is +0.0 for a comparison constant (-0.0 == +0.0, x < -0.0 is x < +0.0);
    # a literal that rounds to an infinity gets no fast path
    expected = [0 if b & MAGNITUDE == 0 else None if b & MAGNITUDE == 0x7F800000 else b for b in compiled]
    assert expected[-6:] == [0x7F7FFFFF, 0x7F7FFFFF, None, None, 0, 0]
    assert [float32_bits(t) for t in texts] == expected


def test_printer_scales_the_first_factor_and_keeps_divisions():
    y, z = sp.symbols("y z")
    p = LnocCPrinter({X: "x", y: "y", z: "z"})
    assert p._print(-2 * X * y) == "LNOC_MUL2K(LNOC_F(-2.0), x, 1)*y"
    assert p._print(X * y / (2 * z)) == "LNOC_MUL2K(LNOC_F(0.5), x, -1)*y/z"
    assert p._print(2 / X) == "LNOC_F(2.0)/x"
    assert p._print(3 * X) == "LNOC_F(3.0)*x"
    assert p._print(sp.Lt(5, X)) == "LNOC_GT(x, LNOC_F(5.0), 0x40A00000ul)"
    assert p._print(sp.Lt(X, 1e39)) == "x < LNOC_F(1e+39)"   # inf in float: the plain operator


def _preprocessed(gen, real: str) -> str:
    return subprocess.run(["gcc", "-E", "-P", f"-DLNOC_REAL={real}", "-I", str(gen.out_dir), str(gen.c_file)],
                          check=True, capture_output=True, text=True).stdout


def test_only_the_float_build_takes_the_fast_paths(gen_cache):
    _, gen = gen_cache("dc_motor_thesis")
    fast = ("lnoc_lt_bits(", "lnoc_eq_bits(", "lnoc_mul2k(")
    step_float = _preprocessed(gen, "float").split("dc_motor_thesis_output_(", 1)[1]
    step_double = _preprocessed(gen, "double").split("dc_motor_thesis_output_(", 1)[1]
    assert all(f in step_float for f in fast)
    assert not any(f in step_double for f in fast)
    assert "((aux_t0) < (-100.0))" in step_double and "((-4.0)*(aux_k0))" in step_double


@pytest.mark.slow
def test_dc_motor_on_the_chip_is_bit_identical_to_the_host_float_build(gen_cache):
    from host_tools.pil.replay import replay_avr
    from host_tools.sil.equivalence import as_float32
    from host_tools.sil.run import replay, run_closed_loop

    model, gen = gen_cache("dc_motor")
    assert "LNOC_LT(" in gen.c_file.read_text() and "LNOC_MUL2K(" in gen.c_file.read_text()
    steps = 2000
    traj = run_closed_loop(model, seconds=steps * float(model.h), controller="double", gen=gen)
    ins = as_float32(traj.inputs[:steps])
    host_o, host_s = replay(gen, ins, "float")
    rows = replay_avr("dc_motor", ins)
    host = {**host_o, **host_s}
    common = [k for k in host if k in rows[0]]
    assert {"u", "ref0", "W1_0_0", "W2_0_0", "diff_z2"} <= set(common)
    differ = {}
    for k in common:
        chip = np.array([r[k] for r in rows], dtype=np.float32).view(np.uint32)
        ours = np.asarray(host[k], dtype=np.float32).view(np.uint32)
        assert len(chip) == len(ours) == steps
        if (chip != ours).any():
            differ[k] = int((chip != ours).sum())
    assert differ == {}
