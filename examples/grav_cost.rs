//! Gravity of one step in parts, from a checkpoint: the tree build, and the
//! walk for every particle or for those in the shortest time bins (the
//! active sets of the galaxy's big steps), best of a few trials each:
//! `cargo run --release --example grav_cost -- out/sb_galaxy/checkpoint.bin`.
use std::time::Instant;

fn best(trials: usize, mut f: impl FnMut()) -> f64 {
    (0..trials)
        .map(|_| {
            let c = Instant::now();
            f();
            c.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let path = std::path::PathBuf::from(std::env::args().nth(1).expect("checkpoint path"));
    let cp = baryon::io::checkpoint::load(&path).expect("checkpoint");
    let mut sim = baryon::core::sim::Simulation::from_state(cp.state);
    let p = sim.particles.clone();
    let shape = sim.gravity.params.shape;
    let t_build = best(5, || {
        std::hint::black_box(baryon::core::tree::Tree::build(&p.pos, &p.mass, shape));
    });
    println!("tree build, {} particles: {:.1} ms", p.len(), 1e3 * t_build);
    sim.gravity.update(&p, p.len());
    let old: Vec<f64> = p.acc.iter().map(|a| a.length()).collect();
    let old_acc = |i: usize| old[i];
    let max_bin = *p.time_bin.iter().max().unwrap();
    for bins_up_to in [max_bin, max_bin - 1, max_bin - 2, max_bin - 3] {
        let mask: Vec<bool> = p.time_bin.iter().map(|&b| b <= bins_up_to).collect();
        let n = mask.iter().filter(|&&a| a).count();
        // With the potentials and without (the steps that write no energies).
        let [t, t_acc] = [true, false].map(|potential| {
            best(3, || {
                std::hint::black_box(sim.gravity.at(&p, Some(&mask), Some(&old_acc), potential));
            })
        });
        let w = sim.gravity.last_walk;
        println!(
            "walk, bins <= {bins_up_to}: {n} targets, {:.1} ms ({:.1} without φ), {:.2} us per target, {:?}",
            1e3 * t,
            1e3 * t_acc,
            1e6 * t / n as f64,
            w
        );
    }
    // The same walks inside the steps: the step's gravity time, then the
    // same walk again at once (same tree, same targets).
    for _ in 0..40 {
        let r = sim.step();
        if r.n_active < 30_000 {
            continue;
        }
        let p = sim.particles.clone();
        let old: Vec<f64> = p.acc.iter().map(|a| a.length()).collect();
        let old_acc = |i: usize| old[i];
        let mask = sim.active().to_vec();
        let c = Instant::now();
        std::hint::black_box(sim.gravity.at(&p, Some(&mask), Some(&old_acc), true));
        println!(
            "step {}: {} active, gravity in the step {:.1} ms, the walk again {:.1} ms",
            r.step,
            r.n_active,
            1e3 * r.timings.gravity,
            1e3 * c.elapsed().as_secs_f64()
        );
    }
}
