//! The variant grammar: overrides, module switches and their names; the
//! variant's scene, validated; [`Variant::apply`], the one way a variant is
//! made from a state; a variant of a fork at the start run alone.

use super::*;
use crate::config::Config;
use crate::core::particles::Species;
use crate::core::scene::Module;
use crate::core::sim::{CoolingState, SimState, Simulation};
use crate::params::{Apply, Value};

/// Modules a branch may switch on or off (gravity and SPH shape the state
/// itself: the forces, bins and smoothing lengths the branch inherits).
pub const SWITCHABLE: [Module; 4] = [
    Module::Cooling,
    Module::H2,
    Module::StarFormation,
    Module::Feedback,
];

/// Run-time parameter values, `(name, value)`, as a runner and a checkpoint hold them.
pub type Values = Vec<(String, f64)>;

/// One change a variant makes to the state it branches from.
#[derive(Clone, Debug, PartialEq)]
pub enum Override {
    /// A run-time physics parameter (a row of [`crate::params::SPECS`] that
    /// goes into the simulation) set to a value [its unit].
    Param {
        /// Parameter name (`section.key`).
        name: &'static str,
        /// New value.
        value: f64,
    },
    /// A module switched on (with the scene's settings) or off.
    Module {
        /// The module.
        module: Module,
        /// On or off.
        on: bool,
    },
}

/// A variant: its name (the folder and namespace it gets) and its overrides.
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    /// Name: a letter, then letters, digits or `_`.
    pub name: String,
    /// What it changes, in the order given.
    pub overrides: Vec<Override>,
    /// The text it was parsed from (`name:key=value,...`).
    pub text: String,
}

/// A name usable as a folder and as a ROS 2 name token.
pub(super) fn valid_name(s: &str) -> bool {
    let mut c = s.chars();
    c.next().is_some_and(|f| f.is_ascii_alphabetic())
        && c.all(|x| x.is_ascii_alphanumeric() || x == '_')
}

/// `0.1` → `0p1`, `-2` → `m2`: a value as part of a name.
pub(super) fn name_part(v: &str) -> String {
    v.chars()
        .filter_map(|c| match c {
            '.' => Some('p'),
            '-' => Some('m'),
            '+' => None,
            c if c.is_ascii_alphanumeric() || c == '_' => Some(c),
            _ => Some('_'),
        })
        .collect()
}

impl Variant {
    /// The variant that changes nothing.
    pub fn base() -> Self {
        Self {
            name: BASE.into(),
            overrides: Vec::new(),
            text: String::new(),
        }
    }

