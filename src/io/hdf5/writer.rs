//! The snapshot observer: a run's snapshots at multiples of simulated time.

use super::*;
use std::path::{Path, PathBuf};

/// Writes `snapshot_NNNN.hdf5` to a run's folder at the first step at or
/// after each multiple k of the interval (NNNN = k).
pub struct SnapshotWriter {
    pub(crate) dir: PathBuf,
    pub(crate) cadence: crate::observe::Cadence,
    /// The run's configuration, for the files' metadata and provenance.
    pub(crate) cfg: crate::config::Config,
}

impl SnapshotWriter {
    /// Snapshots every `cfg.output.snapshot_every_myr` of simulated time into `dir`, for a run
    /// resumed at time `resume` [internal] the first after it.
    pub fn new(dir: &Path, cfg: &crate::config::Config, resume: Option<f64>) -> Self {
        let every = crate::core::units::myr_to_internal(cfg.output.snapshot_every_myr);
        Self {
            dir: dir.to_path_buf(),
            cadence: crate::observe::Cadence::starting(every, resume),
            cfg: cfg.clone(),
        }
    }
}

/// Writes the state of `sim`, a run of `cfg`, to `path`, as it is at the
/// current time ([`Simulation::at_current_time`](crate::core::sim::Simulation::at_current_time)).
pub fn write_simulation(
    path: &Path,
    sim: &crate::core::sim::Simulation,
    cfg: &crate::config::Config,
) -> Result<(), Hdf5Error> {
    write(
        path,
        &sim.at_current_time(&sim.particles),
        &Header {
            time: sim.time(),
            step: sim.step,
            cfg,
        },
    )
}

impl crate::observe::Observer for SnapshotWriter {
    fn name(&self) -> &str {
        "snapshot_NNNN.hdf5"
    }

    fn on_frame(&mut self, f: &crate::observe::Frame) -> std::io::Result<()> {
        let t = f.sim.time();
        if !self.cadence.due(t) {
            return Ok(());
        }
        let path = self
            .dir
            .join(format!("snapshot_{:04}.hdf5", self.cadence.index(t)));
        // Over ranks every rank's particles, gathered on rank 0 (the only
        // rank whose observers run), in the one-process layout.
        let header = Header {
            time: t,
            step: f.sim.step,
            cfg: &self.cfg,
        };
        write(&path, f.particles_now(), &header).map_err(std::io::Error::other)
    }
}
