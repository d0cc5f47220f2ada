//! Counter-based mixing: the SplitMix64 finaliser (Steele, Lea & Flood 2014),
//! the one hash of baryon's keyed random draws and id-based decimation; and
//! FNV-1a, the one hash naming cached files.

/// The golden-ratio increment of SplitMix64 (2⁶⁴/φ).
pub const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's finaliser: a bijection of u64 that spreads every input bit over
/// the output, so nearby counters give unrelated values.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// FNV-1a (64 bit) of `bytes`: the stable hash that names cached files
/// after what they depend on (the same on every build and platform).
pub fn fnv1a(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes.into_iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}
