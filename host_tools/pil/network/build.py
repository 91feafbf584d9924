"""Build a networked PIL: one board firmware per program (firmware/agent/, with the program's
generated controller and its net_config.h), and the harness with the boards' plants, their
sensors and the graph between them (net_model.c, from sympy).  Two kinds of model run here: a
consensus model (family "consensus": ten agents, each a board with neighbours) and a chapter-6
manipulator (family "projection": one board with no neighbours, the true arm as its plant,
host_tools/pil/network/arm.py).  docs/network-pil.md."""
from __future__ import annotations

import contextlib
import dataclasses
import json
import pathlib
import sys

import sympy as sp

from host_tools.pil import build as pil_build
from lnoc_codegen import __version__, tick
from lnoc_codegen.errors import ModelError

NET_VERSION = 1
DEFAULT_BAUD = 250_000
BITS_PER_BYTE_SIM = pil_build.BITS_PER_BYTE_SIM   # simavr counts a byte as 11 bit times (docs/network-pil.md)
LINE_MARGIN = 0.8             # a board's receive line may be busy at most this share of a period
LEAD_MARGIN_CYCLES = 1_600    # the sensor frame ends 100 us before the tick
AGENT_DIR = pil_build.FIRMWARE_DIR / "agent"
NET_DIR = pathlib.Path(__file__).resolve().parent
# what net_model.h sizes its tables for
MAX_BOARDS, MAX_STATE, MAX_IN, MAX_OUT, MAX_DEG = 32, 8, 16, 16, 16


@dataclasses.dataclass
class Board:
    """One board's side of the contract: its number (1..n), its neighbours' numbers (ascending),
    which float of which frame fills each field of its inputs struct (per input, (C array, index):
    ("(own)", j) its sensor frame's j-th, ("(nb)[s]", j) its s-th neighbour's), and the outputs
    its frame carries (names of the outputs struct's fields)."""
    program: object
    number: int
    neighbours: list
    fill: list
    outputs: list


@dataclasses.dataclass
class Plant:
    """The harness's side (net_model.c): per board its plant's x(0), the C statements of
    dx = f(x, u) and of the sensed y = g(t, x) (the sensor frame's n_in floats, t the plant time
    with tick k at t = k h), and its neighbours."""
    name: str
    fingerprint: str
    h: float
    n_state: int
    n_in: int
    n_out: int
    x0: list
    rhs: list
    sense: list
    neighbours: list


@dataclasses.dataclass
class Frames:
    """The floats of one board's frames and the most neighbours a board has (the line budget)."""
    n_in: int
    n_out: int
    max_degree: int
    default_baud: int


@dataclasses.dataclass
class NetworkBuild:
    """The boards' ELFs (in board order), their object directories, the harness, the line timing."""
    model: object
    programs: list
    gen_dir: pathlib.Path
    elves: list
    obj_dirs: list
    harness: pathlib.Path
    schedule: dict
    plant: Plant
    boards: list


def _kind(model):
    """The module that describes a model's boards and plant (consensus here, arm.py)."""
    from . import arm, consensus_plant

    kinds = {"consensus": consensus_plant, "projection": arm}
    family = getattr(model, "family", None)
    if family not in kinds:
        raise ModelError("model", f"{getattr(model, 'name', model)!r} (family {family!r}) has no networked PIL",
                         "give a consensus model (consensus10) or a manipulator (puma_minnorm, jaco2_circle, ..)")
    return kinds[family]


def wire_bytes(n_floats: int) -> int:
    """Bytes of a frame on the wire: COBS([version][source][tick u16][n_floats f32][crc u16]) 0x00."""
    return 4 + 4 * n_floats + 2 + 2


byte_cycles = pil_build.byte_cycles   # cycles a byte takes on a line in simavr, as net_pil.c


def schedule(model, baud: int | None = None) -> dict:
    """The line budget of one period: each board's receive line carries its sensor frame and one
    frame per neighbour, its transmit line its own frame.  ModelError when that does not fit."""
    fr = _kind(model).frames(model)
    baud = fr.default_baud if baud is None else baud
    if not (isinstance(baud, int) and 2_400 <= baud <= 1_000_000):
        raise ModelError("--baud", f"{baud!r} is not a baud rate the UNO makes", "use 250000 or 500000")
    pil_build.check_uart(1, 1.0, baud)   # UBRR0 error at 16 MHz
    period = round(float(model.h) * pil_build.F_CPU)
    bc, deg = byte_cycles(baud), fr.max_degree
    sensor, agent = wire_bytes(fr.n_in), wire_bytes(fr.n_in + fr.n_out)
    rx_cycles = (sensor + deg * agent) * bc
    out = {"baud": baud, "byte_cycles": bc, "period_cycles": period, "sensor_frame_bytes": sensor,
           "agent_frame_bytes": agent, "max_degree": deg, "rx_cycles_per_period": rx_cycles,
           "rx_line_load": rx_cycles / period, "tx_cycles_per_period": agent * bc,
           "lead_cycles": sensor * bc + LEAD_MARGIN_CYCLES}
    if rx_cycles > LINE_MARGIN * period:
        need = (sensor + deg * agent) * BITS_PER_BYTE_SIM / (LINE_MARGIN * float(model.h))
        raise ModelError("--baud", f"a board with {deg} neighbours receives {sensor + deg * agent} bytes a period "
                         f"({rx_cycles} of {period} cycles at {baud} baud, over {LINE_MARGIN:.0%})",
                         f"use a baud rate >= {need:.0f} (250000, 500000) or a longer step h")
    return out


