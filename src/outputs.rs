//! Every output of a run, built in one place for `baryon run` and the benches:
//! the live node(s), `config.toml`, `stats.csv`, the diagnostics tables, the
//! HDF5 snapshots, the MCAP and Rerun recordings, and the checkpoint policy,
//! each as `cfg` asks. Errors name the file or endpoint.

use crate::config::Config;
use crate::io::stats_csv::StatsCsv;
use crate::observe::Observer;
use crate::runner::Runner;
use std::path::{Path, PathBuf};

/// Which families of outputs to build (each still as the config asks).
#[derive(Clone, Debug)]
pub struct Options {
    /// Continue the files of a run resumed from its checkpoint (stats.csv and
    /// the tables keep the rows up to the checkpoint; recordings start anew
    /// beside the old, named `run-from-step-N`).
    pub resume: bool,
    /// The live node(s) of `[live]`.
    pub live: bool,
    /// The MCAP and Rerun recordings of `[output]`.
    pub recordings: bool,
    /// `checkpoint.bin` every `output.checkpoint_every_minutes` and at the end.
    pub checkpoints: bool,
    /// Where the Rerun recording also goes: a viewer to stream to, or served.
    pub rerun_viewer: crate::adapters::Viewer,
}

impl Options {
    /// What `baryon run` builds: everything.
    pub fn run() -> Self {
        Self {
            resume: false,
            live: true,
            recordings: true,
            checkpoints: true,
            rerun_viewer: crate::adapters::Viewer::None,
        }
    }
}

/// `error` with what was being done in front: `creating out/run.mcap: …`.
fn context(what: String) -> impl FnOnce(std::io::Error) -> std::io::Error {
    move |e| std::io::Error::new(e.kind(), format!("{what}: {e}"))
}

/// The files every run writes in `dir`: stats.csv, the HDF5 snapshots and the
/// galaxy's diagnostics tables, as `cfg.output` asks; for a run resumed from
/// the checkpoint of `resume` = (step, time [internal]) continued after it.
fn file_outputs(
    cfg: &Config,
    dir: &Path,
    resume: Option<(u64, f64)>,
) -> std::io::Result<Vec<Box<dyn Observer>>> {
    let stats = match resume {
        Some((step, _)) => StatsCsv::append(dir, step),
        None => StatsCsv::create(dir),
    };
    let opening = format!("opening {}", dir.join("stats.csv").display());
    let mut out: Vec<Box<dyn Observer>> = vec![Box::new(stats.map_err(context(opening))?)];
    #[cfg(feature = "hdf5")]
    if cfg.output.snapshot_every_myr > 0.0 {
        out.push(Box::new(crate::io::hdf5::SnapshotWriter::new(
            dir,
            cfg,
            resume.map(|(_, t)| t),
        )));
    }
    if cfg.output.galaxy_tables {
        let creating = format!("creating {}", dir.join("diagnostics").display());
        out.push(Box::new(
            crate::io::tables::GalaxyTables::create(
                dir,
                cfg.output.tables_interval_myr(),
                cfg.output.fourier_every_myr,
                resume.map(|(_, t)| t),
            )
            .map_err(context(creating))?,
        ));
    }
    Ok(out)
}

/// The outputs of a run that outlive a fork and that its variants share: the
/// Zenoh session (the run's node, then one node per variant), the MCAP file
/// and the Rerun recording in the run's folder. Made by [`attach_run`];
/// [`Shared::attach_variant`] gives a variant its part of each.
pub struct Shared {
    #[cfg(feature = "ros2")]
    zenoh: Option<crate::adapters::zenoh_node::ZenohHub>,
    #[cfg(feature = "mcap")]
    mcap: Option<crate::adapters::mcap_rec::McapRecording>,
    #[cfg(feature = "rerun")]
    rerun: Option<crate::adapters::rerun_log::RerunRecording>,
}

/// The branch requests of the live service: each the variants asked for and
/// where the answer goes.
#[cfg(feature = "ros2")]
pub type BranchRequests = std::sync::mpsc::Receiver<crate::adapters::zenoh_node::BranchCall>;
/// The branch requests of the live service (none in a build without `ros2`).
#[cfg(not(feature = "ros2"))]
pub type BranchRequests = ();

