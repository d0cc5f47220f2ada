//! Scenes for star formation and feedback: `sf_box`, a uniform dense periodic
//! gas box in which a standing velocity wave makes half the gas converge (so
//! the ∇·v < 0 rule selects exactly that half), and `feedback_blast`, one star
//! placed by hand in a uniform box, whose feedback is given at the start.

use super::gas::{h_guess, lattice};
use crate::core::particles::Particles;
use crate::core::space::Boundary;
use crate::core::units::{rho_of_n_h, u_of_temperature};
use glam::DVec3;

/// A uniform periodic box of gas.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UniformGas {
    /// Particles per side.
    pub n_side: usize,
    /// Side [kpc].
    pub size_kpc: f64,
    /// Hydrogen density [cm⁻³].
    pub n_h_cm3: f64,
    /// Temperature [K].
    pub temperature_k: f64,
    /// Adiabatic index.
    pub gamma: f64,
}

impl UniformGas {
    /// The lattice of gas at rest and its periodic boundary.
    pub fn particles(&self) -> (Particles, Boundary) {
        let dx = self.size_kpc / self.n_side as f64;
        let rho = rho_of_n_h(self.n_h_cm3);
        let m = rho * dx * dx * dx;
        let a = crate::core::hydro::eos::entropy_from_u(
            self.gamma,
            u_of_temperature(self.temperature_k, self.gamma),
            rho,
        );
        let mut p = Particles::new();
        for (k, x) in lattice([self.n_side; 3], dx, DVec3::ZERO)
            .into_iter()
            .enumerate()
        {
            p.push_gas(k as u64, m, x, DVec3::ZERO, a, h_guess(m, rho, 50.0));
        }
        (
            p,
            Boundary::Periodic {
                size: DVec3::splat(self.size_kpc),
            },
        )
    }
}

/// The `sf_box`: uniform gas with v_x = A sin(2π x / L), converging where
/// cos(2π x / L) < 0.
pub fn sf_box(g: &UniformGas, wave_km_s: f64) -> (Particles, Boundary) {
    let (mut p, b) = g.particles();
    let k = std::f64::consts::TAU / g.size_kpc;
    for v in 0..p.len() {
        p.vel[v].x = wave_km_s * (k * p.pos[v].x).sin();
    }
    (p, b)
}

/// The `feedback_blast`: uniform gas at rest and one star of `star_mass_msun`
/// born at t = 0 near the centre (off the lattice points, so no gas sits on it).
pub fn feedback_blast(g: &UniformGas, star_mass_msun: f64) -> (Particles, Boundary) {
    let (mut p, b) = g.particles();
    let dx = g.size_kpc / g.n_side as f64;
    let x = DVec3::splat(0.5 * g.size_kpc) + DVec3::new(0.31, 0.17, 0.07) * dx;
    let id = p.len() as u64;
    p.push_new_star(id, star_mass_msun * 1e-10, x, DVec3::ZERO, 0.0, 0.0);
    (p, b)
}
