"""Helpers shared by the Python tools: a rosbags typestore that knows baryon's
messages, Zenoh sessions in client mode, and rmw_zenoh key parsing."""
import json
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

ROOT = Path(__file__).resolve().parents[1]


def typestore():
    """ROS 2 Jazzy types plus baryon_msgs/msg/GalaxyStats from msgs/."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    for msg in sorted((ROOT / "msgs").glob("*.msg")):
        ts.register(get_types_from_msg(msg.read_text(), f"baryon_msgs/msg/{msg.stem}"))
    return ts


def zenoh_client(connect="tcp/127.0.0.1:7447"):
    """A Zenoh session in client mode on one endpoint, multicast scouting off."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def parse_key(key):
    """`0/baryon/sfr/std_msgs::msg::dds_::Float64_/RIHS01_…` -> (domain, '/baryon/sfr',
    'std_msgs/msg/Float64', 'RIHS01_…')."""
    parts = str(key).split("/")
    dds = parts[-2]
    pkg, kind, _, name = dds.split("::")
    return int(parts[0]), "/" + "/".join(parts[1:-2]), f"{pkg}/{kind}/{name.rstrip('_')}", parts[-1]


def cloud_to_numpy(msg):
    """A PointCloud2 of float32 fields as a dict of numpy arrays, one per field."""
    raw = np.asarray(msg.data, dtype=np.uint8).tobytes()
    n = msg.width * msg.height
    out = {}
    for f in msg.fields:
        if f.datatype != 7:
            raise ValueError(f"field {f.name}: only FLOAT32 handled")
        out[f.name] = np.ndarray((n,), dtype="<f4", buffer=raw, offset=f.offset, strides=(msg.point_step,))
    return out
