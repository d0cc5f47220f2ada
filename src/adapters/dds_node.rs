//! The live ROS 2 node over DDS (ros2-client on RustDDS), so that a stock ROS 2
//! node (rclpy or rclcpp on Fast DDS) sees the topics and the parameter services.
//! Opt-in (`live.dds = true` or `--dds`): DDS discovery multicasts on every
//! interface. Writers are RELIABLE, volatile, keep last 10 — a stock rclpy
//! subscription is reliable and refuses a best-effort writer.

use super::live::{node_options, LiveError, LiveNode, Transport};
use super::param_server::{Middleware, Serve};
use super::param_server::{ParamServices, Params};
use crate::config::Config;
use crate::interfaces::messages::CDR_LE_HEADER;
use crate::params::Change;
use crate::snapshot::{topic_name, Snapshot, TOPICS};
use ros2_client::dds::{Context, ContextOptions, Node, Publisher};
use ros2_client::parameters::raw;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{Message, RmwRequestId, ServiceTypeName};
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
    /// A writer per topic of [`TOPICS`], in order (`None`: not published by
    /// this node, `/clock` on a variant's).
    topics: Vec<Option<Publisher<Encoded>>>,
    frame_id: String,
    clock_myr_per_second: f64,
}

/// A message already encoded in CDR by [`Snapshot::encode`] (the one topic
/// table Zenoh and MCAP publish from), written byte for byte after its
/// encapsulation header: RustDDS's little-endian CDR writer adds the same
/// header, and octets take no alignment, so the samples are the bytes the
/// typed messages would give.
struct Encoded(Vec<u8>);

impl serde::Serialize for Encoded {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let body = self.0.get(CDR_LE_HEADER.len()..).unwrap_or_default();
        let mut t = s.serialize_tuple(body.len())?;
        for b in body {
            t.serialize_element(b)?;
        }
        t.end()
    }
}

fn err(what: &str, e: impl std::fmt::Display) -> LiveError {
    LiveError::Declare {
        what: what.into(),
        reason: e.to_string(),
    }
}

/// The writer of topic `k` of [`TOPICS`] under `prefix`.
fn publisher(node: &mut Node, prefix: &str, k: usize) -> Result<Publisher<Encoded>, LiveError> {
    let (_, rel, ty) = TOPICS[k];
    let topic = topic_name(prefix, rel);
    let (pkg, ty) = ty.split_once("/msg/").expect("a pkg/msg/Name type");
    let (ns, base) = topic.rsplit_once('/').expect("absolute topic name");
    let name = Name::new(if ns.is_empty() { "/" } else { ns }, base).map_err(|e| err(&topic, e))?;
    let t = node
        .create_topic(&name, MessageTypeName::new(pkg, ty), &qos())
        .map_err(|e| err(&topic, e))?;
    node.create_publisher::<Encoded>(&t, None)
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
    let mut topics = Vec::new();
    for (k, (key, _, _)) in TOPICS.iter().enumerate() {
        let mine = !(variant.is_some() && *key == "clock");
        topics.push(if mine {
            Some(publisher(&mut node, &prefix, k)?)
        } else {
            None
        });
    }
    let sender = DdsSender {
        topics,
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
        let encoded = s.encode(stamp, &self.frame_id);
        for (((key, _, _), topic), bytes) in TOPICS.iter().zip(&self.topics).zip(encoded) {
            // Empty bytes: nothing to publish (the clouds of a stats-only snapshot).
            if let (Some(t), false) = (topic, bytes.is_empty()) {
                if t.publish(Encoded(bytes)).is_err() {
                    tracing::warn!("DDS publish of {key} failed");
                }
            }
        }
    }
}

/// DDS (ros2-client on RustDDS).
pub struct Dds;

