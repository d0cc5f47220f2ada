#!/usr/bin/env python3
"""A stock rclpy node (Fast DDS) that talks to a running baryon node over DDS:
subscribes /baryon/sfr, /baryon/dark_matter and /clock, then sets parameters
through /baryon/set_parameters, and prints what it saw as one JSON line.

usage: dds_peer.py [--timeout 60] [--node /baryon] [--sfr /baryon/sfr] [--set NAME=VALUE]...
Run it where baryon runs with --dds (the tests use a loopback-only namespace).
"""
import argparse
import json
import time

import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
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
    a = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("baryon_dds_peer")
    seen = {"sfr": [], "clock": [], "cloud_width": [], "cloud_fields": [], "results": []}
    node.create_subscription(Float64, a.sfr, lambda m: seen["sfr"].append(m.data), 10)
    node.create_subscription(Clock, "/clock", lambda m: seen["clock"].append(
        m.clock.sec + m.clock.nanosec * 1e-9), 10)

    def on_cloud(m):
        seen["cloud_width"].append(m.width)
        seen["cloud_fields"] = [f.name for f in m.fields]

    node.create_subscription(PointCloud2, a.cloud, on_cloud, 10)
    deadline = time.time() + a.timeout
    while time.time() < deadline and (len(seen["sfr"]) < 3 or not seen["cloud_width"]):
        rclpy.spin_once(node, timeout_sec=0.1)
    client = node.create_client(SetParameters, f"{a.node}/set_parameters")
    if client.wait_for_service(timeout_sec=max(1.0, deadline - time.time())):
        for spec in a.set:
            name, v = spec.split("=", 1)
            req = SetParameters.Request(parameters=[Parameter(name=name, value=value(v))])
            fut = client.call_async(req)
            rclpy.spin_until_future_complete(node, fut, timeout_sec=max(1.0, deadline - time.time()))
            r = fut.result()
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
