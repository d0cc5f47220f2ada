#!/usr/bin/env python3
"""Set a run-time parameter of a running baryon node through the ROS 2
`set_parameters` service over Zenoh (rmw_zenoh key layout), and print the
answer: accepted, or refused with baryon's reason.

usage: set_param.py NAME VALUE [--connect tcp/127.0.0.1:7447] [--node /baryon]
       set_param.py --describe NAME [--describe NAME]...   (as `ros2 param describe`)
VALUE is parsed as true/false, an integer, or a float: ROS 2 parameter types
are strict, so write a double as 10.0, not 10.
"""
import argparse
import sys

try:  # installed as baryon_tools, or run from scripts/
    from .baryon_ros import describe_parameters, service_typestore, set_parameter, zenoh_client
except ImportError:
    from baryon_ros import describe_parameters, service_typestore, set_parameter, zenoh_client

TYPES = {0: "not set", 1: "boolean", 2: "integer", 3: "double", 4: "string"}


def show(d):
    """A descriptor in `ros2 param describe`'s layout."""
    lines = [f"Parameter name: {d.name}", f"  Type: {TYPES.get(d.type, d.type)}"]
    if d.description:
        lines.append(f"  Description: {d.description}")
    lines.append("  Constraints:")
    if d.read_only:
        lines.append("    Read only: true")
    for r in list(d.floating_point_range) + list(d.integer_range):
        lines += [f"    Min value: {r.from_value}", f"    Max value: {r.to_value}"]
    if d.additional_constraints:
        lines.append(f"    {d.additional_constraints}")
    return "\n".join(lines)


def parse(v):
    if v.lower() in ("true", "false"):
        return v.lower() == "true"
    try:
        return int(v)
    except ValueError:
        return float(v)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("name", nargs="?")
    ap.add_argument("value", nargs="?")
    ap.add_argument("--describe", action="append", default=[], metavar="NAME",
                    help="print the parameter's type, description and range instead")
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447")
    ap.add_argument("--node", default="/baryon")
    ap.add_argument("--domain", type=int, default=0)
    a = ap.parse_args()
    if not a.describe and a.value is None:
        ap.error("NAME VALUE, or --describe NAME")
    session = zenoh_client(a.connect)
    if a.describe:
        for d in describe_parameters(session, service_typestore(), a.describe, a.node, a.domain):
            print(show(d))
        session.close()
        return
    ok, reason = set_parameter(session, service_typestore(), a.name, parse(a.value), a.node, a.domain)
    session.close()
    print(f"{a.name} = {a.value}: {'accepted' if ok else 'refused: ' + reason}")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
