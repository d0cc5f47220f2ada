#!/usr/bin/env python3
"""A stock rclpy node (Fast DDS) that talks to a running baryon node over DDS:
subscribes /baryon/sfr, /baryon/dark_matter and /clock (and /baryon/stats as
baryon_msgs/msg/GalaxyStats with --stats, from the built package), describes
parameters through /baryon/describe_parameters and get_parameter_types, then
sets them through /baryon/set_parameters, and prints what it saw as one JSON line.

usage: dds_peer.py [--timeout 60] [--node /baryon] [--sfr /baryon/sfr] [--stats]
                   [--describe NAME]... [--set NAME=VALUE]...
Run it where baryon runs with --dds (the tests use a loopback-only namespace;
--stats needs `source WORKSPACE/install/setup.bash` of scripts/build_msgs.sh).
"""
import argparse
import json
import time

import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameterTypes, SetParameters
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64


def value(v):
    pv = ParameterValue()
    if v in ("true", "false"):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, v == "true"
    elif "." in v or "e" in v:
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, float(v)
    else:
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, int(v)
    return pv


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--cloud", default="/baryon/dark_matter", help="cloud topic to watch")
    ap.add_argument("--sfr", default="/baryon/sfr", help="SFR topic to watch")
    ap.add_argument("--node", default="/baryon", help="node whose parameters are set")
    ap.add_argument("--stats", action="store_true", help="also receive /baryon/stats (baryon_msgs)")
    ap.add_argument("--describe", action="append", default=[], help="parameter to describe")
    a = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("baryon_dds_peer")
    seen = {"sfr": [], "clock": [], "cloud_width": [], "cloud_fields": [], "results": [],
            "stats": [], "descriptors": [], "types": []}
    if a.stats:
        from baryon_msgs.msg import GalaxyStats
        node.create_subscription(GalaxyStats, f"{a.node}/stats", lambda m: seen["stats"].append(
            {f: getattr(m, f) if f != "parameter_values" else list(m.parameter_values)
             for f in ("t_myr", "step", "n_particles", "e_kin", "e_tot", "parameter_names",
                       "parameter_values")}), 10)
    node.create_subscription(Float64, a.sfr, lambda m: seen["sfr"].append(m.data), 10)
    node.create_subscription(Clock, "/clock", lambda m: seen["clock"].append(
        m.clock.sec + m.clock.nanosec * 1e-9), 10)

    def on_cloud(m):
        seen["cloud_width"].append(m.width)
        seen["cloud_fields"] = [f.name for f in m.fields]

    node.create_subscription(PointCloud2, a.cloud, on_cloud, 10)
    deadline = time.time() + a.timeout
    while time.time() < deadline and (len(seen["sfr"]) < 3 or not seen["cloud_width"]
                                      or (a.stats and len(seen["stats"]) < 3)):
        rclpy.spin_once(node, timeout_sec=0.1)

    clients = {}

    def call(srv, name, req):
        """The response of `<node>/<name>` to `req`, or None (no service or no reply by the deadline)."""
        if name not in clients:
            clients[name] = node.create_client(srv, f"{a.node}/{name}")
        client = clients[name]
        if not client.wait_for_service(timeout_sec=max(1.0, deadline - time.time())):
            return None
        fut = client.call_async(req)
        rclpy.spin_until_future_complete(node, fut, timeout_sec=max(1.0, deadline - time.time()))
        return fut.result()

    if a.describe:
        r = call(DescribeParameters, "describe_parameters", DescribeParameters.Request(names=a.describe))
        seen["descriptors"] = [] if r is None else [{
            "name": d.name, "type": d.type, "description": d.description,
            "additional_constraints": d.additional_constraints, "read_only": d.read_only,
            "floating_point_range": [[x.from_value, x.to_value] for x in d.floating_point_range],
            "integer_range": [[x.from_value, x.to_value] for x in d.integer_range]} for d in r.descriptors]
        r = call(GetParameterTypes, "get_parameter_types", GetParameterTypes.Request(names=a.describe))
        seen["types"] = [] if r is None else list(r.types)
    for spec in a.set:
        name, v = spec.split("=", 1)
        r = call(SetParameters, "set_parameters",
                 SetParameters.Request(parameters=[Parameter(name=name, value=value(v))]))
        seen["results"].append([name, v, bool(r.results[0].successful), r.results[0].reason]
                               if r else [name, v, None, "no response"])
    # Keep listening a little, so the next stats after the change are produced.
    end = time.time() + 1.0
    while time.time() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    print(json.dumps(seen))
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
