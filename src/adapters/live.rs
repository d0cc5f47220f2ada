//! What the Zenoh and DDS nodes share: the observer that snapshots a frame and
//! hands it to a sender thread through a [`DropOldest`] queue (a slow network
//! or subscriber drops old frames and never stalls a step), and the node
//! options.

use super::queue::DropOldest;
use crate::config::LiveConfig;
use crate::observe::{Frame, Observer};
use crate::params::{Change, Value};
use crate::snapshot::Snapshot;
use ros2_client::NodeOptions;
use std::sync::mpsc;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// Why the live node could not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The Zenoh configuration was refused.
    #[error("zenoh configuration: {0}")]
    Config(String),
    /// The session could not be opened (e.g. the listen port is taken).
    #[error("cannot open the zenoh session (listen {listen:?}, connect {connect:?}): {reason}; set live.zenoh_listen to a free endpoint or live.enabled = false")]
    Open {
        /// Listen endpoints.
        listen: Vec<String>,
        /// Connect endpoints.
        connect: Vec<String>,
        /// What zenoh said.
        reason: String,
    },
    /// A publisher or token could not be declared.
    #[error("declaring {what}: {reason}")]
    Declare {
        /// Which entity.
        what: String,
        /// What zenoh said.
        reason: String,
    },
}

/// A middleware that publishes snapshots from the sender thread.
pub trait Transport: Send + 'static {
    /// Answers pending requests (parameter services); called between sends.
    fn spin(&self);
    /// Encodes and publishes one snapshot.
    fn send(&self, s: &Snapshot);
}

/// Node options: rosout as asked, ros2-client's own parameter services off
/// (baryon serves them, [`super::param_server`], with its descriptors).
pub fn node_options(rosout: bool) -> NodeOptions {
    NodeOptions::new()
        .enable_rosout(rosout)
        .start_parameter_services(false)
}

/// A live node as an observer of the run.
pub struct LiveNode {
    queue: Arc<DropOldest<Arc<Snapshot>>>,
    worker: Option<JoinHandle<()>>,
    cfg: LiveConfig,
    /// Publication slot (⌊t / publish_every_myr⌋) of the last frame published.
    last_slot: Option<i64>,
    /// Lines for the node's `/rosout`: (level, text), levels as rcl_interfaces/msg/Log's.
    log: Option<mpsc::Sender<(u8, String)>>,
}

/// `/rosout` levels (rcl_interfaces/msg/Log).
pub const LOG_INFO: u8 = 20;
/// Warning level.
pub const LOG_WARN: u8 = 30;
/// Error level.
pub const LOG_ERROR: u8 = 40;

impl LiveNode {
    /// Starts the sender thread `name` around an opened transport.
    pub fn start(name: &str, transport: impl Transport, cfg: &LiveConfig) -> LiveNode {
        let queue: Arc<DropOldest<Arc<Snapshot>>> = Arc::new(DropOldest::new(2));
        let q = queue.clone();
        let worker = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || {
                loop {
                    transport.spin();
                    match q.pop(Duration::from_millis(10)) {
                        Some(s) => transport.send(&s),
                        None if q.is_closed() => break,
                        None => {}
                    }
                }
                // What was logged as the run ended still goes out.
                transport.spin();
            })
            .expect("spawn a sender thread");
        LiveNode {
            queue,
            worker: Some(worker),
            cfg: cfg.clone(),
            last_slot: None,
            log: None,
        }
    }

    /// Tells the node's `/rosout` how the run ended, through `log`.
    pub fn with_log(mut self, log: mpsc::Sender<(u8, String)>) -> Self {
        self.log = Some(log);
        self
    }

    /// Snapshots dropped because the sender fell behind.
    pub fn dropped(&self) -> u64 {
        self.queue.dropped()
    }
}

impl Observer for LiveNode {
    fn name(&self) -> &str {
        "the live node"
    }

    fn on_frame(&mut self, frame: &Frame) -> std::io::Result<()> {
        let due = if self.cfg.publish_every_myr > 0.0 {
            // The first frame in each interval of publish_every_myr of simulated time.
            let t = crate::core::units::internal_to_myr(frame.report.time);
            let slot = (t / self.cfg.publish_every_myr).floor() as i64;
            let new = self.last_slot != Some(slot);
            self.last_slot = Some(slot);
            new
        } else {
            frame.report.step.is_multiple_of(self.cfg.publish_every)
        };
        if due {
            self.queue.push(frame.snapshot(self.cfg.cloud_max_points));
        }
        Ok(())
    }

    fn on_parameter(&mut self, c: &Change) -> std::io::Result<()> {
        match (c.name.as_str(), c.value) {
            ("live.publish_every", Value::Integer(k)) => self.cfg.publish_every = k.max(1) as u64,
            ("live.cloud_max_points", Value::Integer(k)) => {
                self.cfg.cloud_max_points = k.max(1) as usize
            }
            _ => {}
        }
        Ok(())
    }

    fn finish(&mut self) -> std::io::Result<()> {
        self.queue.close();
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
        Ok(())
    }

    fn on_end(&mut self, error: Option<&std::io::Error>) {
        if let Some(log) = &self.log {
            let line = match error {
                Some(e) => (LOG_ERROR, format!("the run stopped: {e}")),
                None => (LOG_INFO, "the run ended".to_string()),
            };
            let _ = log.send(line);
        }
    }

    fn shared(&self) -> bool {
        true
    }
}

impl Drop for LiveNode {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}
