//! Radiative cooling (seed ch. 4 §3). Above 10^4 K: the Sutherland & Dopita
//! (1993) CIE tables ([`sd93`]). Below: metal fine-structure lines from level
//! populations ([`levels`]). The integration of the energy equation at fixed
//! density ([`integrate`]). H2 and HD, the abundances, the tabulation and the
//! coupling to the step follow.

pub mod h2;
pub mod integrate;
pub mod levels;
pub mod sd93;
pub mod seed;
