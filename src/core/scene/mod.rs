//! Scenes: initial conditions and the physics modules they switch on.

pub mod galaxy;
pub mod gas;
pub mod kepler;
pub mod plummer;
pub mod slab;
pub mod star_forming;

/// A physics family a scene can switch on; one not listed costs nothing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Module {
    /// Self-gravity (tree or direct sum).
    Gravity,
    /// SPH pressure forces, viscosity and the Courant step for the gas.
    Hydro,
    /// Radiative cooling of the gas (the seed's cooling function).
    Cooling,
    /// The molecular fraction of the gas (KMT, shielded against young stars' UV).
    H2,
    /// Stochastic star formation.
    StarFormation,
    /// Supernova feedback of the new stars.
    Feedback,
}

impl Module {
    /// Every module, in the order of a step.
    pub const ALL: [Module; 6] = [
        Module::Gravity,
        Module::Hydro,
        Module::StarFormation,
        Module::Feedback,
        Module::H2,
        Module::Cooling,
    ];

    /// The name used in scene files.
    pub fn name(self) -> &'static str {
        match self {
            Module::Gravity => "gravity",
            Module::Hydro => "hydro",
            Module::Cooling => "cooling",
            Module::H2 => "h2",
            Module::StarFormation => "star_formation",
            Module::Feedback => "feedback",
        }
    }

    /// The module of a scene-file name.
    pub fn from_name(s: &str) -> Option<Module> {
        Module::ALL.into_iter().find(|m| m.name() == s)
    }
}
