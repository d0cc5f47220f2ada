"""baryon's HDF5 snapshots in the astrophysics tools.

Each snapshot is a GADGET/SWIFT-layout file: swiftsimio (`swiftsimio.load`)
and pynbody (`pynbody.load`, its SWIFT reader) take it as it is. yt's GADGET
frontends read no units from a file and assume a box starting at 0, while an
isolated galaxy is centred on the origin; `yt_load` passes both from the file
(its Header's unit attributes and BoxSize, a cube centred on 0).

    from baryon_snap import yt_load
    ds = yt_load("out/sb_galaxy/snapshot_0010.hdf5")
"""
import h5py


def yt_options(path):
    """The `unit_base` and `bounding_box` that yt.load needs for a baryon snapshot."""
    with h5py.File(path, "r") as f:
        h = f["Header"].attrs
        unit_base = {k: float(h[k][0]) for k in ("UnitLength_in_cm", "UnitMass_in_g", "UnitVelocity_in_cm_per_s")}
        half = float(h["BoxSize"][0]) / 2
    return {"unit_base": unit_base, "bounding_box": [[-half, half]] * 3}


def yt_load(path, **kwargs):
    """yt.load of a baryon snapshot with its units and a domain holding every particle."""
    import yt

    return yt.load(str(path), **{**yt_options(path), **kwargs})
