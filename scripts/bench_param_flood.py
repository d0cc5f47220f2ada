#!/usr/bin/env python3
"""Benchmark: a flood of ROS 2 set_parameters requests over Zenoh against a
running node. One run, in windows that take turns: the client idle; the client
sending RATE requests per second to a decoy (a queryable on the same key in a
peer of this process, answering with a reply of the same size), which loads
the machine as the flood does without touching the node; the client sending
them to the node (alternating the scene's own opening angle, accepted, and an
out-of-range one, refused, so both paths are taken and the run stays the same
run). The step rate of each window comes from the run's own wall_s column of
stats.csv; windows of one run cancel the drifts of a shared machine that
separate runs do not. The node runs on CPU 0 and this client on CPU 1
(--no-pin to share both). The node's own cost is node vs decoy windows (on
these 2-core VMs, a client busy on CPU 1 slows CPU 0 by itself, which node vs
idle includes). Writes reports/bench/param_flood.txt.

Usage: bench_param_flood.py [--rate 1000] [--seconds 5] [--cycles 5] [--scene config/plummer.toml --set ic.n=5000]
"""
import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from baryon_ros import (_attachment, free_endpoint, parameter_value, service_typestore,  # noqa: E402
                        zenoh_client, zenoh_session)


def stats_rows(path):
    """{step: wall_s} of the complete rows of stats.csv."""
    try:
        lines = open(path).read().split("\n")[1:-1]
    except OSError:
        return {}
    out = {}
    for line in lines:
        f = line.split(",")
        out[int(f[0])] = float(f[20])
    return out


KINDS = ("idle", "decoy", "node")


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


