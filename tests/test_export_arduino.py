"""`lnoc export arduino` (issue 10): the controller as an Arduino library, built against the
real Arduino core with arduino-builder, run in simavr, and checked against the host float
build on the same inputs; the generated headers link from C++ (g++ and avr-g++)."""
import json
import pathlib
import re
import subprocess

import numpy as np
import pytest

from host_tools.cli import main
from host_tools.export.arduino import check_library_name, export, example_signal
from host_tools.export.arduino.build import build_example
from host_tools.pil.build import FLASH_BUDGET, SRAM_BUDGET
from host_tools.sil.build import CController, generate
from lnoc_codegen import tick
from lnoc_codegen.errors import ModelError
from lnoc_codegen.examples import NAMES, load

STEPS = 2000
ANSI = re.compile(r"\x1b\[[0-9;]*m")


def plotter_lines(elf) -> list[str]:
    """What the sketch printed on UART0 in simavr (the CLI prints it with colour codes and
    `..` for the line end)."""
    p = subprocess.run(["simavr", "-m", "atmega328p", "-f", "16000000", str(elf)], capture_output=True,
                       text=True, timeout=120)
    text = ANSI.sub("", p.stdout + p.stderr)
    return [ln.removesuffix("..").strip() for ln in text.splitlines() if ":" in ln and "," in ln]


@pytest.fixture(scope="module", params=["dc_motor", "example1"])
def sketch(request, tmp_path_factory):
    root = tmp_path_factory.mktemp(f"ard_{request.param}")
    model = load(request.param)
    info = export(model, root / "libs", test_signal=True)
    built = build_example(info["library"], root / "build", f"-DLNOC_EXAMPLE_STEPS={STEPS}")
    return model, info, built


@pytest.mark.slow
def test_sketch_fits_the_uno(sketch):
    _, info, built = sketch
    assert 2000 < built["flash_bytes"] <= FLASH_BUDGET
    assert 100 < built["static_ram_bytes"] <= SRAM_BUDGET // 2
    print(f"{info['name']}: flash {built['flash_bytes']} B, static RAM {built['static_ram_bytes']} B")


@pytest.mark.slow
def test_serial_plotter_lines_equal_the_host_float_build(sketch, tmp_path):
    model, info, built = sketch
    lines = plotter_lines(built["elf"])
    every = info["print_every_steps"]
    assert len(lines) == STEPS // every
    rows = []
    for ln in lines:
        pairs = [kv.split(":") for kv in ln.split(",")]
        assert len(pairs) <= 8 and all(" " not in k for k, _ in pairs)
        assert [k for k, _ in pairs] == info["series"]
        rows.append({k: float(v) for k, v in pairs})
    # the same inputs, step by step, through the host float build: the chip's outputs equal it
    # (no libm call in either step: the reference reads exact-phase or two-level sine tables),
    # every one of the 2,000 steps.  The double build is printed for comparison: example1's
    # learning amplifies rounding (float and double part after ~1,000 steps even about the
    # operating point), which is why the comparison is with the host's *float* build
    gen = generate(model, tmp_path / "gen")
    names = [i.name for i in gen.program.inputs]
    hosts = {}
    for real in ("float", "double"):
        ctrl, rows_k = CController(gen, real), []
        for k in range(STEPS):
            ins = {n: example_signal(k, j, info["example_signal_scale"], info["example_signal_offsets"][j])
                   for j, n in enumerate(names)}
            out = ctrl.step(ins)
            if k % every == 0:
                rows_k.append({**ins, **ctrl.state_by_name(), **out})
        hosts[real] = rows_k
    worst, first_bad = {}, {}
    for label in info["series"]:
        a = np.array([r[label] for r in rows])
        b = np.array([h[label] for h in hosts["float"]])
        d = np.array([h[label] for h in hosts["double"]])
        peak = max(float(np.max(np.abs(b))), 1e-6)
        worst[label] = float(np.max(np.abs(a - b))) / peak
        print(f"{model.name} {label}: chip vs host float {worst[label]:.2e}, host float vs double "
              f"{float(np.max(np.abs(b - d))) / peak:.2e} (of the peak, {STEPS} steps)")
        # 6 decimals printed: 5e-7 of rounding
        bad = np.flatnonzero(np.abs(a - b) > 1e-5 * peak + 5e-7)
        first_bad[label] = int(bad[0]) * every if len(bad) else STEPS
    # example1's law calls sinf (sin x2): avr-libc's and glibc's differ in the last bit for some
    # arguments, and its learning amplifies that (as it amplifies float against double, above);
    # models without such a call (dc_motor: sqrt only, correctly rounded on both) agree on every
    # step; example1 on the first 600 (measured: 1,480)
    needed = STEPS if not (set(gen.flops["functions"]) - {"sqrt", "copysign"}) else 600
    assert min(first_bad.values()) >= needed, (sorted(first_bad.items(), key=lambda kv: kv[1])[:3], worst)


