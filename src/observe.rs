//! The observer contract: what a run shows to the things that watch it (a
//! read-only [`Frame`] after every step), the [`Observer`] trait they implement,
//! and the [`Cadence`] of simulated time on which most of them write. A leaf:
//! it knows the core's state and the published [`Snapshot`], nothing of the run.

use crate::core::diagnostics::{Census, Energies};
use crate::core::particles::Particles;
use crate::core::sim::{Simulation, StepReport};
use crate::params::Change;
use crate::snapshot::Snapshot;

/// What observers see after a step.
pub struct Frame<'a> {
    /// The run's state (read only); over ranks, this rank's part of it
    /// ([`Frame::particles`] has every particle).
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
    cache: std::cell::RefCell<Vec<(usize, std::sync::Arc<Snapshot>)>>,
    census: std::cell::OnceCell<Census>,
    /// Over ranks, every rank's particles (on rank 0), gathered once.
    gathered: std::cell::OnceCell<Particles>,
    /// [`Frame::particles`] at the frame's time, built once.
    now: std::cell::OnceCell<Particles>,
}

/// Over ranks, what rank 0's observers ask of the other ranks while they read
/// a frame (only rank 0 runs observers; the others [`Frame::serve`] it): each
/// ask is broadcast, then computed collectively on every rank.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
enum Ask {
    /// The census ([`Frame::census`]).
    Census,
    /// The snapshot with clouds of at most this many points ([`Frame::snapshot`]).
    Snapshot(usize),
    /// Every rank's particles ([`Frame::particles`]).
    Particles,
    /// Rank 0's observers are done with the frame.
    Done,
}

impl<'a> Frame<'a> {
    /// The frame of step `report` of `sim`.
    pub fn new(
        sim: &'a Simulation,
        report: StepReport,
        energies: Option<Energies>,
        wall_s: f64,
        changes: &'a [Change],
        parameters: &'a [(String, f64)],
    ) -> Self {
        Self {
            sim,
            report,
            energies,
            wall_s,
            changes,
            parameters,
            cache: Default::default(),
            census: Default::default(),
            gathered: Default::default(),
            now: Default::default(),
        }
    }

    /// Over ranks on rank 0: tells the other ranks (in [`Frame::serve`])
    /// what to compute with it next.
    fn ask(&self, a: Ask) {
        if let Some(c) = self.sim.comm().filter(|c| c.rank() == 0) {
            crate::core::domain::broadcast(c, &a);
        }
    }

    /// Over ranks, on the ranks other than 0: computes with rank 0 what its
    /// observers ask of this frame, until they are done ([`Frame::done`]).
    /// Nothing on one process or on rank 0.
    pub fn serve(&self) {
        let Some(c) = self.sim.comm().filter(|c| c.rank() != 0) else {
            return;
        };
        loop {
            match crate::core::domain::broadcast(c, &Ask::Done) {
                Ask::Census => {
                    self.census();
                }
                Ask::Snapshot(max_points) => {
                    self.snapshot(max_points);
                }
                Ask::Particles => {
                    self.particles();
                }
                Ask::Done => return,
            }
        }
    }

    /// Over ranks on rank 0: its observers are done with this frame (the
    /// other ranks leave [`Frame::serve`]). Nothing elsewhere.
    pub fn done(&self) {
        self.ask(Ask::Done);
    }

    /// The global numbers of this frame's state, computed once for all observers.
    pub fn census(&self) -> Census {
        *self.census.get_or_init(|| {
            self.ask(Ask::Census);
            self.sim.census()
        })
    }

    /// [`Frame::particles`] as they are at the frame's time
    /// ([`Simulation::at_current_time`]), built once for the observers that
    /// write the state (snapshots, the galaxy tables).
    pub fn particles_now(&self) -> &Particles {
        self.now
            .get_or_init(|| self.sim.at_current_time(self.particles()))
    }

    /// Every particle of the run: the simulation's own on one process; over
    /// ranks, every rank's gathered on rank 0 in the one-process layout
    /// (species blocks, each rank's segment after the other's) once per
    /// frame, and an empty set on the other ranks.
    pub fn particles(&self) -> &Particles {
        let Some(c) = self.sim.comm() else {
            return &self.sim.particles;
        };
        self.gathered.get_or_init(|| {
            self.ask(Ask::Particles);
            use crate::core::domain::{decode, encode};
            match c.gather_root(&encode(&self.sim.particles)) {
                Some(parts) => {
                    let parts: Vec<Particles> = parts.iter().map(|b| decode(b)).collect();
                    Particles::concat(&parts)
                }
                None => Particles::default(),
            }
        })
    }

    /// The published form of this frame (stats and clouds of at most
    /// `max_points` points; 0: stats only), built once per budget and shared
    /// by the observers asking for it.
    pub fn snapshot(&self, max_points: usize) -> std::sync::Arc<Snapshot> {
        if let Some((_, s)) = self.cache.borrow().iter().find(|(m, _)| *m == max_points) {
            return s.clone();
        }
        // The census first: over ranks it is its own ask (and a stats-only
        // snapshot has nothing more to gather).
        let census = self.census();
        if max_points > 0 {
            self.ask(Ask::Snapshot(max_points));
        }
        let s = std::sync::Arc::new(Snapshot::new(
            self.sim,
            &self.report,
            &census,
            self.energies,
            self.wall_s,
            self.parameters,
            max_points,
        ));
        self.cache.borrow_mut().push((max_points, s.clone()));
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
    /// Called once when the run ends, before [`Observer::finish`], with the
    /// error that stopped it (`None`: it reached its end or was interrupted).
    fn on_end(&mut self, _error: Option<&std::io::Error>) {}
    /// True for an output of the whole run rather than of its folder (the
    /// live node, the MCAP and Rerun recordings): at a fork it stays with the
    /// run's `base` variant, where the folder's files end and start anew in
    /// the variant's folder.
    fn shared(&self) -> bool {
        false
    }
}

/// An observer's error with its name in front, e.g. `stats.csv: No space left on device`.
pub(crate) fn named(o: &dyn Observer, e: std::io::Error) -> std::io::Error {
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

    /// The cadence of a fresh run (`resume` `None`), or of one resumed at time
    /// `resume` [internal]: as the uninterrupted run has it after its step
    /// there, next due at the first multiple after it.
    pub fn starting(every: f64, resume: Option<f64>) -> Self {
        let mut c = Self::new(every);
        if let (Some(t), true) = (resume, every > 0.0) {
            c.next = ((t / every + 1e-9).floor() + 1.0) * every;
        }
        c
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
