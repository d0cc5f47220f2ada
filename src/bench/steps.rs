//! The cost of one step against its number of active particles (`baryon bench
//! steps`): the relaxed fiducial galaxy at a star-forming time (the state
//! `bench galaxy` keeps), with the k particles on the shortest steps made the
//! only active ones (k = 1, 10, 100, 1 000, 10 000, all), one step timed with
//! the trees kept between steps (refitted) and with the trees rebuilt at every
//! step (`gravity.tree_rebuild_fraction = 0`, the behaviour before), in
//! alternation, the median of the repeats. The step alone: no outputs.

use crate::core::integrator::{ticks, MAX_BIN};
use crate::core::sim::Simulation;
use std::path::Path;

/// Header of `steps.csv`.
pub const STEPS_HEADER: &str =
    "n_per_type,particles,k_active,trees,repeats,total_ms,gravity_ms,hydro_ms,other_ms";

/// Active counts timed (0 stands for all).
const COUNTS: [usize; 6] = [1, 10, 100, 1_000, 10_000, 0];

/// Repeats per count and mode.
const REPEATS: usize = 7;

/// Makes exactly the `k` particles with the shortest steps (ties by index)
/// active at the next kick: they end a step of their bin at its next
/// multiple, every other particle much later. A cost probe, not physics.
fn only_active(sim: &mut Simulation, k: usize) {
    let p = &mut sim.particles;
    let n = p.len();
    let mut by_bin: Vec<usize> = (0..n).collect();
    by_bin.sort_by_key(|&i| (p.time_bin[i], i));
    let bin = p.time_bin[by_bin[0]];
    let now = sim.ti_current;
    let next = ((now >> bin) + 1) << bin;
    let far = ((now >> MAX_BIN) + 2) << MAX_BIN;
    for (rank, &i) in by_bin.iter().enumerate() {
        if rank < k {
            p.time_bin[i] = bin;
            p.ti_begin[i] = next - ticks(bin);
            p.ti_end[i] = next;
        } else {
            p.ti_end[i] = far;
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `baryon bench steps`: the table for `n` particles per type from the state
/// at `from_myr`, into `out/steps.csv` and `out/steps.txt`.
pub fn run(n: usize, from_myr: f64, out: &Path) -> std::io::Result<()> {
    let cfg = super::galaxy::fiducial(n)?;
    let runner =
        super::galaxy::window_start(&cfg, from_myr, &super::galaxy::state_dir(&cfg, n, from_myr))?;
    let base = runner.sim;
    let total = base.particles.len();
    let fraction = base.gravity.params.shape.rebuild_fraction;
    let mut table = super::Table::create(out, "steps.csv", STEPS_HEADER, true)?;
    let mut txt = format!(
        "One step of config/sb_galaxy.toml at 3 x {n} ({total} particles) from {from_myr} Myr, the k particles on the shortest steps active,\n\
         median of {REPEATS}, {} threads; trees kept (refitted, rebuilt after {fraction} of the particles were updated) vs rebuilt every step\n\
         {:>8} {:>12} {:>12} {:>9} {:>12} {:>12} {:>9}\n",
        rayon::current_num_threads(),
        "k", "kept ms", "rebuilt ms", "ratio", "kept grav", "kept sph", "kept rest"
    );
    for k in COUNTS {
        let k = if k == 0 { total } else { k.min(total) };
        // [mode][repeat] of (total, gravity, hydro) [s], modes alternating.
        let mut samples = [Vec::new(), Vec::new()];
        for _ in 0..REPEATS {
            for (mode, f) in [fraction, 0.0].into_iter().enumerate() {
                let mut sim = base.clone();
                sim.gravity.params.shape.rebuild_fraction = f;
                sim.gravity.kept.since_build = 0;
                if let Some(h) = &mut sim.hydro {
                    h.params.shape.rebuild_fraction = f;
                    h.kept.since_build = 0;
                }
                only_active(&mut sim, k);
                let r = sim.step();
                // Stars spawned in the step are active too.
                assert!(
                    (k..=k + r.stars_formed).contains(&r.n_active),
                    "the probe set {k} active particles, the step had {}",
                    r.n_active
                );
                let t = r.timings;
                samples[mode].push((t.total, t.gravity, t.hydro));
            }
        }
        let stat = |mode: usize, f: fn(&(f64, f64, f64)) -> f64| {
            1e3 * median(samples[mode].iter().map(f).collect())
        };
        for (mode, name) in [(0, "kept"), (1, "rebuilt")] {
            let (t, g, h) = (
                stat(mode, |s| s.0),
                stat(mode, |s| s.1),
                stat(mode, |s| s.2),
            );
            table.row(&format!(
                "{n},{total},{k},{name},{REPEATS},{t:.3},{g:.3},{h:.3},{:.3}",
                t - g - h
            ))?;
        }
        let (kt, rt) = (stat(0, |s| s.0), stat(1, |s| s.0));
        let (kg, kh) = (stat(0, |s| s.1), stat(0, |s| s.2));
        txt.push_str(&format!(
            "{k:>8} {kt:>12.2} {rt:>12.2} {:>9.2} {kg:>12.2} {kh:>12.2} {:>9.2}\n",
            rt / kt,
            kt - kg - kh
        ));
    }
    let path = table.close()?;
    std::fs::write(out.join("steps.txt"), &txt)?;
    print!("{txt}");
    println!("wrote {} and steps.txt", path.display());
    Ok(())
}