def cpu_use(c0, c1, seconds):
    """CPU use [cores] per part of the node between two thread_ticks samples."""
    hz = os.sysconf("SC_CLK_TCK")
    cpu = {}
    for tid, (name, ticks) in c1.items():
        g = group(name)
        cpu[g] = cpu.get(g, 0.0) + (ticks - c0.get(tid, (name, 0))[1]) / hz / seconds
    return cpu


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--seconds", type=float, default=5.0, help="length of each window")
    ap.add_argument("--cycles", type=int, default=5, help="cycles of idle/decoy/node windows")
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
    endpoint = free_endpoint()
    sets = []
    for s in a.set + ["time.end_myr=1e6", "output.mcap=false", "output.rerun=false",
                      f'live.zenoh_listen=["{endpoint}"]']:
        sets += ["--set", s]
    pin = []
    if a.pin and os.cpu_count() >= 2:
        os.sched_setaffinity(0, {1})
        pin = ["taskset", "-c", "0"]
    ts = service_typestore()
    Param = ts.types["rcl_interfaces/msg/Parameter"]
    Req = ts.types["rcl_interfaces/msg/SetParameters_Request"]
    key = "0/baryon/set_parameters/rcl_interfaces::srv::dds_::SetParameters_/*"
    # 0.7 is the scene's own value (accepted, and the run stays the same run);
    # 5.0 is out of range (refused).
    payloads = [bytes(ts.serialize_cdr(Req(parameters=[Param(name="gravity.opening_angle",
                                                             value=parameter_value(ts, v))]),
                                       "rcl_interfaces/msg/SetParameters_Request")) for v in (0.7, 5.0)]
    tmp = Path(tempfile.mkdtemp())
    stats = tmp / "stats.csv"
    spawned = time.time()
    node = subprocess.Popen(pin + [baryon, "run", a.scene, "--quiet", "--threads", str(a.threads),
                                   "--out", str(tmp)] + sets, cwd=ROOT, stderr=subprocess.DEVNULL)
    replies = [0]
    target, stop = [None], threading.Event()  # the session being flooded (None: nobody)
    sessions = []
    windows = []  # (kind, start, end, requests/s) in the node's clock (seconds since its spawn)
    try:
        # The decoy: a queryable on the same key in a peer of this process,
        # answering with a reply of the node's size, so that the same client
        # work can be done without touching the node.
        decoy_ep = free_endpoint()
        decoy = zenoh_session("peer", decoy_ep, listen=True)
        sessions.append(decoy)
        reply = bytes(ts.serialize_cdr(ts.types["rcl_interfaces/msg/SetParameters_Response"](
            results=[ts.types["rcl_interfaces/msg/SetParametersResult"](successful=True, reason="")]),
            "rcl_interfaces/msg/SetParameters_Response"))
        _queryable = decoy.declare_queryable(key, lambda q: q.reply(q.key_expr, reply))
        clients = {"decoy": zenoh_client(decoy_ep), "node": zenoh_client(endpoint, wait_s=60)}
        sessions += list(clients.values())
        while len(stats_rows(stats)) < 60:
            time.sleep(0.05)

        def on_reply(_r):
            replies[0] += 1

        def flooder():
            sent, t0, current = 0, time.time(), None
            while not stop.is_set():
                if target[0] is not current:
                    current, sent, t0 = target[0], 0, time.time()
                if current is None:
                    time.sleep(0.01)
                    continue
                due = int((time.time() - t0) * a.rate)
                while sent < due:
                    current.get(key, on_reply, payload=payloads[sent % 2], attachment=_attachment(), timeout=5.0)
                    sent += 1
                    counts[0] += 1
                time.sleep(0.001)

        counts = [0]
        th = threading.Thread(target=flooder)
        th.start()
        c = {}
        for k in range(3 * a.cycles):
            kind = KINDS[k % 3]
            target[0] = clients.get(kind)
            t0, k0, ticks0 = time.time(), counts[0], thread_ticks(node.pid)
            time.sleep(a.seconds)
            t1, ticks1 = time.time(), thread_ticks(node.pid)
            windows.append((kind, t0 - spawned, t1 - spawned, (counts[0] - k0) / (t1 - t0)))
            for g, v in cpu_use(ticks0, ticks1, t1 - t0).items():
                c.setdefault((kind, g), []).append(v)
        target[0] = None
        stop.set()
        th.join()
        time.sleep(2.0)
        rows = stats_rows(stats)
    finally:
        for x in sessions:
            x.close()
        node.send_signal(signal.SIGINT)
        node.wait(timeout=60)
        shutil.rmtree(tmp, ignore_errors=True)
    # Steps per second inside each window, from the run's own wall_s column;
    # the first second of a window is left out (the node's clock starts a
    # little after the spawn, and the previous window's requests drain).
    rates = {k: [] for k in KINDS}
    for kind, w0, w1, _ in windows:
        inside = sorted(w for w in rows.values() if w0 + 1.0 <= w <= w1)
        if len(inside) >= 2:
            rates[kind].append((len(inside) - 1) / (inside[-1] - inside[0]))
    mean = {k: sum(v) / len(v) for k, v in rates.items()}
    achieved = {k: sum(w[3] for w in windows if w[0] == k) / a.cycles for k in KINDS}
    own = 1.0 - mean["node"] / mean["decoy"]
    total = 1.0 - mean["node"] / mean["idle"]
    cpu = lambda kind, g: sum(c.get((kind, g), [0.0])) / max(1, len(c.get((kind, g), [])))
    groups = sorted({g for _, g in c})
    text = (f"{a.scene} {' '.join(a.set)}, node on {a.threads} thread(s), "
            f"{'node on CPU 0, client on CPU 1' if pin else 'node and client unpinned'}; one run, {a.cycles} cycles of "
            f"{a.seconds:.0f} s windows: client idle / client flooding a decoy peer ({achieved['decoy']:.0f} requests/s) / "
            f"client flooding the node ({achieved['node']:.0f} set_parameters requests/s, half refused; "
            f"theta set to its own value, so the run stays the same run; {replies[0]} replies in all)\n"
            + "".join(f"  {k:5s} {mean[k]:6.1f} steps/s (windows {', '.join(f'{r:.1f}' for r in rates[k])})\n" for k in KINDS)
            + f"the node's own cost (node vs decoy windows): slowdown {100 * own:.1f}% (target < 10%)\n"
            f"with the client's load on the machine (node vs idle windows): slowdown {100 * total:.1f}%\n"
            f"node CPU [cores] idle / decoy / node windows: "
            + ", ".join(f"{g} {cpu('idle', g):.2f} / {cpu('decoy', g):.2f} / {cpu('node', g):.2f}" for g in groups) + "\n")
    print(text, end="")
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(text)


if __name__ == "__main__":
    main()
