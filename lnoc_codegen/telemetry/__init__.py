"""Telemetry: frame schema, C packer emitter, and the streaming decoder.

    schema  -> the single description (fields, types, units, scale, schema id)
    emit    -> <prefix>_telemetry.h/.c/.json for the firmware and the logger
    decoder -> StreamDecoder for the host side

See docs/telemetry.md for the wire format and the firmware API.
"""
from lnoc_codegen.telemetry.schema import (  # noqa: F401
    CTYPES, PROTOCOL_VERSION, Field, Schema, bytes_per_period, check_budget, encode_frame, pack_payload,
)
from lnoc_codegen.telemetry.dc_motor import (  # noqa: F401
    DC_MOTOR_ESTIMATES, DEFAULT_ESTIMATES, FLAG_BITS, dc_motor_schema, schema_from_metadata,
)
from lnoc_codegen.telemetry.rig import (  # noqa: F401
    FAULT_BITS, Signal, rig_schema, rig_signals, roles_from_names, roles_of,
)
from lnoc_codegen.telemetry.decoder import DecoderStats, StreamDecoder  # noqa: F401
from lnoc_codegen.telemetry.emit import emit_telemetry, render_telemetry  # noqa: F401
