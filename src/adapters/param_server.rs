//! The six `rcl_interfaces` parameter services and `/parameter_events`,
//! served by baryon itself on both middlewares, so that `describe_parameters`
//! and `get_parameter_types` answer with the type, description, range and
//! read-only flag of [`params::SPECS`] (ros2-client's own server has no hook
//! for descriptors and answers "description missing"). The ranges are the
//! constants the validation uses; a change is validated by
//! [`params::validate`], queued for the runner and echoed on
//! `/parameter_events`; a refusal goes to the node's `/rosout` with its reason.

use super::live::{LiveError, LOG_WARN};
use crate::config::Config;
use crate::params::{self, Change, Kind, Value};
use ros2_client::builtin_interfaces::Time;
use ros2_client::parameters::raw::{self, ParameterType};
use ros2_client::rcl_interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParameterTypesRequest,
    GetParameterTypesResponse, GetParametersRequest, GetParametersResponse, ListParametersRequest,
    ListParametersResponse, ListParametersResult, SetParametersAtomicallyResponse,
    SetParametersRequest, SetParametersResponse,
};
use ros2_client::{Message, Name, RmwRequestId, ServiceTypeName};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::sync::mpsc;

/// The parameter every ROS 2 node has; read-only here, since baryon is the
/// clock (it publishes the simulated time on `/clock`).
pub const USE_SIM_TIME: &str = "use_sim_time";

/// A node's parameters: current values, the rules of a change, where accepted
/// changes and refusals go.
pub struct Params {
    /// The node's full name (`/baryon`, `/baryon/fb`), as events carry it.
    node: String,
    /// The configuration changes are validated against (modules, scene name).
    cfg: Config,
    /// Every declared parameter's current value ([`USE_SIM_TIME`] included).
    values: BTreeMap<String, Value>,
    commands: mpsc::Sender<Change>,
    warnings: Option<mpsc::Sender<(u8, String)>>,
    /// The stamp of the events: the simulated time of the last frame sent.
    stamp: Time,
}

/// A ROS parameter value as a baryon one (`None` for types baryon never takes).
fn from_raw(v: &raw::ParameterValue) -> Option<Value> {
    match v.ptype {
        ParameterType::DOUBLE => Some(Value::Double(v.double_value)),
        ParameterType::INTEGER => Some(Value::Integer(v.int_value)),
        ParameterType::BOOL => Some(Value::Bool(v.boolean_value)),
        _ => None,
    }
}

/// The `rcl_interfaces` type of a value (`NOT_SET` for none).
fn type_of(v: Option<Value>) -> u8 {
    match v {
        Some(Value::Double(_)) => ParameterType::DOUBLE,
        Some(Value::Integer(_)) => ParameterType::INTEGER,
        Some(Value::Bool(_)) => ParameterType::BOOL,
        None => ParameterType::NOT_SET,
    }
}

fn to_raw(v: Option<Value>) -> raw::ParameterValue {
    let mut r = raw::ParameterValue {
        ptype: type_of(v),
        boolean_value: false,
        int_value: 0,
        double_value: 0.0,
        string_value: String::new(),
        byte_array: vec![],
        bool_array: vec![],
        int_array: vec![],
        double_array: vec![],
        string_array: vec![],
    };
    match v {
        Some(Value::Double(x)) => r.double_value = x,
        Some(Value::Integer(i)) => r.int_value = i,
        Some(Value::Bool(b)) => r.boolean_value = b,
        None => {}
    }
    r
}

fn result<T>(outcome: &Result<T, String>) -> raw::SetParametersResult {
    raw::SetParametersResult {
        successful: outcome.is_ok(),
        reason: outcome.as_ref().err().cloned().unwrap_or_default(),
    }
}

impl Params {
    /// The parameters of node `node` (its full name) for `scene`: every run-time
    /// parameter at its scene value (also those whose module the scene lacks:
    /// a change to those is refused with that reason), accepted changes sent to
    /// `commands`, each refusal as a `/rosout` line to `warnings`.
    pub fn new(
        node: &str,
        scene: &Config,
        commands: mpsc::Sender<Change>,
        warnings: Option<mpsc::Sender<(u8, String)>>,
    ) -> Self {
        let mut values: BTreeMap<String, Value> = params::declared_values(scene)
            .into_iter()
            .map(|(n, v)| (n.to_string(), v))
            .collect();
        values.insert(USE_SIM_TIME.into(), Value::Bool(false));
        Self {
            node: node.to_string(),
            cfg: scene.clone(),
            values,
            commands,
            warnings,
            stamp: Time::ZERO,
        }
    }

