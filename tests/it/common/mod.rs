//! Helpers shared by the integration tests.

use glam::DVec3;

/// The bits of each vector's components.
pub fn bits3(v: &[DVec3]) -> Vec<[u64; 3]> {
    v.iter().map(|x| x.to_array().map(f64::to_bits)).collect()
}

/// Asserts that two runs' particles have the same positions, velocities and
/// accelerations, bit for bit, at step `step`.
pub fn assert_same_motion(
    p: &baryon::core::particles::Particles,
    q: &baryon::core::particles::Particles,
    step: u64,
) {
    assert_eq!(bits3(&p.pos), bits3(&q.pos), "positions at step {step}");
    assert_eq!(bits3(&p.vel), bits3(&q.vel), "velocities at step {step}");
    assert_eq!(bits3(&p.acc), bits3(&q.acc), "accelerations at step {step}");
}

/// The Sb galaxy with every module at 3 × 3000 particles, unrelaxed, with a
/// 0.5 kpc softening: stars form within a few dozen steps.
pub fn galaxy_3000() -> baryon::config::Config {
    let sets: Vec<String> = [
        "ic.n_per_type=3000",
        "ic.relax_myr=0",
        "gravity.softening_kpc=0.5",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    baryon::config::Config::load(std::path::Path::new("config/sb_galaxy.toml"), &sets).unwrap()
}

/// The points of a `side`³ cubic lattice of spacing `dx` starting at the origin.
pub fn cubic_lattice(side: usize, dx: f64) -> Vec<DVec3> {
    let mut pos = Vec::with_capacity(side * side * side);
    for i in 0..side {
        for j in 0..side {
            for k in 0..side {
                pos.push(DVec3::new(i as f64, j as f64, k as f64) * dx);
            }
        }
    }
    pos
}

/// HDF5 opens files without close-on-exec, so a child process started while
/// another test thread has an HDF5 file open inherits it, with its lock, for
/// the child's whole life. In this one test binary, tests that start processes
/// hold [`children`] (they may run together) and tests that open HDF5 files in
/// this process hold [`hdf5_files`] (alone).
static TURNS: std::sync::RwLock<()> = std::sync::RwLock::new(());

/// The turn of a test that starts child processes.
pub fn children() -> std::sync::RwLockReadGuard<'static, ()> {
    TURNS.read().unwrap_or_else(|e| e.into_inner())
}

/// The turn of a test that opens HDF5 files in this process.
#[cfg(feature = "hdf5")]
pub fn hdf5_files() -> std::sync::RwLockWriteGuard<'static, ()> {
    TURNS.write().unwrap_or_else(|e| e.into_inner())
}

/// `baryon run` arguments for a small, quick Sb galaxy (3 × 2000, no
/// relaxation, no live node or recordings) that still forms stars.
pub const SMALL_GALAXY: [&str; 13] = [
    "--quiet",
    "--set",
    "live.enabled=false",
    "--set",
    "ic.n_per_type=2000",
    "--set",
    "ic.relax_myr=0",
    "--set",
    "gravity.softening_kpc=0.5",
    "--set",
    "output.mcap=false",
    "--set",
    "output.rerun=false",
];