    /// Parses `[NAME:]KEY=VALUE[,KEY=VALUE...]`: KEY a run-time physics
    /// parameter (`feedback.efficiency=0.1`) or a switchable module
    /// (`h2=off`, `feedback=on`). Without a name one is made of the
    /// overrides (`feedback_efficiency_0p1`, `no_h2`). Ranges are checked
    /// against the scene by [`Variant::config`].
    pub fn parse(text: &str) -> Result<Self, String> {
        let (name, body) = match text.split_once(':') {
            Some((n, b)) => (Some(n.trim().to_string()), b),
            None => (None, text),
        };
        let mut overrides = Vec::new();
        let mut parts = Vec::new();
        for item in body.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (key, value) = item
                .split_once('=')
                .map(|(k, v)| (k.trim(), v.trim()))
                .ok_or_else(|| format!("`{item}` is not KEY=VALUE"))?;
            if let Some(module) = Module::from_name(key) {
                if !SWITCHABLE.contains(&module) {
                    return Err(format!(
                        "{key} cannot be switched in a branch (the state's forces, bins and smoothing lengths are made with it); switchable: {}",
                        SWITCHABLE.map(Module::name).join(", ")
                    ));
                }
                let on = match value {
                    "on" | "true" => true,
                    "off" | "false" => false,
                    _ => return Err(format!("{key} takes on or off, not `{value}`")),
                };
                parts.push(format!("{}{key}", if on { "with_" } else { "no_" }));
                overrides.push(Override::Module { module, on });
                continue;
            }
            let spec = crate::params::spec(key).ok_or_else(|| {
                let names: Vec<&str> = crate::params::SPECS
                    .iter()
                    .filter(|s| matches!(s.apply, Apply::Sim(_)))
                    .map(|s| s.name)
                    .collect();
                format!(
                    "unknown variant key {key}; a variant takes the run-time physics parameters ({}) and module switches ({} = on|off)",
                    names.join(", "),
                    SWITCHABLE.map(Module::name).join(", ")
                )
            })?;
            if !matches!(spec.apply, Apply::Sim(_)) {
                return Err(format!(
                    "{key} is not a physics parameter; set it on the variant's running node"
                ));
            }
            let v: f64 = value
                .parse()
                .map_err(|_| format!("{key} takes a number, not `{value}`"))?;
            parts.push(format!("{}_{}", key.replace('.', "_"), name_part(value)));
            overrides.push(Override::Param {
                name: spec.name,
                value: v,
            });
        }
        if overrides.is_empty() {
            return Err(format!("variant `{text}` changes nothing"));
        }
        let name = name.unwrap_or_else(|| parts.join("__"));
        if !valid_name(&name) || name == BASE {
            return Err(format!(
                "variant name `{name}`: a letter, then letters, digits or _ (and not `{BASE}`, the run continued as it is)"
            ));
        }
        Ok(Self {
            name,
            overrides,
            text: text.to_string(),
        })
    }

    /// The scene configuration of this variant: `base` with the modules
    /// switched and the parameters set, validated like a scene file (the
    /// modules' rules), each parameter against its range and module.
    pub fn config(&self, base: &Config) -> Result<Config, String> {
        let mut modules = base.scene.modules.clone();
        let mut sets = Vec::new();
        for o in &self.overrides {
            match *o {
                Override::Module { module, on } => {
                    modules.retain(|m| m != module.name());
                    if on {
                        modules.push(module.name().to_string());
                    }
                }
                Override::Param { name, value } => sets.push(format!("{name}={value:?}")),
            }
        }
        let listed: Vec<String> = modules.iter().map(|m| format!("{m:?}")).collect();
        sets.push(format!("scene.modules=[{}]", listed.join(", ")));
        let text = toml::to_string(base).map_err(|e| e.to_string())?;
        let cfg = unbranched(&Config::from_toml(&text, &sets).map_err(|e| e.to_string())?);
        for o in &self.overrides {
            if let Override::Param { name, value } = *o {
                crate::params::validate(&cfg, name, Value::Double(value))?;
            }
        }
        Ok(cfg)
    }

    /// The variant's simulation from `state` (the branch step) and the
    /// run-time `parameters` there: modules switched (a module switched on
    /// takes the scene's settings; H2 switched off leaves every gas particle
    /// molecule-free, as a run without it has them), then the parameters
    /// applied as a run-time change applies them. Returns the simulation,
    /// its parameter values and the variant's configuration.
    pub fn apply(
        &self,
        mut state: SimState,
        parameters: &[(String, f64)],
        base: &Config,
    ) -> Result<(Simulation, Values, Config), String> {
        let cfg = self.config(base)?;
        let physics = crate::setup::physics(&cfg);
        let gamma = state
            .hydro
            .map_or(crate::core::units::GAMMA_MONATOMIC, |h| h.params.gamma);
        for o in &self.overrides {
            let Override::Module { module, on } = *o else {
                continue;
            };
            // A module already in the requested state keeps its run-time values.
            let present = match module {
                Module::H2 => state.h2.is_some(),
                Module::Cooling => state.cooling.is_some(),
                Module::StarFormation => state.star_formation.is_some(),
                _ => state.feedback.is_some(),
            };
            if present == on {
                continue;
            }
            match module {
                Module::H2 => {
                    state.h2 = physics.h2;
                    if !on {
                        let ng = state.particles.count(Species::Gas);
                        state.particles.gas.h2_fraction[..ng].fill(0.0);
                    }
                }
                Module::Cooling => {
                    state.cooling = physics.cooling_floor_k.map(|floor_k| CoolingState {
                        floor_k,
                        gamma,
                        hd: physics.cooling_hd,
                        solver: Default::default(),
                    })
                }
                Module::StarFormation => state.star_formation = physics.star_formation,
                _ => state.feedback = physics.feedback,
            }
        }
        let mut sim = Simulation::from_state(state);
        // The values as they were, less those of modules now off, plus the
        // scene's for modules now on, then the overrides.
        let mut values: Vec<(String, f64)> = parameters
            .iter()
            .filter(|(n, _)| {
                crate::params::spec(n)
                    .and_then(|s| s.needs)
                    .is_none_or(|m| cfg.has(m))
            })
            .cloned()
            .collect();
        for (n, v) in crate::params::initial_values(&cfg) {
            if !values.iter().any(|(k, _)| k == n) {
                values.push((n.to_string(), v.as_f64()));
            }
        }
        for o in &self.overrides {
            if let Override::Param { name, value } = *o {
                if let Some(Apply::Sim(apply)) = crate::params::spec(name).map(|s| s.apply) {
                    apply(&mut sim, value);
                }
                match values.iter_mut().find(|(n, _)| n == name) {
                    Some(p) => p.1 = value,
                    None => values.push((name.to_string(), value)),
                }
            }
        }
        Ok((sim, values, cfg))
    }
}

/// The configuration of the variant `name` of `scene`'s fork at the start
/// (`[branch]` with `at_myr` 0), to run alone as a run of its own (`base`:
/// the scene unforked): a variant forked at the start is that run, so the
/// seed's grid can go as separate jobs (one `mpirun` each, a job array) and
/// its folders sit where the branched run puts them, `OUT/<name>/`.
pub fn alone(scene: &Config, name: &str) -> Result<Config, String> {
    let b = &scene.branch;
    if b.variants.is_empty() {
        return Err("the scene has no [branch] variants".into());
    }
    if b.at_myr.is_none_or(|t| t > 0.0) {
        return Err(format!(
            "its variants fork from the running scene at {} Myr, not at the start: only a fork at the start (branch.at_myr = 0) makes each variant a run of its own",
            b.at_myr.unwrap_or(f64::NAN)
        ));
    }
    if name == BASE {
        return Ok(unbranched(scene));
    }
    match b
        .variants
        .iter()
        .filter_map(|t| Variant::parse(t).ok())
        .find(|v| v.name == name)
    {
        Some(v) => v.config(scene),
        None => Err(format!(
            "no variant {name} in [branch] (it has {})",
            variant_names(scene).join(", ")
        )),
    }
}

/// The names of `base` and of the variants of `scene`'s `[branch]` that parse.
pub fn variant_names(scene: &Config) -> Vec<String> {
    std::iter::once(BASE.to_string())
        .chain(
            scene
                .branch
                .variants
                .iter()
                .filter_map(|t| Variant::parse(t).ok().map(|v| v.name)),
        )
        .collect()
}

/// `cfg` without its fork (`[branch]` keeps only its comparison interval):
/// the configuration in a variant's folder, which is not forked again when
/// the folder is resumed.
pub fn unbranched(cfg: &Config) -> Config {
    let mut c = cfg.clone();
    c.branch = crate::config::BranchConfig {
        compare_every_myr: cfg.branch.compare_every_myr,
        ..Default::default()
    };
    c
}
