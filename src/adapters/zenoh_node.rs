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

use super::live::{LiveError, LiveNode, Transport};
use super::param_server::{Middleware, Serve};
use super::param_server::{ParamServices, Params};
use crate::config::{Config, LiveConfig};
use crate::interfaces::messages::{BranchRequest, BranchResponse, RosMessage};
use crate::interfaces::{dds_type_name, type_hash};
use crate::params::Change;
use crate::snapshot::{topic_name, Snapshot, TOPICS};
use ros2_client::parameters::raw;
use ros2_client::zenoh::{Context, ContextOptions, Node};
use ros2_client::{Message, Name, RmwRequestId, ServiceTypeName};
use ros2_client::{NodeName, NodeOptions};
use sha2::{Digest, Sha256};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use zenoh::Wait;

/// QoS of every publisher in rmw_zenoh's compact form: reliable, volatile, keep last 10.
pub const QOS_RELIABLE_KEEP_LAST_10: &str = "::,10:,:,:,,";

/// Entity ids of the topics start here, far above those ros2-client gives the
/// node's own entities (parameter services), so they never collide.
const FIRST_TOPIC_ENTITY_ID: u64 = 1000;

/// The configuration file of the session: `live.zenoh_config`, else
/// `ZENOH_SESSION_CONFIG_URI` (as rmw_zenoh reads it).
fn config_file(cfg: &LiveConfig) -> Option<String> {
    cfg.zenoh_config.clone().or_else(|| {
        std::env::var("ZENOH_SESSION_CONFIG_URI")
            .ok()
            .filter(|s| !s.trim().is_empty())
    })
}

/// The Zenoh session configuration of a `[live]` section: a standard JSON5
/// file when one is given ([`config_file`]; multicast scouting off unless it
/// mentions it), else peer or client mode on its endpoints with multicast
/// scouting off (nothing leaves the configured endpoints); then the
/// `key=value;...` entries of `ZENOH_CONFIG_OVERRIDE`, as rmw_zenoh applies them.
pub fn zenoh_config(cfg: &LiveConfig) -> Result<zenoh::Config, LiveError> {
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| LiveError::Config(format!("{k} = {v}: {e}")))
    };
    let mut c = match config_file(cfg) {
        Some(path) => {
            let text = std::fs::read_to_string(&path).map_err(|e| {
                LiveError::Config(format!("reading the Zenoh configuration {path}: {e}"))
            })?;
            let mut c = zenoh::Config::from_json5(&text)
                .map_err(|e| LiveError::Config(format!("the Zenoh configuration {path}: {e}")))?;
            if !text.contains("multicast") {
                set(&mut c, "scouting/multicast/enabled", "false")?;
            }
            c
        }
        None => {
            let mut c = zenoh::Config::default();
            let list = |v: &[String]| {
                let quoted: Vec<String> = v.iter().map(|e| format!("\"{e}\"")).collect();
                format!("[{}]", quoted.join(", "))
            };
            set(&mut c, "mode", &format!("\"{}\"", cfg.zenoh_mode.name()))?;
            if cfg.zenoh_mode == crate::config::ZenohMode::Peer {
                set(&mut c, "listen/endpoints", &list(&cfg.zenoh_listen))?;
            }
            set(&mut c, "connect/endpoints", &list(&cfg.zenoh_connect))?;
            set(&mut c, "scouting/multicast/enabled", "false")?;
            c
        }
    };
    if let Ok(overrides) = std::env::var("ZENOH_CONFIG_OVERRIDE") {
        for entry in overrides
            .split(';')
            .map(str::trim)
            .filter(|e| !e.is_empty())
        {
            let (k, v) = entry.split_once('=').ok_or_else(|| {
                LiveError::Config(format!("ZENOH_CONFIG_OVERRIDE: `{entry}` is not key=value"))
            })?;
            set(&mut c, k.trim(), v.trim())?;
        }
    }
    Ok(c)
}

