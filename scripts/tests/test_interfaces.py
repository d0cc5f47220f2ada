"""The RIHS01 type hashes and CDR encodings baryon uses match ROS 2 Jazzy's.

References, independent of baryon's Rust code:
- the `type_hashes` in the type-description JSON files shipped by the
  `ros-jazzy-*` wheels (what rosidl generated for Jazzy);
- rosbags' own REP-2016 implementation (`Typestore.hash_rihs01`), which also
  hashes the custom baryon_msgs/msg/GalaxyStats from msgs/msg/GalaxyStats.msg;
- rosbags' CDR serializer: decoding baryon's bytes and re-encoding them with
  rosbags must give the same bytes.
"""
import json
import subprocess
import sys
from pathlib import Path

import pytest
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

from conftest import ROOT

STANDARD = [
    "builtin_interfaces/msg/Time",
    "std_msgs/msg/Header",
    "std_msgs/msg/Float64",
    "sensor_msgs/msg/PointField",
    "sensor_msgs/msg/PointCloud2",
    "rosgraph_msgs/msg/Clock",
    "rcl_interfaces/msg/ParameterEvent",
]


CUSTOM = ["baryon_msgs/msg/GalaxyStats", "baryon_msgs/msg/BranchComparison"]


def typestore():
    ts = get_typestore(Stores.ROS2_JAZZY)
    for name in CUSTOM:
        text = (ROOT / f"msgs/msg/{name.split('/')[-1]}.msg").read_text()
        ts.register(get_types_from_msg(text, name))
    return ts


def run(baryon, *args):
    out = subprocess.run([baryon, *args], check=True, capture_output=True, text=True, timeout=60)
    return out.stdout


def rust_hashes(baryon):
    return dict(line.split() for line in run(baryon, "interfaces", "hashes").splitlines())


def wheel_hash(name):
    pkg, _, msg = name.split("/")
    share = Path(sys.prefix) / "share" / pkg / "msg" / f"{msg}.json"
    doc = json.loads(share.read_text())
    return {h["type_name"]: h["hash_string"] for h in doc["type_hashes"]}[name]


@pytest.mark.parametrize("name", STANDARD)
def test_standard_hashes_match_jazzy_wheels(baryon, name):
    assert rust_hashes(baryon)[name] == wheel_hash(name)


def test_custom_message_hash_matches_rosbags(baryon):
    ts = typestore()
    for name in STANDARD:  # rosbags' algorithm agrees with the wheels too
        assert ts.hash_rihs01(name) == wheel_hash(name)
    for name in CUSTOM:
        assert rust_hashes(baryon)[name] == ts.hash_rihs01(name), name


def test_service_hash_matches_rosidl(baryon, tmp_path):
    """baryon_msgs/srv/Branch hashed by rosidl's own generator (the .srv
    converted to IDL by rosidl_adapter, then rosidl_generator_type_description
    with Jazzy's builtin_interfaces and service_msgs descriptions)."""
    from rosidl_adapter.srv import convert_srv_to_idl
    from rosidl_generator_type_description import generate_type_hash

    pkg = tmp_path / "baryon_msgs"
    (pkg / "srv").mkdir(parents=True)
    (pkg / "srv" / "Branch.srv").write_text((ROOT / "msgs/srv/Branch.srv").read_text())
    idl = convert_srv_to_idl(pkg, "baryon_msgs", Path("srv/Branch.srv"), tmp_path / "idl")
    share = Path(sys.prefix) / "share"
    args = {"package_name": "baryon_msgs", "output_dir": str(tmp_path / "out"),
            "idl_tuples": [f"{tmp_path / 'idl'}:{idl.relative_to(tmp_path / 'idl')}"],
            "include_paths": [f"{p}:{share / p}" for p in ["builtin_interfaces", "service_msgs"]]}
    (tmp_path / "args.json").write_text(json.dumps(args))
    generate_type_hash(str(tmp_path / "args.json"))
    doc = json.loads((tmp_path / "out/srv/Branch.json").read_text())
    want = {h["type_name"]: h["hash_string"] for h in doc["type_hashes"]}["baryon_msgs/srv/Branch"]
    assert rust_hashes(baryon)["baryon_msgs/srv/Branch"] == want


def test_cdr_bytes_match_rosbags(baryon):
    ts = typestore()
    samples = dict(line.split() for line in run(baryon, "interfaces", "samples").splitlines())
    assert set(samples) == {
        "std_msgs/msg/Float64", "rosgraph_msgs/msg/Clock",
        "sensor_msgs/msg/PointCloud2", "baryon_msgs/msg/GalaxyStats",
        "baryon_msgs/msg/BranchComparison", "rcl_interfaces/msg/ParameterEvent",
    }
    for name, hexbytes in samples.items():
        raw = bytes.fromhex(hexbytes)
        msg = ts.deserialize_cdr(raw, name)
        assert ts.serialize_cdr(msg, name) == raw, name
    f = ts.deserialize_cdr(bytes.fromhex(samples["std_msgs/msg/Float64"]), "std_msgs/msg/Float64")
    assert f.data == 1.25e-3
    c = ts.deserialize_cdr(bytes.fromhex(samples["sensor_msgs/msg/PointCloud2"]), "sensor_msgs/msg/PointCloud2")
    assert (c.width, c.point_step, [p.name for p in c.fields]) == (2, 16, ["x", "y", "z", "mass"])
    assert c.header.frame_id == "galaxy" and c.header.stamp.nanosec == 345_678_901
    import numpy as np
    pts = np.frombuffer(c.data.tobytes(), dtype="<f4").reshape(2, 4)
    assert pts.tolist() == [[1.0, 2.0, 3.0, 0.5], [-1.0, -2.5, 0.25, 2.0]]
    g = ts.deserialize_cdr(bytes.fromhex(samples["baryon_msgs/msg/GalaxyStats"]), "baryon_msgs/msg/GalaxyStats")
    assert g.step == 77 and g.sfr_msun_per_yr == 2.75
    assert list(g.parameter_names) == ["gravity.opening_angle", "live.publish_every"]
    assert list(g.parameter_values) == [0.7, 1.0]


def test_schema_text_parses_in_rosbags(baryon):
    text = run(baryon, "interfaces", "schema", "sensor_msgs/msg/PointCloud2")
    assert "MSG: std_msgs/Header" in text and "MSG: sensor_msgs/PointField" in text
    types = get_types_from_msg(text.split("\n====")[0], "sensor_msgs/msg/PointCloud2")
    assert "sensor_msgs/msg/PointCloud2" in types
