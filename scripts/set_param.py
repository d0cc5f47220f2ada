#!/usr/bin/env python3
"""Set a run-time parameter of a running baryon node through the ROS 2
`set_parameters` service over Zenoh (rmw_zenoh key layout), and print the
answer: accepted, or refused with baryon's reason.

usage: set_param.py NAME VALUE [--connect tcp/127.0.0.1:7447] [--node /baryon]
VALUE is parsed as true/false, an integer, or a float: ROS 2 parameter types
are strict, so write a double as 10.0, not 10.
"""
import argparse
import sys

from baryon_ros import service_typestore, set_parameter, zenoh_client


def parse(v):
    if v.lower() in ("true", "false"):
        return v.lower() == "true"
    try:
        return int(v)
    except ValueError:
        return float(v)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("name")
    ap.add_argument("value")
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447")
    ap.add_argument("--node", default="/baryon")
    ap.add_argument("--domain", type=int, default=0)
    a = ap.parse_args()
    session = zenoh_client(a.connect)
    ok, reason = set_parameter(session, service_typestore(), a.name, parse(a.value), a.node, a.domain)
    session.close()
    print(f"{a.name} = {a.value}: {'accepted' if ok else 'refused: ' + reason}")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
