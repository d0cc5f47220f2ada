//! Drives a run: one tick applies pending commands, steps the core, and hands a
//! read-only frame to every observer (stats file now; live adapters later).

use crate::core::diagnostics::Energies;
use crate::core::particles::Species;
use crate::core::sim::{Simulation, StepReport};
use crate::core::tree::walk::Opening;
use crate::core::units::{internal_to_myr, ENERGY_UNIT_ERG, TIME_UNIT_MYR};
use crate::params::{Change, Value};
use std::io::Write;
use std::path::Path;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::time::{Duration, Instant};

/// What observers see after a step.
pub struct Frame<'a> {
    /// The run's state (read only).
    pub sim: &'a Simulation,
    /// What the step did.
    pub report: StepReport,
    /// Energies and momentum, on the steps where they were computed.
    pub energies: Option<Energies>,
    /// Wall-clock time since the run started [s].
    pub wall_s: f64,
    /// Parameter changes applied just before this step.
    pub changes: &'a [Change],
    /// Current value of every run-time parameter.
    pub parameters: &'a [(String, f64)],
    /// The snapshot of this frame, built once for all observers that ask.
    cache: std::cell::OnceCell<(usize, std::sync::Arc<crate::snapshot::Snapshot>)>,
}

impl Frame<'_> {
    /// The published form of this frame (stats and clouds of at most
    /// `max_points` points), built once and shared by the observers asking for
    /// the same budget.
    pub fn snapshot(&self, max_points: usize) -> std::sync::Arc<crate::snapshot::Snapshot> {
        if let Some((m, s)) = self.cache.get() {
            if *m == max_points {
                return s.clone();
            }
        }
        let s = std::sync::Arc::new(crate::snapshot::snapshot(self, max_points));
        let _ = self.cache.set((max_points, s.clone()));
        s
    }
}

/// Something that watches a run; called after every step.
pub trait Observer {
    /// What it writes or publishes, named in its errors (e.g. `stats.csv`).
    fn name(&self) -> &str {
        "an observer"
    }
    /// Called with each frame.
    fn on_frame(&mut self, frame: &Frame) -> std::io::Result<()>;
    /// Writes what is buffered to disk (before a checkpoint, so that the files
    /// cover at least the state it saves).
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
    /// Called once when the run ends (flush files).
    fn finish(&mut self) -> std::io::Result<()> {
        Ok(())
    }
    /// Called when a parameter change is applied, before the next step.
    fn on_parameter(&mut self, _change: &Change) -> std::io::Result<()> {
        Ok(())
    }
}

/// An observer's error with its name in front, e.g. `stats.csv: No space left on device`.
fn named(o: &dyn Observer, e: std::io::Error) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("{}: {e}", o.name()))
}

/// Fires at the first step at or after each multiple of an interval of
/// simulated time (and at the first step seen, if that is on a multiple).
#[derive(Clone, Copy, Debug)]
pub struct Cadence {
    every: f64,
    next: f64,
}

impl Cadence {
    /// Every `every` [internal time units]; 0 never fires.
    pub fn new(every: f64) -> Self {
        Self {
            every,
            next: f64::NEG_INFINITY,
        }
    }

    /// Whether time `t` reaches the next multiple after the last one fired.
    pub fn due(&mut self, t: f64) -> bool {
        if self.every <= 0.0 {
            return false;
        }
        if self.next == f64::NEG_INFINITY {
            self.next = (t / self.every - 1e-9).ceil() * self.every;
        }
        if t < self.next - 1e-9 * self.every {
            return false;
        }
        self.next = ((t / self.every + 1e-9).floor() + 1.0) * self.every;
        true
    }

    /// Index of the multiple `t` has just passed (the number of a snapshot).
    pub fn index(&self, t: f64) -> u64 {
        (t / self.every + 1e-9).floor().max(0.0) as u64
    }
}

/// Mass of one species [M☉].
fn mass_msun(p: &crate::core::particles::Particles, s: Species) -> f64 {
    p.mass[p.range(s)].iter().sum::<f64>() * 1e10
}

