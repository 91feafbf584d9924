"""The stand-in device: a SIL run packed as telemetry, logged over a pty and reported on."""
from __future__ import annotations

import os
import threading
import tty

import pytest

from host_tools.logger import log_run
from host_tools.logger.sim_device import sil_frames, wait_read
from host_tools.report import report


@pytest.mark.slow
def test_sil_run_through_a_pty_and_the_report(tmp_path):
    data, schema = sil_frames("dc_motor", seconds=2.0)
    master, slave = os.openpty()
    tty.setraw(slave)

    def write():
        import time
        time.sleep(0.2)
        for k in range(0, len(data), 500):
            os.write(master, data[k:k + 500])
            time.sleep(0.002)
        wait_read(slave)               # a pty loses what is unread when its master closes
        os.close(master)
    threading.Thread(target=write, daemon=True).start()
    s = log_run(os.ttyname(slave), tmp_path / "sil.csv", seconds=30, schema=schema)
    os.close(slave)
    assert s.frames == 200 and s.stats["dropped_frames"] == 0
    m = report([tmp_path / "sil.csv"])["runs"][0]["measures"]
    assert m["samples"] == 200 and m["sample_period_s"] == pytest.approx(0.01)
    assert m["max_abs_error"] >= m["mean_abs_error"] > 0
