"""SIGINT and SIGTERM end a run between two steps with exit code 0, and the
recordings are closed properly: the MCAP has its summary with statistics that
count every message, the .rrd verifies, stats.csv ends on a whole row.

Reference: the MCAP reader's summary and the rerun CLI's verifier.
"""
import csv
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from conftest import ROOT, cloud_records, free_endpoint

RERUN = str(Path(sys.executable).parent / "rerun")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_closes_recordings(baryon, tmp_path, sig):
    proc = subprocess.Popen(
        [baryon, "run", "config/plummer.toml", "--quiet", "--out", str(tmp_path),
         "--set", "ic.n=2000", "--set", "time.end_myr=100000",
         "--set", f'live.zenoh_listen=["{free_endpoint()}"]'],
        cwd=ROOT, stderr=subprocess.PIPE, text=True)
    stats = tmp_path / "stats.csv"
    deadline = time.time() + 30
    while time.time() < deadline and not (stats.exists() and len(stats.read_text().splitlines()) > 50):
        time.sleep(0.05)
    proc.send_signal(sig)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 0, err
    assert "interrupted" in err
    rows = list(csv.DictReader(open(tmp_path / "stats.csv")))
    assert len(rows) >= 50 and rows[-1]["wall_s"] != ""
    with open(tmp_path / "run.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        n = sum(1 for _ in reader.iter_messages())
    assert n == summary.statistics.message_count == 4 * len(rows) + 3 * cloud_records(rows)
    v = subprocess.run([RERUN, "rrd", "verify", str(tmp_path / "run.rrd")], capture_output=True,
                       text=True, timeout=120)
    assert v.returncode == 0, v.stderr
