//! What the Zenoh and DDS nodes share: the observer that snapshots a frame and
//! hands it to a sender thread through a [`DropOldest`] queue (a slow network
//! or subscriber drops old frames and never stalls a step), and the ROS 2
//! parameter declarations with baryon's validation.

use super::queue::DropOldest;
use crate::config::{Config, LiveConfig};
use crate::observe::{Frame, Observer};
use crate::params::{self, Change, Value};
use crate::snapshot::Snapshot;
use ros2_client::{NodeOptions, ParameterValue};
use std::sync::atomic::{AtomicBool, Ordering};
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

/// A ROS parameter value as a baryon one (`None` for types baryon never takes).
fn from_ros(v: &ParameterValue) -> Option<Value> {
    match v {
        ParameterValue::Double(x) => Some(Value::Double(*x)),
        ParameterValue::Integer(i) => Some(Value::Integer(*i)),
        ParameterValue::Boolean(b) => Some(Value::Bool(*b)),
        _ => None,
    }
}

fn to_ros(v: Value) -> ParameterValue {
    match v {
        Value::Double(x) => ParameterValue::Double(x),
        Value::Integer(i) => ParameterValue::Integer(i),
        Value::Bool(b) => ParameterValue::Boolean(b),
    }
}

/// Node options: rosout off, parameter services on, every run-time parameter
/// declared with its current value; the validator refuses a change with baryon's
/// reason, the set action queues it for the runner (applied between steps).
/// ros2-client runs both on the declared values too, while the node is built:
/// until `armed` is set they accept those without queueing anything. Each
/// change refused also goes to `warnings` as a line (for the node's `/rosout`).
pub fn node_options(
    scene: &Config,
    commands: mpsc::Sender<Change>,
    armed: Arc<AtomicBool>,
    warnings: Option<mpsc::Sender<(u8, String)>>,
) -> NodeOptions {
    let mut o = NodeOptions::new().enable_rosout(false);
    for (name, v) in params::declared_values(scene) {
        o = o.declare_parameter(name, to_ros(v));
    }
    let check = {
        let cfg = scene.clone();
        let armed = armed.clone();
        move |name: &str, v: &ParameterValue| -> Result<Option<Value>, String> {
            if !armed.load(Ordering::Acquire) {
                return Ok(None);
            }
            let value =
                from_ros(v).ok_or_else(|| format!("{name}: unsupported parameter type {v:?}"))?;
            params::validate(&cfg, name, value).map(Some)
        }
    };
    let warnings = std::sync::Mutex::new(warnings);
    let validate = {
        let check = check.clone();
        move |name: &str, v: &ParameterValue| -> Result<Option<Value>, String> {
            let checked = check(name, v);
            if let (Err(why), Ok(w)) = (&checked, warnings.lock()) {
                if let Some(w) = w.as_ref() {
                    let shown = from_ros(v).map_or_else(|| format!("{v:?}"), |x| x.to_string());
                    let _ = w.send((
                        LOG_WARN,
                        format!("parameter change {name} = {shown} refused: {why}"),
                    ));
                }
            }
            checked
        }
    };
    let commands = std::sync::Mutex::new(commands);
    let action = move |name: &str, v: &ParameterValue| -> Result<(), String> {
        let Some(value) = check(name, v)? else {
            return Ok(());
        };
        commands
            .lock()
            .map_err(|_| "the run has ended".to_string())?
            .send(Change {
                name: name.to_string(),
                value,
            })
            .map_err(|_| "the run has ended".to_string())
    };
    o.parameter_validator(Box::new(move |n, v| validate(n, v).map(|_| ())))
        .parameter_set_action(Box::new(action))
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
