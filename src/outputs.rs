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
    /// Also stream the Rerun recording to a viewer at this URL.
    pub rerun_connect: Option<String>,
}

impl Options {
    /// What `baryon run` builds: everything.
    pub fn run() -> Self {
        Self {
            resume: false,
            live: true,
            recordings: true,
            checkpoints: true,
            rerun_connect: None,
        }
    }

    /// Files only (stats.csv, tables, snapshots): what a bench of the step writes.
    pub fn files() -> Self {
        Self {
            live: false,
            recordings: false,
            checkpoints: false,
            ..Self::run()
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
pub fn file_outputs(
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
            cfg.output.snapshot_every_myr,
            resume.map(|(_, t)| t),
        )));
    }
    if cfg.output.galaxy_tables {
        let creating = format!("creating {}", dir.join("diagnostics").display());
        out.push(Box::new(
            crate::io::tables::GalaxyTables::create(
                dir,
                cfg.output.snapshot_every_myr,
                cfg.output.fourier_every_myr,
                resume.map(|(_, t)| t),
            )
            .map_err(context(creating))?,
        ));
    }
    Ok(out)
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
    let mut notes = Vec::new();
    if opts.live && cfg.live.enabled {
        live(cfg, runner, &mut notes)?;
    }
    std::fs::create_dir_all(dir)
        .map_err(context(format!("creating output folder {}", dir.display())))?;
    let cfg_path = dir.join("config.toml");
    let text = toml::to_string(cfg).map_err(std::io::Error::other)?;
    std::fs::write(&cfg_path, text).map_err(context(format!("writing {}", cfg_path.display())))?;
    let resume = opts.resume.then(|| (runner.sim.step, runner.sim.time()));
    runner.observers.extend(file_outputs(cfg, dir, resume)?);
    if opts.recordings {
        recordings(cfg, dir, runner, opts, &mut notes)?;
    }
    if opts.checkpoints {
        let every = cfg.output.checkpoint_every_minutes;
        runner.checkpoint = Some((
            dir.join("checkpoint.bin"),
            (every > 0.0).then(|| std::time::Duration::from_secs_f64(every * 60.0)),
        ));
    }
    Ok(notes)
}

/// The Zenoh node, and the DDS node when `live.dds`.
fn live(cfg: &Config, runner: &mut Runner, notes: &mut Vec<String>) -> std::io::Result<()> {
    #[cfg(feature = "ros2")]
    {
        use crate::config::ZenohMode;
        let node = crate::adapters::zenoh_node::start(cfg, runner.commands())
            .map_err(std::io::Error::other)?;
        notes.push(format!(
            "live: node /{} publishing {}/{{gas,stars,dark_matter,sfr,h2_fraction,stats}} and /clock over zenoh ({} {})",
            cfg.live.node_name,
            cfg.live.topic_prefix,
            cfg.live.zenoh_mode.name(),
            match cfg.live.zenoh_mode {
                ZenohMode::Peer => cfg.live.zenoh_listen.join(", "),
                ZenohMode::Client => cfg.live.zenoh_connect.join(", "),
            }
        ));
        runner.observers.push(Box::new(node));
        if cfg.live.dds {
            let node = crate::adapters::dds_node::start(cfg, runner.commands())
                .map_err(std::io::Error::other)?;
            notes.push(format!("live: also on DDS, domain {}", cfg.live.domain_id));
            runner.observers.push(Box::new(node));
        }
    }
    #[cfg(not(feature = "ros2"))]
    {
        let _ = (cfg, runner);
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
    notes: &mut Vec<String>,
) -> std::io::Result<()> {
    let suffix = if opts.resume {
        format!("-from-step-{}", runner.sim.step)
    } else {
        String::new()
    };
    let file = |ext: &str| -> PathBuf { dir.join(format!("run{suffix}.{ext}")) };
    if cfg.output.mcap {
        #[cfg(feature = "mcap")]
        runner.observers.push(Box::new(
            crate::adapters::mcap_rec::McapRecorder::create(
                &file("mcap"),
                cfg.output.record_every,
                &cfg.live,
            )
            .map_err(context(format!("creating {}/run.mcap", dir.display())))?,
        ));
        #[cfg(not(feature = "mcap"))]
        notes.push("output: this build has no `mcap` feature; no run.mcap is written".into());
    }
    if cfg.output.rerun {
        #[cfg(feature = "rerun")]
        runner.observers.push(Box::new(
            crate::adapters::rerun_log::RerunLogger::create(
                &file("rrd"),
                opts.rerun_connect.as_deref(),
                cfg.output.record_every,
                &cfg.live,
            )
            .map_err(context(format!("creating {}/run.rrd", dir.display())))?,
        ));
        #[cfg(not(feature = "rerun"))]
        notes.push("output: this build has no `rerun` feature; no run.rrd is written".into());
    }
    let _ = (&file, &notes);
    Ok(())
}
