//! The fiducial galaxy's cost (`baryon bench galaxy`) as a user lives with it:
//! the relaxed galaxy (its cached initial conditions) run once to a
//! star-forming time and checkpointed, then timed over the next stretch with
//! all the physics and the default outputs (stats.csv, tables, snapshots, the
//! MCAP and Rerun recordings): wall time per simulated Myr, simulated Myr per
//! wall minute, steps, mean active fraction, the share of each part of the
//! step and of the output, and the peak memory per particle.

use crate::config::Config;
use crate::core::units::{internal_to_myr, myr_to_internal};
use crate::runner::Runner;
use std::path::Path;
use std::time::Instant;

/// Header of `galaxy.csv`.
pub const GALAXY_HEADER: &str = "n_per_type,particles,from_myr,steps,sim_myr,wall_s,wall_s_per_myr,myr_per_wall_min,mean_active_fraction,gravity,hydro,h2_cooling_kick,star_formation_feedback,other_step,output,peak_bytes_per_particle,recording_mb_per_myr";

/// One row: shares are fractions of the wall time.
#[derive(Clone, Debug, PartialEq)]
pub struct GalaxyRow {
    /// Particles per type.
    pub n_per_type: usize,
    /// All particles.
    pub particles: usize,
    /// Simulated time the timed stretch starts at [Myr].
    pub from_myr: f64,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time covered [Myr].
    pub sim_myr: f64,
    /// Wall time [s].
    pub wall_s: f64,
    /// Mean over the steps of the active particles' fraction.
    pub mean_active_fraction: f64,
    /// Shares of the wall time: gravity, hydro, h2 + cooling + kicks,
    /// star formation + feedback, rest of the step, output.
    pub shares: [f64; 6],
    /// The process's peak resident memory over the particles [bytes] (0 where
    /// it cannot be read).
    pub peak_bytes_per_particle: f64,
    /// The recordings written (run.mcap and run.rrd) per simulated Myr [MB].
    pub recording_mb_per_myr: f64,
}

impl GalaxyRow {
    /// The CSV line.
    pub fn csv(&self) -> String {
        let s: Vec<String> = self.shares.iter().map(|x| format!("{x:.4}")).collect();
        format!(
            "{},{},{},{},{:.3},{:.2},{:.3},{:.1},{:.4},{},{:.0},{:.3}",
            self.n_per_type,
            self.particles,
            self.from_myr,
            self.steps,
            self.sim_myr,
            self.wall_s,
            self.wall_s / self.sim_myr,
            60.0 * self.sim_myr / self.wall_s,
            self.mean_active_fraction,
            s.join(","),
            self.peak_bytes_per_particle,
            self.recording_mb_per_myr
        )
    }
}

/// The process's peak resident set [bytes] (Linux `VmHWM`).
fn peak_rss() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// The run of `cfg` at simulated time `from_myr`: read from `state_dir`'s
/// checkpoint when an earlier bench left it, else run there (no outputs) from
/// the initial conditions and checkpointed for the next time.
pub(super) fn window_start(
    cfg: &Config,
    from_myr: f64,
    state_dir: &Path,
) -> std::io::Result<Runner> {
    let cp = state_dir.join("checkpoint.bin");
    if let Ok(c) = crate::io::checkpoint::load(&cp) {
        let mut r = Runner::new(
            crate::core::sim::Simulation::from_state(c.state),
            cfg.output.stats_every,
        );
        r.parameters = c.parameters;
        return Ok(r);
    }
    let sim = crate::setup::simulation(cfg).map_err(super::config_error)?;
    let mut runner = Runner::new(sim, cfg.output.stats_every).with_parameters_of(cfg);
    let t_end = myr_to_internal(from_myr);
    eprintln!(
        "bench galaxy: running 3 x {} to {from_myr} Myr once (kept in {})",
        runner.sim.particles.len() / 3,
        cp.display()
    );
    while runner.sim.time() < t_end * (1.0 - 1e-12) {
        runner.sim.step();
    }
    std::fs::create_dir_all(state_dir)?;
    crate::io::checkpoint::save(&cp, &runner.sim, &runner.parameters)?;
    Ok(runner)
}

