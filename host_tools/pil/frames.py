"""Telemetry of the firmware as arrays: the generated packer's frames (COBS + CRC,
docs/telemetry.md) decoded with lnoc_codegen.telemetry's StreamDecoder."""
from __future__ import annotations

import dataclasses

import numpy as np

from lnoc_codegen.telemetry import FLAG_BITS, roles_of   # the status bits' one definition

FLAG_NAMES = dict(enumerate(FLAG_BITS))
FLAG = {name: 1 << bit for bit, name in FLAG_NAMES.items()}


def schema_for(header, model_hash: str = "", io=None):
    """The telemetry schema of the firmware for a generated controller (its interface) and its
    I/O map (default: the thesis's rig when the controller has one input and one output)."""
    from lnoc_codegen.backends import uno

    if io is None:
        io, _ = uno.resolve_io(None, header.interface)
    return uno.schema(header.interface, io, model_hash)


@dataclasses.dataclass
class Frames:
    """One array per field (`cols`, by name), one entry per good frame.  `roles` names the
    fields by what they are (lnoc_codegen.telemetry.roles_of): y / y_d / rate / u are the
    first tracked output, its reference, its rate estimate and the first actuator."""
    seq: np.ndarray
    tick: np.ndarray
    cols: dict
    roles: dict
    estimates: np.ndarray          # shape (n, n_estimates)
    cycles_last: np.ndarray
    cycles_max: np.ndarray
    overruns: np.ndarray
    dropped: np.ndarray
    flags: np.ndarray
    bad_crc: int                   # frames refused for any reason (CRC, COBS, length, schema)
    skipped_bytes: int             # bytes in no frame, but the partial frame at the very start
    lost: int                      # frames missing by their sequence numbers

    def __len__(self) -> int:
        return len(self.seq)

    def _role(self, role: str, k: int = 0):
        names = self.roles.get(role) or []
        return self.cols[names[k]] if len(names) > k else np.full(len(self.seq), np.nan)

    @property
    def y(self) -> np.ndarray:
        """the first tracked output as the controller read it"""
        pairs = self.roles.get("tracking") or []
        return self.cols[pairs[0][0]] if pairs else self._role("inputs")

    @property
    def y_d(self) -> np.ndarray:
        pairs = self.roles.get("tracking") or []
        return self.cols[pairs[0][1]] if pairs else self._role("references")

    @property
    def rate(self) -> np.ndarray:
        return self._role("rates")

    @property
    def u(self) -> np.ndarray:
        return self._role("actuators")

    def references(self) -> np.ndarray:
        """every reference, shape (n, number of references)"""
        names = self.roles.get("references") or []
        return np.stack([self.cols[n] for n in names], axis=1) if names else np.zeros((len(self.seq), 0))


def estimate_names(schema) -> list[str]:
    """The estimate fields of a firmware frame, by name (its roles)."""
    return list(roles_of(schema).get("estimates", []))


def decode(data: bytes, schema, estimates=None) -> Frames:
    """estimates: the estimate field names in column order (e.g. a ModelHeader's
    `estimates`, from the interface file); default: those of the schema."""
    from lnoc_codegen.errors import ToolError
    from lnoc_codegen.telemetry import StreamDecoder

    est_names = list(estimate_names(schema) if estimates is None else estimates)
    have = {f.name for f in schema.fields}
    missing = [n for n in est_names if n not in have]
    if missing:
        raise ToolError(f"telemetry schema {schema.name!r} has no field {missing[0]!r} for the estimate; "
                        f"its fields are {[f.name for f in schema.fields]}; rebuild the firmware (lnoc build)")
    dec = StreamDecoder(schema)
    rows = dec.feed(data)
    st = dec.stats

    def col(name, dtype=float):
        return np.array([r[name] for r in rows], dtype=dtype)

    est = np.array([[r[n] for n in est_names] for r in rows], dtype=float).reshape(len(rows), len(est_names))
    fixed = {"seq", "tick", "cycles_last", "cycles_max", "overruns", "dropped_frames", "flags"}
    cols = {f.name: col(f.name) for f in schema.fields if f.name not in fixed}
    return Frames(seq=col("seq", int), tick=col("tick", np.int64), cols=cols, roles=roles_of(schema),
                  estimates=est, cycles_last=col("cycles_last", int),
                  cycles_max=col("cycles_max", int), overruns=col("overruns", int),
                  dropped=col("dropped_frames", int), flags=col("flags", int),
                  bad_crc=st.crc_errors + st.cobs_errors + st.bad_length + st.bad_version + st.unknown_schema,
                  skipped_bytes=st.garbage_bytes - st.sync_bytes, lost=st.dropped_frames)
