//! SPH gas dynamics (seed ch. 3 §3.2.2): kernel and density with the fixed-mass
//! smoothing length. Forces, viscosity and the Courant step come next.

pub mod density;
pub mod forces;
pub mod kernel;
