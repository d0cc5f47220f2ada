"""A stock rclpy node (PyPI ros-jazzy-rclpy on Fast DDS) receives baryon's
topics over DDS and sets its parameters through the standard service; every
DDS packet stays inside a network namespace that has only loopback
(`unshare -n`, lo up with multicast and a 224.0.0.0/4 route).

Reference: rclpy's own decoding of the messages, and the run's stats.csv for the
parameter change (accepted: applied before a later step; refused: the reason
names the rule, nothing changes).
"""
import csv
import json

import sys

from conftest import in_netns as _in_netns



def test_rclpy_node_sees_topics_and_sets_parameters(baryon, tmp_path):
    script = f"""
"{baryon}" run config/plummer.toml --quiet --dds --out "{tmp_path}" \\
    --set ic.n=2000 --set time.end_myr=400 --set 'live.zenoh_listen=["tcp/127.0.0.1:7447"]' &
B=$!
timeout 90 "{sys.executable}" scripts/dds_peer.py --timeout 60 \\
    --set gravity.opening_angle=0.55 --set gravity.opening_angle=5.0 \\
    --set feedback.efficiency=0.2 > "{tmp_path}/peer.json"
wait $B
"""
    _in_netns(script)
    seen = json.loads((tmp_path / "peer.json").read_text())
    assert len(seen["sfr"]) >= 3 and all(v == 0.0 for v in seen["sfr"])
    assert seen["cloud_width"] and seen["cloud_width"][-1] == 2000
    assert seen["cloud_fields"] == ["x", "y", "z", "mass_msun"]
    assert seen["clock"] == sorted(seen["clock"])
    res = {(n, v): (ok, why) for n, v, ok, why in seen["results"]}
    assert res[("gravity.opening_angle", "0.55")] == (True, "")
    ok, why = res[("gravity.opening_angle", "5.0")]
    assert ok is False and "out of range" in why
    ok, why = res[("feedback.efficiency", "0.2")]
    assert ok is False and "needs the feedback module" in why
    rows = list(csv.DictReader(open(tmp_path / "stats.csv")))
    assert [row["param_changes"] for row in rows if row["param_changes"]] == ["gravity.opening_angle=0.55"]


def test_rclpy_sets_feedback_efficiency_on_a_star_forming_scene(baryon, tmp_path):
    """The same peer on the sf_box with star formation and feedback: SFR above
    zero, the gas cloud with its thermal fields, feedback.efficiency accepted
    (recorded in stats.csv) and an out-of-range value refused with a reason."""
    script = f"""
"{baryon}" run config/sf_box.toml --quiet --dds --out "{tmp_path}" \\
    --set ic.n_side=10 --set time.end_myr=5000 \\
    --set 'scene.modules=["hydro", "star_formation", "feedback"]' \\
    --set 'live.zenoh_listen=["tcp/127.0.0.1:7447"]' &
B=$!
timeout 90 "{sys.executable}" scripts/dds_peer.py --timeout 60 --cloud /baryon/gas \\
    --set feedback.efficiency=0.25 --set feedback.efficiency=5.0 > "{tmp_path}/peer.json"
kill -INT $B
wait $B
"""
    _in_netns(script)
    seen = json.loads((tmp_path / "peer.json").read_text())
    assert len(seen["sfr"]) >= 3 and max(seen["sfr"]) > 0.0
    assert seen["cloud_fields"][:4] == ["x", "y", "z", "mass_msun"]
    assert "temperature_k" in seen["cloud_fields"] and "n_h_cm3" in seen["cloud_fields"]
    res = {(n, v): (ok, why) for n, v, ok, why in seen["results"]}
    assert res[("feedback.efficiency", "0.25")] == (True, "")
    ok, why = res[("feedback.efficiency", "5.0")]
    assert ok is False and "out of range" in why
    rows = list(csv.DictReader(open(tmp_path / "stats.csv")))
    changes = [row["param_changes"] for row in rows if row["param_changes"]]
    assert changes == ["feedback.efficiency=0.25"], changes
    assert float(rows[-1]["stars_formed"]) > 0 and float(rows[-1]["feedback_energy_erg"]) > 0


def test_rclpy_sees_and_steers_a_variant(baryon, tmp_path):
    """A branched run over DDS: the variant's node /baryon/fb publishes
    /baryon/fb/sfr and /baryon/fb/dark_matter, and a parameter set through
    /baryon/fb/set_parameters changes that variant only (its stats.csv; base's
    has no change)."""
    script = f"""
"{baryon}" run config/plummer.toml --quiet --dds --out "{tmp_path}" \\
    --set ic.n=2000 --set time.end_myr=300 --set 'live.zenoh_listen=["tcp/127.0.0.1:7447"]' \\
    --branch-at-myr 1 --variant fb:gravity.opening_angle=0.5 &
B=$!
timeout 90 "{sys.executable}" scripts/dds_peer.py --timeout 60 --node /baryon/fb --sfr /baryon/fb/sfr \\
    --cloud /baryon/fb/dark_matter --set gravity.opening_angle=0.55 > "{tmp_path}/peer.json"
wait $B
"""
    _in_netns(script)
    seen = json.loads((tmp_path / "peer.json").read_text())
    assert len(seen["sfr"]) >= 3 and seen["cloud_width"] and seen["cloud_width"][-1] == 2000
    assert seen["results"] == [["gravity.opening_angle", "0.55", True, ""]]

    def changes(d):
        return [row["param_changes"] for row in csv.DictReader(open(d / "stats.csv")) if row["param_changes"]]
    assert changes(tmp_path / "fb") == ["gravity.opening_angle=0.55"]
    assert changes(tmp_path / "base") == []
