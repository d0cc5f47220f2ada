"""Helpers shared by the Python tools: a rosbags typestore that knows baryon's
messages, Zenoh sessions in client mode, and rmw_zenoh key parsing."""
import json
import socket
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

# baryon_msgs' definitions: msgs/ beside this module (the repository's
# msgs/ through the scripts/msgs link, or the installed package's copy).
MSGS = Path(__file__).resolve().parent / "msgs"


def typestore():
    """ROS 2 Jazzy types plus baryon_msgs' messages from msgs/msg/*.msg and the
    halves of its services from msgs/srv/*.srv (as rosbags names them,
    `baryon_msgs/msg/<Srv>_Request` and `_Response`)."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    for msg in sorted((MSGS / "msg").glob("*.msg")):
        ts.register(get_types_from_msg(msg.read_text(), f"baryon_msgs/msg/{msg.stem}"))
    for srv in sorted((MSGS / "srv").glob("*.srv")):
        request, response = srv.read_text().split("\n---\n")
        ts.register(get_types_from_msg(request, f"baryon_msgs/msg/{srv.stem}_Request"))
        ts.register(get_types_from_msg(response, f"baryon_msgs/msg/{srv.stem}_Response"))
    return ts


def zenoh_client(connect="tcp/127.0.0.1:7447", wait_s=10.0):
    """A Zenoh session in client mode on one endpoint, multicast scouting off;
    retries for up to `wait_s` seconds while the node is starting."""
    import time

    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    deadline = time.time() + wait_s
    while True:
        try:
            return zenoh.open(conf)
        except zenoh.ZError:
            if time.time() > deadline:
                raise
            time.sleep(0.1)


def free_endpoint():
    """A loopback TCP endpoint nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def zenoh_session(mode, endpoint, zid=None, listen=False, acl=None):
    """An eclipse-zenoh session on one loopback endpoint, multicast scouting off:
    a router or peer listening on it, or a client connecting to it."""
    import zenoh

    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("listen/endpoints" if listen else "connect/endpoints", json.dumps([endpoint]))
    c.insert_json5("scouting/multicast/enabled", "false")
    if zid:
        c.insert_json5("id", json.dumps(zid))
    if acl:
        c.insert_json5("access_control", json.dumps(acl))
    return zenoh.open(c)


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
        if n == 0:
            out[f.name] = np.zeros(0, dtype="<f4")
            continue
        out[f.name] = np.ndarray((n,), dtype="<f4", buffer=raw, offset=f.offset, strides=(msg.point_step,))
    return out


SERVICE_TYPES = {
    "rcl_interfaces/msg/SetParameters_Request": "rcl_interfaces/msg/Parameter[] parameters",
    "rcl_interfaces/msg/SetParameters_Response": "rcl_interfaces/msg/SetParametersResult[] results",
    "rcl_interfaces/msg/GetParameters_Request": "string[] names",
    "rcl_interfaces/msg/GetParameters_Response": "rcl_interfaces/msg/ParameterValue[] values",
    "rcl_interfaces/msg/ListParameters_Request": "string[] prefixes\nuint64 depth",
    "rcl_interfaces/msg/DescribeParameters_Request": "string[] names",
    "rcl_interfaces/msg/DescribeParameters_Response": "rcl_interfaces/msg/ParameterDescriptor[] descriptors",
    "rcl_interfaces/msg/GetParameterTypes_Request": "string[] names",
    "rcl_interfaces/msg/GetParameterTypes_Response": "uint8[] types",
    "rcl_interfaces/msg/ListParameters_Response": "rcl_interfaces/msg/ListParametersResult result",
}


def service_typestore():
    """The typestore with the rcl_interfaces parameter service halves registered."""
    ts = typestore()
    for name, text in SERVICE_TYPES.items():
        ts.register(get_types_from_msg(text, name))
    return ts


_SEQ = [0]


def _attachment():
    """rmw_zenoh's request attachment: i64 sequence, i64 time [ns], 16-byte GID."""
    import os
    import struct
    import time

    _SEQ[0] += 1
    return struct.pack("<qq", _SEQ[0], time.time_ns()) + b"\x10" + os.urandom(16)