/// Times `myr` of `runner`'s run with the default outputs of `cfg` written to
/// `out` (the live node off: a bench must not take a port), each part timed.
pub fn measure(
    cfg: &Config,
    mut runner: Runner,
    myr: f64,
    out: &Path,
) -> std::io::Result<GalaxyRow> {
    let opts = crate::outputs::Options {
        live: false,
        checkpoints: false,
        ..crate::outputs::Options::run()
    };
    crate::outputs::attach(cfg, out, &mut runner, &opts)?;
    let particles = runner.sim.particles.len();
    let t0 = runner.sim.time();
    let t_end = t0 + myr_to_internal(myr);
    let started = Instant::now();
    let mut parts = [0.0f64; 6];
    let (mut steps, mut active) = (0u64, 0.0f64);
    while runner.sim.time() < t_end {
        let clock = Instant::now();
        let Some(r) = runner.tick()? else { continue };
        let wall = clock.elapsed().as_secs_f64();
        let t = r.timings;
        parts[0] += t.gravity;
        parts[1] += t.hydro;
        parts[2] += t.h2_cooling_kick;
        parts[3] += t.star_formation_feedback;
        parts[4] += t.total - t.gravity - t.hydro - t.h2_cooling_kick - t.star_formation_feedback;
        parts[5] += wall - t.total;
        steps += 1;
        active += r.n_active as f64 / particles as f64;
    }
    for o in &mut runner.observers {
        o.finish()?;
    }
    let wall_s = started.elapsed().as_secs_f64();
    let sim_myr = internal_to_myr(runner.sim.time() - t0);
    let recorded: u64 = ["run.mcap", "run.rrd"]
        .iter()
        .filter_map(|f| std::fs::metadata(out.join(f)).ok())
        .map(|m| m.len())
        .sum();
    Ok(GalaxyRow {
        n_per_type: particles / 3,
        particles,
        from_myr: internal_to_myr(t0),
        steps,
        sim_myr,
        wall_s,
        mean_active_fraction: active / steps.max(1) as f64,
        shares: parts.map(|x| x / wall_s),
        peak_bytes_per_particle: peak_rss().map_or(0.0, |b| b / particles as f64),
        recording_mb_per_myr: recorded as f64 / 1e6 / sim_myr,
    })
}

/// The cost of the default outputs on the galaxy itself: `runner`'s run in
/// `windows` windows of `window_myr`, each run twice from the same state,
/// once with every output of `cfg` attached (written to `out`) and once
/// with none, in alternating order (on first, then off first, ...). The
/// two passes of a window take the same steps with the same particles
/// (the run is deterministic and the observers only read it), so their
/// difference is the outputs' cost alone, not the galaxy's evolution from
/// one window to the next. The on pass ends by flushing the recordings.
/// Returns (s/Myr with outputs, s/Myr without), or an error if the two
/// passes of a window ever ended in different states.
pub fn output_overhead(
    cfg: &Config,
    mut runner: Runner,
    window_myr: f64,
    windows: usize,
    out: &Path,
) -> std::io::Result<(f64, f64)> {
    use crate::core::sim::Simulation;
    let opts = crate::outputs::Options {
        live: false,
        checkpoints: false,
        ..crate::outputs::Options::run()
    };
    crate::outputs::attach(cfg, out, &mut runner, &opts)?;
    let mut outputs = std::mem::take(&mut runner.observers);
    // [on, off]: (wall s, simulated Myr)
    let mut sums = [(0.0f64, 0.0f64); 2];
    for w in 0..windows {
        let start = runner.sim.state();
        let t0 = start.timeline.time(start.ti_current);
        let t_end = t0 + myr_to_internal(window_myr);
        let mut ends = Vec::with_capacity(2);
        for pass in 0..2 {
            let on = (pass == 0) == (w % 2 == 0);
            // Both passes from a state restored alike, so neither keeps
            // caches the other lacks.
            runner.sim = Simulation::from_state(start.clone());
            if on {
                runner.observers = std::mem::take(&mut outputs);
            }
            let started = Instant::now();
            while runner.sim.time() < t_end {
                runner.tick()?;
            }
            if on {
                for o in &mut runner.observers {
                    o.flush()?;
                }
            }
            let wall = started.elapsed().as_secs_f64();
            if on {
                outputs = std::mem::take(&mut runner.observers);
            }
            let slot = &mut sums[usize::from(!on)];
            slot.0 += wall;
            slot.1 += internal_to_myr(runner.sim.time() - t0);
            ends.push((runner.sim.step, runner.sim.particles.pos.clone()));
        }
        if ends[0] != ends[1] {
            return Err(std::io::Error::other(format!(
                "bench galaxy: the two passes of overhead window {w} ended in different states"
            )));
        }
    }
    for o in &mut outputs {
        o.finish()?;
    }
    Ok((sums[0].0 / sums[0].1, sums[1].0 / sums[1].1))
}

/// The fiducial scene at `n` particles per type, softened by eq. 5.14.
pub(super) fn fiducial(n: usize) -> std::io::Result<Config> {
    let eps = crate::core::scene::galaxy::softening_for(3 * n);
    let sets = vec![
        format!("ic.n_per_type={n}"),
        format!("gravity.softening_kpc={eps:.4}"),
    ];
    Config::load(&super::scene("sb_galaxy.toml"), &sets).map_err(super::config_error)
}

