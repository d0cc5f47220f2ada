//! The molecular fraction of the gas (seed ch. 4 §4): for every active gas
//! particle, before cooling, f_H2 from the KMT closed form ([`kmt`]) with the
//! column Σ = ρ²/|∇ρ| of eq. 4.39, the dust of its metallicity, and χ from the
//! FUV flux of the stars younger than 10 Myr summed through a tree ([`uv`]).

pub mod kmt;
pub mod uv;

use crate::core::particles::{Particles, Species};
use crate::core::star_formation::{free_fall_time, GasState, SfParams};
use crate::core::units::{n_h_cm3, temperature_k_h2, KPC_CM, MASS_UNIT_G, TIME_UNIT_MYR};
use rayon::prelude::*;
use uv::Sources;

/// Allowed factor on χ, the UV field over density (dimensionless).
pub const UV_SCALE_RANGE: crate::core::range::Range = crate::core::range::Range::new(0.0, 1e4);

/// The softening of the FUV flux a gas particle receives from a star,
/// L / 4π(r² + ε²).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UvSoftening {
    /// ε = h/2 of the receiving gas particle (default: the flux of a star
    /// inside a gas particle is that of its kernel's core).
    #[default]
    Smoothing,
    /// ε = the gravitational softening: the seed computes the flux in the
    /// gravity tree, with its softening (ch. 4 §4).
    Gravity,
}

/// Where the FUV field comes from before the run's own stars radiate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialUv {
    /// The stars the star-formation recipe would have formed in the initial
    /// gas over the `young_age_myr` before the start (default): every gas
    /// particle it finds eligible radiates as the young stars of the rate
    /// c* m / t_ff still younger than the age limit, so the field fades
    /// linearly to 0 at t_begin + `young_age_myr` while the run's own stars
    /// take over. Without star formation in the run there are none.
    #[default]
    PriorStarFormation,
    /// No field until the first stars: the shielded gas starts fully molecular.
    None,
}

/// Parameters of the molecular fraction; also the scene file's `[h2]`
/// section (every key optional, unknown keys refused).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct H2Params {
    /// Factor on χ, the UV field over density (default 50, the seed's
    /// number; the galaxy scenes use 3e-3, tuned as the seed tunes it:
    /// `reports/sb_galaxy/h2_scan.md`), in [`UV_SCALE_RANGE`].
    pub uv_scale: f64,
    /// FUV (6–13.6 eV) luminosity of a young star particle per unit mass
    /// [erg s⁻¹ M☉⁻¹] (default 1e36), in [0, 1e40].
    pub fuv_luminosity_erg_s_msun: f64,
    /// Stars younger than this radiate [Myr] (default 10, the seed's), in (0, 1e4].
    pub young_age_myr: f64,
    /// Gas at or above this temperature has no H2 [K] (default 1e4: the seed's
    /// cooling has none above), in [10, 1e9].
    pub t_max_k: f64,
    /// Opening angle of the UV source tree (default 0.3: flux error 0.5% rms,
    /// see `uv_flux_tree_matches_direct_sum`), in (0, 1.2].
    pub opening_angle: f64,
    /// Softening of the flux: `"smoothing"` (h/2, default) or `"gravity"`
    /// (the gravitational softening ε, as the seed).
    pub uv_softening: UvSoftening,
    /// The FUV field before the run's own stars: `"prior_star_formation"`
    /// (default) or `"none"`.
    pub initial_uv: InitialUv,
}

impl Default for H2Params {
    fn default() -> Self {
        Self {
            uv_scale: 50.0,
            fuv_luminosity_erg_s_msun: 1e36,
            young_age_myr: 10.0,
            t_max_k: 1e4,
            opening_angle: 0.3,
            uv_softening: UvSoftening::Smoothing,
            initial_uv: InitialUv::PriorStarFormation,
        }
    }
}

/// What the last update did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct H2Stats {
    /// Young stars radiating.
    pub sources: usize,
    /// Their total FUV luminosity [erg s⁻¹].
    pub luminosity_erg_s: f64,
    /// Gas particles updated.
    pub updated: usize,
    /// Wall time of the update [s].
    pub seconds: f64,
}

