//! The live ROS 2 node over Zenoh, compatible with rmw_zenoh (Jazzy).
//!
//! ros2-client's Zenoh backend opens the session and declares the node (its
//! liveliness token and parameter services); the topics are declared here because
//! ros2-client only knows the RIHS01 hash of a few types and would publish the
//! others under a zero hash that rmw_zenoh subscribers never match. Each topic is
//! a Zenoh publisher on `<domain>/<topic>/<dds type>/<RIHS01 hash>`, a liveliness
//! token `@ros2_lv/<domain>/<zid>/<node id>/<entity id>/MP/%/<ns>/<node>/<topic>/
//! <type>/<hash>/<qos>` and, on every sample, the rmw_zenoh attachment (sequence
//! number, source timestamp, source GID).
//!
//! Encoding and sending run on the sender thread of a [`LiveNode`], fed through
//! a queue of two snapshots: a slow network or subscriber drops old
//! frames and never stalls a step.

use super::live::{node_options, LiveError, LiveNode, Transport};
use crate::config::{Config, LiveConfig};
use crate::interfaces::{dds_type_name, type_hash};
use crate::params::Change;
use crate::snapshot::{topic_name, Snapshot, TOPICS};
use ros2_client::zenoh::{Context, ContextOptions, Node};
use ros2_client::{NodeName, NodeOptions};
use sha2::{Digest, Sha256};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use zenoh::Wait;

/// QoS of every publisher in rmw_zenoh's compact form: reliable, volatile, keep last 10.
pub const QOS_RELIABLE_KEEP_LAST_10: &str = "::,10:,:,:,,";

/// Entity ids of the topics start here, far above those ros2-client gives the
/// node's own entities (parameter services), so they never collide.
const FIRST_TOPIC_ENTITY_ID: u64 = 1000;

/// The Zenoh session configuration of a `[live]` section: peer or client mode,
/// its endpoints, multicast scouting off (nothing leaves the configured endpoints).
pub fn zenoh_config(cfg: &LiveConfig) -> Result<zenoh::Config, LiveError> {
    let mut c = zenoh::Config::default();
    let list = |v: &[String]| {
        let quoted: Vec<String> = v.iter().map(|e| format!("\"{e}\"")).collect();
        format!("[{}]", quoted.join(", "))
    };
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| LiveError::Config(format!("{k} = {v}: {e}")))
    };
    set(&mut c, "mode", &format!("\"{}\"", cfg.zenoh_mode.name()))?;
    if cfg.zenoh_mode == crate::config::ZenohMode::Peer {
        set(&mut c, "listen/endpoints", &list(&cfg.zenoh_listen))?;
    }
    set(&mut c, "connect/endpoints", &list(&cfg.zenoh_connect))?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    Ok(c)
}

/// One topic: publisher, liveliness token, GID and sequence number.
struct Topic {
    publisher: zenoh::pubsub::Publisher<'static>,
    _token: zenoh::liveliness::LivelinessToken,
    gid: [u8; 16],
    seq: AtomicU64,
}

impl Topic {
    /// rmw_zenoh's attachment: i64 sequence, i64 source time [ns], then the 16-byte
    /// GID behind its length varint (zenoh-ext serialisation).
    fn attachment(&self) -> Vec<u8> {
        let seq = self.seq.fetch_add(1, Ordering::Relaxed) as i64 + 1;
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as i64);
        let mut a = Vec::with_capacity(33);
        a.extend_from_slice(&seq.to_le_bytes());
        a.extend_from_slice(&now.to_le_bytes());
        a.push(16);
        a.extend_from_slice(&self.gid);
        a
    }

    fn put(&self, payload: Vec<u8>) {
        if let Err(e) = self
            .publisher
            .put(payload)
            .attachment(self.attachment())
            .wait()
        {
            tracing::warn!("zenoh put failed: {e}");
        }
    }
}

fn mangle(name: &str) -> String {
    if name.is_empty() {
        "%".into()
    } else {
        name.replace('/', "%")
    }
}

fn declare(
    node: &Node,
    session: &zenoh::Session,
    cfg: &LiveConfig,
    entity_id: u64,
    topic: &str,
    ros_type: &str,
) -> Result<Topic, LiveError> {
    let err = |reason: String| LiveError::Declare {
        what: format!("{topic} ({ros_type})"),
        reason,
    };
    let hash = type_hash(ros_type).map_err(err)?;
    let dds = dds_type_name(ros_type);
    let key = format!("{}/{}/{dds}/{hash}", cfg.domain_id, topic.trim_matches('/'));
    let publisher = session
        .declare_publisher(key)
        .wait()
        .map_err(|e| err(e.to_string()))?;
    let name = node.name();
    let token_key = format!(
        "@ros2_lv/{}/{}/0/{entity_id}/MP/%/{}/{}/{}/{dds}/{hash}/{QOS_RELIABLE_KEEP_LAST_10}",
        cfg.domain_id,
        session.zid(),
        mangle(name.namespace()),
        mangle(name.base_name()),
        mangle(topic),
    );
    let token = session
        .liveliness()
        .declare_token(token_key.clone())
        .wait()
        .map_err(|e| err(e.to_string()))?;
    let digest = Sha256::digest(token_key.as_bytes());
    let mut gid = [0u8; 16];
    gid.copy_from_slice(&digest[..16]);
    Ok(Topic {
        publisher,
        _token: token,
        gid,
        seq: AtomicU64::new(0),
    })
}

