//! SPH gas dynamics (seed ch. 3 §3.2.2, ch. 4 §2.2): kernel, density with the
//! fixed-mass smoothing length, forces with viscosity, and the engine that runs
//! them on the active gas of a step.

pub mod density;
pub mod eos;
pub mod forces;
pub mod halo;
pub mod kernel;
pub mod pairs;
pub mod ranks;
pub mod sph;