/// The star formation before the start that [`InitialUv::PriorStarFormation`]
/// stands for: the run's recipe and its start time.
#[derive(Clone, Copy, Debug)]
pub struct Prior<'a> {
    /// The run's star formation parameters.
    pub star_formation: &'a SfParams,
    /// The run's start time [internal].
    pub t_begin: f64,
}

/// The molecular-fraction solver.
#[derive(Clone, Debug)]
pub struct H2 {
    /// Its parameters.
    pub params: H2Params,
    /// Adiabatic index of the gas.
    pub gamma: f64,
    /// What the last update did.
    pub stats: H2Stats,
    /// The gravitational softening ε [kpc], for [`UvSoftening::Gravity`].
    pub gravity_softening: f64,
}

impl H2 {
    /// A solver with these parameters for gas of adiabatic index γ, in a run
    /// of gravitational softening ε `gravity_softening` [kpc].
    pub fn new(params: H2Params, gamma: f64, gravity_softening: f64) -> Self {
        Self {
            params,
            gamma,
            stats: H2Stats::default(),
            gravity_softening,
        }
    }

    /// The young stars at time `t` [internal] as FUV sources.
    pub fn sources(&self, p: &Particles, t: f64) -> Sources {
        self.sources_over(p, t, None, None)
    }

    /// [`H2::sources`] from every rank's young stars (collective over
    /// `comm`; they are few, so every rank holds them all), with the
    /// star formation before the start where `prior` is given and
    /// [`InitialUv::PriorStarFormation`] asks for it.
    pub fn sources_over(
        &self,
        p: &Particles,
        t: f64,
        comm: Option<&dyn crate::core::domain::Comm>,
        prior: Option<Prior>,
    ) -> Sources {
        let r = p.range(Species::NewStars);
        let young = self.params.young_age_myr / TIME_UNIT_MYR;
        let l_per_mass = self.params.fuv_luminosity_erg_s_msun * crate::core::units::MASS_UNIT_MSUN;
        let (mut pos, mut lum) = (Vec::new(), Vec::new());
        for (k, age) in p.star_ages(t).enumerate() {
            if (0.0..young).contains(&age) {
                pos.push(p.pos[r.start + k]);
                lum.push(p.mass[r.start + k] * l_per_mass);
            }
        }
        let left = prior.map_or(0.0, |q| q.t_begin + young - t);
        if let (Some(q), InitialUv::PriorStarFormation, true) =
            (prior, self.params.initial_uv, left > 0.0)
        {
            // The stars formed at the recipe's rate from t − young to t_begin
            // are those still young at t (every gas particle is asked: in
            // parallel, collected in gas order).
            let sf = q.star_formation;
            let (x, l): (Vec<glam::DVec3>, Vec<f64>) = (0..p.count(Species::Gas))
                .into_par_iter()
                .filter_map(|i| {
                    let g = GasState::of(p, i, self.gamma);
                    sf.eligible(&g, self.gamma).then(|| {
                        let rate = sf.efficiency * g.mass / free_fall_time(g.rho);
                        (p.pos[i], rate * left * l_per_mass)
                    })
                })
                .unzip();
            pos.extend(x);
            lum.extend(l);
        }
        if let Some(c) = comm {
            let all: Vec<(Vec<glam::DVec3>, Vec<f64>)> =
                crate::core::domain::gather_all(c, &(pos, lum));
            (pos, lum) = (Vec::new(), Vec::new());
            for (x, l) in all {
                pos.extend(x);
                lum.extend(l);
            }
        }
        Sources::new(&pos, &lum, self.params.opening_angle)
    }

