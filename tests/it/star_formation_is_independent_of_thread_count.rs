//! Star formation and feedback give the same run on 1 and 2 threads, to the
//! bit: the draws are seeded by (run seed, particle id, step), spawns are
//! applied in gas order and new stars take ids in that order, feedback shares
//! are planned in parallel but applied in birth order. The sf_box with
//! feedback, 40 steps: same ids, masses, positions, velocities, entropies,
//! birth times.

use baryon::config::Config;
use baryon::core::particles::Particles;

fn run(threads: usize) -> (Particles, u64) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let sets = [
            "ic.n_side=10".to_string(),
            "scene.modules=[\"hydro\", \"star_formation\", \"feedback\"]".to_string(),
            "star_formation.stars_per_gas=2".to_string(),
            "feedback.neighbours=16".to_string(),
        ];
        let cfg = Config::load(std::path::Path::new("config/sf_box.toml"), &sets).unwrap();
        let mut sim = baryon::setup::simulation(&cfg).expect("initial conditions");
        for _ in 0..40 {
            sim.step();
        }
        (sim.particles, sim.star_totals.stars_formed)
    })
}

#[test]
fn star_formation_is_independent_of_thread_count() {
    let (a, na) = run(1);
    let (b, nb) = run(2);
    assert!(na > 20, "{na} stars formed");
    assert_eq!(na, nb);
    assert_eq!(a.id, b.id);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.mass), bits(&b.mass));
    assert_eq!(bits(&a.gas.entropy), bits(&b.gas.entropy));
    assert_eq!(bits(&a.stars.birth_time), bits(&b.stars.birth_time));
    for i in 0..a.len() {
        assert_eq!(
            a.pos[i].to_array().map(f64::to_bits),
            b.pos[i].to_array().map(f64::to_bits)
        );
        assert_eq!(
            a.vel[i].to_array().map(f64::to_bits),
            b.vel[i].to_array().map(f64::to_bits)
        );
    }
    assert!(a == b);
}
