//! Scenes: initial conditions and the physics modules they switch on.

pub mod kepler;
pub mod plummer;

/// A physics family a scene can switch on; one not listed costs nothing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Module {
    /// Self-gravity (tree or direct sum).
    Gravity,
}

impl Module {
    /// Every module, in the order of a step.
    pub const ALL: [Module; 1] = [Module::Gravity];

    /// The name used in scene files.
    pub fn name(self) -> &'static str {
        match self {
            Module::Gravity => "gravity",
        }
    }

    /// The module of a scene-file name.
    pub fn from_name(s: &str) -> Option<Module> {
        Module::ALL.into_iter().find(|m| m.name() == s)
    }
}
