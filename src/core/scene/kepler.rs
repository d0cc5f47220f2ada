//! Two bodies on a Kepler orbit, started at apocentre in their centre-of-mass frame.

use crate::core::particles::{Particles, Species};
use crate::core::units::G;
use glam::DVec3;
use std::f64::consts::PI;

/// Parameters of a two-body orbit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeplerParams {
    /// Mass of the first body [1e10 M☉].
    pub mass_1: f64,
    /// Mass of the second body [1e10 M☉].
    pub mass_2: f64,
    /// Semi-major axis of the relative orbit [kpc].
    pub semi_major_axis: f64,
    /// Eccentricity, in [0, 1).
    pub eccentricity: f64,
}

impl KeplerParams {
    /// Orbital period 2π sqrt(a³ / G M) [internal time units].
    pub fn period(&self) -> f64 {
        2.0 * PI * (self.semi_major_axis.powi(3) / (G * (self.mass_1 + self.mass_2))).sqrt()
    }

    /// Relative separation vector (body 2 − body 1) at time `t` after apocentre
    /// [kpc], from Kepler's equation solved by Newton iteration.
    pub fn separation_at(&self, t: f64) -> DVec3 {
        let e = self.eccentricity;
        let a = self.semi_major_axis;
        // Mean anomaly counted from pericentre; apocentre is M = π.
        let mean = PI + 2.0 * PI * t / self.period();
        let mut ecc = mean;
        for _ in 0..100 {
            let f = ecc - e * ecc.sin() - mean;
            ecc -= f / (1.0 - e * ecc.cos());
            if f.abs() < 1e-15 {
                break;
            }
        }
        // Pericentre along −x, so that apocentre (the start) is along +x.
        let x = a * (ecc.cos() - e);
        let y = a * (1.0 - e * e).sqrt() * ecc.sin();
        DVec3::new(-x, -y, 0.0)
    }
}

/// The two bodies (as disc stars, ids 0 and 1), at apocentre on the x axis.
pub fn kepler(params: &KeplerParams) -> Particles {
    let (m1, m2) = (params.mass_1, params.mass_2);
    let mt = m1 + m2;
    let e = params.eccentricity;
    let r = params.semi_major_axis * (1.0 + e);
    let v = (G * mt * (1.0 - e) / (params.semi_major_axis * (1.0 + e))).sqrt();
    let sep = DVec3::new(r, 0.0, 0.0);
    let vrel = DVec3::new(0.0, -v, 0.0);
    let mut p = Particles::new();
    p.push(Species::Disc, 0, m1, -sep * (m2 / mt), -vrel * (m2 / mt));
    p.push(Species::Disc, 1, m2, sep * (m1 / mt), vrel * (m1 / mt));
    p
}
