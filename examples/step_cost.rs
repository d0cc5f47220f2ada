//! Time per step against its number of active particles, from a checkpoint:
//! `cargo run --release --example step_cost -- out/sb_galaxy/checkpoint.bin 200`
//! prints step, n_active, wall [ms] and the timed parts, for the steps alone
//! (no outputs, no energies), and on stderr each step's tree builds so far,
//! stars formed and smoothing-length iterations per active gas particle.
//! The environment tries other settings: `GROUP_SIZE`, `REBUILD`,
//! `GAS_GROUP`, `GAS_REBUILD`, `STATS_EVERY`; `SAVE=PATH` writes the state.
fn main() {
    let mut args = std::env::args().skip(1);
    let path = std::path::PathBuf::from(args.next().expect("checkpoint path"));
    let steps: usize = args.next().map_or(200, |s| s.parse().expect("steps"));
    // The cooling table from the on-disk cache, as the CLI has it (a
    // profile of the steps, not of the table's construction).
    baryon::io::cooling_cache::install();
    // The allocator as the CLI sets it.
    baryon::heap::keep_freed_memory();
    let cp = baryon::io::checkpoint::load(&path).expect("checkpoint");
    let mut state = cp.state;
    // GROUP_SIZE=N tries another tree group size (particles sharing a walk),
    // REBUILD=F another gravity tree rebuild fraction.
    if let Some(g) = env("GROUP_SIZE") {
        state.gravity.params.shape.group_size = g;
    }
    if let Some(f) = env("REBUILD") {
        state.gravity.params.shape.rebuild_fraction = f;
    }
    // GAS_GROUP=N and GAS_REBUILD=F: the same for the gas tree (targets
    // sharing a pool).
    if let Some(h) = state.hydro.as_mut() {
        if let Some(g) = env("GAS_GROUP") {
            h.params.shape.group_size = g;
        }
        if let Some(f) = env("GAS_REBUILD") {
            h.params.shape.rebuild_fraction = f;
        }
    }
    let mut sim = baryon::core::sim::Simulation::from_state(state);
    println!("step,n_active,n_active_gas,total_ms,gravity_ms,hydro_ms,h2_cooling_kick_ms,sf_fb_ms,sph_prepare_ms,sph_density_ms,sph_forces_ms");
    // Potentials on the steps a run reports energies, as the runner asks
    // (STATS_EVERY=N, default 16, the galaxy's `output.stats_every`).
    let stats_every: u64 = env("STATS_EVERY").unwrap_or(16);
    for _ in 0..steps {
        sim.want_potentials = (sim.step + 1).is_multiple_of(stats_every.max(1));
        let r = sim.step();
        let gas = sim.hydro.as_ref().map_or(0, |h| h.kept.builds);
        let (h_its, gas_active) = sim
            .hydro
            .as_ref()
            .map_or((0, 0), |h| (h.stats.h_iterations, h.stats.active));
        eprintln!(
            "step {} builds gravity {} gas {} stars formed {} h iterations per active gas {:.2}",
            r.step,
            sim.gravity.kept.builds,
            gas,
            r.stars_formed,
            h_its as f64 / gas_active.max(1) as f64
        );
        let t = r.timings;
        let sph = sim.hydro.as_ref().map_or([0.0; 3], |h| h.stats.seconds);
        println!(
            "{},{},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}",
            r.step,
            r.n_active,
            r.n_active_gas,
            1e3 * t.total,
            1e3 * t.gravity,
            1e3 * t.hydro,
            1e3 * t.h2_cooling_kick,
            1e3 * t.star_formation_feedback,
            1e3 * sph[0],
            1e3 * sph[1],
            1e3 * sph[2]
        );
    }
    // SAVE=PATH writes the state reached (to compare builds bit for bit).
    if let Ok(out) = std::env::var("SAVE") {
        let bytes = bincode::serialize(&sim.state()).expect("state");
        std::fs::write(out, bytes).expect("write the state");
    }
}

/// The environment variable `name` parsed, when set and valid.
fn env<T: std::str::FromStr>(name: &str) -> Option<T> {
    std::env::var(name).ok().and_then(|v| v.parse().ok())
}
