//! The same scene and seed give bit-identical particles with 1 and 2 threads.
//!
//! Every per-particle result (tree walk, direct sum, SPH density, forces and
//! wake-ups, kicks) is computed in a fixed
//! order independent of scheduling, and every global sum runs sequentially, so the
//! tolerance is zero: positions, velocities, accelerations, bins and ids must be
//! equal to the bit after 60 steps with individual time bins and Morton
//! reordering, for gravity alone and for gas (Evrard, Sedov with wake-ups);
//! star formation and feedback: star_formation_is_independent_of_thread_count.

use baryon::config::Config;

fn run(threads: usize, file: &str, overrides: &[String]) -> baryon::core::particles::Particles {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let cfg = Config::load(std::path::Path::new(file), overrides).unwrap();
        let mut sim = baryon::setup::simulation(&cfg).expect("initial conditions");
        for _ in 0..60 {
            sim.step();
        }
        sim.particles
    })
}

#[test]
fn runs_are_bit_identical_across_thread_counts() {
    let plummer = |solver: &str| {
        vec![
            "ic.n=3000".into(),
            format!("gravity.solver=\"{solver}\""),
            "time.reorder_every=16".into(),
            "gravity.softening_kpc=0.01".into(),
        ]
    };
    let cases = [
        ("config/plummer.toml", plummer("tree")),
        ("config/plummer.toml", plummer("direct")),
        // Gas with gravity, individual bins, the limiter and wake-ups.
        ("config/evrard.toml", vec!["ic.n=2000".into()]),
        ("config/sedov.toml", vec!["ic.n_side=12".into()]),
    ];
    for (file, overrides) in cases {
        let solver = file;
        let a = run(1, file, &overrides);
        let b = run(2, file, &overrides);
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
        if a.count(baryon::core::particles::Species::Gas) > 0 {
            let e: Vec<u64> = a.gas.entropy.iter().map(|x| x.to_bits()).collect();
            let f: Vec<u64> = b.gas.entropy.iter().map(|x| x.to_bits()).collect();
            assert_eq!(e, f, "{solver}: entropies differ");
        }
    }
}
