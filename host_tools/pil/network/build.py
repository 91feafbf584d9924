"""Build the ten-board PIL of a consensus model: one agent firmware per agent (firmware/agent/,
with the agent's generated controller and its net_config.h), and the harness with the model's
agents, graph and plants (net_model.c, from sympy).  docs/network-pil.md."""
from __future__ import annotations

import contextlib
import dataclasses
import pathlib
import sys

import sympy as sp

from host_tools.pil import build as pil_build
from lnoc_codegen import __version__
from lnoc_codegen.errors import ModelError
from lnoc_codegen.families.consensus import fingerprint

NET_VERSION = 1
DEFAULT_BAUD = 250_000
BITS_PER_BYTE_SIM = 11        # simavr counts a byte as 11 bit times (docs/network-pil.md)
LINE_MARGIN = 0.8             # a board's receive line may be busy at most this share of a period
LEAD_MARGIN_CYCLES = 1_600    # the sensor frame ends 100 us before the tick
AGENT_DIR = pil_build.FIRMWARE_DIR / "agent"
NET_DIR = pathlib.Path(__file__).resolve().parent


@dataclasses.dataclass
class NetworkBuild:
    """The agents' ELFs (in agent order), their object directories, the harness, the line timing."""
    model: object
    programs: list
    gen_dir: pathlib.Path
    elves: list
    obj_dirs: list
    harness: pathlib.Path
    schedule: dict


def wire_bytes(sigma: int, agent: bool) -> int:
    """Bytes of a frame on the wire: COBS([version][source][tick u16][sigma f32][u f32][crc u16]) 0x00."""
    return 4 + 4 * sigma + (4 if agent else 0) + 2 + 2


