//! Scene files: TOML → typed configuration, with errors that name the key.
//!
//! Every section rejects unknown keys; every value is checked against its allowed
//! range by [`Config::validate`]. Keys carry their units in their names
//! (`softening_kpc`, `end_myr`). `--set a.b=value` overrides edit the parsed table
//! before it is typed, so they are checked exactly like the file.

mod branch;
mod check;
mod cooling;
mod gravity;
mod h2;
mod hydro;
mod ic;
mod live;
mod output;
mod scene;
mod star_formation;
mod time;

pub use crate::core::feedback::section::{FeedbackConfig, FeedbackKind};
pub use branch::{BranchConfig, BASE_VARIANT};
pub(crate) use check::{check, int_in, invalid, number_in, positive};
pub use cooling::CoolingConfig;
pub use gravity::{GravityConfig, GravitySolver, OpeningCriterion};
use h2::validate_h2;
pub use hydro::HydroConfig;
pub use ic::{IcConfig, ListedParticle};
pub use live::{LiveConfig, ZenohMode, CLOUD_MAX_POINTS_RANGE, PUBLISH_EVERY_RANGE};
pub use output::OutputConfig;
pub use scene::SceneConfig;
pub use star_formation::StarFormationConfig;
pub use time::TimeConfig;

use crate::core::h2::H2Params;
use crate::core::scene::Module;
use crate::core::space::Boundary;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A configuration problem, naming the key, the value and what is allowed.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The TOML is malformed.
    #[error("{0}")]
    Syntax(String),
    /// A key is unknown, missing or of the wrong type.
    #[error("{key}: {message}")]
    Schema {
        /// Dotted key path.
        key: String,
        /// What serde said.
        message: String,
    },
    /// A value is outside its allowed range.
    #[error("{key} = {value} is not allowed: expected {allowed}")]
    Invalid {
        /// Dotted key path.
        key: String,
        /// The value given.
        value: String,
        /// The allowed values.
        allowed: String,
    },
    /// The initial-condition file is unusable.
    #[error("ic.path: {0}")]
    InitialConditions(String),
    /// A `--set` override is not of the form key=value.
    #[error("--set {0}: expected key=value, e.g. gravity.opening_angle=0.5")]
    Override(String),
}

/// A whole scene file.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Name, seed and physics modules of the scene.
    pub scene: SceneConfig,
    /// Initial conditions.
    pub ic: IcConfig,
    /// Gravity solver settings.
    #[serde(default)]
    pub gravity: GravityConfig,
    /// SPH settings (used when the scene lists `hydro`).
    #[serde(default)]
    pub hydro: HydroConfig,
    /// Radiative cooling settings (used when the scene lists `cooling`).
    #[serde(default)]
    pub cooling: CoolingConfig,
    /// Molecular fraction settings (used when the scene lists `h2`).
    #[serde(default)]
    pub h2: H2Params,
    /// Star formation settings (used when the scene lists `star_formation`).
    #[serde(default)]
    pub star_formation: StarFormationConfig,
    /// Feedback settings (used when the scene lists `feedback`).
    #[serde(default)]
    pub feedback: FeedbackConfig,
    /// Time integration and run length.
    #[serde(default)]
    pub time: TimeConfig,
    /// Output files.
    #[serde(default)]
    pub output: OutputConfig,
    /// The live node: topics, endpoints, rates.
    #[serde(default)]
    pub live: LiveConfig,
    /// A fork of the run into variants (none by default).
    #[serde(default)]
    pub branch: BranchConfig,
}

