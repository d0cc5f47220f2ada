//! Thermal feedback: the share raises the gas's entropy at fixed density by
//! E/m, its cooling is switched off for a while, and its signal velocity is
//! raised to twice the new sound speed.

use super::Share;
use crate::core::hydro::eos::{entropy_from_u, u_from_entropy};
use crate::core::particles::Particles;

/// Gives share `s` to gas particle `j` at time `t` as heat, its cooling off
/// until `t + cooling_off` [internal time].
pub(super) fn heat(s: &Share, j: usize, p: &mut Particles, gamma: f64, t: f64, cooling_off: f64) {
    let m = p.mass[j];
    let g = &mut p.gas;
    let du = s.energy / m;
    g.entropy[j] += entropy_from_u(gamma, du, g.rho[j]);
    g.cooling_off_until[j] = g.cooling_off_until[j].max(t + cooling_off);
    let u = u_from_entropy(gamma, g.entropy[j], g.rho[j]);
    let c = (gamma * (gamma - 1.0) * u).sqrt();
    g.v_sig_max[j] = g.v_sig_max[j].max(2.0 * c);
}
