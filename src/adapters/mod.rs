//! Observers that carry a run outward, each behind its cargo feature.

#[cfg(feature = "ros2")]
pub mod dds_node;
#[cfg(feature = "ros2")]
pub mod live;
#[cfg(feature = "mcap")]
pub mod mcap_rec;
#[cfg(feature = "ros2")]
pub mod param_server;
#[cfg(feature = "ros2")]
pub mod priority;
pub mod queue;
#[cfg(feature = "rerun")]
pub mod rerun_log;
#[cfg(feature = "ros2")]
pub mod zenoh_node;

/// Where the Rerun recording goes besides `run.rrd`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum Viewer {
    /// Only the file.
    #[default]
    None,
    /// Also streamed to a viewer listening at this `rerun+http://…/proxy` URL.
    Connect(String),
    /// Also served at this `IP:PORT` (gRPC) for viewers to connect to
    /// (`rerun --connect rerun+http://IP:PORT/proxy`), late ones included.
    Serve(String),
}

/// What the recordings (MCAP, Rerun) keep of a run, as `[output]` says.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Recording {
    /// Every this many steps are recorded (stats and scalars).
    pub every: u64,
    /// Clouds every this much simulated time [Myr] (0: at every recorded step).
    pub clouds_every_myr: f64,
    /// Most points per recorded cloud.
    pub max_points: usize,
}

impl Recording {
    /// The recording `[output]` asks for.
    pub fn of(o: &crate::config::OutputConfig) -> Self {
        Self {
            every: o.record_every,
            clouds_every_myr: o.record_every_myr,
            max_points: o.record_max_points,
        }
    }
}

/// A recorder's clock: which frames it records, and with clouds or not.
#[derive(Clone, Debug)]
pub struct RecordClock {
    every: u64,
    clouds: Option<crate::observe::Cadence>,
    max_points: usize,
}

impl RecordClock {
    /// The clock of `r`.
    pub fn new(r: Recording) -> Self {
        let every = crate::core::units::myr_to_internal(r.clouds_every_myr);
        Self {
            every: r.every.max(1),
            clouds: (r.clouds_every_myr > 0.0).then(|| crate::observe::Cadence::new(every)),
            max_points: r.max_points.max(1),
        }
    }

    /// The cloud budget of the frame of step `step` at time `t` [internal]:
    /// `None` when it is not recorded, `Some(0)` for its stats only.
    pub fn budget(&mut self, step: u64, t: f64) -> Option<usize> {
        if !step.is_multiple_of(self.every) {
            return None;
        }
        let clouds = self.clouds.as_mut().is_none_or(|c| c.due(t));
        Some(if clouds { self.max_points } else { 0 })
    }
}