/// Whether something already listens on the TCP endpoint `tcp/HOST:PORT`
/// (a connection is accepted within 300 ms).
fn listened(endpoint: &str) -> bool {
    use std::net::ToSocketAddrs;
    let Some(addr) = endpoint.strip_prefix("tcp/") else {
        return false;
    };
    let addr = addr.split('#').next().unwrap_or(addr);
    addr.to_socket_addrs()
        .ok()
        .and_then(|mut a| a.next())
        .is_some_and(|a| {
            std::net::TcpStream::connect_timeout(&a, std::time::Duration::from_millis(300)).is_ok()
        })
}

/// The `[live]` section as the session opens it: a peer whose first listen
/// endpoint is already taken — by a router (`rmw_zenohd` binds
/// tcp/127.0.0.1:7447, the default) or another node — does as an rmw_zenoh
/// node does: it connects to that endpoint and listens on a free port of
/// the same host. Returns the note saying so, if it did.
pub fn joined(cfg: &LiveConfig) -> (LiveConfig, Option<String>) {
    let first = cfg.zenoh_listen.first().cloned();
    if config_file(cfg).is_some() {
        return (cfg.clone(), None);
    }
    match first {
        Some(e) if cfg.zenoh_mode == crate::config::ZenohMode::Peer && listened(&e) => {
            let host = e
                .strip_prefix("tcp/")
                .and_then(|a| a.rsplit_once(':'))
                .map_or("127.0.0.1", |(h, _)| h);
            let mut c = cfg.clone();
            c.zenoh_listen = vec![format!("tcp/{host}:0")];
            c.zenoh_connect.insert(0, e.clone());
            let note = format!(
                "live: a Zenoh router or node already listens on {e}: connected to it as a peer (as rmw_zenoh nodes do), listening on a free port of {host}"
            );
            (c, Some(note))
        }
        _ => (cfg.clone(), None),
    }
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

/// Declares the liveliness token rmw_zenoh gives an entity of `node` (kind
/// `MP` publisher, `SS` service server) named `name`, of DDS type `dds` with
/// `hash`; returns it with its key (a publisher's GID is the key's digest).
#[allow(clippy::too_many_arguments)]
fn entity_token(
    session: &zenoh::Session,
    cfg: &LiveConfig,
    node: &Node,
    node_id: u64,
    entity_id: u64,
    kind: &str,
    name: &str,
    dds: &str,
    hash: &str,
) -> zenoh::Result<(zenoh::liveliness::LivelinessToken, String)> {
    let n = node.name();
    let key = format!(
        "@ros2_lv/{}/{}/{node_id}/{entity_id}/{kind}/%/{}/{}/{}/{dds}/{hash}/{QOS_RELIABLE_KEEP_LAST_10}",
        cfg.domain_id,
        session.zid(),
        mangle(n.namespace()),
        mangle(n.base_name()),
        mangle(name),
    );
    let token = session.liveliness().declare_token(key.clone()).wait()?;
    Ok((token, key))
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
    node_id: u64,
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
    let (token, token_key) = entity_token(
        session, cfg, node, node_id, entity_id, "MP", topic, &dds, &hash,
    )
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

/// Opens the ros2-client Zenoh context of a `[live]` section (as [`joined`] makes it).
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
        let context = open_context(&joined(cfg).0)?;
        let node_name = NodeName::new(&cfg.namespace, &cfg.node_name)
            .map_err(|e| LiveError::Config(e.to_string()))?;
        let node = context
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(|e| LiveError::Declare {
                what: format!("node {}", cfg.node_fqn()),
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
                0,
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

/// A branch request from the live service: the variants asked for, and
/// where the run sends its answer once it has forked (between two steps).
pub type BranchCall = (BranchRequest, mpsc::Sender<BranchResponse>);

/// One call of the branch service waiting for the run's answer.
struct PendingCall {
    query: zenoh::query::Query,
    attachment: Vec<u8>,
    answer: mpsc::Receiver<BranchResponse>,
}

/// The run's `<node>/branch` service (`baryon_msgs/srv/Branch`), served the
/// way rmw_zenoh serves one: a complete queryable on the service's key with
/// its RIHS01 hash and a liveliness token; each request goes to the run and
/// its reply, when the run has answered, echoes the request's sequence
/// number and client GID.
struct BranchService {
    queryable: zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>,
    _token: zenoh::liveliness::LivelinessToken,
    calls: mpsc::Sender<BranchCall>,
    pending: std::sync::Mutex<Vec<PendingCall>>,
}

/// The service's request attachment as its reply carries it: the client's
/// sequence number and GID, a fresh time stamp.
fn reply_attachment(request: &[u8]) -> Option<Vec<u8>> {
    if request.len() < 33 || request[16] != 16 {
        return None;
    }
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64);
    let mut a = request[..33].to_vec();
    a[8..16].copy_from_slice(&now.to_le_bytes());
    Some(a)
}

impl BranchService {
    fn declare(
        node: &Node,
        node_id: u64,
        session: &zenoh::Session,
        cfg: &LiveConfig,
        calls: mpsc::Sender<BranchCall>,
    ) -> Result<Self, LiveError> {
        let service = format!("{}/branch", cfg.node_fqn());
        let ty = "baryon_msgs/srv/Branch";
        let err = |reason: String| LiveError::Declare {
            what: format!("{service} ({ty})"),
            reason,
        };
        let hash = type_hash(ty).map_err(err)?;
        let dds = dds_type_name(ty);
        let key = format!(
            "{}/{}/{dds}/{hash}",
            cfg.domain_id,
            service.trim_matches('/')
        );
        let queryable = session
            .declare_queryable(key)
            .complete(true)
            .wait()
            .map_err(|e| err(e.to_string()))?;
        let (token, _) = entity_token(
            session,
            cfg,
            node,
            node_id,
            FIRST_TOPIC_ENTITY_ID + 100,
            "SS",
            &service,
            &dds,
            &hash,
        )
        .map_err(|e| err(e.to_string()))?;
        Ok(Self {
            queryable,
            _token: token,
            calls,
            pending: Default::default(),
        })
    }

    /// Hands new requests to the run and replies to those it has answered
    /// (an error reply if the run ended first or the request is malformed).
    fn spin(&self) {
        let Ok(mut pending) = self.pending.lock() else {
            return;
        };
        while let Ok(Some(query)) = self.queryable.try_recv() {
            let request = query
                .payload()
                .map(|p| p.to_bytes().to_vec())
                .and_then(|b| BranchRequest::from_cdr(&b).ok());
            let attachment = query
                .attachment()
                .and_then(|a| reply_attachment(&a.to_bytes()));
            let (Some(request), Some(attachment)) = (request, attachment) else {
                let _ = query
                    .reply_err("not a baryon_msgs/srv/Branch request with an rmw_zenoh attachment")
                    .wait();
                continue;
            };
            let (tx, answer) = mpsc::channel();
            if self.calls.send((request, tx)).is_err() {
                let _ = query.reply_err("this run takes no branch requests").wait();
                continue;
            }
            pending.push(PendingCall {
                query,
                attachment,
                answer,
            });
        }
        pending.retain(|p| {
            let reply = match p.answer.try_recv() {
                Err(mpsc::TryRecvError::Empty) => return true,
                Ok(response) => p
                    .query
                    .reply(p.query.key_expr().clone(), response.to_cdr())
                    .attachment(p.attachment.clone())
                    .wait(),
                Err(mpsc::TryRecvError::Disconnected) => p
                    .query
                    .reply_err("the run ended before it could branch")
                    .wait(),
            };
            if let Err(e) = reply {
                tracing::warn!("replying to a branch request: {e}");
            }
            false
        });
    }
}

/// Everything the sender thread of one node owns.
struct Sender {
    _context: Context,
    node: Node,
    /// The node's parameter services.
    params: ParamServices<Zenoh>,
    /// The topics of [`TOPICS`], in order (`None`: not published by this
    /// node, a variant's `/clock`).
    topics: Vec<Option<Topic>>,
    cfg: LiveConfig,
    branch: Option<BranchService>,
    /// Lines for the node's `/rosout` (refused parameter changes, how the run ended).
    warnings: mpsc::Receiver<(u8, String)>,
}

/// The Zenoh session of a run and the nodes in it: the run's own node
/// (`/<node_name>`, with `/clock` and the branch service) and, once the run
/// is branched, one node per variant (`/<node_name>/<variant>`, its topics
/// under `<topic_prefix>/<variant>/`, its own parameter services).
pub struct ZenohHub {
    context: Context,
    /// Nodes made so far: ros2-client numbers a context's nodes 0, 1, 2, …
    /// in the order they are made, and the topics' tokens carry that id.
    nodes: u64,
    calls: mpsc::Sender<BranchCall>,
    requests: Option<mpsc::Receiver<BranchCall>>,
    /// `<topic_prefix>/comparison` on the run's node, published from the
    /// run's thread once per comparison interval.
    comparison: Option<Topic>,
    joined: Option<String>,
}

impl ZenohHub {
    /// Opens the Zenoh session of `scene`'s `[live]` (its threads below the
    /// simulation, [`super::priority`]).
    pub fn open(scene: &Config) -> Result<Self, LiveError> {
        let (live, joined) = joined(&scene.live);
        let context = super::priority::in_background(|| open_context(&live))?;
        let (calls, requests) = mpsc::channel();
        Ok(Self {
            context,
            nodes: 0,
            calls,
            requests: Some(requests),
            comparison: None,
            joined,
        })
    }

    /// What the session did differently from the configuration (it joined a
    /// router or node already on its listen endpoint), to tell the user.
    pub fn joined(&self) -> Option<&str> {
        self.joined.as_deref()
    }

    /// Publishes a `baryon_msgs/msg/BranchComparison` (CDR) on
    /// `<topic_prefix>/comparison` (nothing before the run's node exists).
    pub fn publish_comparison(&self, cdr: Vec<u8>) {
        if let Some(t) = &self.comparison {
            t.put(cdr);
        }
    }

    /// The branch requests of the live service, for the loop that runs the
    /// run (once; `None` after).
    pub fn branch_requests(&mut self) -> Option<mpsc::Receiver<BranchCall>> {
        self.requests.take()
    }

    /// Declares a node with its parameter services (validated against
    /// `scene`, accepted changes sent to `commands`) and its topics, and
    /// starts its sender thread: the run's own (`variant` `None`) or one
    /// variant's. Errors surface here.
    pub fn node(
        &mut self,
        variant: Option<&str>,
        scene: &Config,
        commands: mpsc::Sender<Change>,
    ) -> Result<LiveNode, LiveError> {
        let cfg = &scene.live;
        let (namespace, base, prefix) = cfg.node_of(variant);
        let node_id = self.nodes;
        let calls = self.calls.clone();
        let context = self.context.clone();
        let (warn_tx, warnings) = mpsc::channel();
        let made =
            super::priority::in_background(|| -> Result<(Sender, Option<Topic>), LiveError> {
                let node_name = NodeName::new(&namespace, &base)
                    .map_err(|e| LiveError::Config(e.to_string()))?;
                let fqn = node_name.fully_qualified_name();
                let mut node = context
                    .new_node(node_name, super::live::node_options(true))
                    .map_err(|e| LiveError::Declare {
                        what: format!("node {}/{base}", namespace.trim_end_matches('/')),
                        reason: e.to_string(),
                    })?;
                let params = ParamServices::declare(
                    &mut node,
                    Params::new(&fqn, scene, commands, Some(warn_tx.clone())),
                )?;
                let session = context.session();
                let mut topics = Vec::new();
                for (k, (key, name, ty)) in TOPICS.iter().enumerate() {
                    if variant.is_some() && *key == "clock" {
                        topics.push(None);
                        continue;
                    }
                    let topic = topic_name(&prefix, name);
                    let id = FIRST_TOPIC_ENTITY_ID + 1 + k as u64;
                    topics.push(Some(declare(&node, node_id, session, cfg, id, &topic, ty)?));
                }
                let (branch, comparison) = match variant {
                    None => {
                        let ty = crate::interfaces::messages::BranchComparison::TYPE;
                        let topic = format!("{prefix}/comparison");
                        let id = FIRST_TOPIC_ENTITY_ID + 1 + TOPICS.len() as u64;
                        (
                            Some(BranchService::declare(&node, node_id, session, cfg, calls)?),
                            Some(declare(&node, node_id, session, cfg, id, &topic, ty)?),
                        )
                    }
                    Some(_) => (None, None),
                };
                let sender = Sender {
                    _context: context.clone(),
                    node,
                    params,
                    topics,
                    cfg: cfg.clone(),
                    branch,
                    warnings,
                };
                Ok((sender, comparison))
            });
        // The id is taken once ros2-client has made the node.
        self.nodes += 1;
        let (sender, comparison) = made?;
        if comparison.is_some() {
            self.comparison = comparison;
        }
        Ok(super::priority::in_background(|| {
            LiveNode::start("baryon-zenoh", sender, cfg).with_log(warn_tx)
        }))
    }
}

impl Transport for Sender {
    fn spin(&self) {
        self.params.spin();
        if let Some(b) = &self.branch {
            b.spin();
        }
        for (level, line) in self.warnings.try_iter() {
            match (self.node.logger(), level) {
                (Some(l), super::live::LOG_ERROR) => l.error(&line),
                (Some(l), super::live::LOG_WARN) => l.warn(&line),
                (Some(l), _) => l.info(&line),
                (None, _) => tracing::info!("{line}"),
            }
        }
    }

    fn send(&self, s: &Snapshot) {
        let stamp = s.stamp(self.cfg.clock_myr_per_second);
        self.params.set_stamp(stamp);
        for (topic, bytes) in self.topics.iter().zip(s.encode(stamp, &self.cfg.frame_id)) {
            // Empty bytes: nothing to publish (the clouds of a stats-only snapshot).
            if let (Some(t), false) = (topic, bytes.is_empty()) {
                t.put(bytes);
            }
        }
    }
}

/// Opens the Zenoh session, declares the run's node (with its parameter and
/// branch services) and its topics — errors surface here, at start — and
/// starts the sender thread; accepted parameter changes go to `commands`.
/// Every thread of the node (Zenoh runtime, sender) runs below the simulation
/// ([`super::priority`]).
pub fn start(scene: &Config, commands: mpsc::Sender<Change>) -> Result<LiveNode, LiveError> {
    ZenohHub::open(scene)?.node(None, scene, commands)
}

/// Zenoh (ros2-client's rmw_zenoh-compatible backend).
pub struct Zenoh;

impl<Req: Message, Resp: Message> Serve<Req, Resp> for ros2_client::zenoh::Server<Req, Resp> {
    fn take(&self) -> Option<(RmwRequestId, Req)> {
        self.try_receive_request().ok().flatten()
    }

    fn answer(&self, id: RmwRequestId, resp: Resp) {
        if let Err(e) = self.send_response(id, resp) {
            tracing::warn!("Zenoh parameter service response: {e:?}");
        }
    }
}

impl Middleware for Zenoh {
    type Node = ros2_client::zenoh::Node;
    type Server<Req: Message + Clone + 'static, Resp: Message + 'static> =
        ros2_client::zenoh::Server<Req, Resp>;
    type Events = ros2_client::zenoh::Publisher<raw::ParameterEvent>;

    fn server<Req: Message + Clone + 'static, Resp: Message + 'static>(
        node: &mut Self::Node,
        name: &Name,
        ty: &ServiceTypeName,
    ) -> Result<Self::Server<Req, Resp>, String> {
        node.create_server(name, ty).map_err(|e| format!("{e:?}"))
    }

    fn events(node: &mut Self::Node) -> Result<Self::Events, String> {
        let topic = node.create_topic(
            &Name::new("/", "parameter_events").map_err(|e| e.to_string())?,
            ros2_client::MessageTypeName::new("rcl_interfaces", "ParameterEvent"),
            &ros2_client::QosProfile::default(),
        );
        node.create_publisher(&topic, None)
            .map_err(|e| format!("{e:?}"))
    }

    fn publish(events: &Self::Events, e: raw::ParameterEvent) {
        if events.publish(e).is_err() {
            tracing::warn!("Zenoh publish of a parameter event failed");
        }
    }
}