    /// f_H2 of gas of density ρ and gradient |∇ρ| [internal], [Fe/H] `feh`, at
    /// temperature `t_k` [K], in the FUV flux `flux` [erg cm⁻² s⁻¹].
    pub fn fraction(&self, rho: f64, grad_rho: f64, feh: f64, t_k: f64, flux: f64) -> f64 {
        if t_k >= self.params.t_max_k || rho <= 0.0 {
            return 0.0;
        }
        // Σ = ρ L with L = ρ/|∇ρ| (eq. 4.39): infinite in uniform gas.
        let sigma = rho * rho / grad_rho * MASS_UNIT_G / (KPC_CM * KPC_CM);
        let tau = kmt::tau_c(sigma, kmt::z_prime(feh));
        let chi = kmt::chi(flux, n_h_cm3(rho), self.params.uv_scale);
        kmt::fraction(chi, tau)
    }

    /// Sets f_H2 of every active gas particle at time `t` [internal] from its
    /// density, density gradient, metallicity and entropy, and the young stars.
    pub fn update(&mut self, p: &mut Particles, active: &[bool], t: f64) {
        self.update_over(p, active, t, None, None)
    }

    /// [`H2::update`] with the young stars of every rank of `comm`
    /// (collective) and the star formation before the start (`prior`).
    pub fn update_over(
        &mut self,
        p: &mut Particles,
        active: &[bool],
        t: f64,
        comm: Option<&dyn crate::core::domain::Comm>,
        prior: Option<Prior>,
    ) {
        let clock = std::time::Instant::now();
        let sources = self.sources_over(p, t, comm, prior);
        let ng = p.count(Species::Gas);
        let pos = &p.pos;
        let g = &mut p.gas;
        let (rho, grad, feh, a, h) = (&g.rho, &g.grad_rho, &g.metallicity, &g.entropy, &g.h);
        let gamma = self.gamma;
        let this = &*self;
        let eps = |i: usize| match this.params.uv_softening {
            UvSoftening::Smoothing => 0.5 * h[i],
            UvSoftening::Gravity => this.gravity_softening,
        };
        // The flux at the active gas, one source walk per cell of the
        // sources' grid for those in it: the walk for the cell's box.
        let mut flux = vec![0.0; ng];
        if !sources.is_empty() {
            let mut targets: Vec<(usize, [i64; 3])> = (0..ng)
                .filter(|&i| active[i])
                .map(|i| (i, sources.cell_of(pos[i])))
                .collect();
            targets.sort_unstable_by_key(|&(i, c)| (c, i));
            let runs: Vec<&[(usize, [i64; 3])]> = targets.chunk_by(|a, b| a.1 == b.1).collect();
            let per: Vec<f64> = runs
                .par_iter()
                .map_init(uv::SourceList::default, |list, run| {
                    let (lo, hi) = sources.cell_box(run[0].1);
                    sources.list_for_box(lo, hi, list);
                    run.iter()
                        .map(|&(i, _)| Sources::flux_from(list, pos[i], eps(i)) / (KPC_CM * KPC_CM))
                        .collect::<Vec<f64>>()
                })
                .flatten_iter()
                .collect();
            for (&(i, _), f) in targets.iter().zip(per) {
                flux[i] = f;
            }
        }
        g.h2_fraction[..ng]
            .par_iter_mut()
            .enumerate()
            .filter(|(i, _)| active[*i])
            .for_each(|(i, f)| {
                let u = crate::core::hydro::eos::u_from_entropy(gamma, a[i], rho[i]);
                let t_k = temperature_k_h2(u, gamma, *f);
                *f = this.fraction(rho[i], grad[i].length(), feh[i], t_k, flux[i]);
            });
        self.stats = H2Stats {
            sources: sources.len(),
            luminosity_erg_s: sources.total(),
            updated: active[..ng].iter().filter(|&&x| x).count(),
            seconds: clock.elapsed().as_secs_f64(),
        };
    }
}

/// Mass-weighted H2 fraction of the hydrogen of the gas (0 without gas).
pub fn global_fraction(p: &Particles) -> f64 {
    let ng = p.count(Species::Gas);
    let [m, m_h2] =
        crate::core::par::chunked_sum(ng, |i| [p.mass[i], p.mass[i] * p.gas.h2_fraction[i]]);
    if m <= 0.0 {
        return 0.0;
    }
    m_h2 / m
}
