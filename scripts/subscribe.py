#!/usr/bin/env python3
"""Print what a running baryon node publishes over Zenoh: SFR and H2 fraction as
they arrive, the stats, and each cloud decoded into numpy.

usage: subscribe.py [--connect tcp/127.0.0.1:7447] [--domain 0] [--seconds 10]
"""
import argparse
import time

try:  # installed as baryon_tools, or run from scripts/
    from .baryon_ros import cloud_to_numpy, parse_key, typestore, zenoh_client
except ImportError:
    from baryon_ros import cloud_to_numpy, parse_key, typestore, zenoh_client


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args()
    ts = typestore()
    session = zenoh_client(args.connect)

    def on_sample(sample):
        _, topic, ros_type, _ = parse_key(sample.key_expr)
        msg = ts.deserialize_cdr(sample.payload.to_bytes(), ros_type)
        if ros_type == "std_msgs/msg/Float64":
            print(f"{topic}: {msg.data:.6g}")
        elif ros_type == "sensor_msgs/msg/PointCloud2":
            pts = cloud_to_numpy(msg)
            print(f"{topic}: {msg.width} points, fields {list(pts)}")
        elif ros_type == "baryon_msgs/msg/GalaxyStats":
            print(f"{topic}: step {msg.step} t = {msg.t_myr:.3f} Myr, E = {msg.e_tot:.6e}")

    sub = session.declare_subscriber(f"{args.domain}/**", on_sample)
    deadline = time.time() + args.seconds
    while time.time() < deadline:
        time.sleep(0.1)
    sub.undeclare()
    session.close()


if __name__ == "__main__":
    main()
