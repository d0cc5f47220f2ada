"""msgs/ is a real ament package: colcon builds baryon_msgs with the ROS 2
Jazzy build tools from PyPI (scripts/build_msgs.sh), the generated Python
types have the fields of the .msg files and the RIHS01 hashes baryon sends,
and a stock rclpy node (Fast DDS) imports baryon_msgs.msg.GalaxyStats and
receives /baryon/stats over DDS inside a loopback-only namespace; the same
node describes baryon's parameters through the standard services.

References: rosidl's own generated type descriptions (share/baryon_msgs/msg/
*.json), rclpy's decoding, the run's stats.csv, and params.rs's ranges as
`baryon interfaces` does not print them: the ranges the validation refuses
outside of (a set just past the described bound is refused).
"""
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, in_netns
from test_interfaces import rust_hashes


@pytest.fixture(scope="module")
def msgs_ws(tmp_path_factory):
    ws = tmp_path_factory.mktemp("msgs_ws")
    r = subprocess.run(["bash", "scripts/build_msgs.sh", str(ws)], cwd=ROOT, capture_output=True,
                       text=True, timeout=600, env={**os.environ, "PYTHON": sys.executable})
    assert r.returncode == 0, (r.stdout + r.stderr)[-4000:]
    return ws


def _sourced(ws, code):
    """Runs python `code` with WS/install/setup.bash sourced, as a ROS user would."""
    script = f'source "{ws}/install/setup.bash" && "{sys.executable}" -c "$CODE"'
    r = subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=60,
                       env={**os.environ, "CODE": code})
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout


def test_built_package_has_the_fields_and_hashes_baryon_sends(baryon, msgs_ws):
    out = _sourced(msgs_ws, """
import json
from baryon_msgs.msg import GalaxyStats, BranchComparison
from baryon_msgs.srv import Branch
print(json.dumps({t.__name__: list(t.get_fields_and_field_types()) for t in
                  (GalaxyStats, BranchComparison, Branch.Request, Branch.Response)}))
""")
    fields = json.loads(out)

    def msg_fields(path, part=0):
        text = (ROOT / path).read_text().split("\n---\n")[part]
        names = []
        for line in text.splitlines():
            line = line.split("#")[0].strip()
            if line:
                names.append(line.split()[1])
        return names
    assert fields["GalaxyStats"] == msg_fields("msgs/msg/GalaxyStats.msg")
    assert fields["BranchComparison"] == msg_fields("msgs/msg/BranchComparison.msg")
    assert fields["Branch_Request"] == msg_fields("msgs/srv/Branch.srv", 0)
    assert fields["Branch_Response"] == msg_fields("msgs/srv/Branch.srv", 1)
    share = msgs_ws / "install/baryon_msgs/share/baryon_msgs"
    ours = rust_hashes(baryon)
    for kind, name in [("msg", "GalaxyStats"), ("msg", "BranchComparison"), ("srv", "Branch")]:
        doc = json.loads((share / kind / f"{name}.json").read_text())
        full = f"baryon_msgs/{kind}/{name}"
        want = {h["type_name"]: h["hash_string"] for h in doc["type_hashes"]}[full]
        assert ours[full] == want, full


def test_rclpy_receives_stats_and_describes_parameters(baryon, msgs_ws, tmp_path):
    names = ["gravity.opening_angle", "live.publish_every", "feedback.efficiency", "run.paused",
             "use_sim_time", "no.such_parameter"]
    describe = " ".join(f"--describe {n}" for n in names)
    script = f"""
source "{msgs_ws}/install/setup.bash"
"{baryon}" run config/plummer.toml --quiet --dds --out "{tmp_path}" \\
    --set ic.n=2000 --set time.end_myr=100000 --set 'live.zenoh_listen=["tcp/127.0.0.1:7447"]' &
B=$!
timeout 90 "{sys.executable}" scripts/dds_peer.py --timeout 60 --stats {describe} \\
    --set gravity.opening_angle=1.2 --set gravity.opening_angle=1.2000001 > "{tmp_path}/peer.json"
# The run goes on until the peer is done (DDS discovery of each service takes a while).
kill -INT $B
wait $B
"""
    in_netns(script)
    seen = json.loads((tmp_path / "peer.json").read_text())
    rows = {int(r["step"]): r for r in csv.DictReader(open(tmp_path / "stats.csv"))}
    assert len(seen["stats"]) >= 3
    for m in seen["stats"]:
        row = rows[m["step"]]
        assert m["n_particles"] == 2000
        assert m["t_myr"] == pytest.approx(float(row["t_myr"]), rel=1e-9)
        assert m["e_tot"] == pytest.approx(float(row["e_tot"]), rel=1e-9)
        assert dict(zip(m["parameter_names"], m["parameter_values"]))["gravity.opening_angle"] in (0.7, 1.2)
    d = {x["name"]: x for x in seen["descriptors"]}
    assert list(d) == names
    theta = d["gravity.opening_angle"]
    assert theta["type"] == 3 and not theta["read_only"]
    assert "opening angle" in theta["description"]
    assert theta["floating_point_range"] == [[0.05, 1.2]]
    assert d["live.publish_every"]["type"] == 2 and d["live.publish_every"]["integer_range"][0][0] == 1
    assert d["feedback.efficiency"]["read_only"]
    assert "does not enable" in d["feedback.efficiency"]["additional_constraints"]
    assert d["run.paused"]["type"] == 1
    assert d["use_sim_time"]["read_only"] and d["no.such_parameter"]["type"] == 0
    assert seen["types"] == [3, 2, 3, 1, 1, 0]
    # The described bound is the validation's: at it accepted, just past it refused.
    res = {v: (ok, why) for _n, v, ok, why in seen["results"]}
    assert res["1.2"] == (True, "")
    assert res["1.2000001"][0] is False and "out of range" in res["1.2000001"][1]
