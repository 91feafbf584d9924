"""What the host tools simulate around a controller: the scenario.

The controller (lnoc_codegen.model.LnocModel) says what runs on the chip; the
scenario says what the SIL and the PIL close the loop around and how they
judge it.  A model file gives it beside its builder, as plain data or as a
function, so the generator never needs the simulator:

    SCENARIO = dict(plant="reference_dc_motor", latency=0.46e-3, seconds=8.0,
                    final_window=2.0, true_values={"W2_0_0": 100.0})

    def scenario(model):            # or a function of the built model
        return Scenario(plant=MyPlant, seconds=30.0)

A model with neither is simulated against its own sympy plant.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

from lnoc_codegen.errors import LnocError, ModelError
from lnoc_codegen.loader import exit_error, user_frame


@dataclasses.dataclass
class Scenario:
    """plant: None (the model's own sympy plant, RK4), a registered plant name
    (host_tools.sil.plants.PLANTS, e.g. "reference_dc_motor") or a factory
    returning an object with x0, substeps, rhs, apply, measure, output.
    substeps: RK4 sub-steps per sample.  latency: input-to-actuation delay of the
    target, s (0 <= latency < h).  sensor_noise: std of Gaussian noise on every
    measured signal.  seconds, final_window: run length and the final window of
    the tracking measures.  performance: (T, Q) of J(t) (3.3) when the law is not
    LNOC.  true_values: estimate name -> true value, to compare the estimates with.
    true_values_of: for a perturbed reference motor (the sweep's draws), a function of its terms
    (c1, c2, c3, tau_c, u_dz, v_supply, v_rig as keywords) -> {estimate name: true value}.

    sensor_noise: in each signal's unit.  seconds: s.  final_window: s."""

    plant: Any = None
    substeps: int = 10
    latency: float = 0.0
    sensor_noise: float = 0.0
    seconds: float = 20.0
    final_window: float = 5.0
    performance: tuple = (1.0, 1.0)
    true_values: dict = dataclasses.field(default_factory=dict)
    true_values_of: Any = None

    def replace(self, **changes) -> "Scenario":
        return dataclasses.replace(self, **changes)

    def make_plant(self, model, program, seed: int = 0):
        from host_tools.sil.plants import PLANTS, SymbolicPlant

        if self.plant is None:
            return SymbolicPlant(model, program, seed, substeps=self.substeps, noise=self.sensor_noise)
        if isinstance(self.plant, str):
            return PLANTS[self.plant]()
        return self.plant()


FIELDS = tuple(f.name for f in dataclasses.fields(Scenario))


def scenario_of(model, **changes) -> Scenario:
    """The model's scenario: its file's SCENARIO / scenario(model), else the deprecated
    LnocModel fields, else the defaults; `changes` replace fields."""
    source = getattr(model, "source", None)
    spec = None
    if source is not None:
        fn = getattr(source.module, "scenario", None)
        if callable(fn) and not isinstance(fn, type):
            try:
                spec = fn(model)
            except LnocError:
                raise
            except SystemExit as exc:
                raise exit_error(source.ref, "scenario(model)", exc, source.path) from None
            except Exception as exc:  # noqa: BLE001 - the user's code: report its own line
                raise ModelError("scenario", f"scenario(model) raised {user_frame(exc, source.path)}",
                                 "correct the model file") from None
        else:
            spec = getattr(source.module, "SCENARIO", None)
    legacy = model.legacy_scenario()
    if isinstance(spec, Scenario):
        sc = spec.replace(**legacy)
    else:
        if spec is not None and not isinstance(spec, dict):
            raise ModelError("SCENARIO", f"is a {type(spec).__name__}", "give a dict of Scenario fields or a Scenario")
        fields = {**(spec or {}), **legacy}
        unknown = sorted(set(fields) - set(FIELDS))
        if unknown:
            raise ModelError(f"SCENARIO.{unknown[0]}", "is not a scenario field", f"use one of {', '.join(FIELDS)}")
        sc = Scenario(**fields)
    sc = sc.replace(**changes) if changes else sc
    validate_scenario(sc, model)
    return sc


def validate_scenario(sc: Scenario, model) -> None:
    from host_tools.sil.plants import PLANTS

    def number(name, low=None, high=None, strict_low=False, integer=False):
        v = getattr(sc, name)
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        if ok and integer:
            ok = float(v).is_integer()
        if ok and low is not None:
            ok = v > low if strict_low else v >= low
        if ok and high is not None:
            ok = v < high
        if not ok:
            rng = f"{'>' if strict_low else '>='} {low}" if low is not None else ""
            rng += f" and < {high:g}" if high is not None else ""
            raise ModelError(f"scenario.{name}", f"must be a finite number {rng}, got {v!r}",
                             f"give {name} {rng}".strip())

    h = float(model.h)
    number("substeps", 1, integer=True)
    number("latency", 0.0, h)
    number("sensor_noise", 0.0)
    number("seconds", 0.0, 1e7, strict_low=True)
    number("final_window", 0.0, strict_low=True)
    check_seconds(model, sc.seconds, "scenario.seconds")
    if sc.final_window > sc.seconds:
        raise ModelError("scenario.final_window", f"{sc.final_window:g} s is longer than the run ({sc.seconds:g} s)",
                         f"give final_window <= {sc.seconds:g}, or a longer run")
    if isinstance(sc.plant, str) and sc.plant not in PLANTS:
        raise ModelError("scenario.plant", f"unknown plant {sc.plant!r}",
                         f"use one of {', '.join(PLANTS)}, None (the model's own plant), or a factory")
    if not (sc.plant is None or isinstance(sc.plant, str) or callable(sc.plant)):
        raise ModelError("scenario.plant", f"{sc.plant!r} is not a plant", "give a name, None or a factory")
    if not (isinstance(sc.performance, (tuple, list)) and len(sc.performance) == 2):
        raise ModelError("scenario.performance", f"{sc.performance!r} is not (T, Q)", "give (T, Q), e.g. (0.001, 1000)")
    if not isinstance(sc.true_values, dict):
        raise ModelError("scenario.true_values", f"{sc.true_values!r} is not a dict", "give {estimate name: value}")
    if sc.true_values_of is not None and not callable(sc.true_values_of):
        raise ModelError("scenario.true_values_of", f"{sc.true_values_of!r} is not a function",
                         "give a function of the motor's terms returning {estimate name: value}, or None")


def check_seconds(model, seconds: float, field: str = "--seconds") -> float:
    """A run of `seconds` has at least two control periods of h (one step measures nothing)."""
    h = float(model.h)
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and seconds >= 2 * h):
        raise ModelError(field, f"{seconds:g} s is shorter than two control periods (h = {h:g} s)",
                         f"give at least {2 * h:g} s")
    return float(seconds)


def for_run(sc: Scenario, model, seconds: float | None) -> tuple[Scenario, float, str | None]:
    """The scenario for a run of `seconds` (None: the scenario's own), its length, and a note
    when the scenario's final window is longer than that run: the window is then the whole
    run, and the note says so (the measures never claim a window the run did not have)."""
    if seconds is None:
        return sc, float(sc.seconds), None
    seconds = check_seconds(model, seconds)
    if sc.final_window <= seconds:
        return sc, seconds, None
    note = (f"the scenario's final window ({sc.final_window:g} s) is longer than the run (--seconds {seconds:g}): "
            f"the final-window measures cover the whole run, {seconds:g} s")
    return sc.replace(final_window=seconds), seconds, note
