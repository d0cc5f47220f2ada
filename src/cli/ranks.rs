//! `mpirun -np K baryon run SCENE.toml`: one run over K processes (gravity,
//! SPH, cooling, H2, star formation and feedback). Every rank reads the
//! scene; rank 0 makes the initial conditions and the decomposition gives
//! each rank its segment of the Morton curve; they step together; rank 0
//! runs every output as one process does — the live node (its parameter
//! changes broadcast to every rank before the same step), the MCAP and
//! Rerun recordings, the run's folder (config.toml, stats.csv, the tables,
//! the snapshots, ranks.csv, the checkpoint) — with the other ranks
//! computing with it what those read (census, clouds, particles; see
//! `observe::Frame::serve`). Branching is refused before anything runs.

use anyhow::Context;
use baryon::config::Config;
use baryon::core::domain::Comm;
use baryon::core::units::{internal_to_myr, myr_to_internal};
use baryon::runner::Runner;
use std::sync::Arc;

/// Why a multi-process run does not branch, as the messages say it: a
/// fork is a copy of the whole state beside the run, which over ranks
/// would be a copy of every rank's, stepped in turn.
const NO_BRANCHING: &str =
    "does not branch (a fork copies the whole state; run branched scenes on one process)";

/// How to run a scene that forks at the start over ranks: each variant
/// alone (empty when it forks later).
fn alone_hint(cfg: &Config) -> String {
    match baryon::branch::alone(cfg, baryon::branch::BASE) {
        Ok(_) => format!(
            "; it forks at the start, so each variant is a run of its own: run them one job each with --only NAME ({})",
            baryon::branch::variant_names(cfg).join(", ")
        ),
        Err(_) => String::new(),
    }
}

/// The options a run over `k` processes refuses before anything runs
/// (`None`: it can run).
pub fn refused(branching: bool, k: usize) -> Option<String> {
    branching.then(|| {
        format!(
            "a run over {k} processes {NO_BRANCHING}: --branch-at-myr and --variant are refused"
        )
    })
}

/// What a run over ranks runs, as `baryon run` was given it.
pub struct Scene {
    /// The scene file (`None` with `resume`).
    pub config: Option<std::path::PathBuf>,
    /// The run folder to continue from its checkpoint.
    pub resume: Option<std::path::PathBuf>,
    /// `--set` overrides.
    pub set: Vec<String>,
    /// The output folder.
    pub out: Option<std::path::PathBuf>,
    /// `--only`: the variant of the scene's fork at the start to run alone.
    pub only: Option<String>,
}