impl Shared {
    /// The live service's branch requests (once; `None` without a live node).
    #[cfg(feature = "ros2")]
    pub fn branch_requests(&mut self) -> Option<BranchRequests> {
        self.zenoh.as_mut().and_then(|z| z.branch_requests())
    }

    /// The live service's branch requests (none: this build has no `ros2`).
    #[cfg(not(feature = "ros2"))]
    pub fn branch_requests(&mut self) -> Option<BranchRequests> {
        None
    }

    /// Publishes and records one comparison of the variants (CDR of a
    /// `baryon_msgs/msg/BranchComparison` at simulated time `t_myr`).
    pub fn compare(&mut self, t_myr: f64, cdr: Vec<u8>) -> std::io::Result<()> {
        // Unused in the builds without the features.
        let _ = (&t_myr, &cdr);
        #[cfg(feature = "ros2")]
        if let Some(z) = &self.zenoh {
            z.publish_comparison(cdr.clone());
        }
        #[cfg(feature = "mcap")]
        if let Some(m) = &self.mcap {
            m.comparison(t_myr, cdr)?;
        }
        Ok(())
    }

    /// Gives `runner`, the variant `name` of the branched run (configuration
    /// `cfg`), its node `/<node>/<name>` in the run's Zenoh session and its
    /// subtree of the run's recordings, and its folder's files in `dir`
    /// (continued from its step when `resume`). Returns the notes to tell.
    pub fn attach_variant(
        &mut self,
        name: &str,
        cfg: &Config,
        dir: &Path,
        runner: &mut Runner,
        resume: bool,
        checkpoints: bool,
    ) -> std::io::Result<Vec<String>> {
        // Unused in the builds without the features.
        let _ = name;
        #[cfg_attr(not(feature = "ros2"), allow(unused_mut))]
        let mut notes = Vec::new();
        #[cfg(feature = "ros2")]
        if let Some(z) = &mut self.zenoh {
            let node = z
                .node(Some(name), cfg, runner.commands())
                .map_err(std::io::Error::other)?;
            notes.push(format!(
                "live: node {}/{name} publishing {}/{name}/{{gas,stars,dark_matter,sfr,h2_fraction,stats}} over zenoh{}",
                cfg.live.node_fqn(),
                cfg.live.prefix(),
                if cfg.live.dds { " and DDS" } else { "" }
            ));
            runner.observers.push(Box::new(node));
            if cfg.live.dds {
                let node = crate::adapters::dds_node::start(cfg, Some(name), runner.commands())
                    .map_err(std::io::Error::other)?;
                runner.observers.push(Box::new(node));
            }
        }
        let recording = crate::adapters::Recording::of(&cfg.output);
        #[cfg(feature = "mcap")]
        if let Some(m) = &mut self.mcap {
            runner
                .observers
                .push(Box::new(m.recorder(Some(name), recording)?));
        }
        #[cfg(feature = "rerun")]
        if let Some(r) = &mut self.rerun {
            runner
                .observers
                .push(Box::new(r.logger(Some(name), recording)?));
        }
        let _ = recording;
        attach_folder(cfg, dir, runner, resume, checkpoints)?;
        Ok(notes)
    }
}

/// Builds every output `opts` asks for into `runner` for the run of `cfg` in
/// `dir`, creating the folder. The live node comes first, so that a taken
/// endpoint is refused before any file is written. Returns the lines to tell
/// the user (what is published where, what this build lacks).
pub fn attach(
    cfg: &Config,
    dir: &Path,
    runner: &mut Runner,
    opts: &Options,
) -> std::io::Result<Vec<String>> {
    attach_run(cfg, dir, runner, opts).map(|(_, notes)| notes)
}

/// [`attach`], keeping the outputs a fork shares ([`Shared`]): the run's
/// node and recordings become its `base` variant's, and each variant gets
/// its part of them.
pub fn attach_run(
    cfg: &Config,
    dir: &Path,
    runner: &mut Runner,
    opts: &Options,
) -> std::io::Result<(Shared, Vec<String>)> {
    let start = (opts.recordings && (cfg.output.mcap || cfg.output.rerun))
        .then(|| recorded_snapshot(cfg, runner));
    attach_run_with(cfg, dir, runner, opts, start.as_ref())
}

