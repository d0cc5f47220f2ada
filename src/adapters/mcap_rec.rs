//! The MCAP recording (`run.mcap`): the published topics in rosbag2's ros2
//! profile — `ros2msg` schemas with their dependencies concatenated, `cdr`
//! message encoding, zstd chunks, rosbag2's channel metadata (offered QoS,
//! type hash), and a summary with statistics. Foxglove, `ros2 bag`, rosbags,
//! mcap-ros2-support and Rerun's MCAP importer read it.
//!
//! Encoding and zstd compression run on a writer thread fed by a bounded
//! channel: a recording must be complete, so a slow disk slows the run (back
//! pressure) rather than losing messages.

use crate::interfaces::messages::RosMessage;
use crate::interfaces::{mcap_schema, type_hash};
use crate::observe::{Frame, Observer};
use crate::snapshot::{topic_name, Snapshot, TOPICS};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// rosbag2's YAML for a reliable, volatile, keep-last publisher.
const OFFERED_QOS: &str = "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false";

/// The MCAP file being written (owned by the writer thread).
struct McapWriter {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    /// Schema ids by message type.
    schemas: BTreeMap<&'static str, u16>,
    /// Channel ids by (source, topic key): a source is one variant of a
    /// branched run (0, the run itself, on the scene's topics).
    channels: BTreeMap<(usize, &'static str), u16>,
    sequence: u32,
    /// Log time of each source's last snapshot [ns].
    last_time: BTreeMap<usize, u64>,
    /// Each source's node, by its full name.
    nodes: BTreeMap<usize, String>,
    /// The run-wide channels (`/parameter_events`, `<prefix>/comparison`)
    /// by topic, declared on their first message.
    run_channels: BTreeMap<String, u16>,
    /// Wall-clock time of the recording's start [ns since the Unix epoch]: the
    /// log times are this plus the simulated time at the clock scale.
    epoch_ns: u64,
    clock_myr_per_second: f64,
    frame_id: String,
    /// The run's topic prefix (of `<prefix>/comparison`).
    prefix: String,
}

/// What the writer thread is asked to write.
enum Job {
    /// Declare the channels of a source under a topic prefix (`/baryon`,
    /// `/baryon/<variant>`), its node's full name; `clock`: also `/clock`
    /// (one source has it).
    Source(usize, String, String, bool),
    Snapshot(usize, std::sync::Arc<Snapshot>),
    /// A parameter change of a source, at the time of its last snapshot.
    Parameter(usize, crate::params::Change),
    /// A `baryon_msgs/msg/BranchComparison` (CDR) at a simulated time [Myr].
    Comparison(f64, Vec<u8>),
    /// Close the open chunk and flush the file (at a checkpoint).
    Flush,
}

/// The writer thread of one MCAP file and the way to it, shared by the
/// recorders of every variant of a run; the last recorder to finish closes it.
struct Shared {
    jobs: std::sync::mpsc::SyncSender<Job>,
    worker: std::sync::Mutex<Option<std::thread::JoinHandle<std::io::Result<()>>>>,
}

/// One MCAP file of a run (`run.mcap`), from which each variant's recorder is made.
pub struct McapRecording {
    shared: std::sync::Weak<Shared>,
    first: Option<std::sync::Arc<Shared>>,
    sources: usize,
    live: crate::config::LiveConfig,
}

/// Records one run (or one variant of a branched run) to MCAP, as an observer.
pub struct McapRecorder {
    shared: Option<std::sync::Arc<Shared>>,
    source: usize,
    clock: super::RecordClock,
}

fn to_io(e: mcap::McapError) -> std::io::Error {
    std::io::Error::other(e.to_string())
}

/// The topics recorded under `prefix`: short key, full topic name, message
/// type (`/clock` only when `clock`).
pub fn recorded_topics(prefix: &str, clock: bool) -> Vec<(&'static str, String, &'static str)> {
    TOPICS
        .iter()
        .filter(|(key, _, _)| clock || *key != "clock")
        .map(|&(key, name, ty)| (key, topic_name(prefix, name), ty))
        .collect()
}

impl McapRecording {
    /// Creates `path` and starts its writer thread.
    pub fn create(path: &Path, live: &crate::config::LiveConfig) -> std::io::Result<Self> {
        let mut w = McapWriter::create(path, live)?;
        let (tx, rx) = std::sync::mpsc::sync_channel::<Job>(4);
        let worker = std::thread::Builder::new()
            .name("baryon-mcap".into())
            .spawn(move || {
                for job in rx {
                    match job {
                        Job::Source(k, prefix, node, clock) => w.source(k, &prefix, node, clock)?,
                        Job::Snapshot(k, s) => w.record(k, &s)?,
                        Job::Parameter(k, change) => w.parameter(k, &change)?,
                        Job::Comparison(t, cdr) => w.comparison(t, &cdr)?,
                        Job::Flush => w.flush()?,
                    }
                }
                w.finish()
            })?;
        let shared = std::sync::Arc::new(Shared {
            jobs: tx,
            worker: std::sync::Mutex::new(Some(worker)),
        });
        Ok(Self {
            shared: std::sync::Arc::downgrade(&shared),
            first: Some(shared),
            sources: 0,
            live: live.clone(),
        })
    }

