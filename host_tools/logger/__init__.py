"""Serial telemetry logger: `lnoc log`.

    log_run(port_url, out_csv, seconds, raw_path=None, schema=None, quiet=True) -> LogSummary
    log_stream(open_serial, out_csv, schema, ...)  -> LogSummary   (for tests and harnesses)
    replay(raw_path, out_csv, schema=None)        -> LogSummary
"""
from host_tools.logger.run import LogSummary, load_schema, log_run, log_stream, replay, status_line  # noqa: F401