    /// Sets the stamp of later events (the simulated time of the frame sent).
    pub fn set_stamp(&mut self, t: crate::interfaces::messages::Time) {
        self.stamp = Time::new(t.sec, t.nanosec);
    }

    fn value(&self, name: &str) -> Option<Value> {
        self.values.get(name).copied()
    }

    /// `list_parameters`, with rclcpp's semantics: no prefixes lists names with
    /// fewer than `depth` dots (0: any); otherwise a name equal to a prefix or
    /// below `prefix.` within `depth` more levels; the prefixes returned are
    /// the listed names' namespaces.
    pub fn list(&self, r: &ListParametersRequest) -> ListParametersResponse {
        let within = |rest: &str| r.depth == 0 || (rest.matches('.').count() as u64) < r.depth;
        let mut result = ListParametersResult {
            names: vec![],
            prefixes: vec![],
        };
        for name in self.values.keys() {
            let listed = if r.prefixes.is_empty() {
                within(name)
            } else {
                r.prefixes.iter().any(|p| {
                    name == p
                        || name
                            .strip_prefix(p.as_str())
                            .and_then(|rest| rest.strip_prefix('.'))
                            .is_some_and(|rest| within(&format!(".{rest}")))
                })
            };
            if listed {
                result.names.push(name.clone());
                if let Some((ns, _)) = name.rsplit_once('.') {
                    if !result.prefixes.iter().any(|p| p == ns) {
                        result.prefixes.push(ns.to_string());
                    }
                }
            }
        }
        ListParametersResponse { result }
    }

    /// `get_parameters`: each value, `NOT_SET` for an unknown name.
    pub fn get(&self, r: &GetParametersRequest) -> GetParametersResponse {
        GetParametersResponse {
            values: r.names.iter().map(|n| to_raw(self.value(n))).collect(),
        }
    }

    /// `get_parameter_types`: each type, `NOT_SET` (0) for an unknown name.
    pub fn types(&self, r: &GetParameterTypesRequest) -> GetParameterTypesResponse {
        GetParameterTypesResponse {
            values: r.names.iter().map(|n| type_of(self.value(n))).collect(),
        }
    }

    /// `describe_parameters`: type, description, range and read-only flag from
    /// [`params::SPECS`] (an unknown name: its name, type `NOT_SET`).
    pub fn describe(&self, r: &DescribeParametersRequest) -> DescribeParametersResponse {
        DescribeParametersResponse {
            values: r.names.iter().map(|n| self.descriptor(n)).collect(),
        }
    }

