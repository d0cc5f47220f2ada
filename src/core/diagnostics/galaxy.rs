//! Diagnostics of a disc galaxy as the seed draws them (ch. 5): surface-density
//! profiles (figs. 5.2, 5.10), Fourier modes of the surface density in annuli
//! (eqs. 5.11–5.13, fig. 5.6), and the Kennicutt–Schmidt polar grid (figs.
//! 5.19–5.20). Positions are taken about `centre` in the x–y plane.

use crate::core::particles::{Particles, Species};
use glam::DVec3;
use std::f64::consts::PI;

/// Mass in each annulus r_edges[k]..r_edges[k+1] over its area [mass/kpc²].
pub fn surface_density(pos: &[DVec3], mass: &[f64], centre: DVec3, r_edges: &[f64]) -> Vec<f64> {
    let mut m = vec![0.0; r_edges.len().saturating_sub(1)];
    for (x, &mi) in pos.iter().zip(mass) {
        let r = (*x - centre).truncate().length();
        let k = r_edges.partition_point(|&e| e <= r);
        if k >= 1 && k < r_edges.len() {
            m[k - 1] += mi;
        }
    }
    m.iter()
        .enumerate()
        .map(|(k, mk)| mk / (PI * (r_edges[k + 1].powi(2) - r_edges[k].powi(2))))
        .collect()
}

/// Fourier mode m of the surface density in one annulus.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Mode {
    /// A_m = a_m / Σ0 (eq. 5.12 normalised).
    pub a: f64,
    /// B_m = b_m / Σ0 (eq. 5.13 normalised).
    pub b: f64,
    /// Amplitude C_m = sqrt(A_m² + B_m²).
    pub amplitude: f64,
    /// Phase φ_m = arctan(a_m / b_m), as the seed defines it [rad].
    pub phase: f64,
}

/// Mode m in each annulus: with particles, A_m = 2 Σ m_k cos(mθ_k) / Σ m_k and
/// B_m = 2 Σ m_k sin(mθ_k) / Σ m_k (so Σ ∝ 1 + ε cos(m(θ − θ0)) gives C_m = ε).
pub fn fourier_modes(
    pos: &[DVec3],
    mass: &[f64],
    centre: DVec3,
    r_edges: &[f64],
    m: u32,
) -> Vec<Mode> {
    let n = r_edges.len().saturating_sub(1);
    // Fixed chunks summed in order: the same bits whatever the thread count.
    let parts = crate::core::par::chunked(pos.len(), |range| {
        let mut sums = vec![(0.0f64, 0.0f64, 0.0f64); n];
        for (x, &mi) in pos[range.clone()].iter().zip(&mass[range]) {
            let d = (*x - centre).truncate();
            let r = d.length();
            let k = r_edges.partition_point(|&e| e <= r);
            if k >= 1 && k <= n {
                // (cos mθ, sin mθ) as the m-th power of the unit vector (cos θ, sin θ).
                let u = if r > 0.0 { d / r } else { glam::DVec2::X };
                let mut w = glam::DVec2::X;
                for _ in 0..m {
                    w = glam::DVec2::new(w.x * u.x - w.y * u.y, w.x * u.y + w.y * u.x);
                }
                let s = &mut sums[k - 1];
                s.0 += mi * w.x;
                s.1 += mi * w.y;
                s.2 += mi;
            }
        }
        sums
    });
    let mut sums = vec![(0.0f64, 0.0f64, 0.0f64); n];
    for part in parts {
        for (s, q) in sums.iter_mut().zip(part) {
            *s = (s.0 + q.0, s.1 + q.1, s.2 + q.2);
        }
    }
    sums.into_iter()
        .map(|(c, s, w)| {
            if w <= 0.0 {
                return Mode::default();
            }
            let (a, b) = (2.0 * c / w, 2.0 * s / w);
            Mode {
                a,
                b,
                amplitude: a.hypot(b),
                phase: a.atan2(b),
            }
        })
        .collect()
}

/// One cell of the Kennicutt–Schmidt polar grid.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KsCell {
    /// Inner and outer radius [kpc].
    pub r: (f64, f64),
    /// Gas surface density [M☉ pc⁻²].
    pub sigma_gas: f64,
    /// Star formation surface density [M☉ yr⁻¹ kpc⁻²].
    pub sigma_sfr: f64,
}

