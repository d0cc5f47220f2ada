//! Run-time parameters: what can change while a run goes on, its type, range and
//! meaning, and the physics module it needs. A change is validated when it is
//! asked for (refused with a reason, nothing changes), queued, and applied by
//! the runner between two steps.

use crate::config::Config;
use crate::core::scene::Module;

/// The value of a parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// A floating-point value.
    Double(f64),
    /// An integer value.
    Integer(i64),
    /// A boolean.
    Bool(bool),
}

impl Value {
    /// As f64 (booleans as 0/1), for the stats message.
    pub fn as_f64(&self) -> f64 {
        match *self {
            Value::Double(v) => v,
            Value::Integer(v) => v as f64,
            Value::Bool(b) => b as u8 as f64,
        }
    }
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Double(v) => write!(f, "{v}"),
            Value::Integer(v) => write!(f, "{v}"),
            Value::Bool(v) => write!(f, "{v}"),
        }
    }
}

/// The declared type of a parameter, with its allowed range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// A double in [min, max].
    Double {
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// An integer in [min, max].
    Integer {
        /// Smallest allowed value.
        min: i64,
        /// Largest allowed value.
        max: i64,
    },
    /// A boolean.
    Bool,
}

/// One run-time parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spec {
    /// Name, as in the scene file (`section.key`).
    pub name: &'static str,
    /// Type and range.
    pub kind: Kind,
    /// One line saying what it is, with its unit.
    pub description: &'static str,
    /// The physics module it needs, if any; without it a change is refused.
    pub needs: Option<&'static str>,
}

/// Every run-time parameter.
pub const SPECS: &[Spec] = &[
    Spec {
        name: "feedback.efficiency",
        kind: Kind::Double { min: 0.0, max: 1.0 },
        description: "fraction alpha_fb of the 1e51 erg per SNII given to the gas (dimensionless)",
        needs: Some("feedback"),
    },
    Spec {
        name: "star_formation.efficiency",
        kind: Kind::Double { min: 0.0, max: 1.0 },
        description: "star formation efficiency c* per free-fall time (dimensionless)",
        needs: Some("star_formation"),
    },
    Spec {
        name: "star_formation.threshold_nh_cm3",
        kind: Kind::Double {
            min: 1e-3,
            max: 1e6,
        },
        description: "hydrogen number density above which gas may form stars [cm^-3]",
        needs: Some("star_formation"),
    },
    Spec {
        name: "h2.uv_scale",
        kind: Kind::Double { min: 0.0, max: 1e4 },
        description: "factor on chi, the young stars' UV field over the gas density (dimensionless; seed fiducial 50)",
        needs: Some("h2"),
    },
    Spec {
        name: "gravity.opening_angle",
        kind: Kind::Double {
            min: 0.05,
            max: 1.2,
        },
        description: "tree opening angle theta of the geometric criterion (dimensionless)",
        needs: Some("gravity"),
    },
    Spec {
        name: "hydro.courant",
        kind: Kind::Double {
            min: 0.01,
            max: 1.0,
        },
        description: "Courant factor C of dt = C h / max v_sig (dimensionless)",
        needs: Some("hydro"),
    },
    Spec {
        name: "hydro.viscosity_alpha",
        kind: Kind::Double { min: 0.0, max: 5.0 },
        description: "Monaghan artificial viscosity alpha (dimensionless)",
        needs: Some("hydro"),
    },
    Spec {
        name: "live.cloud_max_points",
        kind: Kind::Integer {
            min: 1,
            max: 10_000_000,
        },
        description: "most points in each published particle cloud",
        needs: None,
    },
    Spec {
        name: "live.publish_every",
        kind: Kind::Integer {
            min: 1,
            max: 1_000_000,
        },
        description: "publish every this many steps",
        needs: None,
    },
    Spec {
        name: "run.paused",
        kind: Kind::Bool,
        description: "true holds the run between steps (topics and parameters stay live)",
        needs: None,
    },
];

/// The spec of a name.
pub fn spec(name: &str) -> Option<&'static Spec> {
    SPECS.iter().find(|s| s.name == name)
}

/// True when the scene has the module a parameter needs.
fn scene_has(cfg: &Config, module: &str) -> bool {
    Module::from_name(module).is_some_and(|m| cfg.has(m))
}

