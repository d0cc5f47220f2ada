#!/usr/bin/env python3
"""Live plot of a running baryon node over Zenoh: energies, SFR and H2 fraction
against simulated time, and a face-on view of the latest particle clouds.

usage: live_plot.py [--connect tcp/127.0.0.1:7447] [--seconds 0 (forever)] [--png out.png]
With --png the figure is written once at the end instead of shown in a window.
"""
import argparse
import threading
import time

import matplotlib

try:  # installed as baryon_tools, or run from scripts/
    from .baryon_ros import cloud_to_numpy, parse_key, typestore, zenoh_client
except ImportError:
    from baryon_ros import cloud_to_numpy, parse_key, typestore, zenoh_client


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--seconds", type=float, default=0.0)
    ap.add_argument("--png")
    a = ap.parse_args()
    if a.png:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ts = typestore()
    lock = threading.Lock()
    series = {"t": [], "e_tot": [], "e_kin": [], "sfr": [], "h2": []}
    clouds = {}

    def on_sample(sample):
        _, topic, ros_type, _ = parse_key(sample.key_expr)
        msg = ts.deserialize_cdr(sample.payload.to_bytes(), ros_type)
        with lock:
            if ros_type == "baryon_msgs/msg/GalaxyStats":
                series["t"].append(msg.t_myr)
                series["e_tot"].append(msg.e_tot)
                series["e_kin"].append(msg.e_kin)
                series["sfr"].append(msg.sfr_msun_per_yr)
                series["h2"].append(msg.h2_fraction)
            elif ros_type == "sensor_msgs/msg/PointCloud2" and msg.width > 0:
                clouds[topic] = cloud_to_numpy(msg)

    session = zenoh_client(a.connect)
    sub = session.declare_subscriber(f"{a.domain}/**", on_sample)
    fig, (ax_e, ax_s, ax_xy) = plt.subplots(1, 3, figsize=(14, 4.5))
    start = time.time()
    while a.seconds <= 0 or time.time() - start < a.seconds:
        with lock:
            for ax in (ax_e, ax_s, ax_xy):
                ax.clear()
            ax_e.plot(series["t"], series["e_tot"], label="total")
            ax_e.plot(series["t"], series["e_kin"], label="kinetic")
            ax_e.set_xlabel("t [Myr]")
            ax_e.set_ylabel("energy [1e10 Msun (km/s)^2]")
            ax_e.legend()
            ax_s.plot(series["t"], series["sfr"], label="SFR [Msun/yr]")
            ax_s.plot(series["t"], series["h2"], label="H2 fraction")
            ax_s.set_xlabel("t [Myr]")
            ax_s.legend()
            for topic, pts in clouds.items():
                ax_xy.scatter(pts["x"], pts["y"], s=0.3, alpha=0.5, label=topic)
            ax_xy.set_aspect("equal")
            ax_xy.set_xlabel("x [kpc]")
            ax_xy.set_ylabel("y [kpc]")
            if clouds:
                ax_xy.legend(markerscale=10, fontsize=7)
        if a.png:
            time.sleep(0.2)
        else:
            plt.pause(0.5)
    sub.undeclare()
    session.close()
    if a.png:
        fig.tight_layout()
        fig.savefig(a.png, dpi=100)


if __name__ == "__main__":
    main()