/// The seed's polar grid (n_R radial × n_θ azimuthal cells out to r_max):
/// gas surface density from `gas` (positions, masses [1e10 M☉]) and SFR
/// surface density from the stars younger than the window, `young`
/// (positions, masses [1e10 M☉]) formed over `window_myr`.
pub fn ks_grid(
    gas: (&[DVec3], &[f64]),
    young: (&[DVec3], &[f64]),
    centre: DVec3,
    n_r: usize,
    n_theta: usize,
    r_max: f64,
    window_myr: f64,
) -> Vec<KsCell> {
    let cell_of = |x: &DVec3| {
        let d = (*x - centre).truncate();
        let r = d.length();
        if r >= r_max {
            return None;
        }
        let i = ((r / r_max) * n_r as f64) as usize;
        let t = (d.y.atan2(d.x) + PI) / (2.0 * PI);
        let j = ((t * n_theta as f64) as usize).min(n_theta - 1);
        Some(i.min(n_r - 1) * n_theta + j)
    };
    let mut mg = vec![0.0; n_r * n_theta];
    let mut ms = vec![0.0; n_r * n_theta];
    for (x, &m) in gas.0.iter().zip(gas.1) {
        if let Some(c) = cell_of(x) {
            mg[c] += m;
        }
    }
    for (x, &m) in young.0.iter().zip(young.1) {
        if let Some(c) = cell_of(x) {
            ms[c] += m;
        }
    }
    let dr = r_max / n_r as f64;
    (0..n_r * n_theta)
        .map(|c| {
            let (r0, r1) = ((c / n_theta) as f64 * dr, (c / n_theta + 1) as f64 * dr);
            let area_kpc2 = PI * (r1 * r1 - r0 * r0) / n_theta as f64;
            KsCell {
                r: (r0, r1),
                sigma_gas: mg[c] * crate::core::units::MASS_UNIT_MSUN / (area_kpc2 * 1e6),
                sigma_sfr: ms[c] * crate::core::units::MASS_UNIT_MSUN
                    / (window_myr * 1e6)
                    / area_kpc2,
            }
        })
        .collect()
}

/// The Kennicutt (1998) relation Σ_SFR = 2.5e-4 (Σ_gas / M☉ pc⁻²)^1.4 [M☉ yr⁻¹ kpc⁻²].
pub fn kennicutt_1998(sigma_gas_msun_pc2: f64) -> f64 {
    2.5e-4 * sigma_gas_msun_pc2.powf(1.4)
}

/// The centre of the galaxy: centre of mass of the initial stars (disc and
/// bulge), or of everything when there are none.
pub fn centre(p: &Particles) -> DVec3 {
    let (mut m, mut x) = (0.0, DVec3::ZERO);
    for s in [Species::Disc, Species::Bulge] {
        let r = p.range(s);
        let [ms, mx, my, mz] = crate::core::par::chunked_sum(r.len(), |k| {
            let i = r.start + k;
            let q = p.mass[i] * p.pos[i];
            [p.mass[i], q.x, q.y, q.z]
        });
        m += ms;
        x += DVec3::new(mx, my, mz);
    }
    if m > 0.0 {
        x / m
    } else {
        p.centre_of_mass()
    }
}

/// Height z_1/2 [kpc] above the mid-plane where the gas density falls to half
/// of its central value (the seed's characteristic height, fig. 5.22), from the
/// |z| and masses of the particles of one annulus. The density of |z| is the
/// slope of the cumulative mass over a window of w = max(5, n/20) particles:
/// ρ(0) from the innermost w, ρ(z_i) from particles i − w … i + w. `None`
/// with fewer than 20 particles.
pub fn half_density_height(z_abs: &[f64], mass: &[f64]) -> Option<f64> {
    let n = z_abs.len();
    if n < 20 {
        return None;
    }
    let mut zm: Vec<(f64, f64)> = z_abs.iter().copied().zip(mass.iter().copied()).collect();
    zm.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut cum = Vec::with_capacity(n + 1);
    cum.push(0.0);
    for &(_, m) in &zm {
        cum.push(cum.last().unwrap() + m);
    }
    let w = (n / 20).max(5);
    let z = |i: usize| zm[i].0;
    // Mass in [0, z_w) over z_w: the central density (per unit |z|).
    let rho0 = cum[w] / z(w).max(1e-12);
    for i in w..n - w {
        let rho = (cum[i + w] - cum[i - w]) / (z(i + w) - z(i - w)).max(1e-12);
        if rho < 0.5 * rho0 {
            return Some(z(i));
        }
    }
    None
}
