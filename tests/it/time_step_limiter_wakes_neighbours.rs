//! The Saitoh & Makino (2009) limiter keeps neighbouring gas within a factor 4
//! of each other's step, also when a neighbour's step shrinks suddenly (a blast
//! arriving). Exact integer invariants after every step of a Sedov blast whose
//! cold gas starts 2^6 bins above the hot centre (brute-force neighbour pairs):
//! - every gas particle's step still contains now and ends on a multiple of
//!   2^bin of its current bin (later steps nest on the grid);
//! - for every pair closer than h_i (h fresh for the kicked i; the code's own
//!   set, within max(h_i, h_j), contains it) where i was kicked now with bin b,
//!   j's step ends no later than the first multiple of 2^(b+2) after now;
//! - the wake-ups happened (the test is not vacuous: 2760 in 40 steps at 20³).

use baryon::config::Config;
use baryon::core::integrator::ticks;
use baryon::core::particles::Species;

#[test]
fn time_step_limiter_wakes_neighbours() {
    let cfg = Config::load(
        std::path::Path::new("config/sedov.toml"),
        &["ic.n_side=20".into()],
    )
    .unwrap();
    let mut sim = baryon::setup::simulation(&cfg).expect("initial conditions");
    let mut woken = 0;
    let boundary = sim.boundary;
    for _ in 0..40 {
        let r = sim.step();
        woken += r.woken;
        let now = sim.ti_current;
        let p = &sim.particles;
        let ng = p.count(Species::Gas);
        for i in 0..ng {
            assert!(
                p.ti_begin[i] <= now && now < p.ti_end[i],
                "particle {i} outside its step"
            );
            assert_eq!(
                p.ti_end[i] % ticks(p.time_bin[i]),
                0,
                "particle {i} off its grid"
            );
        }
        for i in (0..ng).filter(|&i| sim.active()[i]) {
            let limit = p.time_bin[i] as u32 + 2;
            let ti_w = ((now >> limit) + 1) << limit;
            for j in 0..ng {
                let r = boundary.separation(p.pos[i], p.pos[j]).length();
                if j != i && r < p.gas.h[i] {
                    assert!(
                        p.ti_end[j] <= ti_w,
                        "neighbour {j} of kicked {i} ends at {} after {ti_w}",
                        p.ti_end[j]
                    );
                }
            }
        }
    }
    eprintln!("{woken} wake-ups");
    assert!(woken > 100, "wake-ups happened: {woken}");
}