/// Header of `stats.csv`.
pub const STATS_HEADER: &str =
    "step,t_myr,dt_min_myr,n_active,n_active_gas,e_kin,e_pot,e_thermal,e_tot,momentum_x,momentum_y,momentum_z,h2_fraction,gas_mass_msun,new_star_mass_msun,sfr_10myr_msun_per_yr,sfr_inst_msun_per_yr,stars_formed,feedback_energy_erg,cold_fraction,wall_s,param_changes";

/// Writes `stats.csv`: one row per frame that carries energies.
pub struct StatsCsv {
    out: std::io::BufWriter<std::fs::File>,
}

impl StatsCsv {
    /// Creates (replaces) `dir/stats.csv` holding the header.
    pub fn create(dir: &Path) -> std::io::Result<Self> {
        // The header goes to the file at once, not at the first flush: a kill
        // in the first seconds leaves a file that starts with it, and a full
        // disk is an error at the start.
        let mut f = std::fs::File::create(dir.join("stats.csv"))?;
        writeln!(f, "{STATS_HEADER}")?;
        Ok(Self {
            out: std::io::BufWriter::new(f),
        })
    }

    /// Continues `dir/stats.csv` for a run resumed from the checkpoint of
    /// step `from_step`: the rows after that step (written before a crash, and
    /// about to be redone) and a partial last line are dropped first, so that
    /// every step appears once.
    pub fn append(dir: &Path, from_step: u64) -> std::io::Result<Self> {
        let path = dir.join("stats.csv");
        let old = std::fs::read_to_string(&path).unwrap_or_default();
        let mut kept = String::new();
        for (k, line) in old.split_inclusive('\n').enumerate() {
            if !line.ends_with('\n') {
                break;
            }
            let step = line.split(',').next().and_then(|s| s.parse::<u64>().ok());
            match (k, step) {
                (0, _) => kept.push_str(line),
                (_, Some(s)) if s <= from_step => kept.push_str(line),
                _ => {}
            }
        }
        if kept.is_empty() {
            kept = format!("{STATS_HEADER}\n");
        }
        let tmp = dir.join("stats.csv.tmp");
        std::fs::write(&tmp, kept)?;
        std::fs::rename(&tmp, &path)?;
        let f = std::fs::OpenOptions::new().append(true).open(&path)?;
        Ok(Self {
            out: std::io::BufWriter::new(f),
        })
    }
}

impl Observer for StatsCsv {
    fn name(&self) -> &str {
        "stats.csv"
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }

    fn on_frame(&mut self, f: &Frame) -> std::io::Result<()> {
        let Some(e) = f.energies else { return Ok(()) };
        let changes: Vec<String> = f
            .changes
            .iter()
            .map(|c| format!("{}={}", c.name, c.value))
            .collect();
        writeln!(
            self.out,
            "{},{:.9e},{:.6e},{},{},{:.12e},{:.12e},{:.12e},{:.12e},{:.6e},{:.6e},{:.6e},{:.6e},{:.9e},{:.9e},{:.6e},{:.6e},{},{:.6e},{:.6e},{:.4},{}",
            f.report.step,
            internal_to_myr(f.report.time),
            internal_to_myr(f.report.dt_min),
            f.report.n_active,
            f.report.n_active_gas,
            e.kinetic,
            e.potential,
            e.thermal,
            e.total(),
            e.momentum.x,
            e.momentum.y,
            e.momentum.z,
            crate::core::h2::global_fraction(&f.sim.particles),
            mass_msun(&f.sim.particles, Species::Gas),
            mass_msun(&f.sim.particles, Species::NewStars),
            f.sim.sfr_msun_per_yr(10.0),
            if f.report.dt_step > 0.0 {
                f.report.mass_formed * 1e10 / (f.report.dt_step * TIME_UNIT_MYR * 1e6)
            } else {
                0.0
            },
            f.sim.star_totals.stars_formed,
            f.sim.star_totals.feedback_energy * ENERGY_UNIT_ERG,
            f.sim.cold_gas_fraction(),
            f.wall_s,
            changes.join(";")
        )
    }