impl Config {
    /// Reads, overrides and validates a scene file.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, overrides)
    }

    /// Parses, overrides and validates scene-file text.
    pub fn from_toml(text: &str, overrides: &[String]) -> Result<Config, ConfigError> {
        let mut table: toml::Table =
            toml::from_str(text).map_err(|e| ConfigError::Syntax(e.to_string()))?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        Self::domain_from_environment(&mut table, std::env::var("ROS_DOMAIN_ID").ok().as_deref())?;
        let cfg: Config =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let key = e.path().to_string();
                ConfigError::Schema {
                    key: if key == "." {
                        "(top level)".into()
                    } else {
                        key
                    },
                    message: e.into_inner().to_string().trim().to_string(),
                }
            })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// `live.domain_id` from `ROS_DOMAIN_ID` (as every ROS 2 node takes it) where
    /// neither the file nor an override sets it; an empty variable is unset.
    fn domain_from_environment(
        table: &mut toml::Table,
        env: Option<&str>,
    ) -> Result<(), ConfigError> {
        let Some(text) = env.map(str::trim).filter(|t| !t.is_empty()) else {
            return Ok(());
        };
        let live = table
            .entry("live")
            .or_insert_with(|| toml::Value::Table(Default::default()));
        let Some(live) = live.as_table_mut() else {
            return Ok(());
        };
        if live.contains_key("domain_id") {
            return Ok(());
        }
        let id: u16 = text.parse().ok().filter(|&d| d <= 232).ok_or_else(|| {
            invalid(
                "ROS_DOMAIN_ID (environment)",
                text,
                "an integer in [0, 232]",
            )
        })?;
        live.insert("domain_id".into(), toml::Value::Integer(id.into()));
        Ok(())
    }

    /// Checks every value against its allowed range, section by section, then
    /// the rules across sections.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.scene.validate()?;
        self.ic.validate()?;
        self.hydro.validate()?;
        self.cooling.validate()?;
        self.live.validate()?;
        self.star_formation.validate()?;
        self.feedback.validate()?;
        validate_h2(&self.h2)?;
        self.gravity.validate()?;
        self.time.validate()?;
        self.output.validate()?;
        self.branch.validate()?;
        self.module_rules()
    }

    /// The rules across sections: which modules need which, and which initial
    /// conditions allow which modules.
    fn module_rules(&self) -> Result<(), ConfigError> {
        for m in [Module::StarFormation, Module::Feedback] {
            if self.has(m) && !self.has(Module::Hydro) {
                return Err(invalid(
                    "scene.modules",
                    format!("{:?}", self.scene.modules),
                    &format!(
                        "\"hydro\" with \"{}\" (it reads SPH densities and neighbours)",
                        m.name()
                    ),
                ));
            }
        }
        // Feedback comes from stars born in the run; only scenes that start
        // with such stars (feedback_blast, a file with PartType4) do without.
        let born_stars = matches!(
            self.ic,
            IcConfig::FeedbackBlast { .. } | IcConfig::File { .. }
        );
        if self.has(Module::Feedback) && !self.has(Module::StarFormation) && !born_stars {
            return Err(invalid(
                "scene.modules",
                format!("{:?}", self.scene.modules),
                "\"star_formation\" with \"feedback\" (feedback comes from the stars formed), except for feedback_blast and file initial conditions",
            ));
        }
        let is_box = matches!(self.ic, IcConfig::CoolingBox { .. });
        let is_slab = matches!(self.ic, IcConfig::H2Slab { .. });
        for m in [Module::Cooling, Module::H2] {
            if self.has(m) && !self.has(Module::Hydro) && !is_box && !is_slab {
                return Err(invalid(
                    "scene.modules",
                    format!("{:?}", self.scene.modules),
                    &format!("\"hydro\" with \"{}\" (gas densities come from SPH), except for the static scenes cooling_box and h2_slab", m.name()),
                ));
            }
        }
        // The molecular fraction acts on the gas only through cooling (and the
        // static slab exists to measure it alone).
        if self.has(Module::H2) && !self.has(Module::Cooling) && !is_slab {
            return Err(invalid(
                "scene.modules",
                format!("{:?}", self.scene.modules),
                "\"cooling\" with \"h2\" (f_H2 acts on the gas through the H2 cooling), except for the static h2_slab",
            ));
        }
        if is_slab
            && (self.has(Module::Hydro) || self.has(Module::Gravity) || !self.has(Module::H2))
        {
            return Err(invalid(
                "scene.modules",
                format!("{:?}", self.scene.modules),
                "[\"h2\"] or [\"h2\", \"cooling\"] for ic.kind = \"h2_slab\" (its gas is static)",
            ));
        }
        if is_box && (self.has(Module::Hydro) || self.has(Module::Gravity)) {
            return Err(invalid(
                "scene.modules",
                format!("{:?}", self.scene.modules),
                "[\"cooling\"] alone for ic.kind = \"cooling_box\" (its particles cool at fixed density)",
            ));
        }
        if self.has(Module::Gravity) && self.ic.boundary() != Boundary::Open {
            return Err(invalid(
                "scene.modules",
                "[\"gravity\", ...]",
                "no \"gravity\" with a periodic box (sod, sedov, gas_box): periodic gravity needs Ewald sums, which baryon does not have",
            ));
        }
        Ok(())
    }

    /// True when the scene lists `m` among its modules.
    pub fn has(&self, m: Module) -> bool {
        self.scene.modules.iter().any(|s| s == m.name())
    }

    /// The output folder: `output.dir`, or `out/<scene name>`.
    pub fn output_dir(&self) -> PathBuf {
        self.output
            .dir
            .clone()
            .unwrap_or_else(|| PathBuf::from("out").join(&self.scene.name))
    }
}

/// Sets `a.b.c = value` in a TOML table; the value is parsed as TOML, or taken
/// as a string when it does not parse.
fn apply_override(table: &mut toml::Table, spec: &str) -> Result<(), ConfigError> {
    let (key, value) = spec
        .split_once('=')
        .ok_or_else(|| ConfigError::Override(spec.into()))?;
    let key = key.trim();
    if key.is_empty() {
        return Err(ConfigError::Override(spec.into()));
    }
    let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {}", value.trim()))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.trim().to_string()));
    let parts: Vec<&str> = key.split('.').collect();
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry.as_table_mut().ok_or_else(|| ConfigError::Schema {
            key: key.into(),
            message: format!("`{p}` is not a table"),
        })?;
    }
    t.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}