    fn descriptor(&self, name: &str) -> raw::ParameterDescriptor {
        let mut d = raw::ParameterDescriptor {
            name: name.to_string(),
            r#type: type_of(self.value(name)),
            description: String::new(),
            additional_constraints: String::new(),
            read_only: false,
            dynamic_typing: false,
            floating_point_range: vec![],
            integer_range: vec![],
        };
        if name == USE_SIM_TIME {
            d.description =
                "baryon is the clock: it stamps its messages with the simulated time it publishes on /clock".into();
            d.read_only = true;
            return d;
        }
        let Some(s) = params::spec(name) else {
            return d;
        };
        d.description = s.description.to_string();
        let unit = if s.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", s.unit)
        };
        let mut constraints = vec![];
        match s.kind {
            Kind::Double { min, max } => {
                d.floating_point_range.push(raw::FloatingPointRange {
                    from_value: min,
                    to_value: max,
                    step: 0.0,
                });
                constraints.push(format!("in [{min}, {max}]{unit}"));
            }
            Kind::Integer { min, max } => {
                d.integer_range.push(raw::IntegerRange {
                    from_value: min,
                    to_value: max,
                    step: 0,
                });
                constraints.push(format!("in [{min}, {max}]{unit}"));
            }
            Kind::Bool => {}
        }
        if let Some(m) = s.needs {
            if self.cfg.has(m) {
                constraints.push(format!("needs the {} module", m.name()));
            } else {
                d.read_only = true;
                constraints.push(format!(
                    "needs the {} module, which scene {} does not enable",
                    m.name(),
                    self.cfg.scene.name
                ));
            }
        }
        constraints.push("applied between two steps".into());
        d.additional_constraints = constraints.join("; ");
        d
    }

    /// Checks one requested change (baryon's rules, and `use_sim_time` read-only).
    fn check(&self, p: &raw::Parameter) -> Result<Value, String> {
        if p.name == USE_SIM_TIME {
            return Err(format!(
                "{USE_SIM_TIME} is read-only: baryon is the clock (it publishes the simulated time on /clock)"
            ));
        }
        let v = from_raw(&p.value).ok_or_else(|| {
            format!(
                "{}: unsupported parameter type {} (baryon's parameters are doubles, integers and booleans)",
                p.name, p.value.ptype
            )
        })?;
        params::validate(&self.cfg, &p.name, v)
    }

    /// Tells `/rosout` of a refusal.
    fn warn(&self, p: &raw::Parameter, why: &str) {
        if let Some(w) = &self.warnings {
            let shown = from_raw(&p.value)
                .map_or_else(|| format!("{:?}", p.value.ptype), |v| v.to_string());
            let _ = w.send((
                LOG_WARN,
                format!("parameter change {} = {shown} refused: {why}", p.name),
            ));
        }
    }

    /// Queues accepted changes for the runner and keeps their values.
    fn apply(&mut self, changes: Vec<(String, Value)>) -> Result<Vec<raw::Parameter>, String> {
        let mut changed = vec![];
        for (name, value) in changes {
            self.commands
                .send(Change {
                    name: name.clone(),
                    value,
                })
                .map_err(|_| "the run has ended".to_string())?;
            self.values.insert(name.clone(), value);
            changed.push(raw::Parameter {
                name,
                value: to_raw(Some(value)),
            });
        }
        Ok(changed)
    }

    fn event(&self, changed: Vec<raw::Parameter>) -> Option<raw::ParameterEvent> {
        (!changed.is_empty()).then(|| raw::ParameterEvent {
            stamp: self.stamp,
            node: self.node.clone(),
            new_parameters: vec![],
            changed_parameters: changed,
            deleted_parameters: vec![],
        })
    }

    /// `set_parameters`: each change on its own; the event of those accepted.
    pub fn set(
        &mut self,
        r: &SetParametersRequest,
    ) -> (SetParametersResponse, Option<raw::ParameterEvent>) {
        let mut results = vec![];
        let mut changed = vec![];
        for p in &r.parameter {
            let outcome = self
                .check(p)
                .inspect_err(|why| self.warn(p, why))
                .and_then(|v| self.apply(vec![(p.name.clone(), v)]));
            results.push(result(&outcome));
            changed.extend(outcome.unwrap_or_default());
        }
        (SetParametersResponse { results }, self.event(changed))
    }

    /// `set_parameters_atomically`: every change or none (the first refusal's
    /// reason).
    pub fn set_atomically(
        &mut self,
        r: &SetParametersRequest,
    ) -> (SetParametersAtomicallyResponse, Option<raw::ParameterEvent>) {
        let checked: Result<Vec<_>, String> = r
            .parameter
            .iter()
            .map(|p| {
                self.check(p)
                    .inspect_err(|why| self.warn(p, why))
                    .map(|v| (p.name.clone(), v))
            })
            .collect();
        let applied = checked.and_then(|c| self.apply(c));
        let response = SetParametersAtomicallyResponse {
            result: result(&applied),
        };
        (response, self.event(applied.unwrap_or_default()))
    }
}

/// One service server of a middleware, polled from the node's sender thread.
pub trait Serve<Req, Resp> {
    /// The next pending request, if any.
    fn take(&self) -> Option<(RmwRequestId, Req)>;
    /// Sends the response to request `id`.
    fn answer(&self, id: RmwRequestId, resp: Resp);
}

/// What a middleware (DDS or Zenoh) gives the parameter services: servers
/// and the `/parameter_events` publisher.
pub trait Middleware {
    /// Its node.
    type Node;
    /// Its service server.
    type Server<Req: Message + Clone + 'static, Resp: Message + 'static>: Serve<Req, Resp>;
    /// Its `/parameter_events` publisher.
    type Events;
    /// A server of `rcl_interfaces/srv/<ty>` named `<node>/<service>`.
    fn server<Req: Message + Clone + 'static, Resp: Message + 'static>(
        node: &mut Self::Node,
        name: &Name,
        ty: &ServiceTypeName,
    ) -> Result<Self::Server<Req, Resp>, String>;
    /// The `/parameter_events` publisher.
    fn events(node: &mut Self::Node) -> Result<Self::Events, String>;
    /// Publishes an event.
    fn publish(events: &Self::Events, e: raw::ParameterEvent);
}

