//! The finiteness check after each step: the first bad quantity names the
//! module that made it, the same on every rank.

use super::*;
use crate::core::domain::{self};
use crate::core::particles::{Particles, Species};
use glam::DVec3;
use rayon::prelude::*;

/// A non-finite value found in the particle state after a step.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("non-finite {quantity} of particle id {id} ({species}) after step {step}, from the {module} module ({count} particle(s) affected); the run stops")]
pub struct NonFinite {
    /// Step at which it appeared.
    pub step: u64,
    /// Id of the first particle (lowest id) with a non-finite value.
    pub id: u64,
    /// Its species.
    pub species: &'static str,
    /// Which quantity (`acceleration`, `potential`, `velocity`, `position`).
    pub quantity: &'static str,
    /// The module that computes it (`gravity` or `integrator`).
    pub module: &'static str,
    /// How many particles have a non-finite value of that quantity.
    pub count: usize,
}

/// Everything a run needs to continue bit-identically: the particle state, the

impl Simulation {
    /// Checks every particle's position, acceleration, potential and velocity, in
    /// the order a step computes them (drift, forces, kick), so that the first
    /// quantity found bad names the module where the value went wrong: a bad
    /// velocity shows first in its own particle's drifted position, a bad force
    /// in the accelerations before the kick spreads it to velocities.
    pub fn check_finite(&self) -> Result<(), NonFinite> {
        let p = &self.particles;
        type Check = (&'static str, &'static str, fn(&Particles, usize) -> bool);
        let checks: [Check; 7] = [
            ("position", "integrator (drift)", |p, i| {
                p.pos[i].is_finite()
            }),
            ("acceleration", "gravity or hydro forces", |p, i| {
                p.acc[i].is_finite()
            }),
            ("potential", "gravity", |p, i| p.pot[i].is_finite()),
            ("density", "hydro (density)", |p, i| {
                i >= p.count(Species::Gas) || p.gas.rho[i].is_finite()
            }),
            ("smoothing length", "hydro (density)", |p, i| {
                i >= p.count(Species::Gas) || p.gas.h[i].is_finite()
            }),
            ("velocity", "integrator (kick)", |p, i| p.vel[i].is_finite()),
            ("entropy", "hydro (entropy kick)", |p, i| {
                i >= p.count(Species::Gas) || p.gas.entropy[i].is_finite()
            }),
        ];
        // (check, lowest id, its species, count) of this rank's first failing check.
        let mut found: Option<(usize, u64, usize, usize)> = None;
        // One parallel scan of the arrays says whether any value is bad; only
        // then are the checks run one by one to name the first.
        let ng = p.count(Species::Gas);
        let g = &p.gas;
        let finite = |v: &[f64]| v.par_iter().all(|x| x.is_finite());
        let finite3 = |v: &[DVec3]| v.par_iter().all(|x| x.is_finite());
        let clean = finite3(&p.pos)
            && finite3(&p.acc)
            && finite(&p.pot)
            && finite(&g.rho[..ng])
            && finite(&g.h[..ng])
            && finite3(&p.vel)
            && finite(&g.entropy[..ng]);
        for (k, (_, _, ok)) in checks.iter().enumerate().filter(|_| !clean) {
            let bad: Vec<usize> = (0..p.len()).filter(|&i| !ok(p, i)).collect();
            if let Some(&first) = bad.iter().min_by_key(|&&i| p.id[i]) {
                found = Some((k, p.id[first], p.species_of(first) as usize, bad.len()));
                break;
            }
        }
        // Every rank learns of a failure anywhere (and stops with the same
        // message): the earliest check failing on any rank, its lowest id.
        if let Some(c) = self.comm() {
            let all: Vec<Option<(usize, u64, usize, usize)>> = domain::gather_all(c, &found);
            let first = all.iter().flatten().min_by_key(|f| (f.0, f.1)).copied();
            found = first.map(|(k, id, sp, _)| {
                let count = all.iter().flatten().filter(|f| f.0 == k).map(|f| f.3).sum();
                (k, id, sp, count)
            });
        }
        if let Some((k, id, species, count)) = found {
            let (quantity, module, _) = checks[k];
            return Err(NonFinite {
                step: self.step,
                id,
                species: Species::ALL[species].name(),
                quantity,
                module,
                count,
            });
        }
        Ok(())
    }
}
