//! The same scene and seed give bit-identical particles with 1 and 2 threads.
//!
//! Every per-particle result (tree walk, direct sum, kicks) is computed in a fixed
//! order independent of scheduling, and every global sum runs sequentially, so the
//! tolerance is zero: positions, velocities, accelerations, bins and ids must be
//! equal to the bit after 60 steps with individual time bins and Morton reordering.

use baryon::config::Config;

fn run(threads: usize, solver: &str) -> baryon::core::particles::Particles {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let cfg = Config::load(
            std::path::Path::new("config/plummer.toml"),
            &[
                "ic.n=3000".into(),
                format!("gravity.solver=\"{solver}\""),
                "time.reorder_every=16".into(),
                "gravity.softening_kpc=0.01".into(),
            ],
        )
        .unwrap();
        let mut sim = cfg.simulation();
        for _ in 0..60 {
            sim.step();
        }
        sim.particles
    })
}

#[test]
fn runs_are_bit_identical_across_thread_counts() {
    for solver in ["tree", "direct"] {
        let a = run(1, solver);
        let b = run(2, solver);
        assert!(
            a.time_bin.iter().any(|&x| x != a.time_bin[0]),
            "individual bins in use"
        );
        assert_eq!(a.id, b.id);
        for i in 0..a.len() {
            assert_eq!(
                a.pos[i].to_array().map(f64::to_bits),
                b.pos[i].to_array().map(f64::to_bits),
                "pos {i}"
            );
            assert_eq!(
                a.vel[i].to_array().map(f64::to_bits),
                b.vel[i].to_array().map(f64::to_bits),
                "vel {i}"
            );
        }
        assert!(a == b, "{solver}: states differ");
    }
}