/// [`attach_run`] with the recordings' size estimated from `start` (a
/// snapshot of the run's clouds; over ranks every rank's, taken together
/// before rank 0 builds the outputs): the one builder of a run's outputs
/// for any number of processes.
pub fn attach_run_with(
    cfg: &Config,
    dir: &Path,
    runner: &mut Runner,
    opts: &Options,
    start: Option<&crate::snapshot::Snapshot>,
) -> std::io::Result<(Shared, Vec<String>)> {
    let (shared, mut notes) = attach_shared(cfg, dir, runner, opts)?;
    attach_folder(cfg, dir, runner, opts.resume, opts.checkpoints)?;
    if let Some(s) = start {
        notes.push(recording_estimate(cfg, s, free_bytes(dir)));
    }
    Ok((shared, notes))
}

/// Where and how often the run of `cfg` in `dir` writes its checkpoint
/// (`checkpoint.bin` every `output.checkpoint_every_minutes` of wall time and
/// at the end; `None` without `checkpoints`): the one policy, for every rank.
pub fn checkpoint_policy(
    cfg: &Config,
    dir: &Path,
    checkpoints: bool,
) -> Option<(std::path::PathBuf, Option<std::time::Duration>)> {
    checkpoints.then(|| {
        let every = cfg.output.checkpoint_every_minutes;
        (
            dir.join("checkpoint.bin"),
            (every > 0.0).then(|| std::time::Duration::from_secs_f64(every * 60.0)),
        )
    })
}

/// The outputs of the run as a whole, for `runner` as the run itself (or a
/// branched run's `base`): its live node(s) and the recordings in `dir`
/// (`run.mcap`, `run.rrd`, or `run-from-step-N` when resumed), as `opts`
/// asks. The live node comes first, so that a taken endpoint is refused
/// before any file is written.
pub fn attach_shared(
    cfg: &Config,
    dir: &Path,
    runner: &mut Runner,
    opts: &Options,
) -> std::io::Result<(Shared, Vec<String>)> {
    let mut notes = Vec::new();
    let mut shared = Shared {
        #[cfg(feature = "ros2")]
        zenoh: None,
        #[cfg(feature = "mcap")]
        mcap: None,
        #[cfg(feature = "rerun")]
        rerun: None,
    };
    if opts.live && cfg.live.enabled {
        live(cfg, runner, &mut shared, &mut notes)?;
    }
    std::fs::create_dir_all(dir)
        .map_err(context(format!("creating output folder {}", dir.display())))?;
    if opts.recordings && (cfg.output.mcap || cfg.output.rerun) {
        recordings(cfg, dir, runner, opts, &mut shared, &mut notes)?;
    }
    Ok((shared, notes))
}

/// The files of one run folder `dir` (its config.toml, stats.csv, the tables
/// and snapshots, the disk guard, checkpoint.bin), continued after the
/// runner's step when `resume`.
pub fn attach_folder(
    cfg: &Config,
    dir: &Path,
    runner: &mut Runner,
    resume: bool,
    checkpoints: bool,
) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)
        .map_err(context(format!("creating output folder {}", dir.display())))?;
    let cfg_path = dir.join("config.toml");
    let text = toml::to_string(cfg).map_err(std::io::Error::other)?;
    std::fs::write(&cfg_path, text).map_err(context(format!("writing {}", cfg_path.display())))?;
    let resume = resume.then(|| (runner.sim.step, runner.sim.time()));
    runner.exact_energies = cfg.output.exact_energies;
    runner.observers.extend(file_outputs(cfg, dir, resume)?);
    if cfg.output.mcap || cfg.output.rerun {
        let guard = DiskGuard::new(dir, &runner.sim);
        guard.check()?;
        runner.observers.push(Box::new(guard));
    }
    runner.checkpoint = checkpoint_policy(cfg, dir, checkpoints);
    Ok(())
}