# -- net_config.h: one board's side of the contract ------------------------------------------------

def runs(pairs: list, layout: dict) -> list[tuple]:
    """(field, array, index, count) per run of consecutive struct fields (layout: field ->
    (offset, size), the interface file's) that take consecutive floats of one array: one memcpy
    each instead of a load and a store per float (flash the big steps need)."""
    out = []
    for field, (array, index) in pairs:
        if out:
            f0, a0, i0, n0 = out[-1]
            off0, size = layout[f0]
            if a0 == array and index == i0 + n0 and layout[field] == (off0 + n0 * size, size):
                out[-1] = (f0, a0, i0, n0 + 1)
                continue
        out.append((field, array, index, 1))
    return out


def _layout(interface: dict, struct: str) -> dict:
    fields = interface["structs"][struct]["fields"]
    if any(f["ctype"] != "LNOC_REAL" or f["array"] for f in fields if f["name"]):
        raise ModelError(struct, "has a field that is not one real", "the frames carry reals only")
    return {f["name"]: (f["offset"], f["size"]) for f in fields}


def fill_macro(board: Board, interface: dict) -> str:
    """NET_FILL_INPUTS(in, own, nb): each input of the board's struct from the frame it is measured in."""
    pairs = [(sig.name, src) for sig, src in zip(board.program.inputs, board.fill)]
    parts = [f"memcpy(&(in).{f}, &{a}[{i}], {n}u * sizeof(float));"
             for f, a, i, n in runs(pairs, _layout(interface, "inputs"))]
    return "#define NET_FILL_INPUTS(in, own, nb) do { " + " ".join(parts) + " } while (0)"


def take_macro(board: Board, interface: dict) -> str:
    """NET_TAKE_OUTPUTS(o, out): the floats of the board's frame from its outputs struct."""
    pairs = [(name, ("(o)", j)) for j, name in enumerate(board.outputs)]
    parts = [f"memcpy(&{a}[{i}], &(out).{f}, {n}u * sizeof(float));"
             for f, a, i, n in runs(pairs, _layout(interface, "outputs"))]
    return "#define NET_TAKE_OUTPUTS(o, out) do { " + " ".join(parts) + " } while (0)"


def subticks(h: float) -> int:
    """Timer2 interrupts per period: the fewest that make h exactly (lnoc_codegen.tick's planner,
    firmware/timing.c tick_init: at most 256 counts at one of the prescalers), each shorter than
    2^15 cycles (the boards unwrap Timer1's 16 bits with them, firmware/agent/main.c) and at most
    255 of them (the agent counts them in 8 bits).  ModelError when none does."""
    period = round(float(h) * pil_build.F_CPU)
    p = tick.plan_cycles(period, hw_min=1, hw_max=2**15 - 1)
    if p is None or p.divider > 255 or abs(float(h) * pil_build.F_CPU - period) > 1e-6:
        raise ModelError("h", f"{h:g} s ({period} cycles) is not a whole number of Timer2 periods",
                         "give h a whole number of milliseconds, e.g. 0.01")
    return p.divider


def net_config(model, board: Board, plant: Plant, baud: int, interface: dict) -> str:
    nbs = board.neighbours
    return "\n".join([
        f"/* Board {board.number} ({board.program.name}) of {model.name} on the network.  "
        f"{_stamp(board.program.meta['hash'])} */",
        "#ifndef LNOC_NET_CONFIG_H", "#define LNOC_NET_CONFIG_H",
        f"#define NET_VERSION {NET_VERSION}u", f"#define NET_N_IN {plant.n_in}u", f"#define NET_N_OUT {plant.n_out}u",
        f"#define NET_ID {board.number}u", f"#define NET_BAUD {baud}UL",
        f"#define NET_SUBTICKS {subticks(model.h)}u",
        f"#define NET_N_NEIGHBOURS {len(nbs)}u", "#define NET_NEIGHBOURS {" + ", ".join(map(str, nbs)) + "}",
        fill_macro(board, interface), take_macro(board, interface), "#endif", ""])


# -- net_model.c: the harness's side ---------------------------------------------------------------

def _stamp(model_hash: str) -> str:
    return (f"Generated by lnoc {__version__} (host_tools/pil/network/build.py) from the model with hash "
            f"{model_hash}; DO NOT EDIT.")


def _braces(items) -> str:
    return "{" + ", ".join(items) + "}"