/// The six services and the events publisher of one node, with its
/// [`Params`]; answered from the node's sender thread ([`Self::spin`]).
pub struct ParamServices<M: Middleware> {
    list: M::Server<ListParametersRequest, ListParametersResponse>,
    get: M::Server<GetParametersRequest, GetParametersResponse>,
    types: M::Server<GetParameterTypesRequest, GetParameterTypesResponse>,
    set: M::Server<SetParametersRequest, SetParametersResponse>,
    set_atomically: M::Server<SetParametersRequest, SetParametersAtomicallyResponse>,
    describe: M::Server<DescribeParametersRequest, DescribeParametersResponse>,
    events: M::Events,
    params: RefCell<Params>,
}

/// Answers every pending request of `server` with `f`.
fn serve<Req, Resp>(server: &impl Serve<Req, Resp>, mut f: impl FnMut(Req) -> Resp) {
    while let Some((id, req)) = server.take() {
        server.answer(id, f(req));
    }
}

impl<M: Middleware> ParamServices<M> {
    /// Declares the services of `node` (full name `params.node`).
    pub fn declare(node: &mut M::Node, params: Params) -> Result<Self, LiveError> {
        let fqn = params.node.clone();
        let err = |what: &str, reason: String| LiveError::Declare {
            what: format!("{fqn}/{what}"),
            reason,
        };
        let name = |base: &str| Name::new(&fqn, base).map_err(|e| err(base, e.to_string()));
        let ty = |t: &str| ServiceTypeName::new("rcl_interfaces", t);
        macro_rules! server {
            ($base:literal, $ty:literal) => {
                M::server(node, &name($base)?, &ty($ty)).map_err(|e| err($base, e))?
            };
        }
        Ok(Self {
            list: server!("list_parameters", "ListParameters"),
            get: server!("get_parameters", "GetParameters"),
            types: server!("get_parameter_types", "GetParameterTypes"),
            set: server!("set_parameters", "SetParameters"),
            set_atomically: server!("set_parameters_atomically", "SetParametersAtomically"),
            describe: server!("describe_parameters", "DescribeParameters"),
            events: M::events(node).map_err(|e| err("parameter_events", e))?,
            params: RefCell::new(params),
        })
    }

    /// Sets the stamp of later events.
    pub fn set_stamp(&self, t: crate::interfaces::messages::Time) {
        self.params.borrow_mut().set_stamp(t);
    }