/// The run's Zenoh node, and its DDS node when `live.dds`.
fn live(
    cfg: &Config,
    runner: &mut Runner,
    shared: &mut Shared,
    notes: &mut Vec<String>,
) -> std::io::Result<()> {
    #[cfg(feature = "ros2")]
    {
        use crate::config::ZenohMode;
        let mut hub =
            crate::adapters::zenoh_node::ZenohHub::open(cfg).map_err(std::io::Error::other)?;
        notes.extend(hub.joined().map(String::from));
        let node = hub
            .node(None, cfg, runner.commands())
            .map_err(std::io::Error::other)?;
        shared.zenoh = Some(hub);
        notes.push(format!(
            "live: node {} publishing {}/{{gas,stars,dark_matter,sfr,h2_fraction,stats}} and /clock, serving {}/branch, over zenoh ({} {})",
            cfg.live.node_fqn(),
            cfg.live.prefix(),
            cfg.live.node_fqn(),
            cfg.live.zenoh_mode.name(),
            match cfg.live.zenoh_mode {
                ZenohMode::Peer => cfg.live.zenoh_listen.join(", "),
                ZenohMode::Client => cfg.live.zenoh_connect.join(", "),
            }
        ));
        runner.observers.push(Box::new(node));
        if cfg.live.dds {
            let node = crate::adapters::dds_node::start(cfg, None, runner.commands())
                .map_err(std::io::Error::other)?;
            notes.push(format!("live: also on DDS, domain {}", cfg.live.domain_id));
            runner.observers.push(Box::new(node));
        }
    }
    #[cfg(not(feature = "ros2"))]
    {
        let _ = (cfg, runner, shared);
        notes.push("live: this build has no `ros2` feature; nothing is published".into());
    }
    Ok(())
}

/// `run.mcap` and `run.rrd` (named `run-from-step-N` in a resumed run).
fn recordings(
    cfg: &Config,
    dir: &Path,
    runner: &mut Runner,
    opts: &Options,
    shared: &mut Shared,
    notes: &mut Vec<String>,
) -> std::io::Result<()> {
    let suffix = if opts.resume {
        format!("-from-step-{}", runner.sim.step)
    } else {
        String::new()
    };
    let file = |ext: &str| -> PathBuf { dir.join(format!("run{suffix}.{ext}")) };
    let recording = crate::adapters::Recording::of(&cfg.output);
    if cfg.output.mcap {
        #[cfg(feature = "mcap")]
        {
            let creating = context(format!("creating {}", file("mcap").display()));
            let mut m = crate::adapters::mcap_rec::McapRecording::create(&file("mcap"), &cfg.live)
                .map_err(creating)?;
            runner
                .observers
                .push(Box::new(m.recorder(None, recording)?));
            shared.mcap = Some(m);
        }
        #[cfg(not(feature = "mcap"))]
        notes.push("output: this build has no `mcap` feature; no run.mcap is written".into());
    }
    if cfg.output.rerun {
        #[cfg(feature = "rerun")]
        {
            let creating = context(format!("creating {}", file("rrd").display()));
            let mut r = crate::adapters::rerun_log::RerunRecording::create(
                &file("rrd"),
                &opts.rerun_viewer,
                &cfg.live,
            )
            .map_err(creating)?;
            runner.observers.push(Box::new(r.logger(None, recording)?));
            shared.rerun = Some(r);
        }
        #[cfg(not(feature = "rerun"))]
        notes.push("output: this build has no `rerun` feature; no run.rrd is written".into());
    }
    // Unused in the builds without one of the two features.
    let _ = (&file, &notes, &recording, &shared);
    Ok(())
}

/// Bytes free for an unprivileged writer in the file system holding `dir`
/// (`None` where it cannot be told).
pub fn free_bytes(dir: &Path) -> Option<u64> {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::ffi::OsStrExt;
        let c = std::ffi::CString::new(dir.as_os_str().as_bytes()).ok()?;
        let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
        // SAFETY: `c` is a NUL-terminated path and `s` a valid statvfs to fill.
        if unsafe { libc::statvfs(c.as_ptr(), &mut s) } != 0 {
            return None;
        }
        Some(s.f_bavail as u64 * s.f_frsize as u64)
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = dir;
        None
    }
}

/// The snapshot a recording of `runner`'s state now holds (its clouds at
/// `output.record_max_points`): what [`recording_estimate`] measures. Over
/// ranks it is collective (every rank calls it; rank 0's is the run's).
pub fn recorded_snapshot(cfg: &Config, runner: &Runner) -> crate::snapshot::Snapshot {
    let sim = &runner.sim;
    let report = crate::core::sim::StepReport {
        time: sim.time(),
        ..Default::default()
    };
    crate::snapshot::Snapshot::new(
        sim,
        &report,
        &sim.census(),
        None,
        0.0,
        &runner.parameters,
        cfg.output.record_max_points,
    )
}

