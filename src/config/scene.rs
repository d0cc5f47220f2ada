//! `[scene]`: the scene's name, modules and seed.

use super::check::*;
use super::ConfigError;
use crate::core::scene::Module;
use serde::{Deserialize, Serialize};

/// `[scene]`: what is simulated.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SceneConfig {
    /// Scene name, used for the default output folder.
    pub name: String,
    /// Seed of every random draw of the run (default 1).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Physics modules switched on, e.g. `["gravity"]`; modules not listed cost nothing.
    #[serde(default)]
    pub modules: Vec<String>,
}

pub(super) fn default_seed() -> u64 {
    1
}

impl SceneConfig {
    /// Checks `[scene]`: a name, known modules.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            !self.name.is_empty(),
            "scene.name",
            "\"\"",
            "a non-empty name",
        )?;
        for m in &self.modules {
            if Module::from_name(m).is_none() {
                let names: Vec<&str> = Module::ALL.iter().map(|m| m.name()).collect();
                return Err(invalid(
                    "scene.modules",
                    format!("\"{m}\""),
                    &format!("one of {names:?}"),
                ));
            }
        }
        Ok(())
    }
}
