#!/usr/bin/env python3
"""Benchmark: a flood of ROS 2 set_parameters requests over Zenoh against a
running node. Measures the step rate of `baryon run` (from its stats.csv)
without requests, then while a client sends about RATE requests per second
(alternating an accepted value and a refused one, so both paths are taken),
and writes the slowdown to reports/bench/param_flood.txt.

Usage: bench_param_flood.py [--rate 1000] [--seconds 8] [--scene config/plummer.toml --set ic.n=5000]
"""
import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from baryon_ros import _attachment, parameter_value, service_typestore, zenoh_client  # noqa: E402


def rows(path):
    try:
        return sum(1 for _ in open(path)) - 1
    except OSError:
        return 0


def last_row(path):
    """(step, wall_s) of the last complete row of stats.csv."""
    lines = open(path).read().split("\n")[1:-1]
    f = lines[-1].split(",")
    return int(f[0]), float(f[20])


def thread_ticks(pid):
    """CPU time [clock ticks] of every thread of process `pid`, by thread name."""
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            stat = (task / "stat").read_text()
        except OSError:
            continue
        name = stat[stat.index("(") + 1:stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2:].split()
        out[task.name] = (name, int(fields[11]) + int(fields[12]))
    return out


def group(name):
    """The part of the node a thread belongs to."""
    if name.startswith("baryon-zenoh"):
        return "sender/parameter server"
    if name in ("baryon",) or name.startswith("rayon"):
        return "simulation"
    return "zenoh runtime"


def step_rate(path, seconds, pid):
    """Steps per second of wall time between the rows written around a window
    (the run's own wall_s column, so file buffering does not matter), and the
    node's CPU use [cores] per part over the window."""
    s0, w0 = last_row(path)
    c0, t0 = thread_ticks(pid), time.time()
    time.sleep(seconds)
    s1, w1 = last_row(path)
    c1, t1 = thread_ticks(pid), time.time()
    hz = os.sysconf("SC_CLK_TCK")
    cpu = {}
    for tid, (name, ticks) in c1.items():
        g = group(name)
        cpu[g] = cpu.get(g, 0.0) + (ticks - c0.get(tid, (name, 0))[1]) / hz / (t1 - t0)
    return (s1 - s0) / (w1 - w0), cpu


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--scene", default="config/plummer.toml")
    ap.add_argument("--set", action="append", default=["ic.n=5000"])
    ap.add_argument("--threads", type=int, default=1,
                    help="node threads (default 1, leaving the other core to the flooding client)")
    ap.add_argument("--pin", action=argparse.BooleanOptionalAction, default=True,
                    help="node on CPU 0, this client on CPU 1, so that the client's own Python and "
                         "Zenoh threads do not take the node's core (default on)")
    ap.add_argument("--out", type=Path, default=ROOT / "reports" / "bench" / "param_flood.txt")
    a = ap.parse_args()
    target = os.environ.get("CARGO_TARGET_DIR", str(Path.home() / ".cache/baryon-target"))
    baryon = os.environ.get("BARYON_BIN", str(Path(target) / "release" / "baryon"))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    tmp = Path(tempfile.mkdtemp())
    sets = []
    for s in a.set + ["time.end_myr=1e6", "output.mcap=false", "output.rerun=false",
                      f'live.zenoh_listen=["{endpoint}"]']:
        sets += ["--set", s]
    pin = []
    if a.pin and os.cpu_count() >= 2:
        os.sched_setaffinity(0, {1})
        pin = ["taskset", "-c", "0"]
    node = subprocess.Popen(pin + [baryon, "run", a.scene, "--quiet", "--threads", str(a.threads), "--out", str(tmp)] + sets,
                            cwd=ROOT,
                            stderr=subprocess.DEVNULL)
    stats = tmp / "stats.csv"
    try:
        while rows(stats) < 60:
            time.sleep(0.1)
        session = zenoh_client(endpoint)
        ts = service_typestore()
        Param = ts.types["rcl_interfaces/msg/Parameter"]
        Req = ts.types["rcl_interfaces/msg/SetParameters_Request"]
        key = "0/baryon/set_parameters/rcl_interfaces::srv::dds_::SetParameters_/*"
        payloads = [bytes(ts.serialize_cdr(Req(parameters=[Param(name="gravity.opening_angle",
                                                                 value=parameter_value(ts, v))]),
                                           "rcl_interfaces/msg/SetParameters_Request")) for v in (0.7, 5.0)]
        base, cpu_base = step_rate(stats, a.seconds, node.pid)
        sent, replies = [0], [0]
        stop = threading.Event()

        def on_reply(_r):
            replies[0] += 1

        def flood():
            t0 = time.time()
            while not stop.is_set():
                due = int((time.time() - t0) * a.rate)
                while sent[0] < due:
                    session.get(key, on_reply, payload=payloads[sent[0] % 2], attachment=_attachment(), timeout=5.0)
                    sent[0] += 1
                time.sleep(0.001)

        th = threading.Thread(target=flood)
        t_start = time.time()
        th.start()
        flooded, cpu_flood = step_rate(stats, a.seconds, node.pid)
        stop.set()
        th.join()
        achieved = sent[0] / (time.time() - t_start)
        time.sleep(1.0)
        session.close()
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(timeout=60)
    slowdown = 1.0 - flooded / base
    text = (f"{a.scene} {' '.join(a.set)}, node on {a.threads} thread(s): {base:.1f} steps/s alone, {flooded:.1f} steps/s while "
            f"{achieved:.0f} set_parameters requests/s were sent ({replies[0]} replies, half refused): "
            f"slowdown {100 * slowdown:.1f}% (target < 10%)\n"
            f"{'client on CPU 1, node on CPU 0' if pin else 'client and node unpinned'}; node CPU [cores] alone / flooded: "
            + ", ".join(f"{g} {cpu_base.get(g, 0.0):.2f} / {cpu_flood.get(g, 0.0):.2f}"
                        for g in sorted(set(cpu_base) | set(cpu_flood))) + "\n")
    print(text, end="")
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(text)


if __name__ == "__main__":
    main()
