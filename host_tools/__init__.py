"""Host-side tools: SIL harness, PIL harness, serial logger, reports, and the `lnoc` CLI.

Public API (each returns what the command's --json prints): `sil`, `replay`,
`build_firmware`, `pil`, `flash` (host_tools/api.py); `Scenario`, `scenario_of`
(host_tools/scenario.py).
"""

__all__ = ["sil", "replay", "build_firmware", "pil", "flash", "Scenario", "scenario_of"]


def __getattr__(name):
    if name in ("sil", "replay", "build_firmware", "pil", "flash"):
        from host_tools import api

        return getattr(api, name)
    if name in ("Scenario", "scenario_of"):
        from host_tools import scenario

        return getattr(scenario, name)
    raise AttributeError(f"module 'host_tools' has no attribute {name!r}")
