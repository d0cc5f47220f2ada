//! Exact reference solutions the tests and benchmarks compare the code with;
//! they share nothing with the solvers they check.

pub mod cooling;
pub mod riemann;