@pytest.mark.slow
@pytest.mark.parametrize("h, plan", [(1e-3, (4, 249, 1)), (1e-2, (5, 249, 5))])
def test_the_test_signal_sketch_ticks_on_the_firmwares_plan(h, plan, tmp_path):
    """The test-signal sketch ticks as the firmware does (lnoc_codegen/tick.py): Timer2 in CTC mode at
    the plan's clock select and OCR2A, every divider-th compare match a tick (10 ms: 5 matches of
    2 ms at /128), not Timer1; and it still builds for the UNO with arduino-builder."""
    model = load("dc_motor", h=h)
    info = export(model, tmp_path / "libs", test_signal=True)
    p = tick.plan(h)
    assert (p.clock_select, p.top, p.divider) == plan
    assert info["tick"] == p.describe() and info["tick_plan"] == {"prescaler": p.prescaler, "top": p.top,
                                                                  "divider": p.divider}
    ino = pathlib.Path(info["example"]).read_text()
    assert f"#define LNOC_TICK_CS {p.clock_select} " in ino and f"#define LNOC_TICK_TOP {p.top}u " in ino
    assert f"#define LNOC_TICK_DIVIDER {p.divider}u " in ino and "if (++matches < LNOC_TICK_DIVIDER) return;" in ino
    assert "ISR(TIMER2_COMPA_vect)" in ino and "OCR2A = LNOC_TICK_TOP;" in ino and "TIMSK2 = _BV(OCIE2A);" in ino
    assert "TCCR2B = LNOC_TICK_CS;" in ino and not re.search(r"TIMER1|TCCR1|OCR1A|TIMSK1", ino)
    built = build_example(info["library"], tmp_path / "build")
    assert 2000 < built["flash_bytes"] <= FLASH_BUDGET


def test_an_h_the_tick_cannot_make_is_refused_in_one_line(capsys, tmp_path):
    # 1.00003 ms is no whole prescaler x counts x divider: refused as lnoc build refuses it, nothing written
    assert main(["export", "arduino", "dc_motor", "--set", "h=0.00100003", "--test-signal", "--out",
                 str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lnoc export: error: h: ") and "no timer makes it exactly" in err[0], err
    assert "Fix: use h = 0.999 ms" in err[0], err
    assert list(tmp_path.iterdir()) == []


def test_library_layout_and_metadata(tmp_path):
    info = export(load("dc_motor"), tmp_path, test_signal=True)
    root = tmp_path / info["name"]
    props = dict(ln.split("=", 1) for ln in (root / "library.properties").read_text().splitlines())
    for key in ("name", "version", "author", "maintainer", "sentence", "paragraph", "category", "url",
                "architectures", "includes"):
        assert props[key], key
    assert props["name"] == "LnocDcMotor" and props["architectures"] == "avr"
    assert re.fullmatch(r"\d+\.\d+\.\d+", props["version"]) and props["includes"] == "LnocDcMotor.h"
    pio = json.loads((root / "library.json").read_text())
    assert pio["platforms"] == "*" and pio["name"] == "LnocDcMotor"
    assert (root / "src" / "dc_motor.c").exists() and (root / "examples" / "LnocDcMotorDemo" / "LnocDcMotorDemo.ino").exists()
    assert sorted(p.name for p in (root / "src").iterdir()) == ["LnocDcMotor.cpp", "LnocDcMotor.h", "dc_motor.c",
                                                                "dc_motor.h"]


@pytest.mark.parametrize("name,words", [("My Motor", "has spaces"), ("ArduinoMotor", "starts with 'Arduino'"),
                                        ("-x", "not a valid"), ("a" * 64, "not a valid"), ("", "is empty")])
def test_bad_library_names(name, words):
    with pytest.raises(ModelError) as err:
        check_library_name(name)
    assert err.value.field == "--name" and words in str(err.value)


def test_bad_name_from_the_cli(capsys, tmp_path):
    assert main(["export", "arduino", "dc_motor", "--out", str(tmp_path), "--name", "Arduino Thing"]) == 2
    assert "--name" in capsys.readouterr().err


CPP = """#include "{name}.h"
#include <string.h>
int main(void) {{
    static {name}_state_t s; static {name}_inputs_t in; static {name}_outputs_t out;
    memset(&in, 0, sizeof in);
    {name}_init(&s, 0);
    unsigned st = {name}_step(&s, &in, &out);
    return (int)(st & 0u);
}}
"""


@pytest.mark.parametrize("name", NAMES)
def test_generated_header_links_from_cpp(name, tmp_path):
    gen = generate(load(name), tmp_path / "gen")
    cpp = tmp_path / "main.cpp"
    cpp.write_text(CPP.format(name=name))
    inc = ["-I", str(gen.out_dir)]
    subprocess.run(["gcc", "-std=c99", "-c", *inc, str(gen.c_file), "-o", str(tmp_path / "m.o")], check=True)
    p = subprocess.run(["g++", *inc, str(cpp), str(tmp_path / "m.o"), "-lm", "-o", str(tmp_path / "a.out")],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    subprocess.run([str(tmp_path / "a.out")], check=True)
    # ch4_sim's 256 neurons do not fit the UNO's 2 KB of RAM (lnoc bench says so): its C++
    # linkage is checked on the ATmega2560's 8 KB
    avr = ["-mmcu=atmega2560" if name == "ch4_sim" else "-mmcu=atmega328p", "-Os"]
    subprocess.run(["avr-gcc", *avr, "-std=c99", "-c", *inc, str(gen.c_file), "-o", str(tmp_path / "m.avr.o")],
                   check=True)
    p = subprocess.run(["avr-g++", *avr, *inc, str(cpp), str(tmp_path / "m.avr.o"), "-lm",
                        "-o", str(tmp_path / "a.elf")], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