def ccode(expr) -> str:
    """A sympy expression as C, on one line."""
    return " ".join(sp.ccode(sp.sympify(expr)).split())


def harness_config(plant: Plant) -> str:
    """The harness's net_config.h: what firmware/agent/net.c needs to encode and decode the frames."""
    return "\n".join([f"/* {plant.name}: the frames, for the harness.  {_stamp(plant.fingerprint)} */",
                      "#ifndef LNOC_NET_CONFIG_H", "#define LNOC_NET_CONFIG_H",
                      f"#define NET_VERSION {NET_VERSION}u", f"#define NET_N_IN {plant.n_in}u",
                      f"#define NET_N_OUT {plant.n_out}u", "#endif", ""])


def _cases(bodies: list) -> list[str]:
    return [f"    case {i}:\n" + "\n".join(f"        {s}" for s in body) + "\n        break;"
            for i, body in enumerate(bodies)]


def net_model_c(plant: Plant) -> str:
    n, nbs = len(plant.x0), plant.neighbours
    deg = max(map(len, nbs))
    if (n > MAX_BOARDS or plant.n_state > MAX_STATE or plant.n_in > MAX_IN or plant.n_out > MAX_OUT
            or deg > MAX_DEG):
        raise ModelError("model", f"{n} boards of {plant.n_state} states, frames of {plant.n_in} + {plant.n_out} "
                         f"floats, degree up to {deg}",
                         f"the harness takes up to {MAX_BOARDS} boards, {MAX_STATE} states, {MAX_IN} + {MAX_OUT} "
                         f"floats, {MAX_DEG} neighbours")
    return "\n".join([
        f"/* {plant.name}: boards, graph, plants and sensors for the PIL harness.  {_stamp(plant.fingerprint)} */",
        "#include <math.h>", '#include "net_model.h"',
        f"const int net_n = {n}, net_n_state = {plant.n_state}, net_n_in = {plant.n_in}, net_n_out = {plant.n_out};",
        f"const double net_h = {float(plant.h)!r};",
        "const int net_deg[] = " + _braces([str(len(v)) for v in nbs]) + ";",
        "const int net_nb[][NET_MAX_DEG] = " + _braces([_braces([str(k) for k in v] or ["0"]) for v in nbs]) + ";",
        "const double net_x0[][NET_MAX_STATE] = " + _braces([_braces([repr(float(v)) for v in x]) for x in plant.x0])
        + ";",
        "void net_rhs(int i, const double *x, const double *u, double *dx)", "{",
        "    (void)x;", "    (void)u;", "    switch (i) {", *_cases(plant.rhs), "    }", "}",
        "void net_sense(int i, double t, const double *x, double *y)", "{",
        "    (void)t;", "    switch (i) {", *_cases(plant.sense), "    }", "}", ""])


def _write(path: pathlib.Path, text: str) -> None:
    """Only when changed, so that make rebuilds only what did."""
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def build(model, build_dir: pathlib.Path | None = None, baud: int | None = None) -> NetworkBuild:
    """Generate every board's controller, build its firmware, build the harness with its plant."""
    from lnoc_codegen.api import generate

    kind = _kind(model)
    sched = schedule(model, baud)
    root = pathlib.Path(build_dir or pil_build.DEFAULT_BUILD / "pil-network" / model.name).resolve()
    gen = root / "gen"
    gen.mkdir(parents=True, exist_ok=True)
    with contextlib.redirect_stdout(sys.stderr):
        system = generate(model, gen)
    programs = list(system.programs) if hasattr(system, "programs") else [system.program]   # one controller: its code
    boards, plant = kind.boards(model, programs), kind.plant(model, programs)
    elves, objs = [], []
    for board in boards:
        name = board.program.name
        net_dir = root / "net" / name
        net_dir.mkdir(parents=True, exist_ok=True)
        interface = json.loads((gen / f"{name}.interface.json").read_text())
        _write(net_dir / "net_config.h", net_config(model, board, plant, sched["baud"], interface))
        out = root / "boards" / name
        pil_build._run(["make", "-s", "-C", str(AGENT_DIR), f"GEN_DIR={gen}", f"NET_DIR={net_dir}", f"MODEL={name}",
                        f"BUILD={out}"], f"board firmware build of {name}")
        elves.append(out / "agent.elf")
        objs.append(out / "obj")
    model_c = root / "harness" / "net_model.c"
    model_c.parent.mkdir(parents=True, exist_ok=True)
    _write(model_c, net_model_c(plant))
    _write(model_c.parent / "net_config.h", harness_config(plant))
    pil_build._run(["make", "-s", "-C", str(NET_DIR), f"BUILD={model_c.parent}", f"MODEL_C={model_c}",
                    f"AGENT_DIR={AGENT_DIR}"],
                   "PIL harness build (gcc + libsimavr)")
    return NetworkBuild(model, programs, gen, elves, objs, model_c.parent / "net_pil", sched, plant, boards)