def call_service(session, ts, domain, service, srv_type, request, timeout=5.0):
    """Calls a ROS 2 service over rmw_zenoh; returns the decoded response or raises."""
    pkg, _, name = srv_type.split("/")
    key = f"{domain}/{service.strip('/')}/{pkg}::srv::dds_::{name}_/*"
    # rosbags keeps the service halves as messages named pkg/msg/<Srv>_Request.
    payload = bytes(ts.serialize_cdr(request, f"{pkg}/msg/{name}_Request"))
    for reply in session.get(key, payload=payload, attachment=_attachment(), timeout=timeout):
        if reply.ok is not None:
            return ts.deserialize_cdr(reply.ok.payload.to_bytes(), f"{pkg}/msg/{name}_Response")
        raise RuntimeError(f"service {service} replied with an error: {reply.err}")
    raise TimeoutError(f"no reply from {service} within {timeout} s")


def parameter_value(ts, value):
    """A Python bool, int or float as rcl_interfaces/msg/ParameterValue."""
    PV = ts.types["rcl_interfaces/msg/ParameterValue"]
    kw = dict(type=0, bool_value=False, integer_value=0, double_value=0.0, string_value="",
              byte_array_value=np.zeros(0, np.uint8), bool_array_value=np.zeros(0, np.bool_),
              integer_array_value=np.zeros(0, np.int64), double_array_value=np.zeros(0, np.float64),
              string_array_value=[])
    if isinstance(value, bool):
        kw.update(type=1, bool_value=value)
    elif isinstance(value, int):
        kw.update(type=2, integer_value=value)
    elif isinstance(value, float):
        kw.update(type=3, double_value=value)
    else:
        raise TypeError(f"unsupported parameter value {value!r}")
    return PV(**kw)


def branch(session, ts, variants, node="/baryon", domain=0, timeout=30.0):
    """Forks the running galaxy into `variants` (each `[NAME:]KEY=VALUE,...`)
    through `<node>/branch`; returns the response (accepted, refused, step, time_myr)."""
    Req = ts.types["baryon_msgs/msg/Branch_Request"]
    return call_service(session, ts, domain, f"{node}/branch", "baryon_msgs/srv/Branch",
                        Req(variants=list(variants)), timeout=timeout)


def set_parameter(session, ts, name, value, node="/baryon", domain=0):
    """Sets one parameter; returns (successful, reason)."""
    Param = ts.types["rcl_interfaces/msg/Parameter"]
    Req = ts.types["rcl_interfaces/msg/SetParameters_Request"]
    resp = call_service(session, ts, domain, f"{node}/set_parameters", "rcl_interfaces/srv/SetParameters",
                        Req(parameters=[Param(name=name, value=parameter_value(ts, value))]))
    r = resp.results[0]
    return bool(r.successful), r.reason


def describe_parameters(session, ts, names, node="/baryon", domain=0):
    """The rcl_interfaces/msg/ParameterDescriptor of each name (type,
    description, ranges, read-only flag), through `<node>/describe_parameters`."""
    Req = ts.types["rcl_interfaces/msg/DescribeParameters_Request"]
    return call_service(session, ts, domain, f"{node}/describe_parameters",
                        "rcl_interfaces/srv/DescribeParameters", Req(names=list(names))).descriptors


def parameter_types(session, ts, names, node="/baryon", domain=0):
    """The rcl_interfaces ParameterType of each name (0: not set), through
    `<node>/get_parameter_types`."""
    Req = ts.types["rcl_interfaces/msg/GetParameterTypes_Request"]
    return [int(t) for t in call_service(session, ts, domain, f"{node}/get_parameter_types",
                                         "rcl_interfaces/srv/GetParameterTypes", Req(names=list(names))).types]


def retry(call, deadline):
    """`call()` until it answers (the node may still be starting) or the deadline."""
    import time

    while True:
        try:
            return call()
        except TimeoutError:
            if time.time() > deadline:
                raise
            time.sleep(0.2)
