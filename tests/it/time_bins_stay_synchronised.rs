//! Individual power-of-two time bins stay nested and synchronised (seed fig. 4.2).
//!
//! Invariants checked after every step of a Plummer run with several bins in use
//! (exact, integer arithmetic, so no tolerance):
//! - every step begins on a multiple of its own length (ti_begin % 2^bin == 0);
//! - every particle's step contains the current time (ti_begin ≤ now < ti_begin + 2^bin);
//! - exactly the particles whose step ended now were kicked;
//! - at multiples of the longest step every particle is active;
//! - forces computed for an active subset equal, to the bit, those of a full
//!   evaluation on the same tree (only active particles need their forces).

use baryon::config::Config;
use baryon::core::integrator::{ticks, MAX_BIN};
use glam::DVec3;

#[test]
fn time_bins_stay_synchronised() {
    let cfg = Config::load(
        std::path::Path::new("config/plummer.toml"),
        &["ic.n=2000".into(), "gravity.softening_kpc=0.005".into()],
    )
    .unwrap();
    let mut sim = baryon::setup::simulation(&cfg).expect("initial conditions");
    let mut bins_seen = std::collections::BTreeSet::new();
    let mut partial_steps = 0;
    for _ in 0..400 {
        let before: Vec<(u64, u8)> = (0..sim.particles.len())
            .map(|i| (sim.particles.ti_begin[i], sim.particles.time_bin[i]))
            .collect();
        let ids_before = sim.particles.id.clone();
        let r = sim.step();
        let now = sim.ti_current;
        let p = &sim.particles;
        // Which particles had a step ending now (ids survive the Morton reordering).
        let ending: std::collections::HashSet<u64> = ids_before
            .iter()
            .zip(&before)
            .filter(|(_, &(tb, b))| tb + ticks(b) == now)
            .map(|(&id, _)| id)
            .collect();
        for i in 0..p.len() {
            let (tb, b) = (p.ti_begin[i], p.time_bin[i]);
            bins_seen.insert(b);
            assert_eq!(tb % ticks(b), 0, "step not aligned");
            assert!(
                tb <= now && now < tb + ticks(b),
                "step does not contain now"
            );
            assert_eq!(sim.active()[i], ending.contains(&p.id[i]), "active set");
        }
        if now.is_multiple_of(ticks(MAX_BIN)) {
            assert!(
                r.synchronised,
                "all particles active at a multiple of dt_max"
            );
        } else {
            partial_steps += 1;
        }
    }
    assert!(bins_seen.len() >= 3, "bins in use: {bins_seen:?}");
    assert!(partial_steps > 0);

    // Active-subset forces equal the full evaluation on the same tree.
    let active = sim.active().to_vec();
    let n = sim.particles.len();
    let (mut a1, mut p1) = (vec![DVec3::ZERO; n], vec![0.0; n]);
    let (mut a2, mut p2) = (vec![DVec3::ZERO; n], vec![0.0; n]);
    let part = sim.particles.clone();
    sim.gravity.prepare(&part);
    sim.gravity
        .accelerations(&part, Some(&active), None, &mut a1, &mut p1);
    sim.gravity
        .accelerations(&part, None, None, &mut a2, &mut p2);
    for i in 0..n {
        if active[i] {
            assert_eq!(a1[i], a2[i]);
            assert_eq!(p1[i], p2[i]);
        }
    }
}
