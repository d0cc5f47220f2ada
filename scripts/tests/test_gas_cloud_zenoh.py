"""The gas cloud of a hydro scene reaches a Python Zenoh subscriber with its SPH
fields (n_h_cm3, temperature_k, smoothing_length_kpc) and values that follow
from the physics, computed here independently of the Rust code.

Reference: a Sedov box of density 1e10 Msun/kpc^3 in internal units, so the
ambient n_H = X rho / m_p = 0.76 * 6.770e-22 g/cm^3 / 1.6726e-24 g = 307.6 cm^-3
(within 5%: the SPH density of the lattice and the shocked shell); the kernel
holds 50 particle masses, so h = (3 * 50 m / (4 pi rho))^(1/3) for the ambient
gas (within 5%); the hot centre is hotter than the ambient gas by the injected
energy contrast (> 1e4 times). Loopback only, bounded in time.
"""
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from baryon_ros import cloud_to_numpy, parse_key, typestore, zenoh_client  # noqa: E402
from conftest import Node, free_endpoint  # noqa: E402

KPC_CM = 3.085678e21
MSUN_G = 1.989e33
M_P = 1.67262192e-24


def test_gas_cloud_carries_sph_fields(baryon, tmp_path):
    endpoint = free_endpoint()
    n_side = 16
    node = Node([baryon, "run", "config/sedov.toml", "--quiet", "--out", str(tmp_path),
                 "--set", f"ic.n_side={n_side}", "--set", "time.max_dt_myr=0.5",
                 "--set", f'live.zenoh_listen=["{endpoint}"]'], timeout=120)
    ts = typestore()
    got = []
    try:
        session = zenoh_client(endpoint)
        sub = session.declare_subscriber(
            "0/baryon/gas/**", lambda s: got.append((str(s.key_expr), s.payload.to_bytes())))
        node.wait()
        sub.undeclare()
        session.close()
    finally:
        node.kill()
    assert got, "no gas cloud received"
    _, topic, ros_type, _ = parse_key(got[-1][0])
    assert topic == "/baryon/gas"
    pts = cloud_to_numpy(ts.deserialize_cdr(got[-1][1], ros_type))
    assert set(pts) == {"x", "y", "z", "mass_msun", "n_h_cm3", "temperature_k", "smoothing_length_kpc",
                        "h2_fraction"}
    assert len(pts["x"]) == n_side ** 3

    rho_cgs = 1e10 * MSUN_G / KPC_CM ** 3
    n_h = 0.76 * rho_cgs / M_P
    ambient = np.median(pts["n_h_cm3"].astype(float))
    assert abs(ambient / n_h - 1) < 0.05, (ambient, n_h)
    m = pts["mass_msun"].astype(float)[0] / 1e10
    h = (3 * 50 * m / (4 * math.pi * 1.0)) ** (1 / 3)
    assert abs(np.median(pts["smoothing_length_kpc"].astype(float)) / h - 1) < 0.05
    t = pts["temperature_k"].astype(float)
    assert t.max() > 1e4 * np.median(t), (t.max(), np.median(t))
