"""The wire, fuzzed: every C function a received (or sent) serial byte reaches, compiled for the
host with clang's libFuzzer, AddressSanitizer and UndefinedBehaviorSanitizer (docs/telemetry.md,
"The wire, fuzzed").

    build  -> the targets (host_tools/fuzz/targets/*.c against firmware/wire.c, firmware/agent/net.c
              and a generated telemetry packer), one binary each
    run    -> each binary for N inputs from a fixed seed: inputs run, crashes, sanitizer reports

`lnoc fuzz` is the command; tests/test_fuzz_wire.py runs a reduced count.
"""
