"""A Python eclipse-zenoh client receives baryon's topics from a running
`baryon run` and the values match the run's stats.csv.

Reference: the run's own stats.csv, written independently of the publishing
path; /clock must equal t_myr at the documented scale (1 ROS s = 1 Myr); the
decoded dark-matter cloud must hold every particle (N below the point budget)
with the total mass of the scene (f32 sum, 1e-5); the liveliness tokens must
carry the same RIHS01 hash as the data keys. Loopback only, bounded in time.
"""
import csv
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from baryon_ros import cloud_to_numpy, parse_key, typestore, zenoh_client  # noqa: E402
from conftest import Node, free_endpoint  # noqa: E402


def test_python_subscriber_receives_topics(baryon, tmp_path):
    endpoint = free_endpoint()
    node = Node([baryon, "run", "config/plummer.toml", "--quiet", "--out", str(tmp_path),
                 "--set", "ic.n=3000", "--set", "time.end_myr=400",
                 "--set", f'live.zenoh_listen=["{endpoint}"]'], timeout=150.0)
    ts = typestore()
    got = []
    try:
        session = zenoh_client(endpoint)
        sub = session.declare_subscriber(
            "0/**", lambda s: got.append((str(s.key_expr), s.payload.to_bytes())))
        tokens = [str(r.ok.key_expr) for r in session.liveliness().get("@ros2_lv/0/**", timeout=2) if r.ok]
        node.wait()
        sub.undeclare()
        session.close()
    finally:
        node.kill()

    by_topic = {}
    for key, payload in got:
        _, topic, ros_type, rihs = parse_key(key)
        by_topic.setdefault(topic, []).append((ros_type, rihs, ts.deserialize_cdr(payload, ros_type)))
    for topic in ["/baryon/stats", "/baryon/sfr", "/baryon/h2_fraction", "/baryon/dark_matter",
                  "/baryon/gas", "/baryon/stars", "/clock"]:
        assert len(by_topic.get(topic, [])) >= 3, (topic, {k: len(v) for k, v in by_topic.items()})

    rows = {int(r["step"]): r for r in csv.DictReader(open(tmp_path / "stats.csv"))}
    stats = [m for _, _, m in by_topic["/baryon/stats"]]
    for m in stats:
        row = rows[m.step]
        assert abs(m.t_myr - float(row["t_myr"])) < 1e-6 * max(1.0, m.t_myr)
        assert abs(m.e_tot / float(row["e_tot"]) - 1) < 1e-10
        assert m.n_particles == 3000 and m.sfr_msun_per_yr == 0.0
    clocks = [m.clock.sec + m.clock.nanosec * 1e-9 for _, _, m in by_topic["/clock"]]
    assert all(b >= a for a, b in zip(clocks, clocks[1:])), "clock runs forward"
    assert abs(max(clocks) - max(m.t_myr for m in stats)) < 5.0

    cloud = by_topic["/baryon/dark_matter"][-1][2]
    pts = cloud_to_numpy(cloud)
    assert cloud.header.frame_id == "galaxy"
    assert set(pts) == {"x", "y", "z", "mass_msun"} and len(pts["x"]) == 3000
    assert abs(pts["mass_msun"].astype(float).sum() / 1e10 - 1.0) < 1e-5
    assert by_topic["/baryon/gas"][-1][2].width == 0

    hashes = {t: v[0][1] for t, v in by_topic.items()}
    for t in tokens:
        parts = t.split("/")
        if len(parts) > 10 and parts[5] == "MP":
            topic = parts[9].replace("%", "/")
            assert hashes.get(topic, parts[11]) == parts[11], t
    assert any("%baryon%dark_matter" in t for t in tokens), tokens


def test_publish_every_myr_publishes_once_per_interval(baryon, tmp_path):
    """With live.publish_every_myr = 20 the node publishes the first step of
    each 20 Myr interval of simulated time: one /baryon/stats message per
    interval, at a time within one step after the interval's start (checked
    against the steps of stats.csv)."""
    endpoint = free_endpoint()
    node = Node([baryon, "run", "config/plummer.toml", "--quiet", "--out", str(tmp_path),
                 "--set", "ic.n=2000", "--set", "time.end_myr=400", "--set", "live.publish_every_myr=20",
                 "--set", f'live.zenoh_listen=["{endpoint}"]'], timeout=150.0)
    ts = typestore()
    got = []
    try:
        session = zenoh_client(endpoint)
        sub = session.declare_subscriber("0/baryon/stats/**", lambda s: got.append(s.payload.to_bytes()))
        node.wait()
        time.sleep(0.3)
        sub.undeclare()
        session.close()
    finally:
        node.kill()
    stats = [ts.deserialize_cdr(p, "baryon_msgs/msg/GalaxyStats") for p in got]
    times = [float(r["t_myr"]) for r in csv.DictReader(open(tmp_path / "stats.csv"))]
    dt_max = max(b - a for a, b in zip(times, times[1:]))
    intervals = [int(m.t_myr // 20 + 1e-9) for m in stats]
    assert len(stats) >= 5, len(stats)
    assert len(set(intervals)) == len(intervals), f"two messages in one interval: {intervals}"
    for m in stats:
        assert m.t_myr - 20 * (m.t_myr // 20) <= dt_max + 1e-9, (m.t_myr, dt_max)