    fn finish(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// The files a run writes in `dir` whatever else watches it: stats.csv
/// (continued after the checkpoint's step when `resume`), the HDF5 snapshots
/// and the galaxy's diagnostics tables, as `cfg.output` asks; errors name the file.
pub fn file_outputs(
    cfg: &crate::config::Config,
    dir: &Path,
    resume: Option<u64>,
) -> std::io::Result<Vec<Box<dyn Observer>>> {
    let context = |verb: &'static str, what: &str| {
        let at = dir.join(what);
        move |e: std::io::Error| {
            std::io::Error::new(e.kind(), format!("{verb} {}: {e}", at.display()))
        }
    };
    let stats = match resume {
        Some(step) => StatsCsv::append(dir, step),
        None => StatsCsv::create(dir),
    };
    let mut out: Vec<Box<dyn Observer>> =
        vec![Box::new(stats.map_err(context("opening", "stats.csv"))?)];
    #[cfg(feature = "hdf5")]
    if cfg.output.snapshot_every_myr > 0.0 {
        out.push(Box::new(crate::hdf5_io::SnapshotWriter::new(
            dir,
            cfg.output.snapshot_every_myr,
        )));
    }
    if cfg.output.galaxy_tables {
        out.push(Box::new(
            crate::galaxy_tables::GalaxyTables::create(
                dir,
                cfg.output.snapshot_every_myr,
                cfg.output.fourier_every_myr,
                resume.is_some(),
            )
            .map_err(context("creating", "diagnostics"))?,
        ));
    }
    Ok(out)
}

/// A run with its observers.
pub struct Runner {
    /// The simulation being run.
    pub sim: Simulation,
    /// Everything watching it.
    pub observers: Vec<Box<dyn Observer>>,
    /// Energies are computed every this many steps, and at synchronised steps.
    pub stats_every: u64,
    /// True while `run.paused` holds the run between steps.
    pub paused: bool,
    /// Current value of every run-time parameter.
    pub parameters: Vec<(String, f64)>,
    /// Checkpoint file and wall-clock interval (`None`: no checkpoints); one is
    /// also written when the run ends, by Ctrl-C or at its end time.
    pub checkpoint: Option<(std::path::PathBuf, Option<Duration>)>,
    /// Set when a step failed: the checkpoint then holds the state before it.
    failed: bool,
    started: Instant,
    commands: Receiver<Change>,
    sender: Sender<Change>,
}

impl Runner {
    /// Wraps a simulation.
    pub fn new(sim: Simulation, stats_every: u64) -> Self {
        let (sender, commands) = channel();
        Self {
            sim,
            observers: Vec::new(),
            stats_every: stats_every.max(1),
            paused: false,
            parameters: Vec::new(),
            checkpoint: None,
            failed: false,
            started: Instant::now(),
            commands,
            sender,
        }
    }

    /// Starts the run-time parameters at the values the scene `cfg` gives them.
    pub fn with_parameters_of(mut self, cfg: &crate::config::Config) -> Self {
        self.parameters = crate::params::initial_values(cfg)
            .into_iter()
            .map(|(n, v)| (n.to_string(), v.as_f64()))
            .collect();
        self
    }

    /// Where validated parameter changes are sent; they apply before the next step.
    pub fn commands(&self) -> Sender<Change> {
        self.sender.clone()
    }