    /// Records a `baryon_msgs/msg/BranchComparison` (CDR) of simulated time
    /// `t_myr` on `<prefix>/comparison` (nothing once the file is closed).
    pub fn comparison(&self, t_myr: f64, cdr: Vec<u8>) -> std::io::Result<()> {
        if let Some(s) = self.shared.upgrade() {
            s.jobs
                .send(Job::Comparison(t_myr, cdr))
                .map_err(|_| std::io::Error::other("the MCAP writer thread has stopped"))?;
        }
        Ok(())
    }

    /// The recorder of the run itself (`variant` `None`: the scene's topics
    /// and `/clock`) or of one variant (its topics under `<prefix>/<variant>`);
    /// `recording` says which steps it records, and with clouds. Fails once
    /// every recorder made before has finished (the file is closed).
    pub fn recorder(
        &mut self,
        variant: Option<&str>,
        recording: super::Recording,
    ) -> std::io::Result<McapRecorder> {
        let shared = match self.first.take() {
            Some(s) => s,
            None => self
                .shared
                .upgrade()
                .ok_or_else(|| std::io::Error::other("the MCAP recording is closed"))?,
        };
        let source = self.sources;
        self.sources += 1;
        let (ns, name, prefix) = self.live.node_of(variant);
        let node = format!("{}/{name}", ns.trim_end_matches('/'));
        let mut r = McapRecorder {
            shared: Some(shared),
            source,
            clock: super::RecordClock::new(recording),
        };
        r.send(Job::Source(source, prefix, node, variant.is_none()))?;
        Ok(r)
    }
}

impl McapRecorder {
    /// Creates `path` with the one recorder of a run; `recording` says which
    /// steps are recorded, and with clouds.
    pub fn create(
        path: &Path,
        recording: super::Recording,
        live: &crate::config::LiveConfig,
    ) -> std::io::Result<Self> {
        McapRecording::create(path, live)?.recorder(None, recording)
    }

    /// Hands a job to the writer thread; if it has stopped, returns its error.
    fn send(&mut self, job: Job) -> std::io::Result<()> {
        let sent = self
            .shared
            .as_ref()
            .is_some_and(|s| s.jobs.send(job).is_ok());
        if sent {
            Ok(())
        } else {
            match self
                .shared
                .take()
                .and_then(|s| s.worker.lock().ok()?.take())
            {
                Some(w) => match w.join() {
                    Ok(Err(e)) => Err(e),
                    _ => Err(std::io::Error::other("the MCAP writer thread has stopped")),
                },
                None => Err(std::io::Error::other("the MCAP writer thread has stopped")),
            }
        }
    }
}

impl McapWriter {
    /// Ends the current chunk and writes it out, so that a crash after this
    /// loses nothing recorded before.
    fn flush(&mut self) -> std::io::Result<()> {
        if let Some(w) = &mut self.writer {
            w.flush().map_err(std::io::Error::other)?;
        }
        Ok(())
    }

