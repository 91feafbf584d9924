"""Run a networked PIL and measure it (docs/network-pil.md).

`run` returns what the harness and the boards counted (each board's `net_stats` and controller
state read from its RAM at the end) and the sampled sensors and the boards' outputs; for a
consensus model `summarise` turns them into the figures `lnoc pil` prints and `pil_network` does
both, with the SIL beside them (a manipulator's: host_tools/pil/network/manipulator.py).
"""
from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import struct
import subprocess
import tempfile

import numpy as np

from host_tools.pil import build as pil_build
from lnoc_codegen.errors import CheckFailed, ModelError, ToolError

from . import build as net_build

SECONDS_MIN, SECONDS_MAX = 0.1, 600.0
AGE_NO_LOSS = 1   # periods: without loss a neighbour's state is used one tick after it was measured


def stats_format(degree: int) -> str:
    """struct net_stats of firmware/agent/main.c (AVR: no padding, little-endian)."""
    return "<IIQIIIHIIHIHHHHHHII" + "I" * degree + "H" * degree


STATS_FIELDS = ("steps", "control_steps", "cycles_sum", "cycles_min", "cycles_max", "busy_max", "overruns",
                "period_cycles", "frames_sent", "tx_dropped", "sensor_ok", "sensor_stale", "rx_bad",
                "rx_foreign", "bad_status", "age_min", "age_max", "age_sum", "age_n")


def parse_stats(raw: bytes, degree: int) -> dict:
    vals = struct.unpack(stats_format(degree), raw)
    out = dict(zip(STATS_FIELDS, vals))
    n = len(STATS_FIELDS)
    out["rx_ok"], out["lost"] = list(vals[n:n + degree]), list(vals[n + degree:])
    return out


def parse_state(raw: bytes, interface: dict) -> dict:
    """The controller state's real fields by name, from the interface file's layout (one source)."""
    out = {}
    for f in interface["structs"]["state"]["fields"]:
        if f["ctype"] == "LNOC_REAL":
            out[f["name"]] = struct.unpack_from("<f", raw, f["offset"])[0]
    return out


@dataclasses.dataclass
class NetRun:
    """One run: per board (board order) its stats, controller state and the hub's counts; y the
    sensed values (ticks x n x n_in, the sensor frames' values before rounding to float), out
    the outputs each board sent for each tick (ticks x n x n_out); sampled and applied the seconds
    from each tick to its sensors' sampling and to its outputs' application at the plant (ticks x n)."""
    model: object
    seconds: float
    loss: float
    corrupt: float
    seed: int
    stats: list
    states: list
    hub: list
    y: np.ndarray
    out: np.ndarray
    sampled: np.ndarray
    applied: np.ndarray
    wall_seconds: float
    sizes: list
    schedule: dict

    @property
    def x(self) -> np.ndarray:
        """A consensus model's sampled states (its sensors are its states)."""
        return self.y

    @property
    def u(self) -> np.ndarray:
        """A consensus model's u, each board's one output (ticks x n)."""
        return self.out[:, :, 0]


def validate_options(seconds, loss, corrupt, seed) -> None:
    """ModelError naming the option, before anything is built or run."""
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and SECONDS_MIN <= seconds <= SECONDS_MAX):
        raise ModelError("--seconds", f"{seconds!r} s is out of range", f"give {SECONDS_MIN:g} <= S <= {SECONDS_MAX:g}")
    for name, p in (("--loss", loss), ("--corrupt", corrupt)):
        if not (isinstance(p, (int, float)) and math.isfinite(p) and 0.0 <= p < 1.0):
            raise ModelError(name, f"{p!r} is not a probability in [0, 1)",
                             "give e.g. 0.05 for 5 % of the neighbour frames")
    if loss + corrupt >= 1.0:
        raise ModelError("--corrupt", f"--loss {loss:g} + --corrupt {corrupt:g} is not below 1", "lower one of them")
    if not (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**63):
        raise ModelError("--seed", f"{seed!r} is not an integer >= 0", "give e.g. 0")


