//! Drives a run: one tick applies pending parameter changes, steps the core,
//! and hands a read-only [`Frame`] to every observer; checkpoints on a
//! wall-clock interval and when the run ends.

use crate::core::diagnostics::Energies;
use crate::core::particles::Species;
use crate::core::sim::{SimState, Simulation, StepReport};
use crate::observe::{named, Frame, Observer};
use crate::params::{Apply, Change, Value};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::time::{Duration, Instant};

/// Steps between two copies of the last good state (while checkpoints are on):
/// a failing step then loses at most this many steps, and the copy of the
/// whole state is not paid at every step.
pub const GUARD_EVERY: u64 = 32;

/// A run with its observers.
pub struct Runner {
    /// The simulation being run.
    pub sim: Simulation,
    /// Everything watching it.
    pub observers: Vec<Box<dyn Observer>>,
    /// Energies are computed every this many steps, and at synchronised steps.
    pub stats_every: u64,
    /// Exact energies at every stats row (a potential walk of the inactive
    /// particles); false: exact at synchronised steps and after a parameter
    /// change, elsewhere from the potentials as last computed
    /// ([`Simulation::energies_as_computed`]).
    pub exact_energies: bool,
    /// True while `run.paused` holds the run between steps.
    pub paused: bool,
    /// Current value of every run-time parameter.
    pub parameters: Vec<(String, f64)>,
    /// Checkpoint file and wall-clock interval (`None`: no checkpoints); one is
    /// also written when the run ends, by Ctrl-C or at its end time.
    pub checkpoint: Option<(std::path::PathBuf, Option<Duration>)>,
    /// Set when a step failed: the checkpoint then holds the last good state.
    failed: bool,
    /// The last good state and its parameter values, kept while checkpoints
    /// are on: refreshed every [`GUARD_EVERY`] steps and after every parameter
    /// change (a copy of the whole state, so not every step).
    guard: Option<(SimState, Vec<(String, f64)>)>,
    started: Instant,
    last_checkpoint: Instant,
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
            exact_energies: true,
            paused: false,
            parameters: Vec::new(),
            checkpoint: None,
            failed: false,
            guard: None,
            started: Instant::now(),
            last_checkpoint: Instant::now(),
            commands,
            sender,
        }
    }

    /// Wraps a simulation continued from a saved state with its run-time
    /// parameter `values`; it starts running (`run.paused` held a live
    /// session, not the state).
    pub fn resumed(sim: Simulation, mut values: Vec<(String, f64)>, stats_every: u64) -> Self {
        if let Some(p) = values.iter_mut().find(|(n, _)| n == "run.paused") {
            p.1 = 0.0;
        }
        let mut r = Self::new(sim, stats_every);
        r.parameters = values;
        r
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
        let mut changes: Vec<Change> = self.commands.try_iter().collect();
        let lead = self.sim.comm().is_none_or(|c| c.rank() == 0);
        if let Some(c) = self.sim.comm() {
            // Over ranks the changes rank 0 took (its live node) apply on
            // every rank before the same step.
            changes = crate::core::domain::broadcast(c, &changes);
        }
        for c in &changes {
            match crate::params::spec(&c.name).map(|s| s.apply) {
                Some(Apply::Sim(apply)) => apply(&mut self.sim, c.value.as_f64()),
                Some(Apply::Runner) => self.paused = c.value == Value::Bool(true),
                Some(Apply::Observers) | None => {}
            }
            match self.parameters.iter_mut().find(|(n, _)| *n == c.name) {
                Some(p) => p.1 = c.value.as_f64(),
                None => self.parameters.push((c.name.clone(), c.value.as_f64())),
            }
            if lead {
                tracing::info!(
                    "parameter {} = {} (step {})",
                    c.name,
                    c.value,
                    self.sim.step
                );
            }
            for o in &mut self.observers {
                o.on_parameter(c)?;
            }
        }
        Ok(changes)
    }

    /// Shows the initial state to the observers (as step 0).
    pub fn start(&mut self) -> std::io::Result<()> {
        let energies = Some(self.sim.energies());
        let p = &self.sim.particles;
        let min_bin = p.time_bin.iter().copied().min().map_or(u64::MAX, u64::from);
        let min_bin = self.sim.min_over_ranks(min_bin);
        let counts = self.sim.sum_over_ranks(&[
            p.len() as f64,
            self.sim.gravity.last_walk.interactions() as f64,
            p.count(Species::Gas) as f64,
        ]);
        let report = StepReport {
            step: 0,
            time: self.sim.time(),
            dt_min: u8::try_from(min_bin).map_or(f64::INFINITY, |b| self.sim.timeline.dt(b)),
            n_active: counts[0] as usize,
            synchronised: true,
            interactions: counts[1] as u64,
            n_active_gas: counts[2] as usize,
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
        // With checkpoints on, a recent good state is kept so that a step that
        // produces a non-finite value leaves it on disk (over ranks, each
        // rank its part, at the same steps).
        if self.checkpoint.is_some() {
            let stale = self
                .guard
                .as_ref()
                .is_none_or(|(g, _)| self.sim.step >= g.step + GUARD_EVERY);
            if stale || !changes.is_empty() {
                self.guard = Some((self.sim.state(), self.parameters.clone()));
            }
        }
        // Potentials only where energies are reported: the stats rows, the
        // step after a change (synchronised steps compute them anyway).
        self.sim.want_potentials =
            !changes.is_empty() || (self.sim.step + 1).is_multiple_of(self.stats_every);
        let report = self.sim.step();
        // A non-finite state is never handed to the observers (over ranks
        // every rank learns of it, with the same message, from check_finite).
        if let Err(e) = self.sim.check_finite() {
            if let (Some((path, _)), Some((state, parameters))) =
                (self.checkpoint.clone(), self.guard.take())
            {
                let step = state.step;
                self.failed = true;
                // Over ranks rank 0 writes every rank's part of it.
                let saved = match self.sim.merged_over_ranks(state) {
                    Some(state) => {
                        crate::io::checkpoint::save_state_anywhere(&path, state, &parameters)?
                            .display()
                            .to_string()
                    }
                    None => format!("{} by rank 0", path.display()),
                };
                return Err(std::io::Error::other(format!(
                    "{e}; the last good state (step {step}, {} step(s) before this one) is saved in {saved}",
                    report.step - step,
                )));
            }
            return Err(std::io::Error::other(e));
        }
        let exact = report.synchronised || !changes.is_empty();
        let energies =
            if exact || (self.exact_energies && report.step.is_multiple_of(self.stats_every)) {
                Some(self.sim.energies())
            } else if report.step.is_multiple_of(self.stats_every) {
                Some(self.sim.energies_as_computed())
            } else {
                None
            };
        self.emit(report, energies, &changes)?;
        Ok(Some(report))
    }

    fn emit(
        &mut self,
        report: StepReport,
        energies: Option<Energies>,
        changes: &[Change],
    ) -> std::io::Result<()> {
        let frame = Frame::new(
            &self.sim,
            report,
            energies,
            self.started.elapsed().as_secs_f64(),
            changes,
            &self.parameters,
        );
        // Over ranks only rank 0's observers read the frame; the other ranks
        // compute with it what they ask (the census, clouds, the particles),
        // until it says they are done — after a failing observer too.
        if self.sim.comm().is_some_and(|c| c.rank() != 0) {
            frame.serve();
            return Ok(());
        }
        let seen = self
            .observers
            .iter_mut()
            .try_for_each(|o| o.on_frame(&frame).map_err(|e| named(o.as_ref(), e)));
        frame.done();
        seen
    }

    /// True once simulated time `t_end` [internal] is reached.
    pub fn reached(&self, t_end: f64) -> bool {
        self.sim.time() >= t_end * (1.0 - 1e-12)
    }

    /// Flushes the observers and writes the checkpoint when its wall-clock
    /// interval has passed since the last one.
    pub fn checkpoint_if_due(&mut self) -> std::io::Result<()> {
        if self.checkpoint_due() {
            self.write_checkpoint()?;
        }
        Ok(())
    }

    /// True when the checkpoint's wall-clock interval has passed (this
    /// rank's clock: over ranks [`Runner::run_until`] agrees on it).
    fn checkpoint_due(&self) -> bool {
        matches!(&self.checkpoint, Some((_, Some(every))) if self.last_checkpoint.elapsed() >= *every)
    }

    /// Flushes the observers and writes the checkpoint now (over ranks,
    /// collective: rank 0 writes every rank's state in one file).
    fn write_checkpoint(&mut self) -> std::io::Result<()> {
        let Some((path, _)) = self.checkpoint.clone() else {
            return Ok(());
        };
        self.flush()?;
        if let Some(state) = self.sim.state_over_ranks() {
            crate::io::checkpoint::save_state(&path, state, &self.parameters)?;
        }
        self.last_checkpoint = Instant::now();
        Ok(())
    }

    /// Writes what every observer buffers (the files then cover the state).
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.observers
            .iter_mut()
            .try_for_each(|o| o.flush().map_err(|e| named(o.as_ref(), e)))
    }

    /// Ends the run's folder outputs where the run goes on elsewhere (a
    /// fork: the run continues as the `base` variant in its own folder): the
    /// checkpoint of the state now, and every observer of the folder
    /// finished; the shared ones ([`Observer::shared`]: the live node, the
    /// recordings) stay, and no checkpoint is written until a new one is set.
    pub fn end_folder(&mut self) -> std::io::Result<()> {
        if let Some((path, _)) = self.checkpoint.take() {
            crate::io::checkpoint::save(&path, &self.sim, &self.parameters)?;
        }
        let (shared, folder): (Vec<_>, Vec<_>) = std::mem::take(&mut self.observers)
            .into_iter()
            .partition(|o| o.shared());
        self.observers = shared;
        for mut o in folder {
            o.finish().map_err(|e| named(o.as_ref(), e))?;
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
        while !self.reached(t_end) {
            let stopping = stop.load(std::sync::atomic::Ordering::Relaxed);
            // Over ranks, every rank stops at the same step: when any was
            // interrupted or failed (its error is its own; the others say which
            // rank ended the run).
            // (One collective decides it all, the checkpoint's interval on
            // any rank's clock too.)
            let due = result.is_ok() && self.checkpoint_due();
            let why = self.sim.sum_over_ranks(&[
                stopping as u8 as f64,
                result.is_err() as u8 as f64,
                due as u8 as f64,
            ]);
            if why[1] > 0.0 && result.is_ok() {
                result = Err(std::io::Error::other(
                    "another rank failed (its message is above); every rank stops",
                ));
            }
            if why[0] > 0.0 || why[1] > 0.0 {
                break;
            }
            if why[2] > 0.0 {
                // A failure here ends the loop like a failed step: the
                // recordings are still closed and the state saved by `end`.
                result = self.write_checkpoint();
                if result.is_err() {
                    continue;
                }
            }
            match self.tick() {
                Ok(Some(r)) => progress(&r),
                Ok(None) => {}
                Err(e) => result = Err(e),
            }
        }
        self.end(result)
    }

    /// Ends the run that stopped with `result`: the checkpoint of the state
    /// reached (after a failed step, [`Runner::tick`] saved the one before it)
    /// and every observer finished (recordings closed) whatever stopped it.
    pub fn end(&mut self, mut result: std::io::Result<()>) -> std::io::Result<()> {
        // The state at the end; after a failed step tick() saved the one before it.
        if let (Some((path, _)), false) = (&self.checkpoint, self.failed) {
            // Over ranks every rank takes part; rank 0 writes.
            let saved = match self.sim.state_over_ranks() {
                Some(state) => {
                    crate::io::checkpoint::save_state_anywhere(path, state, &self.parameters)
                }
                None => Ok(path.clone()),
            };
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
        // The recordings are closed whatever stopped the loop (and let go:
        // a live node's endpoint is free again once this returns).
        for mut o in std::mem::take(&mut self.observers) {
            o.on_end(result.as_ref().err());
            let finished = o.finish().map_err(|e| named(o.as_ref(), e));
            if result.is_ok() {
                result = finished;
            }
        }
        result
    }
}
