//! One run over K processes (gravity, SPH, cooling, H2, star formation and
//! feedback), for any [`Comm`]: MPI under `mpirun` (`crate::ranks`) or
//! threads in one process (`core::domain::testing`, for tests). Every rank
//! reads the scene; rank 0 makes the initial conditions and the
//! decomposition gives each rank its segment of the Morton curve; they step
//! together; rank 0 runs every output as one process does, built by the one
//! builder of outputs ([`crate::outputs::attach_run_with`]) — the live node
//! (its parameter changes broadcast to every rank before the same step), the
//! MCAP and Rerun recordings, the run's folder (config.toml, stats.csv, the
//! tables, the snapshots, ranks.csv, the checkpoint) — with the other ranks
//! computing with it what those read (census, clouds, particles; see
//! `observe::Frame::serve`). Branching is refused before anything runs.

use crate::config::Config;
use crate::core::domain::{self, Comm, Traffic};
use crate::core::sim::{SimState, Simulation, StepReport};
use crate::core::units::{internal_to_myr, myr_to_internal};
use crate::runner::Runner;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// What a run over ranks fails with (the message says which rank and why).
pub type Error = Box<dyn std::error::Error + Send + Sync>;

/// Why a multi-process run does not branch, as the messages say it: a
/// fork is a copy of the whole state beside the run, which over ranks
/// would be a copy of every rank's, stepped in turn.
pub const NO_BRANCHING: &str =
    "does not branch (a fork copies the whole state; run branched scenes on one process)";

