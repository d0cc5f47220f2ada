"""The simulation never waits for the network: with the node in client mode
behind a Zenoh router (a separate eclipse-zenoh process in router mode, loopback
only), a subscriber that stops reading and a router killed with SIGKILL leave
the step rate as it was, and once the router is back publishing resumes within
seconds.

Reference: the run's own step rate before the faults (stats.csv rows per
second); the time from the router's restart to the first message received.
"""
import signal
import subprocess
import sys
import threading
import time

from conftest import client_mode_node, free_endpoint, zenoh_session

ROUTER = """
import json, sys, time, zenoh
c = zenoh.Config()
c.insert_json5("mode", '"router"')
c.insert_json5("listen/endpoints", json.dumps([sys.argv[1]]))
c.insert_json5("scouting/multicast/enabled", "false")
s = zenoh.open(c)
print("ready", flush=True)
time.sleep(600)
"""


def start_router(endpoint):
    p = subprocess.Popen([sys.executable, "-c", ROUTER, endpoint], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    return p


def rows(path):
    try:
        return sum(1 for _ in open(path)) - 1
    except OSError:
        return 0


def rate(path, seconds):
    r0, t0 = rows(path), time.time()
    time.sleep(seconds)
    return (rows(path) - r0) / (time.time() - t0)


def test_router_restart_and_stalled_subscriber(baryon, tmp_path):
    endpoint = free_endpoint()
    router = start_router(endpoint)
    stalled, release = threading.Event(), threading.Event()
    slow = zenoh_session("client", endpoint)
    # A subscriber that stops reading: its callback does not return until the
    # test ends (then every queued sample returns at once, so nothing hangs).
    slow_sub = slow.declare_subscriber("0/baryon/gas/**", lambda s: (stalled.set(), release.wait(30)))
    stats = tmp_path / "stats.csv"
    node = client_mode_node(baryon, tmp_path, endpoint)
    try:
        deadline = time.time() + 60
        while rows(stats) < 20 and time.time() < deadline:
            time.sleep(0.1)
        assert rows(stats) >= 20, "the run did not start"
        assert stalled.wait(20), "the slow subscriber got nothing"
        before = rate(stats, 3.0)
        router.send_signal(signal.SIGKILL)
        router.wait(timeout=10)
        without = rate(stats, 3.0)
        router = start_router(endpoint)
        t_back = time.time()
        got = threading.Event()
        fresh = zenoh_session("client", endpoint)
        sub = fresh.declare_subscriber("0/baryon/sfr/**", lambda s: got.set())
        assert got.wait(20), "publishing did not resume after the router came back"
        resumed_after = time.time() - t_back
        after = rate(stats, 2.0)
        print(f"steps/s: {before:.1f} with a stalled subscriber, {without:.1f} without a router, "
              f"{after:.1f} after; first message {resumed_after:.2f} s after the router restarted")
        # Not stalled (a blocked publisher would stop the steps): the rates are
        # noisy on 2 shared cores, so only a quarter of the first is asked for.
        assert without > 0.25 * before and after > 0.25 * before, (before, without, after)
        assert resumed_after < 10
        sub.undeclare()
        fresh.close()
    finally:
        release.set()
        node.send_signal(signal.SIGINT)
        try:
            err = node.communicate(timeout=60)[1]
        except subprocess.TimeoutExpired:
            node.kill()
            err = node.communicate()[1]
        router.kill()
        try:
            slow_sub.undeclare()
            slow.close()
        except Exception:
            pass
    assert node.returncode == 0, err
