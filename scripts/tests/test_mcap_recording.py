"""`run.mcap` is a rosbag2-style MCAP that mcap-ros2-support and rosbags read
with every message decoded, and its stats match the run's stats.csv: the stats
and scalar topics at every step, the clouds once per `output.record_every_myr`
(1 Myr by default) of simulated time.

References: the MCAP Python reader (profile, summary statistics, chunk
compression, channel metadata as rosbag2 writes it), two independent ROS 2 CDR
decoders (mcap-ros2-support from the ros2msg schema in the file, rosbags from
its own Jazzy type store), and stats.csv for the values.
"""
import csv
import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from baryon_ros import typestore  # noqa: E402
from conftest import ROOT, cloud_records  # noqa: E402
from collections import Counter  # noqa: E402

TOPICS = {"/clock", "/baryon/stats", "/baryon/sfr", "/baryon/h2_fraction",
          "/baryon/gas", "/baryon/stars", "/baryon/dark_matter"}


def record(baryon, out):
    subprocess.run(
        [baryon, "run", "config/plummer.toml", "--quiet", "--out", str(out),
         "--set", "ic.n=2000", "--set", "time.end_myr=10", "--set", "live.enabled=false"],
        cwd=ROOT, check=True, timeout=300, capture_output=True)
    return out / "run.mcap"


def test_mcap_is_read_by_mcap_ros2_and_rosbags(baryon, tmp_path):
    import time
    started_ns = time.time_ns()
    path = record(baryon, tmp_path)
    rows = {int(r["step"]): r for r in csv.DictReader(open(tmp_path / "stats.csv"))}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert {c.topic for c in summary.channels.values()} == TOPICS
        for c in summary.channels.values():
            assert c.message_encoding == "cdr"
            assert c.metadata["topic_type_hash"].startswith("RIHS01_")
            assert "reliability" in c.metadata["offered_qos_profiles"]
            assert summary.schemas[c.schema_id].encoding == "ros2msg"
        assert summary.chunk_indexes and all(ci.compression == "zstd" for ci in summary.chunk_indexes)
        decoded = 0
        per_topic = Counter()
        for _schema, channel, msg, m in reader.iter_decoded_messages():
            decoded += 1
            per_topic[channel.topic] += 1
            if channel.topic == "/clock":
                # Log times on a real clock: the recording's wall-clock start
                # plus the simulated time at the clock scale (1 Myr per s).
                offset = msg.log_time - (m.clock.sec * 1_000_000_000 + m.clock.nanosec)
                assert started_ns <= offset <= time.time_ns(), (offset, started_ns)
            if channel.topic == "/baryon/stats":
                row = rows[m.step]
                assert abs(m.e_tot / float(row["e_tot"]) - 1) < 1e-10
            if channel.topic == "/baryon/dark_matter":
                assert m.width == 2000 and m.point_step == 16
        assert decoded == summary.statistics.message_count
        clouds = cloud_records(rows.values())
        assert 5 <= clouds < len(rows), (clouds, len(rows))
        for topic in ["/clock", "/baryon/stats", "/baryon/sfr", "/baryon/h2_fraction"]:
            assert per_topic[topic] == len(rows), (topic, per_topic[topic], len(rows))
        for topic in ["/baryon/gas", "/baryon/stars", "/baryon/dark_matter"]:
            assert per_topic[topic] == clouds, (topic, per_topic[topic], clouds)
        assert summary.statistics.message_count == 4 * len(rows) + 3 * clouds

    from rosbags.rosbag2 import Reader

    ts = typestore()
    n = 0
    with Reader(path) as bag:
        assert {c.topic for c in bag.connections} == TOPICS
        for conn, _t, raw in bag.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            n += 1
            if conn.topic == "/clock":
                assert msg.clock.sec >= 0
    assert n == decoded

    out = subprocess.run([sys.executable, str(ROOT / "scripts/mcap_summary.py"), str(path)],
                         check=True, capture_output=True, text=True, timeout=60).stdout
    assert "profile 'ros2'" in out and "/baryon/dark_matter" in out


def test_replay_is_received_by_the_zenoh_subscriber(baryon, tmp_path):
    """`baryon replay` republishes every recorded message; a Zenoh client gets
    the stats with the recorded values, in order."""
    from baryon_ros import parse_key, zenoh_client
    from conftest import Node, free_endpoint

    path = record(baryon, tmp_path)
    with open(path, "rb") as f:
        recorded = [m for _s, _c, _m, m in make_reader(f, decoder_factories=[DecoderFactory()])
                    .iter_decoded_messages(topics=["/baryon/stats"])]
    endpoint = free_endpoint()
    node = Node([baryon, "replay", str(path), "--rate", "20", "--listen", endpoint, "--delay", "2"])
    ts = typestore()
    got = []
    session = zenoh_client(endpoint)
    sub = session.declare_subscriber("0/baryon/stats/**", lambda s: got.append(
        ts.deserialize_cdr(s.payload.to_bytes(), parse_key(s.key_expr)[2])))
    node.wait()
    sub.undeclare()
    session.close()
    assert [m.step for m in got] == [m.step for m in recorded]
    assert [m.e_tot for m in got] == [m.e_tot for m in recorded]
