#!/usr/bin/env python3
"""Kinetic + thermal energy of the gas in snapshots, and its change.

Reads baryon's or SWIFT's HDF5 snapshots (the same names: PartType0/Masses,
Velocities, InternalEnergies), so the energy conservation of two codes run on
the same initial conditions is compared on one footing: from the integrated
internal energies and the velocities written at the snapshot's time.
(SWIFT's statistics.txt takes the thermal energy from its drifted entropies,
which at the end of a Sedov run differs from its snapshot's by ~2e-3 of E.)

    energy_budget.py FIRST.hdf5 LAST.hdf5 [MORE.hdf5 ...]

prints, per snapshot, time, E_kin, E_thermal, E [internal units] and
(E - E_first) / E_first.
"""

import argparse
import sys

import h5py
import numpy as np


def energies(path):
    """(time, E_kin, E_thermal) of the gas in the snapshot at `path` [internal units]."""
    with h5py.File(path, "r") as f:
        g = f["PartType0"]
        m = np.asarray(g["Masses"][:], dtype=np.float64)
        v = np.asarray(g["Velocities"][:], dtype=np.float64)
        u = np.asarray(g["InternalEnergies"][:], dtype=np.float64)
        t = float(np.ravel(f["Header"].attrs["Time"])[0])
    return t, 0.5 * float(np.sum(m * np.sum(v * v, axis=1))), float(np.sum(m * u))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("snapshots", nargs="+", help="HDF5 snapshots, the reference first")
    args = ap.parse_args(argv)
    rows = [energies(s) for s in args.snapshots]
    e0 = rows[0][1] + rows[0][2]
    print("snapshot time e_kin e_thermal e_tot rel_change")
    for s, (t, k, th) in zip(args.snapshots, rows):
        print(f"{s} {t:.9e} {k:.9e} {th:.9e} {k + th:.9e} {(k + th - e0) / e0:+.4e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