impl<Req: Message + Clone + 'static, Resp: Message + 'static> Serve<Req, Resp>
    for ros2_client::dds::Server<Req, Resp>
{
    fn take(&self) -> Option<(RmwRequestId, Req)> {
        self.receive_request().ok().flatten()
    }

    fn answer(&self, id: RmwRequestId, resp: Resp) {
        if let Err(e) = self.send_response(id, resp) {
            tracing::warn!("DDS parameter service response: {e:?}");
        }
    }
}

impl Middleware for Dds {
    type Node = ros2_client::dds::Node;
    type Server<Req: Message + Clone + 'static, Resp: Message + 'static> =
        ros2_client::dds::Server<Req, Resp>;
    type Events = ros2_client::dds::Publisher<raw::ParameterEvent>;

    fn server<Req: Message + Clone + 'static, Resp: Message + 'static>(
        node: &mut Self::Node,
        name: &Name,
        ty: &ServiceTypeName,
    ) -> Result<Self::Server<Req, Resp>, String> {
        // rclcpp's service QoS: reliable, volatile, keep last.
        let qos = ros2_client::QosProfile::publisher_default()
            .history(ros2_client::qos::History::KeepLast { depth: 10 });
        node.create_server(
            ros2_client::dds::ServiceMapping::Enhanced,
            name,
            ty,
            qos.clone(),
            qos,
        )
        .map_err(|e| format!("{e:?}"))
    }

    fn events(node: &mut Self::Node) -> Result<Self::Events, String> {
        let topic = node
            .create_topic(
                &Name::new("/", "parameter_events").map_err(|e| e.to_string())?,
                ros2_client::MessageTypeName::new("rcl_interfaces", "ParameterEvent"),
                &qos(),
            )
            .map_err(|e| format!("{e:?}"))?;
        node.create_publisher(&topic, None)
            .map_err(|e| format!("{e:?}"))
    }

    fn publish(events: &Self::Events, e: raw::ParameterEvent) {
        if events.publish(e).is_err() {
            tracing::warn!("DDS publish of a parameter event failed");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Encoded;
    use crate::interfaces::messages::{
        Clock, Float64, GalaxyStats, Header, PointCloud2, RosMessage, Time,
    };
    use ros2_client::dds::rustdds::no_key::SerializerAdapter;
    use ros2_client::dds::rustdds::CDRSerializerAdapter;

    /// RustDDS's own CDR writer (the one the DDS writers use) gives for a
    /// message as [`Encoded`] CDR — what the one topic table publishes — the
    /// bytes it gives for the typed message, for each message type of the
    /// table, with strings of odd and even lengths before aligned fields
    /// (padding is relative to the body's start in both).
    #[test]
    fn encoded_samples_are_the_typed_messages_bytes() {
        fn same<M: RosMessage>(m: &M) {
            let typed = CDRSerializerAdapter::<M>::to_bytes(m).expect("typed");
            let raw = CDRSerializerAdapter::<Encoded>::to_bytes(&Encoded(m.to_cdr())).expect("raw");
            assert_eq!(typed.as_ref(), raw.as_ref(), "{}", M::TYPE);
            assert!(!typed.is_empty());
        }
        let stamp = Time {
            sec: 12,
            nanosec: 345_678_901,
        };
        same(&Clock { clock: stamp });
        same(&Float64 { data: 2.5e-3 });
        same(&GalaxyStats {
            t_myr: 101.25,
            step: 4242,
            n_particles: 126_691,
            sfr_msun_per_yr: 1.7,
            e_pot: -3.4e6,
            parameter_names: vec!["feedback.efficiency".into(), "run.paused".into()],
            parameter_values: vec![0.01, 0.0],
            ..Default::default()
        });
        for frame in ["galaxy", "galaxy_", "a"] {
            let header = Header {
                stamp,
                frame_id: frame.into(),
            };
            let values: Vec<f32> = (0..4 * 5).map(|i| i as f32 * 0.5 - 3.0).collect();
            same(&PointCloud2::from_f32(
                header,
                &["x", "y", "z", "rho"],
                &values,
            ));
        }
    }
}