    fn create(path: &Path, live: &crate::config::LiveConfig) -> std::io::Result<Self> {
        let file = BufWriter::new(File::create(path)?);
        let w = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("baryon ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(4 << 20))
            .create(file)
            .map_err(to_io)?;
        Ok(Self {
            writer: Some(w),
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            sequence: 0,
            last_time: BTreeMap::new(),
            nodes: BTreeMap::new(),
            run_channels: BTreeMap::new(),
            epoch_ns: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos() as u64),
            clock_myr_per_second: live.clock_myr_per_second,
            frame_id: live.frame_id.clone(),
            prefix: live.prefix(),
        })
    }

    /// Declares the schema of `ty` (once) and a channel `topic` of it, with
    /// rosbag2's metadata; returns the channel id.
    fn channel(&mut self, topic: &str, ty: &'static str) -> std::io::Result<u16> {
        let w = self.writer.as_mut().expect("writer open");
        let sid = match self.schemas.get(ty) {
            Some(&id) => id,
            None => {
                let text = mcap_schema(ty).map_err(std::io::Error::other)?;
                let id = w
                    .add_schema(ty, "ros2msg", text.as_bytes())
                    .map_err(to_io)?;
                self.schemas.insert(ty, id);
                id
            }
        };
        let mut meta = BTreeMap::new();
        meta.insert("offered_qos_profiles".to_string(), OFFERED_QOS.to_string());
        meta.insert(
            "topic_type_hash".to_string(),
            type_hash(ty).map_err(std::io::Error::other)?,
        );
        w.add_channel(sid, topic, "cdr", &meta).map_err(to_io)
    }

    /// The channel of a run-wide `topic` of type `ty`, declared the first time.
    fn run_channel(&mut self, topic: &str, ty: &'static str) -> std::io::Result<u16> {
        if let Some(&c) = self.run_channels.get(topic) {
            return Ok(c);
        }
        let c = self.channel(topic, ty)?;
        self.run_channels.insert(topic.to_string(), c);
        Ok(c)
    }

    /// Declares the channels of source `k` under `prefix`.
    fn source(&mut self, k: usize, prefix: &str, node: String, clock: bool) -> std::io::Result<()> {
        self.nodes.insert(k, node);
        for (key, topic, ty) in recorded_topics(prefix, clock) {
            let cid = self.channel(&topic, ty)?;
            self.channels.insert((k, key), cid);
        }
        Ok(())
    }

    /// Records a comparison of the variants at simulated time `t_myr`.
    fn comparison(&mut self, t_myr: f64, cdr: &[u8]) -> std::io::Result<()> {
        use crate::interfaces::messages::BranchComparison;
        let topic = format!("{}/comparison", self.prefix);
        let cid = self.run_channel(&topic, BranchComparison::TYPE)?;
        let t = self.epoch_ns + (t_myr / self.clock_myr_per_second * 1e9) as u64;
        self.put(cid, t, cdr)
    }

    fn write(
        &mut self,
        k: usize,
        key: &'static str,
        log_time: u64,
        data: &[u8],
    ) -> std::io::Result<()> {
        // A source without the channel (a variant's /clock) records nothing there.
        let Some(&cid) = self.channels.get(&(k, key)) else {
            return Ok(());
        };
        self.put(cid, log_time, data)
    }

