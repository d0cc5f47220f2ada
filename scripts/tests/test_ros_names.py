"""ROS 2 naming conventions: `--ros-args -r __ns:=/lab -r __node:=sim` (what
`ros2 launch` passes) puts the node at /lab/sim with its topics under it and
its parameter services there, as the ROS graph shows; a remap baryon does not
take is refused naming it, before anything runs.

Reference: the keys and liveliness tokens rmw_zenoh would use for that node
(`0/lab/sim/sfr/...`, `@ros2_lv/0/<zid>/<n>/<n>/NN/%/%lab/sim`) and the run's
stats.csv for the parameter change; loopback only, loops bounded in time.
"""
import csv
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from baryon_ros import parse_key, service_typestore, set_parameter, zenoh_client  # noqa: E402
from conftest import ROOT, Node, free_endpoint  # noqa: E402


def test_namespace_and_node_name_remaps(baryon, tmp_path):
    endpoint = free_endpoint()
    node = Node([baryon, "run", "config/plummer.toml", "--quiet", "--out", str(tmp_path),
                 "--set", "ic.n=1000", "--set", "time.end_myr=300",
                 "--set", f'live.zenoh_listen=["{endpoint}"]',
                 "--ros-args", "-r", "__ns:=/lab", "-r", "__node:=sim"])
    ts = service_typestore()
    topics = set()
    try:
        session = zenoh_client(endpoint)
        sub = session.declare_subscriber("0/**", lambda s: topics.add(parse_key(s.key_expr)[1]))
        answer = None
        while answer is None and time.time() < node.deadline:
            try:
                answer = set_parameter(session, ts, "live.publish_every", 2, node="/lab/sim")
            except TimeoutError:
                time.sleep(0.2)
        tokens = [str(r.ok.key_expr) for r in session.liveliness().get("@ros2_lv/0/**", timeout=5.0)
                  if r.ok is not None]
        node.wait()
        sub.undeclare()
        session.close()
    finally:
        node.kill()
    assert answer == (True, "")
    assert {"/lab/sim/sfr", "/lab/sim/stats", "/lab/sim/dark_matter", "/clock"} <= topics, topics
    assert not any(t.startswith("/baryon") for t in topics), topics
    assert any(t.endswith("/NN/%/%lab/sim") for t in tokens), tokens
    rows = list(csv.DictReader(open(tmp_path / "stats.csv")))
    assert [r["param_changes"] for r in rows if r["param_changes"]] == ["live.publish_every=2"]


def test_unknown_ros_argument_is_refused(baryon, tmp_path):
    r = subprocess.run([baryon, "run", "config/plummer.toml", "--quiet", "--out", str(tmp_path / "x"),
                        "--ros-args", "-r", "chatter:=talk"], cwd=ROOT, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode != 0 and "__ns and __node" in r.stderr, r.stderr
    assert not (tmp_path / "x").exists()