    /// Answers every pending request; publishes the events of accepted changes.
    pub fn spin(&self) {
        let mut p = self.params.borrow_mut();
        serve(&self.list, |r| p.list(&r));
        serve(&self.get, |r| p.get(&r));
        serve(&self.types, |r| p.types(&r));
        serve(&self.describe, |r| p.describe(&r));
        let mut events = vec![];
        serve(&self.set, |r| {
            let (resp, e) = p.set(&r);
            events.extend(e);
            resp
        });
        serve(&self.set_atomically, |r| {
            let (resp, e) = p.set_atomically(&r);
            events.extend(e);
            resp
        });
        for e in events {
            M::publish(&self.events, e);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(scene: &str) -> (Params, mpsc::Receiver<Change>, mpsc::Receiver<(u8, String)>) {
        let cfg = Config::load(std::path::Path::new(scene), &[]).unwrap();
        let (tx, rx) = mpsc::channel();
        let (wtx, wrx) = mpsc::channel();
        (Params::new("/baryon", &cfg, tx, Some(wtx)), rx, wrx)
    }

    fn param(name: &str, v: Value) -> raw::Parameter {
        raw::Parameter {
            name: name.into(),
            value: to_raw(Some(v)),
        }
    }

    /// Descriptors carry the ranges of the validation itself: a value at the
    /// described bound is accepted, one just past it refused; a parameter
    /// whose module the scene lacks is read-only and says why.
    #[test]
    fn descriptors_are_the_validation_ranges() {
        let (mut p, changes, warnings) = node("config/plummer.toml");
        let names: Vec<String> = params::SPECS.iter().map(|s| s.name.to_string()).collect();
        let d = p.describe(&DescribeParametersRequest {
            names: names.clone(),
        });
        for (s, d) in params::SPECS.iter().zip(&d.values) {
            assert_eq!(d.name, s.name);
            assert_eq!(d.description, s.description);
            assert_eq!(
                d.read_only,
                s.needs.is_some_and(|m| !p.cfg.has(m)),
                "{}",
                s.name
            );
            match s.kind {
                Kind::Double { .. } => {
                    assert_eq!(d.r#type, ParameterType::DOUBLE);
                    let r = &d.floating_point_range[0];
                    if d.read_only {
                        continue;
                    }
                    let edge = r.to_value;
                    let past = edge + edge.abs().max(1.0) * 1e-6;
                    let req = SetParametersRequest {
                        parameter: vec![
                            param(s.name, Value::Double(edge)),
                            param(s.name, Value::Double(past)),
                        ],
                    };
                    let (resp, _) = p.set(&req);
                    assert!(resp.results[0].successful, "{} = {edge}", s.name);
                    assert!(!resp.results[1].successful, "{} = {past}", s.name);
                }
                Kind::Integer { .. } => {
                    assert_eq!(d.r#type, ParameterType::INTEGER);
                    let r = &d.integer_range[0];
                    let req = SetParametersRequest {
                        parameter: vec![
                            param(s.name, Value::Integer(r.from_value)),
                            param(s.name, Value::Integer(r.from_value - 1)),
                        ],
                    };
                    let (resp, _) = p.set(&req);
                    assert!(resp.results[0].successful && !resp.results[1].successful);
                }
                Kind::Bool => assert_eq!(d.r#type, ParameterType::BOOL),
            }
        }
        // The feedback module is off in the Plummer scene.
        let fb = &d.values[names
            .iter()
            .position(|n| n == "feedback.efficiency")
            .unwrap()];
        assert!(fb.read_only && fb.additional_constraints.contains("does not enable"));
        // Every accepted change reached the runner; every refusal /rosout.
        assert!(changes.try_iter().count() > 0);
        assert!(warnings
            .try_iter()
            .all(|(lv, l)| lv == LOG_WARN && l.contains("refused")));
    }

    /// Types, values and listing as rclcpp gives them; an atomic set with one
    /// bad change applies none; use_sim_time is read-only.
    #[test]
    fn types_values_and_atomic_sets() {
        let (mut p, changes, _w) = node("config/plummer.toml");
        let t = p.types(&GetParameterTypesRequest {
            names: vec![
                "gravity.opening_angle".into(),
                "run.paused".into(),
                "nope".into(),
            ],
        });
        assert_eq!(
            t.values,
            vec![
                ParameterType::DOUBLE,
                ParameterType::BOOL,
                ParameterType::NOT_SET
            ]
        );
        let l = p.list(&ListParametersRequest {
            prefixes: vec!["gravity".into()],
            depth: 0,
        });
        assert_eq!(l.result.names, vec!["gravity.opening_angle"]);
        assert_eq!(l.result.prefixes, vec!["gravity"]);
        let all = p.list(&ListParametersRequest {
            prefixes: vec![],
            depth: 1,
        });
        assert_eq!(all.result.names, vec![USE_SIM_TIME]);
        let (resp, event) = p.set_atomically(&SetParametersRequest {
            parameter: vec![
                param("live.publish_every", Value::Integer(3)),
                param("gravity.opening_angle", Value::Double(99.0)),
            ],
        });
        assert!(!resp.result.successful && resp.result.reason.contains("out of range"));
        assert!(event.is_none() && changes.try_recv().is_err());
        let (resp, event) = p.set_atomically(&SetParametersRequest {
            parameter: vec![param("gravity.opening_angle", Value::Double(0.5))],
        });
        assert!(resp.result.successful);
        assert_eq!(event.unwrap().changed_parameters[0].value.double_value, 0.5);
        let got = p.get(&GetParametersRequest {
            names: vec!["gravity.opening_angle".into()],
        });
        assert_eq!(got.values[0].double_value, 0.5);
        let (resp, _) = p.set(&SetParametersRequest {
            parameter: vec![param(USE_SIM_TIME, Value::Bool(true))],
        });
        assert!(!resp.results[0].successful && resp.results[0].reason.contains("read-only"));
    }
}
