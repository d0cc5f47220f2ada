//! The MCAP recording (`run.mcap`): the published topics in rosbag2's ros2
//! profile — `ros2msg` schemas with their dependencies concatenated, `cdr`
//! message encoding, zstd chunks, rosbag2's channel metadata (offered QoS,
//! type hash), and a summary with statistics. Foxglove, `ros2 bag`, rosbags,
//! mcap-ros2-support and Rerun's MCAP importer read it.
//!
//! Encoding and zstd compression run on a writer thread fed by a bounded
//! channel: a recording must be complete, so a slow disk slows the run (back
//! pressure) rather than losing messages.

use crate::interfaces::messages::{RosMessage, StringMsg};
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
    channels: BTreeMap<&'static str, u16>,
    sequence: u32,
    last_time: u64,
    /// Wall-clock time of the recording's start [ns since the Unix epoch]: the
    /// log times are this plus the simulated time at the clock scale.
    epoch_ns: u64,
    clock_myr_per_second: f64,
    frame_id: String,
}

/// What the writer thread is asked to write.
enum Job {
    Snapshot(std::sync::Arc<Snapshot>),
    Parameter(String),
    /// Close the open chunk and flush the file (at a checkpoint).
    Flush,
}

/// Records the run to MCAP, as an observer.
pub struct McapRecorder {
    jobs: Option<std::sync::mpsc::SyncSender<Job>>,
    worker: Option<std::thread::JoinHandle<std::io::Result<()>>>,
    clock: super::RecordClock,
}

fn to_io(e: mcap::McapError) -> std::io::Error {
    std::io::Error::other(e.to_string())
}

/// The topics recorded: short key, full topic name, message type.
pub fn recorded_topics(prefix: &str) -> Vec<(&'static str, String, &'static str)> {
    TOPICS
        .iter()
        .map(|&(key, name, ty)| (key, topic_name(prefix, name), ty))
        .chain([(
            "parameter_changes",
            format!("{prefix}/parameter_changes"),
            StringMsg::TYPE,
        )])
        .collect()
}

impl McapRecorder {
    /// Creates `path`, declares the schemas and channels, and starts the writer
    /// thread; `recording` says which steps are recorded, and with clouds.
    pub fn create(
        path: &Path,
        recording: super::Recording,
        live: &crate::config::LiveConfig,
    ) -> std::io::Result<Self> {
        let mut w = McapWriter::create(path, live)?;
        let (tx, rx) = std::sync::mpsc::sync_channel::<Job>(4);
        let worker = std::thread::Builder::new()
            .name("baryon-mcap".into())
            .spawn(move || {
                for job in rx {
                    match job {
                        Job::Snapshot(s) => w.record(&s)?,
                        Job::Parameter(text) => w.parameter(&text)?,
                        Job::Flush => w.flush()?,
                    }
                }
                w.finish()
            })?;
        Ok(Self {
            jobs: Some(tx),
            worker: Some(worker),
            clock: super::RecordClock::new(recording),
        })
    }

    /// Hands a job to the writer thread; if it has stopped, returns its error.
    fn send(&mut self, job: Job) -> std::io::Result<()> {
        let sent = self.jobs.as_ref().is_some_and(|t| t.send(job).is_ok());
        if sent {
            Ok(())
        } else {
            self.jobs = None;
            match self.worker.take().map(|w| w.join()) {
                Some(Ok(Err(e))) => Err(e),
                _ => Err(std::io::Error::other("the MCAP writer thread has stopped")),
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
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("baryon ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(4 << 20))
            .create(file)
            .map_err(to_io)?;
        let mut schemas: BTreeMap<&'static str, u16> = BTreeMap::new();
        let mut channels = BTreeMap::new();
        for (key, topic, ty) in recorded_topics(&live.topic_prefix) {
            let sid = match schemas.get(ty) {
                Some(&id) => id,
                None => {
                    let text = mcap_schema(ty).map_err(std::io::Error::other)?;
                    let id = w
                        .add_schema(ty, "ros2msg", text.as_bytes())
                        .map_err(to_io)?;
                    schemas.insert(ty, id);
                    id
                }
            };
            let mut meta = BTreeMap::new();
            meta.insert("offered_qos_profiles".to_string(), OFFERED_QOS.to_string());
            meta.insert(
                "topic_type_hash".to_string(),
                type_hash(ty).map_err(std::io::Error::other)?,
            );
            let cid = w.add_channel(sid, &topic, "cdr", &meta).map_err(to_io)?;
            channels.insert(key, cid);
        }
        Ok(Self {
            writer: Some(w),
            channels,
            sequence: 0,
            last_time: 0,
            epoch_ns: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos() as u64),
            clock_myr_per_second: live.clock_myr_per_second,
            frame_id: live.frame_id.clone(),
        })
    }

    fn write(&mut self, key: &'static str, log_time: u64, data: &[u8]) -> std::io::Result<()> {
        let cid = self.channels[key];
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

    /// Writes one snapshot. Its log and publish times are on a real clock, as
    /// rosbag2 writes them: the wall-clock start of the recording plus the
    /// simulated time at the clock scale [ns]; the messages keep the sim time.
    fn record(&mut self, s: &Snapshot) -> std::io::Result<()> {
        let stamp = s.stamp(self.clock_myr_per_second);
        let t = self.epoch_ns + stamp.sec as u64 * 1_000_000_000 + stamp.nanosec as u64;
        self.last_time = t;
        for ((key, _, _), bytes) in TOPICS.iter().zip(s.encode(stamp, &self.frame_id)) {
            // A stats-only snapshot has no cloud bytes: nothing is recorded for them.
            if !bytes.is_empty() {
                self.write(key, t, &bytes)?;
            }
        }
        Ok(())
    }
}

impl McapWriter {
    /// Records a parameter change at the time of the last snapshot.
    fn parameter(&mut self, text: &str) -> std::io::Result<()> {
        let msg = StringMsg { data: text.into() };
        self.write("parameter_changes", self.last_time, &msg.to_cdr())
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
            self.send(Job::Snapshot(frame.snapshot(budget)))?;
        }
        Ok(())
    }

    fn on_parameter(&mut self, c: &crate::params::Change) -> std::io::Result<()> {
        self.send(Job::Parameter(format!("{}={}", c.name, c.value)))
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.send(Job::Flush)
    }

    fn finish(&mut self) -> std::io::Result<()> {
        self.jobs = None;
        match self.worker.take().map(|w| w.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(std::io::Error::other("the MCAP writer thread panicked")),
            None => Ok(()),
        }
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        let _ = Observer::finish(self);
    }
}