/// How to run a scene that forks at the start over ranks: each variant
/// alone (empty when it forks later).
fn alone_hint(cfg: &Config) -> String {
    match crate::branch::alone(cfg, crate::branch::BASE) {
        Ok(_) => format!(
            "; it forks at the start, so each variant is a run of its own: run them one job each with --only NAME ({})",
            crate::branch::variant_names(cfg).join(", ")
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

/// What a run over ranks runs: the scene (its file and overrides, already
/// read, with `only` applied) and where.
pub struct Scene {
    /// The scene file it was read from (for the messages).
    pub path: PathBuf,
    /// The scene.
    pub cfg: Config,
    /// The run folder to continue from its checkpoint.
    pub resume: Option<PathBuf>,
    /// The output folder (default: `resume`, else the scene's).
    pub out: Option<PathBuf>,
    /// The outputs (`resume` and the Rerun viewer as the command line asks).
    pub options: crate::outputs::Options,
}

/// How a run over ranks ended.
pub struct Ended {
    /// Its folder.
    pub dir: PathBuf,
    /// Particles per rank at the end.
    pub held: Vec<u64>,
    /// Whether a stop was asked on any rank (the checkpoint then written).
    pub interrupted: bool,
    /// Simulated time at the end [Myr].
    pub t_myr: f64,
    /// Steps taken.
    pub step: u64,
    /// Times the domains were cut again.
    pub rebalances: u64,
    /// Wall time of the whole run [s].
    pub wall_s: f64,
}

/// Runs `scene` over the ranks of `comm` (collective: every rank calls it):
/// its file with its overrides into its folder, or, with `resume`, the run
/// of that folder from its checkpoint (written on any number of processes).
/// `stop` ends the run cleanly (recordings closed, checkpoint written) once
/// any rank has it set; `notes` (rank 0) receives what the user should be
/// told (what runs where, an interruption, the closing line), `progress`
/// each step's report.
pub fn run(
    comm: Arc<dyn Comm>,
    scene: Scene,
    stop: &AtomicBool,
    notes: &mut dyn FnMut(String),
    progress: &mut dyn FnMut(&StepReport),
) -> Result<Ended, Error> {
    let Scene {
        path,
        cfg,
        resume,
        out,
        options,
    } = scene;
    let (rank, k) = (comm.rank(), comm.size());
    let lead = rank == 0;
    if !cfg.branch.variants.is_empty() {
        return Err(format!(
            "{}: the scene branches ([branch]); a run over {k} processes {NO_BRANCHING}{}",
            path.display(),
            alone_hint(&cfg)
        )
        .into());
    }
    let physics = crate::setup::physics(&cfg);
    if let Some(what) = physics.not_distributed() {
        return Err(format!(
            "{}: {what} does not run over {k} processes; run this scene on one process",
            path.display()
        )
        .into());
    }
    let dir = out.unwrap_or_else(|| resume.clone().unwrap_or_else(|| cfg.output_dir()));
    if lead {
        notes(format!(
            "baryon over {k} processes, each a segment of the Morton curve; rank 0 runs the live node and the recordings and writes {} (config.toml, stats.csv, ranks.csv, the tables, the snapshots, the checkpoint)",
            dir.display(),
        ));
    }
    let mut runner = match &resume {
        Some(d) => {
            let (sim, parameters) = resumed(&comm, d, notes)?;
            Runner::resumed(sim, parameters, cfg.output.stats_every)
        }
        None => {
            // Rank 0 makes (or reads) the initial conditions; the
            // decomposition sends each rank its share.
            let made = if lead {
                crate::setup::initial_state(&cfg).map_err(Error::from)
            } else {
                Ok((Default::default(), 0.0))
            };
            let (particles, t_begin) = agree(&*comm, made)?;
            let t_begin = domain::gather_all(&*comm, &t_begin)[0];
            let sim = Simulation::with_physics_on(
                particles,
                physics,
                crate::setup::time_params(&cfg),
                t_begin,
                Some(comm.clone()),
            );
            Runner::new(sim, cfg.output.stats_every).with_parameters_of(&cfg)
        }
    };
    // What the recordings' size is estimated from: every rank's clouds
    // (collective, so every rank takes part).
    let recorded = options.recordings && (cfg.output.mcap || cfg.output.rerun);
    let start = recorded.then(|| crate::outputs::recorded_snapshot(&cfg, &runner));
    // Rank 0 has every output a one-process run has; every rank takes part
    // in the checkpoints (rank 0 writes them) by the same policy.
    let attached = if lead {
        crate::outputs::attach_run_with(&cfg, &dir, &mut runner, &options, start.as_ref())
            .map(|(shared, said)| {
                said.into_iter().for_each(&mut *notes);
                Some(shared)
            })
            .map_err(|e| Error::from(format!("the run folder {}: {e}", dir.display())))
    } else {
        runner.exact_energies = cfg.output.exact_energies;
        runner.checkpoint = crate::outputs::checkpoint_policy(&cfg, &dir, options.checkpoints);
        Ok(None)
    };
    let mut shared = agree(&*comm, attached)?;
    if resume.is_none() {
        let started = runner.start().map_err(Error::from);
        agree(&*comm, started)?;
    }
    let t_end = myr_to_internal(cfg.time.end_myr);
    let started = std::time::Instant::now();
    let before = (comm.traffic(), runner.sim.gravity.exchange);
    let requests = shared.as_mut().and_then(|s| s.branch_requests());
    let result = runner.run_until(t_end, stop, |r| {
        refuse_branches(requests.as_ref(), k, r);
        progress(r);
    });
    let wall = started.elapsed().as_secs_f64();
    let n = runner.sim.particles.len() as u64;
    let (t, x) = (comm.traffic(), runner.sim.gravity.exchange);
    let spent = Traffic {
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
    let all = domain::gather_all(&*comm, &(n, wall, spent, gravity));
    if lead {
        write_ranks_csv(&dir.join("ranks.csv"), &all, runner.sim.step)?;
    }
    let interrupted = domain::count_all(&*comm, stop.load(Ordering::Relaxed) as u64) > 0;
    result?;
    let ended = Ended {
        dir,
        held: all.iter().map(|a| a.0).collect(),
        interrupted,
        t_myr: internal_to_myr(runner.sim.time()),
        step: runner.sim.step,
        rebalances: runner.sim.rebalances,
        wall_s: started.elapsed().as_secs_f64(),
    };
    // Said before the run's outputs are dropped: after a Ctrl-C, mpirun
    // stops forwarding the ranks' output soon.
    if lead && interrupted {
        notes(format!(
            "interrupted at t = {:.3} Myr (step {}): {} written; `mpirun -np K baryon run --resume {}` continues it (any K)",
            ended.t_myr,
            ended.step,
            ended.dir.join("checkpoint.bin").display(),
            ended.dir.display()
        ));
    }
    if lead {
        notes(format!(
            "done: t = {:.3} Myr, step {}, in {:.1} s over {k} processes (particles per rank {:?}, {} rebalances)",
            ended.t_myr, ended.step, ended.wall_s, ended.held, ended.rebalances
        ));
    }
    Ok(ended)
}

/// Answers the live service's branch calls (on rank 0) with every variant
/// refused: a run over `k` processes does not branch.
fn refuse_branches(requests: Option<&crate::outputs::BranchRequests>, k: usize, r: &StepReport) {
    #[cfg(feature = "ros2")]
    if let Some(rx) = requests {
        while let Ok((request, answer)) = rx.try_recv() {
            let why = format!("a run over {k} processes {NO_BRANCHING}");
            let _ = answer.send(crate::interfaces::messages::BranchResponse {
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
    path: &Path,
    all: &[(u64, f64, Traffic, [u64; 4])],
    steps: u64,
) -> Result<(), Error> {
    let mut text = String::from(
        "rank,particles,wall_s,mpi_s,mpi_calls,bytes_sent,summary_bytes,export_bytes,exported_groups,gravity_computations,steps\n",
    );
    for (r, (n, wall, t, g)) in all.iter().enumerate() {
        text += &format!(
            "{r},{n},{wall:.6},{:.6},{},{},{},{},{},{},{steps}\n",
            t.seconds, t.calls, t.bytes_sent, g[0], g[1], g[2], g[3]
        );
    }
    std::fs::write(path, text).map_err(|e| format!("writing {}: {e}", path.display()).into())
}

/// `result` on every rank once all have one: where any rank failed, the
/// others fail too (naming it) instead of waiting for it in a collective.
fn agree<T>(comm: &dyn Comm, result: Result<T, Error>) -> Result<T, Error> {
    let ok = domain::gather_all(comm, &result.is_ok());
    match (result, ok.iter().position(|&o| !o)) {
        (Err(e), _) => Err(e),
        (Ok(_), Some(r)) => {
            Err(format!("rank {r} failed (its message is above); every rank stops").into())
        }
        (Ok(v), None) => Ok(v),
    }
}

/// This rank's part of the checkpoint in `dir` (collective; rank 0 reads
/// it): written on as many ranks, each rank's state as it was; written on
/// another number (or on one process), every particle to rank 0, then the
/// curve cut again for this K.
fn resumed(
    comm: &Arc<dyn Comm>,
    dir: &Path,
    notes: &mut dyn FnMut(String),
) -> Result<(Simulation, Vec<(String, f64)>), Error> {
    let k = comm.size();
    let path = dir.join("checkpoint.bin");
    let loaded = if comm.rank() == 0 {
        crate::io::checkpoint::load(&path)
            .map(Some)
            .map_err(|e| Error::from(format!("--resume {}: {e}", dir.display())))
    } else {
        Ok(None)
    };
    let loaded = agree(&**comm, loaded)?;
    let parts = loaded.map(|cp| {
        let same = cp.state.ranks.as_ref().is_some_and(|r| r.counts.len() == k);
        notes(format!(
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
        ));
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
                domain::encode(&(state, cp.parameters.clone(), !same))
            })
            .collect()
    });
    let (state, parameters, cut): (SimState, Vec<(String, f64)>, bool) =
        domain::decode(&comm.scatter_root(parts));
    let mut sim = Simulation::from_state(state);
    sim.join_ranks(comm.clone(), cut);
    Ok((sim, parameters))
}