def board_sizes(nb: net_build.NetworkBuild) -> list[dict]:
    """Flash, static RAM and stack per board; CheckFailed when one exceeds the UNO's budgets."""
    out, problems = [], []
    for prog, elf, objs in zip(nb.programs, nb.elves, nb.obj_dirs):
        s = pil_build.sizes(elf, objs)
        out.append({k: s[k] for k in ("flash_bytes", "static_ram_bytes", "stack_bytes")})
        problems += [f"{prog.name}: {p}" for p in pil_build.check_budgets(s)]
    if problems:
        raise CheckFailed("; ".join(problems))
    return out


def run(model, seconds: float, loss: float = 0.0, corrupt: float = 0.0, seed: int = 0,
        baud: int | None = None, build_dir=None, nb: net_build.NetworkBuild | None = None) -> NetRun:
    """Build (unless given `nb`) and run the boards for `seconds`."""
    validate_options(seconds, loss, corrupt, seed)
    nb = nb or net_build.build(model, build_dir, baud)
    sizes = board_sizes(nb)
    degrees = [len(b.neighbours) for b in nb.boards]
    dumps = []
    for i, elf in enumerate(nb.elves):
        for sym in ("net_stats", "lnoc_ctrl_state"):
            addr, size = pil_build.symbol_address(elf, sym)
            dumps += ["--dump", f"{i},{addr},{size}"]
    n, n_in, n_out = len(nb.elves), nb.plant.n_in, nb.plant.n_out
    with tempfile.TemporaryDirectory() as tmp:
        log = pathlib.Path(tmp) / "x.bin"
        cmd = [str(nb.harness), *[a for e in nb.elves for a in ("--board", str(e))],
               "--seconds", repr(float(seconds)), "--baud", str(nb.schedule["baud"]),
               "--lead", str(nb.schedule["lead_cycles"]), "--loss", repr(float(loss)),
               "--corrupt", repr(float(corrupt)), "--seed", str(seed), "--log", str(log), *dumps]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            raise ToolError(f"the PIL harness failed ({p.returncode}): {p.stderr[-2000:]}")
        summary = json.loads(p.stdout.strip().splitlines()[-1])   # simavr's loader prints lines before it
        rows = np.fromfile(log, dtype="<f8").reshape(summary["n_ticks"], n, n_in + n_out + 2)
    stats, states = [], []
    for prog, deg, board in zip(nb.programs, degrees, summary["boards"]):
        if board["crashed"]:
            raise ToolError(f"{prog.name}: the simulated MCU crashed or stopped")
        stats.append(parse_stats(bytes.fromhex(board["dumps"][0]), deg))
        interface = json.loads((nb.gen_dir / f"{prog.name}.interface.json").read_text())
        states.append(parse_state(bytes.fromhex(board["dumps"][1]), interface))
    complete = np.all(np.isfinite(rows), axis=(1, 2))   # the sensors sampled and the outputs sent for that tick
    last = int(np.nonzero(complete)[0][-1]) + 1 if complete.any() else 0
    rows = rows[:last]
    return NetRun(model, float(seconds), float(loss), float(corrupt), seed, stats, states, summary["boards"],
                  rows[:, :, :n_in], rows[:, :, n_in:n_in + n_out], rows[:, :, -2], rows[:, :, -1],
                  summary["wall_seconds"], sizes, nb.schedule)


def incoming(r: NetRun) -> list[dict]:
    """Per receiving board, the hub's counts of the frames its neighbours sent it."""
    n = len(r.model.agents)
    out = [{"forwarded": 0, "dropped": 0, "corrupted": 0} for _ in range(n)]
    for i in range(n):
        for s, (k, _) in enumerate(r.model.graph.neighbours(i)):
            for key in out[k]:
                out[k][key] += r.hub[i][key][s]
    return out


def _spread(x: np.ndarray) -> np.ndarray:
    return x[:, :, 0].max(axis=1) - x[:, :, 0].min(axis=1)


