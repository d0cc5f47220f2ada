//! Wall time of stepping a checkpoint's galaxy over a stretch of simulated
//! time with each opening criterion, in alternating windows (A, B, B, A, …)
//! from the same state: `cargo run --release --example galaxy_opening_steps
//! -- CHECKPOINT MYR`.
use baryon::core::gravity::Opening;

fn main() {
    let mut args = std::env::args().skip(1);
    let path = std::path::PathBuf::from(args.next().expect("checkpoint path"));
    let myr: f64 = args.next().map_or(5.0, |v| v.parse().expect("MYR"));
    let state = baryon::io::checkpoint::load(&path)
        .expect("checkpoint")
        .state;
    let openings = [
        Opening::Geometric { theta: 0.7 },
        Opening::Relative {
            alpha: 0.02,
            theta_fallback: 0.7,
        },
    ];
    let mut total = [0.0; 2];
    for k in 0..4 {
        for j in [0, 1] {
            let j = if k % 2 == 0 { j } else { 1 - j };
            let mut sim = baryon::core::sim::Simulation::from_state(state.clone());
            sim.gravity.params.opening = openings[j];
            let t_end = sim.time() + baryon::core::units::myr_to_internal(myr);
            let t = std::time::Instant::now();
            let mut steps = 0;
            while sim.time() < t_end * (1.0 - 1e-12) {
                sim.step();
                steps += 1;
            }
            let s = t.elapsed().as_secs_f64();
            total[j] += s;
            println!("{:?}: {s:.2} s, {steps} steps", openings[j]);
        }
    }
    println!(
        "total: geometric {:.2} s, relative {:.2} s, ratio {:.3}",
        total[0],
        total[1],
        total[1] / total[0]
    );
}