    /// Applies the pending changes (already validated) and tells the observers.
    fn apply_pending(&mut self) -> std::io::Result<Vec<Change>> {
        let changes: Vec<Change> = self.commands.try_iter().collect();
        for c in &changes {
            match (c.name.as_str(), c.value) {
                ("gravity.opening_angle", Value::Double(theta)) => {
                    let o = &mut self.sim.gravity.params.opening;
                    *o = match *o {
                        Opening::Geometric { .. } => Opening::Geometric { theta },
                        Opening::Relative { alpha, .. } => Opening::Relative {
                            alpha,
                            theta_fallback: theta,
                        },
                    };
                }
                ("hydro.courant", Value::Double(c)) => {
                    if let Some(h) = &mut self.sim.hydro {
                        h.params.courant = c;
                    }
                }
                ("hydro.viscosity_alpha", Value::Double(a)) => {
                    if let Some(h) = &mut self.sim.hydro {
                        h.params.alpha = a;
                    }
                }
                ("feedback.efficiency", Value::Double(x)) => {
                    if let Some(f) = &mut self.sim.feedback {
                        f.efficiency = x;
                    }
                }
                ("star_formation.efficiency", Value::Double(x)) => {
                    if let Some(f) = &mut self.sim.star_formation {
                        f.efficiency = x;
                    }
                }
                ("star_formation.threshold_nh_cm3", Value::Double(x)) => {
                    if let Some(f) = &mut self.sim.star_formation {
                        f.threshold_nh_cm3 = x;
                    }
                }
                ("h2.uv_scale", Value::Double(x)) => {
                    if let Some(h) = &mut self.sim.h2 {
                        h.params.uv_scale = x;
                    }
                }
                ("run.paused", Value::Bool(p)) => self.paused = p,
                _ => {}
            }
            match self.parameters.iter_mut().find(|(n, _)| *n == c.name) {
                Some(p) => p.1 = c.value.as_f64(),
                None => self.parameters.push((c.name.clone(), c.value.as_f64())),
            }
            tracing::info!(
                "parameter {} = {} (step {})",
                c.name,
                c.value,
                self.sim.step
            );
            for o in &mut self.observers {
                o.on_parameter(c)?;
            }
        }
        Ok(changes)
    }

    /// Shows the initial state to the observers (as step 0).
    pub fn start(&mut self) -> std::io::Result<()> {
        let energies = Some(self.sim.energies());
        let report = StepReport {
            step: 0,
            time: self.sim.time(),
            dt_min: self
                .sim
                .particles
                .time_bin
                .iter()
                .map(|&b| self.sim.timeline.dt(b))
                .fold(f64::INFINITY, f64::min),
            n_active: self.sim.particles.len(),
            synchronised: true,
            interactions: self.sim.gravity.last_walk.interactions(),
            n_active_gas: self.sim.particles.count(Species::Gas),
            woken: 0,
            ..Default::default()
        };
        self.emit(report, energies, &[])
    }

    /// One tick: apply pending parameter changes, step the core (unless paused),
    /// then hand the frame to every observer. `None` when paused.
    pub fn tick(&mut self) -> std::io::Result<Option<StepReport>> {
        let changes = self.apply_pending()?;
        if self.paused {
            std::thread::sleep(Duration::from_millis(20));
            return Ok(None);
        }
        // With checkpoints on, the state before the step is kept so that a step
        // that produces a non-finite value leaves the last good state on disk.
        let before = self.checkpoint.as_ref().map(|_| self.sim.state());
        let report = self.sim.step();
        // A non-finite state is never handed to the observers.
        if let Err(e) = self.sim.check_finite() {
            if let (Some((path, _)), Some(state)) = (&self.checkpoint, before) {
                let saved = crate::checkpoint::save_state_anywhere(path, state, &self.parameters)?;
                self.failed = true;
                return Err(std::io::Error::other(format!(
                    "{e}; the state before this step is saved in {}",
                    saved.display()
                )));
            }
            return Err(std::io::Error::other(e));
        }
        let energies = (report.synchronised
            || report.step.is_multiple_of(self.stats_every)
            || !changes.is_empty())
        .then(|| self.sim.energies());
        self.emit(report, energies, &changes)?;
        Ok(Some(report))
    }

    fn emit(
        &mut self,
        report: StepReport,
        energies: Option<Energies>,
        changes: &[Change],
    ) -> std::io::Result<()> {
        let frame = Frame {
            sim: &self.sim,
            report,
            energies,
            wall_s: self.started.elapsed().as_secs_f64(),
            changes,
            parameters: &self.parameters,
            cache: Default::default(),
        };
        for o in &mut self.observers {
            o.on_frame(&frame).map_err(|e| named(o.as_ref(), e))?;
        }
        Ok(())
    }

