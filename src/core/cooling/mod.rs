//! Radiative cooling (seed ch. 4 §3). Above 10^4 K: the Sutherland & Dopita
//! (1993) CIE tables ([`sd93`]). The metal fine-structure and H2 terms below
//! 10^4 K and the integration of the entropy equation follow.

pub mod sd93;