/// The line said at the start of a recorded run: the recordings' expected size
/// per simulated Myr (the clouds at `output.record_every_myr`, measured on the
/// encoding of `snap`, the state now ([`recorded_snapshot`]), in both
/// recordings; the scalars per recorded step), and a warning when the clouds
/// of the whole run would not fit in the free space.
pub fn recording_estimate(
    cfg: &Config,
    snap: &crate::snapshot::Snapshot,
    free: Option<u64>,
) -> String {
    let bytes = snap.encode(snap.stamp(1.0), &cfg.live.frame_id);
    // Both recordings hold the clouds (MCAP compresses them little: float noise).
    let recordings = (cfg.output.mcap as u64 + cfg.output.rerun as u64) as f64;
    use crate::interfaces::messages::{PointCloud2, RosMessage};
    let is_cloud = |ty: &str| ty == PointCloud2::TYPE;
    let size_of = |cloud: bool| -> usize {
        crate::snapshot::TOPICS
            .iter()
            .zip(&bytes)
            .filter(|((_, _, ty), _)| is_cloud(ty) == cloud)
            .map(|(_, b)| b.len())
            .sum()
    };
    // The scalars: the MCAP's stats topics and the Rerun plots (9 series, ~64 B each).
    let (cloud, scalars) = (size_of(true), size_of(false) + 9 * 64);
    let per_myr = if cfg.output.record_every_myr > 0.0 {
        recordings * cloud as f64 / cfg.output.record_every_myr
    } else {
        f64::NAN
    };
    let remaining_myr = (cfg.time.end_myr - snap.t_myr).max(0.0);
    let mut line = if per_myr.is_finite() {
        format!(
            "recordings: about {:.2} MB per simulated Myr of clouds (every {} Myr) and {:.1} kB per recorded step of stats; {:.0} MB of clouds to t = {} Myr",
            per_myr / 1e6,
            cfg.output.record_every_myr,
            recordings * scalars as f64 / 1e3,
            per_myr * remaining_myr / 1e6,
            cfg.time.end_myr
        )
    } else {
        format!(
            "recordings: clouds at every recorded step, about {:.2} MB per step (output.record_every_myr = 0)",
            recordings * (cloud + scalars) as f64 / 1e6
        )
    };
    if let Some(free) = free {
        if per_myr * remaining_myr > free as f64 {
            line.push_str(&format!(
                "; WARNING: only {:.0} MB are free there: the run will stop cleanly before the disk is full (raise output.record_every_myr to record less)",
                free as f64 / 1e6
            ));
        }
    }
    line
}

/// Stops a recorded run cleanly before the output disk is full: after every
/// step (a statvfs call, about a microsecond) the free space of the output
/// folder is read, and below the reserve (room for two checkpoints and 64 MB)
/// the run ends with an error that says so (recordings closed, checkpoint
/// written, as after any failure).
pub struct DiskGuard {
    dir: PathBuf,
    reserve: u64,
}

impl DiskGuard {
    /// The guard of `dir` for the state of `sim` (over ranks, whose
    /// checkpoint holds about this rank's share times the ranks: the
    /// decomposition balances them within [`crate::core::sim::REBALANCE_AT`]).
    pub fn new(dir: &Path, sim: &crate::core::sim::Simulation) -> Self {
        let ranks = sim.comm().map_or(1, |c| c.size()) as u64;
        let checkpoint = ranks * bincode::serialized_size(&sim.particles).unwrap_or(0);
        Self {
            dir: dir.to_path_buf(),
            reserve: 2 * checkpoint + (64 << 20),
        }
    }

    /// An error when less than the reserve is free.
    pub fn check(&self) -> std::io::Result<()> {
        match self.free_bytes() {
            Some(free) if free < self.reserve => Err(std::io::Error::new(
                std::io::ErrorKind::StorageFull,
                format!(
                    "only {:.0} MB are free in {} (the reserve for the checkpoint is {:.0} MB): the run stops here; free some space, then continue with baryon run --resume {}",
                    free as f64 / 1e6,
                    self.dir.display(),
                    self.reserve as f64 / 1e6,
                    self.dir.display()
                ),
            )),
            _ => Ok(()),
        }
    }

    /// Bytes free where the guard watches.
    pub fn free_bytes(&self) -> Option<u64> {
        free_bytes(&self.dir)
    }
}

impl Observer for DiskGuard {
    fn name(&self) -> &str {
        "the disk-space guard"
    }

    fn on_frame(&mut self, _f: &crate::observe::Frame) -> std::io::Result<()> {
        self.check()
    }
}
