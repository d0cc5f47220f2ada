//! # baryon
//!
//! A simulation node for isolated disc galaxies that people watch and steer while
//! it runs: Barnes–Hut gravity with spline softening and a KDK leapfrog with
//! individual power-of-two time steps (following Hallé 2013, a GADGET-2 TreeSPH code
//! with baryonic physics), driven by scene files.
//!
//! [`core`] is the numerical engine and imports no I/O; [`config`] turns scene
//! files into typed parameters; [`runner`] drives a run and hands each step to
//! observers (the stats file, and later the live adapters).

pub mod adapters;
pub mod bench;
pub mod checkpoint;
pub mod config;
pub mod core;
pub mod galaxy_tables;
#[cfg(feature = "hdf5")]
pub mod hdf5_io;
pub mod interfaces;
pub mod params;
pub mod reference;
pub mod runner;
pub mod snapshot;
