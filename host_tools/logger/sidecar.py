"""The log's schema beside its CSV: RUN.csv -> RUN.schema.json.

The frames' fields with their units, and the schema's meta: the model, its tick period h, T and Q
of J (3.3), u_max, the signals' roles, the tunables, the estimates' true values where the scenario
knows them (host_tools/pil/telemetry_files.py writes them into the generated schema).  lnoc log
(and its --replay) writes it when it closes a CSV with rows, with the schema of the last frame;
lnoc report reads it, so that a log is measured against its own model without --model.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from lnoc_codegen.errors import ModelError


def path_for(csv_path: str | Path) -> Path:
    p = Path(csv_path)
    return p.with_name(f"{p.stem}.schema.json")


def write(csv_path: str | Path, schema) -> Path:
    """Atomically (a temporary file, then a rename): a reader sees the old file or the new one."""
    path = path_for(csv_path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.part")
    tmp.write_text(json.dumps(schema.to_dict(), indent=2) + "\n")
    os.replace(tmp, path)
    return path


def read(csv_path: str | Path) -> tuple[dict, Path] | None:
    """(the schema's JSON, its path), or None when the CSV has none beside it; ModelError naming
    the file when it is there but not a schema."""
    if not Path(csv_path).name:   # ".", "" or a directory's "x/": no log there (the report says so)
        return None
    path = path_for(csv_path)
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ModelError(str(csv_path), f"its schema file {path} cannot be read ({exc})",
                         f"delete {path} (the report then needs --model) or log the run again") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("fields"), list) or not isinstance(doc.get("meta"), dict):
        raise ModelError(str(csv_path), f"{path} is not a telemetry schema (no fields and meta)",
                         f"delete {path} (the report then needs --model) or log the run again")
    return doc, path