/// Checks a requested change: known name, right type, in range, module present.
/// Integers are accepted for doubles. Returns the value to apply.
pub fn validate(cfg: &Config, name: &str, value: Value) -> Result<Value, String> {
    let s = spec(name).ok_or_else(|| {
        let names: Vec<&str> = SPECS.iter().map(|s| s.name).collect();
        format!("unknown parameter {name}; known: {}", names.join(", "))
    })?;
    if let Some(m) = s.needs {
        if !scene_has(cfg, m) {
            return Err(format!(
                "{name} needs the {m} module, which scene {} does not enable",
                cfg.scene.name
            ));
        }
    }
    match (s.kind, value) {
        (Kind::Double { min, max }, Value::Double(_) | Value::Integer(_)) => {
            let v = value.as_f64();
            if v.is_finite() && (min..=max).contains(&v) {
                Ok(Value::Double(v))
            } else {
                Err(format!("{name} = {v} is out of range [{min}, {max}]"))
            }
        }
        (Kind::Integer { min, max }, Value::Integer(v)) => {
            if (min..=max).contains(&v) {
                Ok(Value::Integer(v))
            } else {
                Err(format!("{name} = {v} is out of range [{min}, {max}]"))
            }
        }
        (Kind::Bool, Value::Bool(b)) => Ok(Value::Bool(b)),
        (k, v) => Err(format!(
            "{name} takes {}, not {v:?}",
            match k {
                Kind::Double { .. } => "a double",
                Kind::Integer { .. } => "an integer",
                Kind::Bool => "a boolean",
            }
        )),
    }
}

/// The current value of every parameter the scene can change.
pub fn initial_values(cfg: &Config) -> Vec<(&'static str, Value)> {
    declared_values(cfg)
        .into_iter()
        .filter(|(n, _)| spec(n).is_some_and(|s| s.needs.is_none_or(|m| scene_has(cfg, m))))
        .collect()
}

/// Every parameter as the node declares it: the scene's values, and the seed's
/// fiducial ones for parameters whose module the scene lacks (a change to those
/// is refused with that reason).
pub fn declared_values(cfg: &Config) -> Vec<(&'static str, Value)> {
    SPECS
        .iter()
        .map(|s| {
            let v = match s.name {
                "gravity.opening_angle" => Value::Double(cfg.gravity.opening_angle),
                "hydro.courant" => Value::Double(cfg.hydro.courant),
                "hydro.viscosity_alpha" => Value::Double(cfg.hydro.viscosity_alpha),
                "live.cloud_max_points" => Value::Integer(cfg.live.cloud_max_points as i64),
                "live.publish_every" => Value::Integer(cfg.live.publish_every as i64),
                "run.paused" => Value::Bool(false),
                "feedback.efficiency" => Value::Double(cfg.feedback.efficiency),
                "star_formation.efficiency" => Value::Double(cfg.star_formation.efficiency),
                "star_formation.threshold_nh_cm3" => {
                    Value::Double(cfg.star_formation.threshold_nh_cm3)
                }
                "h2.uv_scale" => Value::Double(cfg.h2.uv_scale),
                other => unreachable!("no value for declared parameter {other}"),
            };
            (s.name, v)
        })
        .collect()
}

/// A validated change waiting to be applied between steps.
#[derive(Clone, Debug, PartialEq)]
pub struct Change {
    /// Parameter name.
    pub name: String,
    /// New value.
    pub value: Value,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plummer() -> Config {
        Config::load(std::path::Path::new("config/plummer.toml"), &[]).unwrap()
    }

    /// Out-of-range, wrongly typed, unknown and module-less changes are refused
    /// with a reason naming the parameter; valid ones pass (integers as doubles).
    #[test]
    fn changes_are_validated() {
        let c = plummer();
        assert_eq!(
            validate(&c, "gravity.opening_angle", Value::Double(0.5)),
            Ok(Value::Double(0.5))
        );
        assert_eq!(
            validate(&c, "gravity.opening_angle", Value::Integer(1)),
            Ok(Value::Double(1.0))
        );
        let e = validate(&c, "gravity.opening_angle", Value::Double(3.0)).unwrap_err();
        assert!(
            e.contains("gravity.opening_angle") && e.contains("[0.05, 1.2]"),
            "{e}"
        );
        let e = validate(&c, "gravity.opening_angle", Value::Bool(true)).unwrap_err();
        assert!(e.contains("a double"), "{e}");
        let e = validate(&c, "feedback.efficiency", Value::Double(0.1)).unwrap_err();
        assert!(e.contains("feedback module"), "{e}");
        let e = validate(&c, "nope", Value::Double(0.1)).unwrap_err();
        assert!(e.contains("unknown parameter nope"), "{e}");
        assert!(validate(&c, "live.publish_every", Value::Integer(0)).is_err());
        assert_eq!(
            validate(&c, "run.paused", Value::Bool(true)),
            Ok(Value::Bool(true))
        );
        let names: Vec<&str> = initial_values(&c).iter().map(|(n, _)| *n).collect();
        assert_eq!(
            names,
            [
                "gravity.opening_angle",
                "live.cloud_max_points",
                "live.publish_every",
                "run.paused"
            ]
        );
    }
}
