//! `[output]`: what a run writes and records, and how often.

use super::check::*;
use super::ConfigError;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// `[output]`: where and how often files are written.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Output folder (default `out/<scene name>`).
    pub dir: Option<PathBuf>,
    /// Write a stats.csv row every this many steps, and at every synchronised
    /// step (default 1). The potentials, which only the energies read, are
    /// computed on those steps alone (GADGET-2 computes them only for its
    /// energy statistics): the steps between skip them, 10–15% of the gravity.
    pub stats_every: u64,
    /// Exact energies in every stats row (default true: the tree is walked for
    /// the potentials of the inactive particles at every row); false: exact at
    /// synchronised steps and after a parameter change, elsewhere each
    /// particle's potential as its last force computation on a row's step
    /// left it (SWIFT's statistics take each particle's last one), which
    /// saves a tree walk per row.
    pub exact_energies: bool,
    /// Record the published topics to `run.mcap` (default true).
    pub mcap: bool,
    /// Record particles and time series to `run.rrd` for the Rerun viewer (default true).
    pub rerun: bool,
    /// Record every this many steps to the MCAP and Rerun recordings (default 1):
    /// the stats and scalar topics.
    pub record_every: u64,
    /// Particle clouds in the recordings every this much simulated time [Myr]
    /// (default 1; 0: at every recorded step), in [0, 1e5]. The live topics
    /// are not affected.
    pub record_every_myr: f64,
    /// Most points per recorded cloud, per species group (default 15 000; the
    /// live topics have `live.cloud_max_points`), in [1, 1e7].
    pub record_max_points: usize,
    /// Write `checkpoint.bin` every this many minutes of wall time (default 30;
    /// 0: only when the run ends or is interrupted), in [0, 1e5].
    pub checkpoint_every_minutes: f64,
    /// Write `snapshot_NNNN.hdf5` (GADGET/SWIFT layout) every this many Myr of
    /// simulated time (default 0: none), in [0, 1e5].
    pub snapshot_every_myr: f64,
    /// Write the galaxy diagnostics tables to `diagnostics/` at each snapshot
    /// time, or every `tables_every_myr` (default false; the profiles, KS
    /// grid, phase and vertical tables need one of the two > 0; the Fourier
    /// modes and the births have their own cadence).
    pub galaxy_tables: bool,
    /// Interval of the profile, KS, phase and vertical tables [Myr] (default
    /// 0: at the snapshot times), in [0, 1e5]: the seed's KS diagrams pool 50
    /// times from 200 to 700 Myr, every 10 Myr, without a snapshot each.
    pub tables_every_myr: f64,
    /// Interval of the m = 2 Fourier modes in `diagnostics/fourier_m2.csv`
    /// [Myr] (default 1, as the seed), in [0, 1e5].
    pub fourier_every_myr: f64,
}

impl OutputConfig {
    /// The interval of the snapshot-time galaxy tables [Myr] (0: none).
    pub fn tables_interval_myr(&self) -> f64 {
        if self.tables_every_myr > 0.0 {
            self.tables_every_myr
        } else {
            self.snapshot_every_myr
        }
    }
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            dir: None,
            stats_every: 1,
            exact_energies: true,
            mcap: true,
            rerun: true,
            record_every: 1,
            record_every_myr: 1.0,
            record_max_points: 15_000,
            checkpoint_every_minutes: 30.0,
            snapshot_every_myr: 0.0,
            galaxy_tables: false,
            tables_every_myr: 0.0,
            fourier_every_myr: 1.0,
        }
    }
}

impl OutputConfig {
    /// Checks `[output]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            self.stats_every >= 1,
            "output.stats_every",
            self.stats_every,
            "an integer >= 1",
        )?;
        check(
            self.record_every >= 1,
            "output.record_every",
            self.record_every,
            "an integer >= 1",
        )?;
        number_in(
            "output.checkpoint_every_minutes",
            self.checkpoint_every_minutes,
            0.0,
            1e5,
        )?;
        number_in(
            "output.snapshot_every_myr",
            self.snapshot_every_myr,
            0.0,
            1e5,
        )?;
        number_in("output.fourier_every_myr", self.fourier_every_myr, 0.0, 1e5)?;
        number_in("output.tables_every_myr", self.tables_every_myr, 0.0, 1e5)?;
        number_in("output.record_every_myr", self.record_every_myr, 0.0, 1e5)?;
        int_in(
            "output.record_max_points",
            self.record_max_points,
            1,
            10_000_000,
        )?;
        #[cfg(not(feature = "hdf5"))]
        check(
            self.snapshot_every_myr == 0.0,
            "output.snapshot_every_myr",
            self.snapshot_every_myr,
            "0: this build has no `hdf5` feature",
        )?;
        Ok(())
    }
}