def byte_cycles(baud: int) -> int:
    """Cycles a byte takes on a line in simavr (11 bits, whole microseconds), as net_pil.c."""
    return -(-BITS_PER_BYTE_SIM * 1_000_000 // baud) * (pil_build.F_CPU // 1_000_000)


def schedule(model, baud: int = DEFAULT_BAUD) -> dict:
    """The line budget of one period: each board's receive line carries its sensor frame and one
    frame per neighbour, its transmit line its own frame.  ModelError when that does not fit."""
    if not (isinstance(baud, int) and 2_400 <= baud <= 1_000_000):
        raise ModelError("--baud", f"{baud!r} is not a baud rate the UNO makes", "use 250000 (default) or 500000")
    pil_build.check_uart(1, 1.0, baud)   # UBRR0 error at 16 MHz
    sigma, period = model.sigma, round(float(model.h) * pil_build.F_CPU)
    bc = byte_cycles(baud)
    deg = max(len(model.graph.neighbours(i)) for i in range(len(model.agents)))
    sensor, agent = wire_bytes(sigma, False), wire_bytes(sigma, True)
    rx_cycles = (sensor + deg * agent) * bc
    out = {"baud": baud, "byte_cycles": bc, "period_cycles": period, "sensor_frame_bytes": sensor,
           "agent_frame_bytes": agent, "max_degree": deg, "rx_cycles_per_period": rx_cycles,
           "rx_line_load": rx_cycles / period, "lead_cycles": sensor * bc + LEAD_MARGIN_CYCLES}
    if rx_cycles > LINE_MARGIN * period:
        need = (sensor + deg * agent) * BITS_PER_BYTE_SIM / (LINE_MARGIN * float(model.h))
        raise ModelError("--baud", f"a board with {deg} neighbours receives {sensor + deg * agent} bytes a period "
                         f"({rx_cycles} of {period} cycles at {baud} baud, over {LINE_MARGIN:.0%})",
                         f"use a baud rate >= {need:.0f} (250000, 500000) or a longer step h")
    return out


# -- net_config.h: one agent's side of the contract ------------------------------------------------

def _state_index(model) -> dict:
    """plant state symbol -> (agent 0-based, derivative order)."""
    return {sp.sympify(s): (i, j) for i, a in enumerate(model.agents) for j, s in enumerate(a.states)}


def fill_macro(model, program) -> str:
    """NET_FILL_INPUTS(in, own, nb): each input of the agent's struct from the frame it is measured
    in (program.sensors: input name -> plant state symbol)."""
    i = program.meta["agent"] - 1
    nbs = [k - 1 for k in program.meta["neighbours"]]
    where = _state_index(model)
    parts = []
    for sig in program.inputs:
        agent, j = where[sp.sympify(program.sensors[sig.name])]
        src = f"(own)[{j}]" if agent == i else f"(nb)[{nbs.index(agent)}][{j}]"
        parts.append(f"(in).{sig.name} = {src};")
    return "#define NET_FILL_INPUTS(in, own, nb) do { " + " ".join(parts) + " } while (0)"


TIMER2_PRESCALERS = (1, 8, 32, 64, 128, 256, 1024)


def subticks(h: float) -> int:
    """Timer2 interrupts per period: the fewest that make h exactly (firmware/timing.c tick_init:
    at most 256 counts at one of the prescalers).  ModelError when none does."""
    period = round(float(h) * pil_build.F_CPU)
    for s in range(1, 256):
        if period % s == 0 and any((period // s) % p == 0 and period // s // p <= 256 for p in TIMER2_PRESCALERS):
            return s
    raise ModelError("h", f"{h:g} s ({period} cycles) is not a whole number of Timer2 periods",
                     "give h a whole number of milliseconds, e.g. 0.01")


def net_config(model, program, baud: int) -> str:
    nbs = program.meta["neighbours"]
    return "\n".join([
        f"/* Agent {program.meta['agent']} of {model.name} on the network.  {_stamp(program.meta['hash'])} */",
        "#ifndef LNOC_NET_CONFIG_H", "#define LNOC_NET_CONFIG_H",
        f"#define NET_VERSION {NET_VERSION}u", f"#define NET_SIGMA {model.sigma}u",
        f"#define NET_ID {program.meta['agent']}u", f"#define NET_BAUD {baud}UL",
        f"#define NET_SUBTICKS {subticks(model.h)}u",
        f"#define NET_N_NEIGHBOURS {len(nbs)}u", "#define NET_NEIGHBOURS {" + ", ".join(map(str, nbs)) + "}",
        fill_macro(model, program), "#endif", ""])


# -- net_model.c: the harness's side ---------------------------------------------------------------

def _rhs_case(i: int, agent) -> str:
    xs = [sp.Symbol(f"x[{j}]") for j in range(agent.sigma)]
    u = sp.Symbol("u")
    sub = dict(zip(agent.states, xs))
    top = (agent.drift() + agent.gain() * u).xreplace(sub)
    lines = [f"        dx[{j}] = x[{j + 1}];" for j in range(agent.sigma - 1)]
    lines.append(f"        dx[{agent.sigma - 1}] = {sp.ccode(sp.sympify(top))};")
    return f"    case {i}:\n" + "\n".join(lines) + "\n        break;"


def _stamp(model_hash: str) -> str:
    return (f"Generated by lnoc {__version__} (host_tools/pil/network/build.py) from the model with hash "
            f"{model_hash}; DO NOT EDIT.")


def _braces(items) -> str:
    return "{" + ", ".join(items) + "}"


def harness_config(model) -> str:
    """The harness's net_config.h: what firmware/agent/net.c needs to encode and decode the frames."""
    return "\n".join([f"/* {model.name}: the frames, for the harness.  {_stamp(fingerprint(model))} */",
                      "#ifndef LNOC_NET_CONFIG_H", "#define LNOC_NET_CONFIG_H",
                      f"#define NET_VERSION {NET_VERSION}u", f"#define NET_SIGMA {model.sigma}u", "#endif", ""])


def net_model_c(model) -> str:
    n, sigma = len(model.agents), model.sigma
    nbs = [[k + 1 for k, _ in model.graph.neighbours(i)] for i in range(n)]
    if n > 32 or sigma > 8 or max(map(len, nbs)) > 16:
        raise ModelError("agents", f"{n} agents of order {sigma}, degree up to {max(map(len, nbs))}",
                         "the harness takes up to 32 agents, order 8, 16 neighbours")
    return "\n".join([
        f"/* {model.name}: agents, graph and plants for the ten-board harness.  {_stamp(fingerprint(model))} */",
        "#include <math.h>", '#include "net_model.h"',
        f"const int net_n = {n}, net_sigma = {sigma};",
        f"const double net_h = {float(model.h)!r};",
        "const int net_deg[] = " + _braces([str(len(v)) for v in nbs]) + ";",
        "const int net_nb[][NET_MAX_DEG] = " + _braces([_braces([str(k) for k in v]) for v in nbs]) + ";",
        "const double net_x0[][NET_MAX_SIGMA] = "
        + _braces([_braces([repr(float(v)) for v in a.x0]) for a in model.agents]) + ";",
        "void net_rhs(int i, const double *x, double u, double *dx)", "{", "    switch (i) {",
        *[_rhs_case(i, a) for i, a in enumerate(model.agents)], "    }", "}", ""])


def _write(path: pathlib.Path, text: str) -> None:
    """Only when changed, so that make rebuilds only what did."""
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def build(model, build_dir: pathlib.Path | None = None, baud: int = DEFAULT_BAUD) -> NetworkBuild:
    """Generate every agent's controller, build its firmware, check its budgets, build the harness."""
    from lnoc_codegen.api import generate

    sched = schedule(model, baud)
    root = pathlib.Path(build_dir or pil_build.DEFAULT_BUILD / "pil-network" / model.name).resolve()
    gen = root / "gen"
    gen.mkdir(parents=True, exist_ok=True)
    with contextlib.redirect_stdout(sys.stderr):
        system = generate(model, gen)
    elves, objs = [], []
    for program in system.programs:
        name = program.name
        net_dir = root / "net" / name
        net_dir.mkdir(parents=True, exist_ok=True)
        _write(net_dir / "net_config.h", net_config(model, program, baud))
        out = root / "boards" / name
        pil_build._run(["make", "-s", "-C", str(AGENT_DIR), f"GEN_DIR={gen}", f"NET_DIR={net_dir}", f"MODEL={name}",
                        f"BUILD={out}"], f"agent firmware build of {name}")
        elves.append(out / "agent.elf")
        objs.append(out / "obj")
    model_c = root / "harness" / "net_model.c"
    model_c.parent.mkdir(parents=True, exist_ok=True)
    _write(model_c, net_model_c(model))
    _write(model_c.parent / "net_config.h", harness_config(model))
    pil_build._run(["make", "-s", "-C", str(NET_DIR), f"BUILD={model_c.parent}", f"MODEL_C={model_c}",
                    f"AGENT_DIR={AGENT_DIR}"],
                   "ten-board harness build (gcc + libsimavr)")
    return NetworkBuild(model, list(system.programs), gen, elves, objs, model_c.parent / "net_pil", sched)
