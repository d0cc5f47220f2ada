//! The simulation core: pure numerics, no I/O, no middleware.

pub mod cooling;
pub mod diagnostics;
pub mod domain;
pub mod feedback;
pub mod gravity;
pub mod h2;
pub mod hydro;
pub mod integrator;
pub mod mix;
pub mod par;
pub mod particles;
pub mod range;
pub mod scene;
pub mod sim;
pub mod space;
pub mod star_formation;
pub mod tree;
pub mod units;
