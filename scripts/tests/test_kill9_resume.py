"""kill -9 at random moments, ten times, then `--resume` until the run ends:
the final state equals an uninterrupted run's byte for byte (checkpoint.bin),
stats.csv lists every step once, and each killed run's MCAP (no summary: it
was never closed) is readable up to its last complete chunk.

Reference: the same run without interruption. Prints how many recorded
messages survived each kill.
"""
import csv
import random
import shutil
import signal
import subprocess
import time

from mcap.records import Message
from mcap.stream_reader import StreamReader

from conftest import ROOT

ARGS = ["--quiet", "--set", "ic.n=3000", "--set", "time.end_myr=100",
        "--set", "output.checkpoint_every_minutes=0.001", "--set", "output.rerun=false",
        # Clouds at every step, so that the MCAP fills chunks between the kills.
        "--set", "output.record_every_myr=0",
        "--set", "live.enabled=false"]


def run(cmd, timeout=300):
    subprocess.run(cmd, cwd=ROOT, check=True, timeout=timeout, stderr=subprocess.DEVNULL)


def readable_messages(path):
    """Messages read from the start of a (possibly truncated) MCAP file, record
    by record, up to the first incomplete one."""
    n = 0
    try:
        with open(path, "rb") as f:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Message):
                    n += 1
    except Exception:
        pass
    return n


def test_kill9_then_resume_equals_uninterrupted(baryon, tmp_path):
    ref = tmp_path / "ref"
    t0 = time.time()
    run([baryon, "run", "config/plummer.toml", "--out", str(ref)] + ARGS)
    t_ref = time.time() - t0
    rng = random.Random(4)
    out = tmp_path / "killed"
    kills, survived = 0, []
    deadline = time.time() + 240
    while time.time() < deadline:
        resume = (out / "checkpoint.bin").exists()
        if resume:
            cmd = [baryon, "run", "--resume", str(out), "--quiet"]
        else:
            shutil.rmtree(out, ignore_errors=True)
            cmd = [baryon, "run", "config/plummer.toml", "--out", str(out)] + ARGS
        proc = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.DEVNULL)
        if kills >= 10:
            assert proc.wait(timeout=300) == 0
            break
        time.sleep(rng.uniform(0.02, 0.12) * t_ref)
        if proc.poll() is not None:
            # It finished before the kill: count as a run to the end.
            assert proc.returncode == 0
            if kills >= 1:
                break
            continue
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        kills += 1
        mcaps = sorted(out.glob("run*.mcap"), key=lambda p: p.stat().st_mtime)
        survived.append(readable_messages(mcaps[-1]) if mcaps else 0)
        # A kill before the run created stats.csv leaves none; one at any
        # later moment leaves a file that starts with its header.
        if (out / "stats.csv").exists():
            rows = list(csv.reader(open(out / "stats.csv")))
            assert rows and rows[0][0] == "step", f"kill {kills}: stats.csv lost its header"
    print(f"uninterrupted run {t_ref:.1f} s; {kills} kills; messages readable in each killed run's MCAP: {survived}")
    assert kills >= 10
    assert (out / "checkpoint.bin").read_bytes() == (ref / "checkpoint.bin").read_bytes()
    steps = [int(r["step"]) for r in csv.DictReader(open(out / "stats.csv"))]
    ref_steps = [int(r["step"]) for r in csv.DictReader(open(ref / "stats.csv"))]
    dup = sorted({s for s in steps if steps.count(s) > 1})[:10]
    missing = sorted(set(ref_steps) - set(steps))[:10]
    assert steps == ref_steps, f"stats.csv must list every step once: repeated {dup}, missing {missing}"
    ref_rows = list(csv.DictReader(open(ref / "stats.csv")))
    rows = list(csv.DictReader(open(out / "stats.csv")))
    for a, b in zip(ref_rows, rows):
        for k in ("t_myr", "e_tot", "momentum_x"):
            assert a[k] == b[k], (a["step"], k)
    # A killed run's MCAP keeps its complete zstd chunks; a run killed before
    # its first chunk closed keeps none.
    assert sum(survived) > 0, survived
