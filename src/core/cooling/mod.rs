//! Radiative cooling (seed ch. 4 §3). Above 10^4 K: the Sutherland & Dopita
//! (1993) CIE tables ([`sd93`]); the integration of the energy equation at
//! fixed density ([`integrate`]). The metal fine-structure and H2 terms below
//! 10^4 K, and the coupling to the step, follow.

pub mod integrate;
pub mod sd93;
