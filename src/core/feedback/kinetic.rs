//! Kinetic feedback (Navarro & White 1993; the seed's fiducial): a velocity
//! kick sqrt(2E/m) away from the star, the signal velocity at least the sum
//! of this step's kicks (the seed's feedback time-step limiter).

use super::Share;
use crate::core::particles::Particles;
use glam::DVec3;

/// Gives share `s` to gas particle `j` as a kick; `kicks` sums this step's
/// kicks per particle.
pub(super) fn kick(
    s: &Share,
    j: usize,
    p: &mut Particles,
    kicks: &mut std::collections::BTreeMap<usize, DVec3>,
) {
    let m = p.mass[j];
    let dv = s.dir * (2.0 * s.energy / m).sqrt();
    p.vel[j] += dv;
    let total = kicks.entry(j).or_insert(DVec3::ZERO);
    *total += dv;
    p.gas.v_sig_max[j] = p.gas.v_sig_max[j].max(total.length());
}