    /// Writes one message on channel `cid` logged (and published) at `log_time` [ns].
    fn put(&mut self, cid: u16, log_time: u64, data: &[u8]) -> std::io::Result<()> {
        self.sequence += 1;
        let w = self.writer.as_mut().expect("writer open");
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: cid,
                sequence: self.sequence,
                log_time,
                publish_time: log_time,
            },
            data,
        )
        .map_err(to_io)
    }

    /// Writes one snapshot of source `k`. Its log and publish times are on a
    /// real clock, as rosbag2 writes them: the wall-clock start of the
    /// recording plus the simulated time at the clock scale [ns]; the
    /// messages keep the sim time.
    fn record(&mut self, k: usize, s: &Snapshot) -> std::io::Result<()> {
        let stamp = s.stamp(self.clock_myr_per_second);
        let t = self.epoch_ns + stamp.sec as u64 * 1_000_000_000 + stamp.nanosec as u64;
        self.last_time.insert(k, t);
        for ((key, _, _), bytes) in TOPICS.iter().zip(s.encode(stamp, &self.frame_id)) {
            // A stats-only snapshot has no cloud bytes: nothing is recorded for them.
            if !bytes.is_empty() {
                self.write(k, key, t, &bytes)?;
            }
        }
        Ok(())
    }

    /// Records a parameter change of source `k` on `/parameter_events`, as
    /// the node publishes it live (an `rcl_interfaces/msg/ParameterEvent`
    /// naming the node), at the time of the source's last snapshot.
    fn parameter(&mut self, k: usize, c: &crate::params::Change) -> std::io::Result<()> {
        use crate::interfaces::messages::{Parameter, ParameterEvent, ParameterValue, Time};
        use crate::params::Value;
        let cid = self.run_channel("/parameter_events", ParameterEvent::TYPE)?;
        let mut value = ParameterValue::default();
        match c.value {
            Value::Bool(b) => (value.kind, value.bool_value) = (1, b),
            Value::Integer(i) => (value.kind, value.integer_value) = (2, i),
            Value::Double(x) => (value.kind, value.double_value) = (3, x),
        }
        let t = self.last_time.get(&k).copied().unwrap_or(self.epoch_ns);
        let since = t.saturating_sub(self.epoch_ns);
        let msg = ParameterEvent {
            stamp: Time {
                sec: (since / 1_000_000_000) as i32,
                nanosec: (since % 1_000_000_000) as u32,
            },
            node: self.nodes.get(&k).cloned().unwrap_or_default(),
            changed_parameters: vec![Parameter {
                name: c.name.clone(),
                value,
            }],
            ..Default::default()
        };
        self.put(cid, t, &msg.to_cdr())
    }

    /// Writes the summary and closes the file.
    fn finish(&mut self) -> std::io::Result<()> {
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(to_io)?;
        }
        Ok(())
    }
}

impl Observer for McapRecorder {
    fn name(&self) -> &str {
        "run.mcap"
    }

    fn on_frame(&mut self, frame: &Frame) -> std::io::Result<()> {
        if let Some(budget) = self.clock.budget(frame.report.step, frame.report.time) {
            let job = Job::Snapshot(self.source, frame.snapshot(budget));
            self.send(job)?;
        }
        Ok(())
    }

    fn on_parameter(&mut self, c: &crate::params::Change) -> std::io::Result<()> {
        self.send(Job::Parameter(self.source, c.clone()))
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.send(Job::Flush)
    }

    fn finish(&mut self) -> std::io::Result<()> {
        // The last recorder of the file closes it: its thread ends when the
        // last sender is gone, then its result is this recorder's.
        let Some(shared) = self.shared.take() else {
            return Ok(());
        };
        let Ok(shared) = std::sync::Arc::try_unwrap(shared) else {
            return Ok(());
        };
        let Shared { jobs, worker } = shared;
        drop(jobs);
        match worker.into_inner().ok().flatten().map(|w| w.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(std::io::Error::other("the MCAP writer thread panicked")),
            None => Ok(()),
        }
    }

    fn shared(&self) -> bool {
        true
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        let _ = Observer::finish(self);
    }
}
