//! Morton (Z-order) keys: 21 bits per axis interleaved into a 63-bit key.

use glam::DVec3;

/// Bits per axis in a key.
pub const BITS: u32 = 21;

/// Spreads the low 21 bits of `v` so that bit k lands at bit 3k.
#[inline]
fn spread(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | (x << 32)) & 0x001f_0000_0000_ffff;
    x = (x | (x << 16)) & 0x001f_0000_ff00_00ff;
    x = (x | (x << 8)) & 0x100f_00f0_0f00_f00f;
    x = (x | (x << 4)) & 0x10c3_0c30_c30c_30c3;
    x = (x | (x << 2)) & 0x1249_2492_4924_9249;
    x
}

/// The key of `p` inside the cube of corner `lo` and side `side` (clamped to the cube).
#[inline]
pub fn key(p: DVec3, lo: DVec3, side: f64) -> u64 {
    let scale = (1u64 << BITS) as f64 / side;
    let q = |x: f64, l: f64| -> u64 {
        let v = ((x - l) * scale).floor();
        v.clamp(0.0, ((1u64 << BITS) - 1) as f64) as u64
    };
    (spread(q(p.x, lo.x)) << 2) | (spread(q(p.y, lo.y)) << 1) | spread(q(p.z, lo.z))
}

/// The bounding cube `(corner, side)` of a set of points, slightly enlarged so that
/// every point falls strictly inside; a unit cube around the origin when empty.
pub fn bounding_cube(pos: &[DVec3]) -> (DVec3, f64) {
    if pos.is_empty() {
        return (DVec3::splat(-0.5), 1.0);
    }
    let (lo, hi) = pos.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    cube_around(lo, hi)
}

/// The cube `(corner, side)` around the box [lo, hi], slightly enlarged (as
/// [`bounding_cube`]; a multi-process run takes the union of every rank's box).
pub fn cube_around(lo: DVec3, hi: DVec3) -> (DVec3, f64) {
    let centre = 0.5 * (lo + hi);
    let mut side = (hi - lo).max_element();
    if side.is_nan() || side <= 0.0 {
        side = 1.0;
    }
    side *= 1.0 + 1e-6;
    (centre - DVec3::splat(0.5 * side), side)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Interleaving agrees with a bit-by-bit reference on a few values.
    #[test]
    fn spread_matches_bitwise_reference() {
        for v in [0u64, 1, 2, 3, 0x15_5555, 0x1f_ffff, 12345] {
            let mut r = 0u64;
            for k in 0..21 {
                r |= ((v >> k) & 1) << (3 * k);
            }
            assert_eq!(spread(v), r, "{v}");
        }
    }

    /// Keys order points of the first octant before the last octant.
    #[test]
    fn keys_respect_octants() {
        let lo = DVec3::ZERO;
        let a = key(DVec3::splat(0.1), lo, 1.0);
        let b = key(DVec3::splat(0.9), lo, 1.0);
        assert!(a < b);
        assert_eq!(b >> 60, 7);
    }
}
