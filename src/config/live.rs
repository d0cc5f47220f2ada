//! `[live]`: the ROS 2 node (middleware, names, domain, cadence of the
//! published clouds) and the ROS names of the run's node and its variants'.

use super::check::*;
use super::ConfigError;
use serde::{Deserialize, Serialize};

/// `live.zenoh_mode`.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ZenohMode {
    /// Listens on `zenoh_listen`, no router needed (default).
    #[default]
    Peer,
    /// Connects to a router at `zenoh_connect`.
    Client,
}

impl ZenohMode {
    /// The name Zenoh's configuration uses (`peer`, `client`).
    pub fn name(self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Client => "client",
        }
    }
}

/// Allowed `live.publish_every` [steps].
pub const PUBLISH_EVERY_RANGE: (i64, i64) = (1, 1_000_000);

/// Allowed `live.cloud_max_points` [points per cloud].
pub const CLOUD_MAX_POINTS_RANGE: (i64, i64) = (1, 10_000_000);

/// `[live]`: what the node publishes, where, and how often.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct LiveConfig {
    /// Publish over ROS 2 / Zenoh (default true).
    pub enabled: bool,
    /// Also publish over DDS, for stock ROS 2 nodes (default false: DDS discovery
    /// multicasts on every interface).
    pub dds: bool,
    /// Zenoh mode: `"peer"` (default, listens on `zenoh_listen`, no router needed)
    /// or `"client"` (connects to a router at `zenoh_connect`).
    pub zenoh_mode: ZenohMode,
    /// Endpoints a peer listens on (default `["tcp/127.0.0.1:7447"]`; loopback only by default).
    /// If a router (rmw_zenohd binds that port) or another node already listens on the first,
    /// the node connects to it and listens on a free port of the same host, as rmw_zenoh nodes do.
    pub zenoh_listen: Vec<String>,
    /// Endpoints to connect to (a `zenohd` router in client mode; default none).
    pub zenoh_connect: Vec<String>,
    /// A standard Zenoh JSON5 configuration file for the session (default none;
    /// `ZENOH_SESSION_CONFIG_URI` as rmw_zenoh reads it; `--zenoh-config FILE`):
    /// it replaces `zenoh_mode`, `zenoh_listen` and `zenoh_connect`, multicast
    /// scouting stays off unless it says otherwise; `ZENOH_CONFIG_OVERRIDE`
    /// (`key=value;...`) applies on top either way.
    pub zenoh_config: Option<String>,
    /// ROS domain id, the first chunk of every key expression (default `ROS_DOMAIN_ID`
    /// from the environment, else 0), in [0, 232].
    pub domain_id: u16,
    /// Node name (default `baryon`; `--ros-args -r __node:=NAME` sets it).
    pub node_name: String,
    /// Namespace of the node (default `/`; `--ros-args -r __ns:=/NS` sets it).
    pub namespace: String,
    /// Prefix of the topics: `~` (default) the node's full name (`/baryon/gas`,
    /// `/NS/baryon/gas` in a namespace), a relative name under the namespace,
    /// or an absolute one as it is.
    pub topic_prefix: String,
    /// Publish every this many steps (default 1).
    pub publish_every: u64,
    /// Publish instead every this much simulated time [Myr] (default 0: by steps), in [0, 1e5].
    pub publish_every_myr: f64,
    /// Most points in each published cloud (default 50 000), chosen reproducibly by id.
    pub cloud_max_points: usize,
    /// Simulated Myr per ROS second on `/clock` and in message stamps (default 1).
    pub clock_myr_per_second: f64,
    /// Frame id of the clouds (default `galaxy`; positions in kpc).
    pub frame_id: String,
}

impl Default for LiveConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            dds: false,
            zenoh_mode: ZenohMode::Peer,
            zenoh_listen: vec!["tcp/127.0.0.1:7447".into()],
            zenoh_connect: vec![],
            zenoh_config: None,
            domain_id: 0,
            node_name: "baryon".into(),
            namespace: "/".into(),
            topic_prefix: "~".into(),
            publish_every: 1,
            publish_every_myr: 0.0,
            cloud_max_points: 50_000,
            clock_myr_per_second: 1.0,
            frame_id: "galaxy".into(),
        }
    }
}

impl LiveConfig {
    /// Checks `[live]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let (lo, hi) = PUBLISH_EVERY_RANGE;
        int_in(
            "live.publish_every",
            self.publish_every as usize,
            lo as usize,
            hi as usize,
        )?;
        let (lo, hi) = CLOUD_MAX_POINTS_RANGE;
        int_in(
            "live.cloud_max_points",
            self.cloud_max_points,
            lo as usize,
            hi as usize,
        )?;
        number_in("live.publish_every_myr", self.publish_every_myr, 0.0, 1e5)?;
        let token = |t: &str| {
            let mut c = t.chars();
            c.next()
                .is_some_and(|f| f.is_ascii_alphabetic() || f == '_')
                && c.all(|x| x.is_ascii_alphanumeric() || x == '_')
        };
        let path = |p: &str| p.split('/').all(token);
        check(
            token(&self.node_name),
            "live.node_name",
            &self.node_name,
            "a ROS name: a letter or _, then letters, digits or _",
        )?;
        check(
            self.namespace == "/" || self.namespace.strip_prefix('/').is_some_and(&path),
            "live.namespace",
            &self.namespace,
            "/ or an absolute ROS namespace such as /lab/run1",
        )?;
        check(
            self.topic_prefix == "~"
                || path(
                    self.topic_prefix
                        .strip_prefix('/')
                        .unwrap_or(&self.topic_prefix),
                ),
            "live.topic_prefix",
            &self.topic_prefix,
            "~ (the node's full name), or a relative or absolute ROS name",
        )?;
        Ok(())
    }

    /// The node's full name, e.g. `/baryon` or `/lab/baryon`.
    pub fn node_fqn(&self) -> String {
        join_ros(&self.namespace, &self.node_name)
    }

    /// The resolved prefix of the topics (`~` the node's full name, a
    /// relative one under the namespace).
    pub fn prefix(&self) -> String {
        match self.topic_prefix.as_str() {
            "~" => self.node_fqn(),
            p if p.starts_with('/') => p.to_string(),
            p => join_ros(&self.namespace, p),
        }
    }

    /// The node of the run itself (`variant` `None`) or of one variant of a
    /// branched run: its namespace, its name and its topics' prefix (a
    /// variant's node is `<node>/<variant>`, its topics under `<prefix>/<variant>`).
    pub fn node_of(&self, variant: Option<&str>) -> (String, String, String) {
        match variant {
            None => (
                self.namespace.clone(),
                self.node_name.clone(),
                self.prefix(),
            ),
            Some(v) => (
                self.node_fqn(),
                v.to_string(),
                format!("{}/{v}", self.prefix()),
            ),
        }
    }
}

/// `ns` and `name` joined as ROS names are (`/` + `a` = `/a`, `/x` + `a` = `/x/a`).
pub(super) fn join_ros(ns: &str, name: &str) -> String {
    format!("{}/{name}", ns.trim_end_matches('/'))
}