/// Runs the `scene` over the ranks of `comm` (the Rerun recording also to
/// `viewer`): its file with its overrides into its folder, or, with
/// `resume`, the run of that folder from its checkpoint (written on any
/// number of processes).
pub fn run(
    comm: Arc<dyn Comm>,
    scene: Scene,
    quiet: bool,
    viewer: baryon::adapters::Viewer,
) -> anyhow::Result<()> {
    let Scene {
        config,
        resume,
        set,
        out,
        only,
    } = scene;
    let (rank, k) = (comm.rank(), comm.size());
    let lead = rank == 0;
    let config = crate::run::config_path(config.as_deref(), resume.as_deref())?;
    let config = config.as_path();
    let (cfg, out) = crate::run::scene_of(config, &set, only.as_deref(), out)?;
    anyhow::ensure!(
        cfg.branch.variants.is_empty(),
        "{}: the scene branches ([branch]); a run over {k} processes {NO_BRANCHING}{}",
        config.display(),
        alone_hint(&cfg)
    );
    let physics = baryon::setup::physics(&cfg);
    if let Some(what) = physics.not_distributed() {
        anyhow::bail!(
            "{}: {what} does not run over {k} processes; run this scene on one process",
            config.display()
        );
    }
    let dir = out.unwrap_or_else(|| resume.clone().unwrap_or_else(|| cfg.output_dir()));
    if lead {
        eprintln!(
            "baryon over {k} processes, each a segment of the Morton curve; rank 0 runs the live node and the recordings and writes {} (config.toml, stats.csv, ranks.csv, the tables, the snapshots, the checkpoint)",
            dir.display(),
        );
    }
    let mut runner = match &resume {
        Some(d) => {
            let (sim, parameters) = resumed(&*comm, &comm, d)?;
            Runner::resumed(sim, parameters, cfg.output.stats_every)
        }
        None => {
            // Rank 0 makes (or reads) the initial conditions; the
            // decomposition sends each rank its share.
            let made = if lead {
                baryon::setup::initial_state(&cfg).map_err(anyhow::Error::from)
            } else {
                Ok((Default::default(), 0.0))
            };
            let (particles, t_begin) = agree(&*comm, made)?;
            let t_begin = baryon::core::domain::gather_all(&*comm, &t_begin)[0];
            let sim = baryon::core::sim::Simulation::with_physics_on(
                particles,
                physics,
                baryon::setup::time_params(&cfg),
                t_begin,
                Some(comm.clone()),
            );
            Runner::new(sim, cfg.output.stats_every).with_parameters_of(&cfg)
        }
    };
    runner.exact_energies = cfg.output.exact_energies;
    // Every rank takes part in the checkpoints (rank 0 writes them).
    let every = cfg.output.checkpoint_every_minutes;
    runner.checkpoint = Some((
        dir.join("checkpoint.bin"),
        (every > 0.0).then(|| std::time::Duration::from_secs_f64(every * 60.0)),
    ));
    // What the recordings' size is estimated from: every rank's clouds.
    let recorded = cfg.output.mcap || cfg.output.rerun;
    let start = recorded.then(|| baryon::outputs::recorded_snapshot(&cfg, &runner));
    // Rank 0 has every output a one-process run has (the live node first,
    // so that a taken endpoint is refused before any file is written).
    let attached = if lead {
        let opts = baryon::outputs::Options {
            resume: resume.is_some(),
            rerun_viewer: viewer,
            ..baryon::outputs::Options::run()
        };
        attach(&cfg, &dir, &mut runner, &opts, start.as_ref()).map(Some)
    } else {
        Ok(None)
    };
    let mut shared = agree(&*comm, attached)?;
    if resume.is_none() {
        let started = runner.start().map_err(anyhow::Error::from);
        agree(&*comm, started)?;
    }
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, std::sync::atomic::Ordering::Relaxed))
        .context("installing the SIGINT/SIGTERM handler")?;
    let t_end = myr_to_internal(cfg.time.end_myr);
    let started = std::time::Instant::now();
    let before = (comm.traffic(), runner.sim.gravity.exchange);
    let mut last = std::time::Instant::now();
    let requests = shared.as_mut().and_then(|s| s.branch_requests());
    let result = runner.run_until(t_end, &stop, |r| {
        refuse_branches(requests.as_ref(), k, r);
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
    let wall = started.elapsed().as_secs_f64();
    let n = runner.sim.particles.len() as u64;
    let (t, x) = (comm.traffic(), runner.sim.gravity.exchange);
    let spent = baryon::core::domain::Traffic {
        calls: t.calls - before.0.calls,
        bytes_sent: t.bytes_sent - before.0.bytes_sent,
        seconds: t.seconds - before.0.seconds,
    };
    let computations = x.computations - before.1.computations;
    let gravity = [
        (x.summary_bytes - before.1.summary_bytes) / computations.max(1),
        (x.export_bytes - before.1.export_bytes) / computations.max(1),
        (x.exported - before.1.exported) / computations.max(1),
        computations,
    ];
    let mine = (n, wall, spent, gravity);
    let all = baryon::core::domain::gather_all(&*comm, &mine);
    let held: Vec<u64> = all.iter().map(|a| a.0).collect();
    if lead {
        write_ranks_csv(&dir.join("ranks.csv"), &all, runner.sim.step)?;
    }
    let interrupted = baryon::core::domain::count_all(
        &*comm,
        stop.load(std::sync::atomic::Ordering::Relaxed) as u64,
    ) > 0;
    result?;
    if lead && interrupted {
        eprintln!(
            "interrupted at t = {:.3} Myr (step {}): {} written; `mpirun -np K baryon run --resume {}` continues it (any K)",
            internal_to_myr(runner.sim.time()),
            runner.sim.step,
            dir.join("checkpoint.bin").display(),
            dir.display()
        );
    }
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

/// Rank 0's outputs of the run of `cfg` in `dir`, as one process has them
/// ([`baryon::outputs::attach_run`], with the recordings' estimate measured on
/// `start`, every rank's clouds); the notes said to the user.
fn attach(
    cfg: &Config,
    dir: &std::path::Path,
    runner: &mut Runner,
    opts: &baryon::outputs::Options,
    start: Option<&baryon::snapshot::Snapshot>,
) -> anyhow::Result<baryon::outputs::Shared> {
    let (shared, mut notes) = baryon::outputs::attach_shared(cfg, dir, runner, opts)?;
    baryon::outputs::attach_folder(cfg, dir, runner, opts.resume, true)
        .with_context(|| format!("the run folder {}", dir.display()))?;
    if let Some(s) = start {
        let free = baryon::outputs::free_bytes(dir);
        notes.push(baryon::outputs::recording_estimate(cfg, s, free));
    }
    for n in notes {
        eprintln!("{n}");
    }
    Ok(shared)
}

/// Answers the live service's branch calls (on rank 0) with every variant
/// refused: a run over `k` processes does not branch.
fn refuse_branches(
    requests: Option<&baryon::outputs::BranchRequests>,
    k: usize,
    r: &baryon::core::sim::StepReport,
) {
    #[cfg(feature = "ros2")]
    if let Some(rx) = requests {
        while let Ok((request, answer)) = rx.try_recv() {
            let why = format!("a run over {k} processes {NO_BRANCHING}");
            let _ = answer.send(baryon::interfaces::messages::BranchResponse {
                accepted: Vec::new(),
                refused: request
                    .variants
                    .iter()
                    .map(|v| format!("{v}: {why}"))
                    .collect(),
                step: r.step,
                time_myr: internal_to_myr(r.time),
            });
        }
    }
    #[cfg(not(feature = "ros2"))]
    let _ = (requests, k, r);
}

/// `ranks.csv` of a run over ranks: per rank its particles at the end, the
/// wall time of the stepping loop, the time, calls and bytes of its
/// collectives, per gravity computation its summary's bytes, the bytes of
/// its exports and answers and the groups it exported, the gravity
/// computations, and the run's steps (what `baryon bench scaling` reads).
fn write_ranks_csv(
    path: &std::path::Path,
    all: &[(u64, f64, baryon::core::domain::Traffic, [u64; 4])],
    steps: u64,
) -> anyhow::Result<()> {
    let mut text = String::from(
        "rank,particles,wall_s,mpi_s,mpi_calls,bytes_sent,summary_bytes,export_bytes,exported_groups,gravity_computations,steps\n",
    );
    for (r, (n, wall, t, g)) in all.iter().enumerate() {
        text += &format!(
            "{r},{n},{wall:.6},{:.6},{},{},{},{},{},{},{steps}\n",
            t.seconds, t.calls, t.bytes_sent, g[0], g[1], g[2], g[3]
        );
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// `result` on every rank once all have one: where any rank failed, the
/// others fail too (naming it) instead of waiting for it in a collective.
fn agree<T>(comm: &dyn Comm, result: anyhow::Result<T>) -> anyhow::Result<T> {
    let ok = baryon::core::domain::gather_all(comm, &result.is_ok());
    match (result, ok.iter().position(|&o| !o)) {
        (Err(e), _) => Err(e),
        (Ok(_), Some(r)) => {
            anyhow::bail!("rank {r} failed (its message is above); every rank stops")
        }
        (Ok(v), None) => Ok(v),
    }
}

/// This rank's part of the checkpoint in `dir` (collective; rank 0 reads
/// it): written on as many ranks, each rank's state as it was; written on
/// another number (or on one process), every particle to rank 0, then the
/// curve cut again for this K.
fn resumed(
    comm: &dyn Comm,
    arc: &Arc<dyn Comm>,
    dir: &std::path::Path,
) -> anyhow::Result<(baryon::core::sim::Simulation, Vec<(String, f64)>)> {
    use baryon::core::domain::{decode, encode};
    use baryon::core::sim::SimState;
    let k = comm.size();
    let path = dir.join("checkpoint.bin");
    let loaded = if comm.rank() == 0 {
        baryon::io::checkpoint::load(&path)
            .map(Some)
            .with_context(|| format!("--resume {}", dir.display()))
    } else {
        Ok(None)
    };
    let loaded = agree(comm, loaded)?;
    let parts = loaded.map(|cp| {
        let same = cp.state.ranks.as_ref().is_some_and(|r| r.counts.len() == k);
        eprintln!(
            "resume: step {} from {} ({})",
            cp.state.step,
            path.display(),
            match &cp.state.ranks {
                Some(r) if same => format!(
                    "written on {} processes: each rank's state as it was",
                    r.counts.len()
                ),
                Some(r) => format!("written on {} processes: cut again for {k}", r.counts.len()),
                None => format!("written on one process: cut for {k}"),
            }
        );
        (0..k)
            .map(|r| {
                let state = if same {
                    cp.state.of_rank(r)
                } else if r == 0 {
                    SimState {
                        ranks: None,
                        ..cp.state.clone()
                    }
                } else {
                    SimState {
                        particles: Default::default(),
                        active: Vec::new(),
                        star_totals: Default::default(),
                        trees: Default::default(),
                        ranks: None,
                        ..cp.state.clone()
                    }
                };
                encode(&(state, cp.parameters.clone(), !same))
            })
            .collect()
    });
    let (state, parameters, cut): (SimState, Vec<(String, f64)>, bool) =
        decode(&comm.scatter_root(parts));
    let mut sim = baryon::core::sim::Simulation::from_state(state);
    sim.join_ranks(arc.clone(), cut);
    Ok((sim, parameters))
}