/// Where the state of the galaxy of `cfg` (`n` per type) at `from_myr` is
/// kept (beside the IC cache, not in the bench output, which may be the
/// committed reports/): named by a hash of the whole configuration, so a
/// changed scene is run again rather than timed from a stale state.
pub(super) fn state_dir(cfg: &Config, n: usize, from_myr: f64) -> std::path::PathBuf {
    let text = toml::to_string(cfg).unwrap_or_default();
    let h = crate::core::mix::fnv1a(text.bytes().chain(env!("CARGO_PKG_VERSION").bytes()));
    Path::new("out/bench-state").join(format!("galaxy-{n}-from-{from_myr}-{h:016x}"))
}

/// `baryon bench galaxy`: for each N of `ns` (default 3 × 10 000, 40 000,
/// 160 000 and the seed's own 400 000) the relaxed galaxy at `from_myr`, timed over `myr`, into
/// `out/galaxy.csv` and the summary `out/galaxy.txt`. The state at `from_myr`
/// is kept in `out/bench-state/galaxy-N-from-T/` for the next bench.
pub fn run(
    ns: Vec<usize>,
    myr: f64,
    from_myr: f64,
    overhead_myr: f64,
    out: &Path,
) -> std::io::Result<()> {
    let ns = if ns.is_empty() {
        vec![10_000, 40_000, 160_000, 400_000]
    } else {
        ns
    };
    let scene = super::scene("sb_galaxy.toml");
    let base = Config::load(&scene, &[]).map_err(super::config_error)?;
    let mut table = super::Table::create(out, "galaxy.csv", GALAXY_HEADER, true)?;
    let mut txt = format!(
        "config/sb_galaxy.toml (relaxed {} Myr, all modules, default outputs but the live node), timed over {myr} Myr from {from_myr} Myr, {} threads\n\
         {:>8} {:>9} {:>6} {:>8} {:>9} {:>7} {:>7} {:>7} {:>7} {:>9} {:>7} {:>7} {:>8} {:>10}\n",
        match base.ic {
            crate::config::IcConfig::SbGalaxy { relax_myr, .. } => relax_myr,
            _ => 0.0,
        },
        rayon::current_num_threads(),
        "n/type", "particles", "steps", "s/Myr", "Myr/min", "active", "gravity", "sph", "h2+cool", "sf+fb", "other", "output", "B/part", "rec MB/Myr"
    );
    for n in ns {
        let cfg = fiducial(n)?;
        let runner = window_start(&cfg, from_myr, &state_dir(&cfg, n, from_myr))?;
        let scratch = out.join(format!("galaxy-scratch-{n}"));
        let _ = std::fs::remove_dir_all(&scratch);
        let mut row = measure(&cfg, runner, myr, &scratch)?;
        row.n_per_type = n;
        table.row(&row.csv())?;
        let s = row.shares;
        txt.push_str(&format!(
            "{:>8} {:>9} {:>6} {:>8.3} {:>9.1} {:>6.1}% {:>6.1}% {:>6.1}% {:>6.1}% {:>8.1}% {:>6.1}% {:>6.1}% {:>8.0} {:>10.2}\n",
            row.n_per_type,
            row.particles,
            row.steps,
            row.wall_s / row.sim_myr,
            60.0 * row.sim_myr / row.wall_s,
            100.0 * row.mean_active_fraction,
            100.0 * s[0], 100.0 * s[1], 100.0 * s[2], 100.0 * s[3], 100.0 * s[4], 100.0 * s[5],
            row.peak_bytes_per_particle,
            row.recording_mb_per_myr
        ));
        std::fs::remove_dir_all(&scratch)?;
        if overhead_myr > 0.0 {
            // Every output, then without each recording, to say which costs.
            type Variant = (&'static str, fn(&mut Config));
            let variants: [Variant; 3] = [
                ("default outputs", |_| {}),
                ("without run.rrd", |c| c.output.rerun = false),
                ("without run.mcap", |c| c.output.mcap = false),
            ];
            for (name, change) in variants {
                let mut c = cfg.clone();
                change(&mut c);
                // Every variant from the same state: the outputs do not
                // change the run.
                let runner = window_start(&cfg, from_myr, &state_dir(&cfg, n, from_myr))?;
                let (windows, window) = (16, overhead_myr / 16.0);
                let (on, off) = output_overhead(&c, runner, window, windows, &scratch)?;
                txt.push_str(&format!(
                    "{:>8}  {name:<17} on vs off, {windows} windows of {window} Myr from {from_myr} Myr each run both ways: {on:.3} vs {off:.3} s/Myr, overhead {:+.1}%\n",
                    n,
                    100.0 * (on / off - 1.0)
                ));
                std::fs::remove_dir_all(&scratch)?;
            }
        }
    }
    let path = table.close()?;
    std::fs::write(out.join("galaxy.txt"), &txt)?;
    print!("{txt}");
    println!("wrote {} and galaxy.txt", path.display());
    Ok(())
}
