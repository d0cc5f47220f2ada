//! # baryon
//!
//! A simulation node for isolated disc galaxies that people watch and steer while
//! it runs: tree gravity, entropy SPH and the baryonic physics of Hallé 2013 (a
//! GADGET-2 TreeSPH code extended with cooling, H2, star formation and feedback),
//! with individual power-of-two time steps, driven by scene files.
//!
//! Layers, each importing only those above it: [`core`] is the numerical
//! engine and imports no I/O; [`config`] the scene files (data and
//! validation); [`params`] the run-time parameter table; [`interfaces`] the
//! ROS 2 messages; [`snapshot`] what is published of a state; [`observe`] the
//! observer contract; [`io`] the run's files; [`setup`] config → initial
//! conditions and simulation; [`runner`] drives a run and hands each step to observers; [`adapters`] the
//! live nodes and recordings; [`outputs`] builds every output of a run in one
//! place; [`branch`] forks a run into variants run in lockstep; [`bench`]
//! the benchmark suites; [`ranks`] (feature `mpi`) the processes of a run
//! under `mpirun`, beside [`io`].

pub mod adapters;
pub mod bench;
pub mod branch;
pub mod config;
pub mod core;
pub mod heap;
pub mod interfaces;
pub mod io;
pub mod observe;
pub mod outputs;
pub mod over_ranks;
pub mod params;
#[cfg(feature = "mpi")]
pub mod ranks;
pub mod reference;
pub mod runner;
pub mod setup;
pub mod snapshot;