/// Opens the ros2-client Zenoh context of a `[live]` section.
fn open_context(cfg: &LiveConfig) -> Result<Context, LiveError> {
    let zc = zenoh_config(cfg)?;
    Context::with_options(
        ContextOptions::new()
            .domain_id(cfg.domain_id)
            .zenoh_config(zc),
    )
    .map_err(|e| LiveError::Open {
        listen: cfg.zenoh_listen.clone(),
        connect: cfg.zenoh_connect.clone(),
        reason: e.to_string(),
    })
}

/// Republishes raw CDR messages under their recorded topics and types (for
/// `baryon replay`): a node without parameters, topics declared on first use.
pub struct RawPublisher {
    _context: Context,
    node: Node,
    cfg: LiveConfig,
    topics: std::collections::HashMap<String, Topic>,
}

impl RawPublisher {
    /// Opens the session and declares the node.
    pub fn open(cfg: &LiveConfig) -> Result<Self, LiveError> {
        let context = open_context(cfg)?;
        let node_name =
            NodeName::new("/", &cfg.node_name).map_err(|e| LiveError::Config(e.to_string()))?;
        let node = context
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(|e| LiveError::Declare {
                what: format!("node /{}", cfg.node_name),
                reason: e.to_string(),
            })?;
        Ok(Self {
            _context: context,
            node,
            cfg: cfg.clone(),
            topics: Default::default(),
        })
    }

    /// Publishes `payload` (CDR, header included) on `topic` as `ros_type`.
    pub fn publish(
        &mut self,
        topic: &str,
        ros_type: &str,
        payload: Vec<u8>,
    ) -> Result<(), LiveError> {
        if !self.topics.contains_key(topic) {
            let id = FIRST_TOPIC_ENTITY_ID + 1 + self.topics.len() as u64;
            let t = declare(
                &self.node,
                self._context.session(),
                &self.cfg,
                id,
                topic,
                ros_type,
            )?;
            self.topics.insert(topic.to_string(), t);
        }
        self.topics[topic].put(payload);
        Ok(())
    }
}

/// Everything the sender thread owns.
struct Sender {
    _context: Context,
    _node: Node,
    topics: Vec<Topic>,
    cfg: LiveConfig,
}

impl Sender {
    fn open(scene: &Config, commands: mpsc::Sender<Change>) -> Result<Sender, LiveError> {
        let cfg = &scene.live;
        let context = open_context(cfg)?;
        let node_name =
            NodeName::new("/", &cfg.node_name).map_err(|e| LiveError::Config(e.to_string()))?;
        let armed = Arc::new(AtomicBool::new(false));
        let node = context
            .new_node(node_name, node_options(scene, commands, armed.clone()))
            .map_err(|e| LiveError::Declare {
                what: format!("node /{}", cfg.node_name),
                reason: e.to_string(),
            })?;
        armed.store(true, Ordering::Release);
        let session = context.session();
        let topics = TOPICS
            .iter()
            .enumerate()
            .map(|(k, (_, name, ty))| {
                let topic = topic_name(&cfg.topic_prefix, name);
                declare(
                    &node,
                    session,
                    cfg,
                    FIRST_TOPIC_ENTITY_ID + 1 + k as u64,
                    &topic,
                    ty,
                )
            })
            .collect::<Result<Vec<Topic>, LiveError>>()?;
        Ok(Sender {
            _context: context,
            _node: node,
            topics,
            cfg: cfg.clone(),
        })
    }
}

impl Transport for Sender {
    fn spin(&self) {
        if let Some(p) = self._node.parameter_server() {
            p.spin_once();
        }
    }

    fn send(&self, s: &Snapshot) {
        let stamp = s.stamp(self.cfg.clock_myr_per_second);
        for (topic, bytes) in self.topics.iter().zip(s.encode(stamp, &self.cfg.frame_id)) {
            topic.put(bytes);
        }
    }
}

/// Opens the Zenoh session, declares the node (with its parameter services) and
/// its topics — errors surface here, at start — and starts the sender thread;
/// accepted parameter changes go to `commands`.
/// Every thread of the node (Zenoh runtime, sender) runs below the simulation
/// ([`super::priority`]).
pub fn start(scene: &Config, commands: mpsc::Sender<Change>) -> Result<LiveNode, LiveError> {
    super::priority::in_background(|| {
        let sender = Sender::open(scene, commands)?;
        Ok(LiveNode::start("baryon-zenoh", sender, &scene.live))
    })
}
