//! `mpirun -np K baryon run SCENE.toml`: one run over K processes (issue 16,
//! stage 1: tree gravity). Every rank reads the scene and makes the same
//! initial conditions, keeps its segment of the Morton curve, and steps with
//! the others; rank 0 writes the run's folder (config.toml, stats.csv) and
//! the progress. What is not distributed yet is refused before anything runs.

use anyhow::Context;
use baryon::config::Config;
use baryon::core::domain::Comm;
use baryon::core::units::{internal_to_myr, myr_to_internal};
use baryon::runner::Runner;
use std::sync::Arc;

/// The settings a multi-process run turns off (each named to the user):
/// they come with the later stages of issue 16.
const OFF_OVER_RANKS: [(&str, &str); 6] = [
    ("live.enabled=false", "the live node"),
    ("output.mcap=false", "the MCAP recording"),
    ("output.rerun=false", "the Rerun recording"),
    ("output.snapshot_every_myr=0", "HDF5 snapshots"),
    ("output.galaxy_tables=false", "the galaxy tables"),
    ("output.checkpoint_every_minutes=0", "checkpoints"),
];

/// What a multi-process `baryon run` was given that it cannot do yet, as
/// the message that refuses it (`None`: it can run).
pub fn refused(resume: bool, branching: bool, viewer: bool, dds: bool) -> Option<&'static str> {
    if resume {
        Some("--resume (checkpoints per rank come with a later stage of issue 16)")
    } else if branching {
        Some("branching (--branch-at-myr, --variant, [branch])")
    } else if viewer {
        Some("--rerun-connect / --rerun-serve (no Rerun recording yet)")
    } else if dds {
        Some("--dds (no live node yet)")
    } else {
        None
    }
}

/// Runs `config` (with `set`) over the ranks of `comm`, writing to `out`.
pub fn run(
    comm: Arc<dyn Comm>,
    config: &std::path::Path,
    mut set: Vec<String>,
    out: Option<std::path::PathBuf>,
    quiet: bool,
) -> anyhow::Result<()> {
    let (rank, k) = (comm.rank(), comm.size());
    let lead = rank == 0;
    set.extend(OFF_OVER_RANKS.iter().map(|(s, _)| s.to_string()));
    let cfg = Config::load(config, &set)?;
    anyhow::ensure!(
        cfg.branch.variants.is_empty(),
        "{}: the scene branches ([branch]); a run over {k} processes does not branch yet",
        config.display()
    );
    let physics = baryon::setup::physics(&cfg);
    if let Some(what) = physics.not_distributed() {
        anyhow::bail!(
            "{}: {what} does not run over {k} processes yet (issue 16 distributes tree gravity first); run this scene on one process",
            config.display()
        );
    }
    let dir = out.unwrap_or_else(|| cfg.output_dir());
    if lead {
        let off: Vec<&str> = OFF_OVER_RANKS.iter().map(|(_, what)| *what).collect();
        eprintln!(
            "baryon over {k} processes: tree gravity on Morton domains; rank 0 writes {}/config.toml and stats.csv ({} are off over several processes for now)",
            dir.display(),
            off.join(", ")
        );
    }
    let (particles, t_begin) = baryon::setup::initial_state(&cfg)?;
    let sim = baryon::core::sim::Simulation::with_physics_on(
        particles,
        physics,
        baryon::setup::time_params(&cfg),
        t_begin,
        Some(comm.clone()),
    );
    let mut runner = Runner::new(sim, cfg.output.stats_every).with_parameters_of(&cfg);
    runner.exact_energies = cfg.output.exact_energies;
    if lead {
        baryon::outputs::attach_folder(&cfg, &dir, &mut runner, false, false)
            .with_context(|| format!("the run folder {}", dir.display()))?;
    }
    runner.start()?;
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, std::sync::atomic::Ordering::Relaxed))
        .context("installing the SIGINT/SIGTERM handler")?;
    let t_end = myr_to_internal(cfg.time.end_myr);
    let started = std::time::Instant::now();
    let mut last = std::time::Instant::now();
    let result = runner.run_until(t_end, &stop, |r| {
        if lead && !quiet && last.elapsed().as_secs_f64() >= 10.0 {
            eprintln!(
                "progress: t = {:.3} / {} Myr, step {}, {} active",
                internal_to_myr(r.time),
                cfg.time.end_myr,
                r.step,
                r.n_active
            );
            last = std::time::Instant::now();
        }
    });
    let n = runner.sim.particles.len();
    let held = baryon::core::domain::gather_all(&*comm, &(n as u64));
    result?;
    if lead {
        eprintln!(
            "done: t = {:.3} Myr, step {}, in {:.1} s over {k} processes (particles per rank {held:?}, {} rebalances)",
            internal_to_myr(runner.sim.time()),
            runner.sim.step,
            started.elapsed().as_secs_f64(),
            runner.sim.rebalances
        );
    }
    Ok(())
}
