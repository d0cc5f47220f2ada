//! Run-time parameters: what can change while a run goes on — one row per
//! parameter ([`SPECS`]) with its type, range, unit, meaning, the physics
//! module it needs, its value in a scene file and where a change goes. A change is validated when it is
//! asked for (refused with a reason, nothing changes), queued, and applied by
//! the runner between two steps.

use crate::config::Config;
use crate::core::scene::Module;
use crate::core::sim::Simulation;

/// The value of a parameter.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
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

/// Where an accepted change goes, between two steps.
#[derive(Clone, Copy, Debug)]
pub enum Apply {
    /// Into the simulation's parameters (a no-op when the module is off).
    Sim(fn(&mut Simulation, f64)),
    /// The runner's own state (`run.paused`).
    Runner,
    /// The observers only (the live node's rates and budgets), through their
    /// `on_parameter`.
    Observers,
}

/// One run-time parameter: everything about it in one row.
#[derive(Clone, Copy, Debug)]
pub struct Spec {
    /// Name, as in the scene file (`section.key`).
    pub name: &'static str,
    /// Type and range (the range constant the scene-file validation uses too).
    pub kind: Kind,
    /// Unit of the value (`""` when dimensionless).
    pub unit: &'static str,
    /// One line saying what it is.
    pub description: &'static str,
    /// The physics module it needs, if any; without it a change is refused.
    pub needs: Option<Module>,
    /// Its value in a scene file (the configured start of a run).
    pub initial: fn(&Config) -> Value,
    /// Where a change goes.
    pub apply: Apply,
}

const fn double(r: crate::core::range::Range) -> Kind {
    Kind::Double {
        min: r.min,
        max: r.max,
    }
}

const fn integer((min, max): (i64, i64)) -> Kind {
    Kind::Integer { min, max }
}

/// Every run-time parameter.
pub const SPECS: &[Spec] = &[
    Spec {
        name: "feedback.efficiency",
        kind: double(crate::core::feedback::EFFICIENCY_RANGE),
        unit: "",
        description: "fraction alpha_fb of the 1e51 erg per SNII given to the gas (dimensionless)",
        needs: Some(Module::Feedback),
        initial: |c| Value::Double(c.feedback.efficiency),
        apply: Apply::Sim(|s, x| {
            if let Some(f) = &mut s.feedback {
                f.efficiency = x;
            }
        }),
    },
    Spec {
        name: "star_formation.efficiency",
        kind: double(crate::core::star_formation::EFFICIENCY_RANGE),
        unit: "",
        description: "star formation efficiency c* per free-fall time (dimensionless)",
        needs: Some(Module::StarFormation),
        initial: |c| Value::Double(c.star_formation.efficiency),
        apply: Apply::Sim(|s, x| {
            if let Some(f) = &mut s.star_formation {
                f.efficiency = x;
            }
        }),
    },
    Spec {
        name: "star_formation.threshold_nh_cm3",
        kind: double(crate::core::star_formation::THRESHOLD_NH_CM3_RANGE),
        unit: "cm^-3",
        description: "hydrogen number density above which gas may form stars [cm^-3]",
        needs: Some(Module::StarFormation),
        initial: |c| Value::Double(c.star_formation.threshold_nh_cm3),
        apply: Apply::Sim(|s, x| {
            if let Some(f) = &mut s.star_formation {
                f.threshold_nh_cm3 = x;
            }
        }),
    },
    Spec {
        name: "h2.uv_scale",
        kind: double(crate::core::h2::UV_SCALE_RANGE),
        unit: "",
        description: "factor on chi, the young stars' UV field over the gas density (dimensionless; the galaxy scenes tuned to 3e-3)",
        needs: Some(Module::H2),
        initial: |c| Value::Double(c.h2.uv_scale),
        apply: Apply::Sim(|s, x| {
            if let Some(h) = &mut s.h2 {
                h.params.uv_scale = x;
            }
        }),
    },
    Spec {
        name: "gravity.opening_angle",
        kind: double(crate::core::gravity::OPENING_ANGLE_RANGE),
        unit: "",
        description: "tree opening angle theta of the geometric criterion (dimensionless)",
        needs: Some(Module::Gravity),
        initial: |c| Value::Double(c.gravity.opening_angle),
        apply: Apply::Sim(|s, theta| s.gravity.params.opening.set_theta(theta)),
    },
    Spec {
        name: "hydro.courant",
        kind: double(crate::core::hydro::sph::COURANT_RANGE),
        unit: "",
        description: "Courant factor C of dt = C h / max v_sig (dimensionless)",
        needs: Some(Module::Hydro),
        initial: |c| Value::Double(c.hydro.courant),
        apply: Apply::Sim(|s, x| {
            if let Some(h) = &mut s.hydro {
                h.params.courant = x;
            }
        }),
    },
    Spec {
        name: "hydro.viscosity_alpha",
        kind: double(crate::core::hydro::sph::VISCOSITY_ALPHA_RANGE),
        unit: "",
        description: "Monaghan artificial viscosity alpha (dimensionless)",
        needs: Some(Module::Hydro),
        initial: |c| Value::Double(c.hydro.viscosity_alpha),
        apply: Apply::Sim(|s, x| {
            if let Some(h) = &mut s.hydro {
                h.params.alpha = x;
            }
        }),
    },
    Spec {
        name: "live.cloud_max_points",
        kind: integer(crate::config::CLOUD_MAX_POINTS_RANGE),
        unit: "points",
        description: "most points in each published particle cloud",
        needs: None,
        initial: |c| Value::Integer(c.live.cloud_max_points as i64),
        apply: Apply::Observers,
    },
    Spec {
        name: "live.publish_every",
        kind: integer(crate::config::PUBLISH_EVERY_RANGE),
        unit: "steps",
        description: "publish every this many steps",
        needs: None,
        initial: |c| Value::Integer(c.live.publish_every as i64),
        apply: Apply::Observers,
    },
    Spec {
        name: "run.paused",
        kind: Kind::Bool,
        unit: "",
        description: "true holds the run between steps (topics and parameters stay live)",
        needs: None,
        initial: |_| Value::Bool(false),
        apply: Apply::Runner,
    },
];

/// The spec of a name.
pub fn spec(name: &str) -> Option<&'static Spec> {
    SPECS.iter().find(|s| s.name == name)
}

/// Checks a requested change: known name, right type, in range, module present.
/// Integers are accepted for doubles. Returns the value to apply.
pub fn validate(cfg: &Config, name: &str, value: Value) -> Result<Value, String> {
    let s = spec(name).ok_or_else(|| {
        let names: Vec<&str> = SPECS.iter().map(|s| s.name).collect();
        format!("unknown parameter {name}; known: {}", names.join(", "))
    })?;
    if let Some(m) = s.needs {
        if !cfg.has(m) {
            return Err(format!(
                "{name} needs the {} module, which scene {} does not enable",
                m.name(),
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
    SPECS
        .iter()
        .filter(|s| s.needs.is_none_or(|m| cfg.has(m)))
        .map(|s| (s.name, (s.initial)(cfg)))
        .collect()
}

/// Every parameter as the node declares it: the scene's values, also for
/// parameters whose module the scene lacks (a change to those is refused
/// with that reason).
pub fn declared_values(cfg: &Config) -> Vec<(&'static str, Value)> {
    SPECS.iter().map(|s| (s.name, (s.initial)(cfg))).collect()
}

/// A validated change waiting to be applied between steps.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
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
