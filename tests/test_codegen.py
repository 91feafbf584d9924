"""The emitted C: golden files, strict compilation with gcc and avr-gcc, the header contract."""
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from host_tools.sil.build import AVR_CFLAGS, generate
from lnoc_codegen.examples import NAMES, load

GOLDEN = Path(__file__).parent / "golden"
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion", "-Wfloat-conversion", "-pedantic"]


@pytest.fixture(scope="module", params=NAMES)
def generated(request, tmp_path_factory):
    model = load(request.param)
    return model, generate(model, tmp_path_factory.mktemp(request.param))


def test_golden_files(generated, update_golden):
    model, gen = generated
    if update_golden:   # writing the goldens compares nothing: say so instead of passing
        GOLDEN.mkdir(exist_ok=True)
        changed = [p.name for p in (gen.h_file, gen.c_file)
                   if not (GOLDEN / p.name).exists() or (GOLDEN / p.name).read_text() != p.read_text()]
        for path in (gen.h_file, gen.c_file):
            shutil.copy(path, GOLDEN / path.name)
        pytest.skip(f"--update-golden: wrote {', '.join(changed) or 'nothing new'} (review the diff)")
    for path in (gen.h_file, gen.c_file):
        golden = GOLDEN / path.name
        assert golden.exists(), f"no golden file {golden}; run pytest --update-golden"
        assert path.read_text() == golden.read_text(), f"{path.name} differs from {golden} (pytest --update-golden)"


@pytest.mark.parametrize("real", ["float", "double"])
def test_golden_compiles_with_strict_gcc(generated, real, tmp_path):
    _, gen = generated
    src = GOLDEN / gen.c_file.name
    subprocess.run(["gcc", *STRICT, f"-DLNOC_REAL={real}", "-I", str(GOLDEN), "-c", str(src),
                    "-o", str(tmp_path / "x.o")], check=True, capture_output=True)


def test_golden_compiles_with_avr_gcc(generated, tmp_path):
    _, gen = generated
    src = GOLDEN / gen.c_file.name
    proc = subprocess.run(["avr-gcc", *AVR_CFLAGS, "-I", str(GOLDEN), "-c", str(src), "-o", str(tmp_path / "x.o")],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_header_contract(generated):
    model, gen = generated
    for path in (gen.h_file, gen.c_file):
        head = path.read_text().splitlines()[:5]
        text = "\n".join(head)
        assert "DO NOT EDIT" in text and model.fingerprint() in text and f'"{model.name}"' in text
        m = re.search(r"FLOPs per step: (\d+)", text)
        assert m and int(m.group(1)) == gen.flops["total"]
    c = gen.c_file.read_text()
    assert "malloc" not in c
    assert "#ifndef LNOC_REAL" in gen.h_file.read_text()
    # every literal goes through LNOC_F, so the float build gets the f suffix
    body = re.sub(r"/\*.*?\*/", "", c.split(f"unsigned {model.name}_step", 1)[1], flags=re.S)
    bare = re.findall(r"(?<![\w(.])\d+\.\d+(?:e[-+]?\d+)?(?![\w)])", body)
    assert bare == [], bare


def test_every_block_of_a_golden_example_is_lowered_by_sympys_cse(generated):
    """The golden files are sympy's CSE and term order: no block of a shipped example is above
    lower.LARGE_BLOCK (mutation caught: LARGE_BLOCK = 60 moves vessel's aux to linear_cse)."""
    from lnoc_codegen.lower import lowered

    _, gen = generated
    assert not [lb.name for lb in lowered(gen.program) if lb.large]


def test_only_needed_libm_functions(generated):
    model, gen = generated
    c = gen.c_file.read_text()
    declared = set(re.findall(r"#define LNOC_(\w+) \w+f\n", c))
    declared.discard("F")
    wanted = {f.upper() for f in gen.flops["functions"]} | ({"FABS"} if "LNOC_FABS(" in c else set())
    assert declared == wanted


def test_float_build_calls_float_libm(tmp_path):
    model = load("example1")  # 0.5 rad/s: no exact phase, so sin/cos are libm calls
    gen = generate(model, tmp_path)
    asm = subprocess.run(["gcc", "-std=c99", "-O2", "-S", "-o", "-", "-I", str(gen.out_dir), str(gen.c_file)],
                         capture_output=True, text=True, check=True).stdout
    assert re.search(r"call\s+(sinf|sincosf)\b", asm), "float build should call the float libm"
    assert "cvtss2sd" not in asm  # no float -> double promotion anywhere


def test_exact_phase_reads_a_sine_table(tmp_path):
    """4 pi at 1 kHz is 1/500 turn a step.  dc_motor's y_d, y_d', y_d'' are functions of the
    phase alone: each is read from a 500-entry table of its values (lower.tabulate_references),
    no sine table, no arithmetic; with a ramp added (y_d reads t) y_d computes from the
    500-entry sine table, the derivatives (still the phase's alone) from theirs; all in flash."""
    import sympy as sp

    from lnoc_codegen.model import t

    c = generate(load("dc_motor"), tmp_path / "pure").c_file.read_text()
    for j in range(3):
        assert f"dc_motor_phase0_ref{j}[500] LNOC_FLASH" in c
        assert f"ref{j} = LNOC_TABLE(dc_motor_phase0_ref{j}, state->phase0);" in c
    assert "dc_motor_phase0_sin[" not in c and "pgm_read_float" in c
    assert "LNOC_SIN(" not in c and "LNOC_COS(" not in c
    ramp = generate(load("dc_motor", reference=2 * sp.sin(4 * sp.pi * t) + t / 10), tmp_path / "ramp")
    c = ramp.c_file.read_text()
    assert "dc_motor_phase0_sin[500] LNOC_FLASH" in c and "dc_motor_phase0_ref0[" not in c
    assert "dc_motor_phase0_ref1[500]" in c and "dc_motor_phase0_ref2[500]" in c
    assert "LNOC_SIN(" not in c and "LNOC_COS(" not in c