def board_summary(r: NetRun, i: int, into: dict) -> dict:
    st, hub = r.stats[i], r.hub[i]
    cs = st["control_steps"]
    return {
        "agent": i + 1, "neighbours": [k + 1 for k, _ in r.model.graph.neighbours(i)],
        "cycles_per_step": {"min": st["cycles_min"], "mean": st["cycles_sum"] / cs if cs else math.nan,
                            "max": st["cycles_max"]},
        "busy_cycles_max": st["busy_max"], "overruns": st["overruns"], "steps": st["steps"], "control_steps": cs,
        **r.sizes[i],
        "frames": {"sent": st["frames_sent"], "tx_dropped": st["tx_dropped"], "received": sum(st["rx_ok"]),
                   "lost": sum(st["lost"]), "corrupted": st["rx_bad"], "foreign": st["rx_foreign"],
                   "hub_forwarded_to": into["forwarded"], "hub_dropped_to": into["dropped"],
                   "hub_corrupted_to": into["corrupted"], "hub_received_from": hub["tx_good"]},
        "sensor": {"received": st["sensor_ok"], "stale": st["sensor_stale"], "late": hub["sensor_late"]},
        "age_periods": {"min": st["age_min"] if st["age_n"] else None, "max": st["age_max"] if st["age_n"] else None,
                        "mean": st["age_sum"] / st["age_n"] if st["age_n"] else math.nan},
        "bad_status": st["bad_status"], "estimates": {k: r.states[i][k] for k in _estimate_names(r, i)},
    }


def _estimate_names(r: NetRun, i: int) -> list[str]:
    return [k for k in r.states[i] if k.startswith(("W1_", "W2_"))]


def summarise(r: NetRun, sil: dict | None = None) -> dict:
    into = incoming(r)
    boards = [board_summary(r, i, into[i]) for i in range(len(r.model.agents))]
    spread = _spread(r.x)
    h = float(r.model.h)
    out = {"model": r.model.name, "seconds": r.seconds, "loss": r.loss, "corrupt": r.corrupt, "seed": r.seed,
           "sim_wall_seconds": r.wall_seconds, "network": r.schedule, "period_cycles": r.schedule["period_cycles"],
           "boards": boards,
           # overruns: the single board's spelling (docs/json/pil.schema.json); overruns_total, the
           # same number, is deprecated and kept one release
           "overruns": sum(b["overruns"] for b in boards), "overruns_total": sum(b["overruns"] for b in boards),
           "spread": {"initial": float(spread[0]), "final": float(spread[-1]), "final_t": len(spread) * h,
                      "at": {f"{t:g}": float(spread[int(round(t / h)) - 1]) for t in (1, 2, 5, 10, 20, 30)
                             if 0 < int(round(t / h)) <= len(spread)}},
           "consensus_value": float(np.mean(r.x[-1, :, 0])), "max_abs_u": float(np.nanmax(np.abs(r.u)))}
    if sil is not None:
        out["sil"] = sil
        out["pil_vs_sil_spread_ratio"] = out["spread"]["final"] / sil["delay0"]["spread_final"]
    return out


def sil_comparison(model, r: NetRun) -> dict:
    """The SIL (host_tools/sil/consensus.py, the generated C in float) at the PIL's length and loss:
    its final spread with the links delivering at once (delay 0) and a period late (delay 1, the age
    the PIL's links give), and the largest difference between its final estimates and the boards'."""
    from host_tools.sil import consensus as sil

    out = {}
    for delay in (0, 1):
        traj = sil.simulate(model, r.seconds, controller="float", delay=delay, loss=r.loss, seed=r.seed)
        diff = max(abs(v - r.states[i][k]) for i in range(len(model.agents))
                   for k, v in traj["estimates"][model.agent_name(i)].items())
        out[f"delay{delay}"] = {"spread_final": float(traj["spread"][-1]), "diverged": bool(traj["diverged"]),
                                "estimates_max_abs_diff": float(diff)}
    return out


def pil_network(model, seconds: float = 30.0, loss: float = 0.0, seed: int = 0, corrupt: float = 0.0,
                compare_sil: bool = True, build_dir=None) -> dict:
    """The ten-board PIL, summarised (what `lnoc pil MODEL` prints for a consensus model)."""
    validate_options(seconds, loss, corrupt, seed)
    r = run(model, seconds, loss=loss, corrupt=corrupt, seed=seed, build_dir=build_dir)
    return summarise(r, sil_comparison(model, r) if compare_sil else None)