    /// Runs until simulated time `t_end` [internal] or until `stop` is set (Ctrl-C),
    /// calling `progress` after each step; the observers are finished either way
    /// (recordings closed, files flushed).
    pub fn run_until(
        &mut self,
        t_end: f64,
        stop: &std::sync::atomic::AtomicBool,
        mut progress: impl FnMut(&StepReport),
    ) -> std::io::Result<()> {
        let mut result = Ok(());
        let mut last_checkpoint = Instant::now();
        while self.sim.time() < t_end * (1.0 - 1e-12)
            && !stop.load(std::sync::atomic::Ordering::Relaxed)
        {
            match self.tick() {
                Ok(Some(r)) => progress(&r),
                Ok(None) => {}
                Err(e) => {
                    result = Err(e);
                    break;
                }
            }
            if let Some((path, Some(every))) = &self.checkpoint {
                if last_checkpoint.elapsed() >= *every {
                    // A failure here ends the loop like a failed step: the
                    // recordings are still closed and the state saved below.
                    let flushed = self
                        .observers
                        .iter_mut()
                        .try_for_each(|o| o.flush().map_err(|e| named(o.as_ref(), e)));
                    if let Err(e) = flushed
                        .and_then(|()| crate::checkpoint::save(path, &self.sim, &self.parameters))
                    {
                        result = Err(e);
                        break;
                    }
                    last_checkpoint = Instant::now();
                }
            }
        }
        // The state at the end; after a failed step tick() saved the one before it.
        if let (Some((path, _)), false) = (&self.checkpoint, self.failed) {
            let saved =
                crate::checkpoint::save_state_anywhere(path, self.sim.state(), &self.parameters);
            result = match (result, saved) {
                (r, Ok(p)) if p == *path => r,
                // Saved elsewhere: say where, after what stopped the run.
                (r, Ok(p)) => {
                    let (kind, cause) = match r {
                        Ok(()) => (
                            std::io::ErrorKind::Other,
                            "the output folder refused the checkpoint".to_string(),
                        ),
                        Err(e) => (e.kind(), e.to_string()),
                    };
                    Err(std::io::Error::new(
                        kind,
                        format!(
                            "{cause}; the state at step {} is saved in {}",
                            self.sim.step,
                            p.display()
                        ),
                    ))
                }
                (Ok(()), Err(e)) => Err(e),
                (Err(e), Err(e2)) => Err(std::io::Error::new(e.kind(), format!("{e}; {e2}"))),
            };
        }
        // The recordings are closed whatever stopped the loop.
        for o in &mut self.observers {
            let finished = o.finish().map_err(|e| named(o.as_ref(), e));
            if result.is_ok() {
                result = finished;
            }
        }
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("baryon-stats-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_killed_run_leaves_the_stats_header() {
        let d = scratch("header");
        // forget: the process dies without running destructors (kill -9).
        std::mem::forget(StatsCsv::create(&d).unwrap());
        let text = std::fs::read_to_string(d.join("stats.csv")).unwrap();
        assert_eq!(text, format!("{STATS_HEADER}\n"));
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_resumed_run_drops_the_rows_it_will_redo() {
        let d = scratch("append");
        let body = format!("{STATS_HEADER}\n0,a\n5,b\n10,c\n15,d\n20,partial");
        std::fs::write(d.join("stats.csv"), body).unwrap();
        let mut s = StatsCsv::append(&d, 10).unwrap();
        writeln!(s.out, "15,e").unwrap();
        s.finish().unwrap();
        let text = std::fs::read_to_string(d.join("stats.csv")).unwrap();
        assert_eq!(text, format!("{STATS_HEADER}\n0,a\n5,b\n10,c\n15,e\n"));
        std::fs::remove_dir_all(&d).unwrap();
    }
}
