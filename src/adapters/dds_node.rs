//! The live ROS 2 node over DDS (ros2-client on RustDDS), so that a stock ROS 2
//! node (rclpy or rclcpp on Fast DDS) sees the topics and the parameter services.
//! Opt-in (`live.dds = true` or `--dds`): DDS discovery multicasts on every
//! interface. Writers are RELIABLE, volatile, keep last 10 — a stock rclpy
//! subscription is reliable and refuses a best-effort writer.

use super::live::{node_options, LiveError, LiveNode, Transport};
use super::param_server::{Dds, ParamServices, Params};
use crate::config::Config;
use crate::interfaces::messages::{Clock, Float64, GalaxyStats, Header, PointCloud2};
use crate::params::Change;
use crate::snapshot::{topic_name, Snapshot, TOPICS};
use ros2_client::dds::{Context, ContextOptions, Node, Publisher};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{MessageTypeName, Name, NodeName, QosProfile};
use std::sync::mpsc;

/// The DDS writers' QoS: reliable, volatile, keep last 10.
pub(super) fn qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

struct DdsSender {
    _node: Node,
    /// The node's parameter services (answered between sends).
    params: ParamServices<Dds>,
    /// `/clock` (the run's node only; a variant's has none).
    clock: Option<Publisher<Clock>>,
    stats: Publisher<GalaxyStats>,
    sfr: Publisher<Float64>,
    h2: Publisher<Float64>,
    clouds: [Publisher<PointCloud2>; 3],
    frame_id: String,
    clock_myr_per_second: f64,
}

fn err(what: &str, e: impl std::fmt::Display) -> LiveError {
    LiveError::Declare {
        what: what.into(),
        reason: e.to_string(),
    }
}

/// The writer of topic `k` of [`TOPICS`] under `prefix`.
fn publisher<M: serde::Serialize>(
    node: &mut Node,
    prefix: &str,
    k: usize,
) -> Result<Publisher<M>, LiveError> {
    let (_, rel, ty) = TOPICS[k];
    let topic = topic_name(prefix, rel);
    let (pkg, ty) = ty.split_once("/msg/").expect("a pkg/msg/Name type");
    let (ns, base) = topic.rsplit_once('/').expect("absolute topic name");
    let name = Name::new(if ns.is_empty() { "/" } else { ns }, base).map_err(|e| err(&topic, e))?;
    let t = node
        .create_topic(&name, MessageTypeName::new(pkg, ty), &qos())
        .map_err(|e| err(&topic, e))?;
    node.create_publisher::<M>(&t, None)
        .map_err(|e| err(&topic, e))
}

/// Creates the DDS participant, the node (its discovery spun on a thread of
/// its own), its parameter services (answered by the sender thread) and the writers, then starts the sender thread; all of
/// them run below the simulation ([`super::priority`]). `variant` `None`:
/// the run's node with `/clock`; else a variant's node `<node>/<variant>`
/// ([`crate::config::LiveConfig::node_of`]).
pub fn start(
    scene: &Config,
    variant: Option<&str>,
    commands: mpsc::Sender<Change>,
) -> Result<LiveNode, LiveError> {
    super::priority::in_background(|| start_here(scene, variant, commands))
}

fn start_here(
    scene: &Config,
    variant: Option<&str>,
    commands: mpsc::Sender<Change>,
) -> Result<LiveNode, LiveError> {
    let cfg = &scene.live;
    let context = Context::with_options(ContextOptions::new().domain_id(cfg.domain_id))
        .map_err(|e| err("DDS participant", e))?;
    let (namespace, base, prefix) = cfg.node_of(variant);
    let name = NodeName::new(&namespace, &base).map_err(|e| LiveError::Config(e.to_string()))?;
    let fqn = name.fully_qualified_name();
    let mut node = context
        .new_node(name, node_options(false))
        .map_err(|e| err("DDS node", e))?;
    let params = ParamServices::declare(&mut node, Params::new(&fqn, scene, commands, None))?;
    let spinner = node.spinner().map_err(|e| err("DDS spinner", e))?;
    std::thread::Builder::new()
        .name("baryon-dds-spin".into())
        .spawn(move || {
            if let Err(e) = futures::executor::block_on(spinner.spin()) {
                tracing::warn!("DDS spinner stopped: {e}");
            }
        })
        .expect("spawn the DDS spinner thread");
    let p = &prefix;
    let sender = DdsSender {
        clock: match variant {
            None => Some(publisher(&mut node, p, 0)?),
            Some(_) => None,
        },
        stats: publisher(&mut node, p, 1)?,
        sfr: publisher(&mut node, p, 2)?,
        h2: publisher(&mut node, p, 3)?,
        clouds: [
            publisher(&mut node, p, 4)?,
            publisher(&mut node, p, 5)?,
            publisher(&mut node, p, 6)?,
        ],
        _node: node,
        params,
        frame_id: cfg.frame_id.clone(),
        clock_myr_per_second: cfg.clock_myr_per_second,
    };
    Ok(LiveNode::start("baryon-dds", sender, cfg))
}

impl Transport for DdsSender {
    fn spin(&self) {
        self.params.spin();
    }

    fn send(&self, s: &Snapshot) {
        let stamp = s.stamp(self.clock_myr_per_second);
        self.params.set_stamp(stamp);
        let warn = |what: &str, ok: bool| {
            if !ok {
                tracing::warn!("DDS publish of {what} failed");
            }
        };
        if let Some(clock) = &self.clock {
            warn("clock", clock.publish(Clock { clock: stamp }).is_ok());
        }
        warn("stats", self.stats.publish(s.stats.clone()).is_ok());
        warn(
            "sfr",
            self.sfr
                .publish(Float64 {
                    data: s.stats.sfr_msun_per_yr,
                })
                .is_ok(),
        );
        warn(
            "h2",
            self.h2
                .publish(Float64 {
                    data: s.stats.h2_fraction,
                })
                .is_ok(),
        );
        let header = Header {
            stamp,
            frame_id: self.frame_id.clone(),
        };
        for (p, c) in self.clouds.iter().zip([&s.gas, &s.stars, &s.dark_matter]) {
            let msg = PointCloud2::from_f32(header.clone(), &c.names, &c.values);
            warn("cloud", p.publish(msg).is_ok());
        }
    }
}
