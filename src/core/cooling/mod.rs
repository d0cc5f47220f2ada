//! Radiative cooling (seed ch. 4 §3). Above 10^4 K: the Sutherland & Dopita
//! (1993) CIE tables ([`sd93`]). Below: metal fine-structure lines from level
//! populations ([`levels`]); H2 ([`h2`]) and HD ([`hd`]); the total ([`seed`]),
//! tabulated below 10^4 K at start-up ([`table`]); the integration of the
//! energy equation at fixed density ([`integrate`]).

pub mod h2;
pub mod hd;
pub mod integrate;
pub mod levels;
pub mod sd93;
pub mod seed;
pub mod table;

use crate::core::units::{
    DENSITY_UNIT_CGS, ENERGY_PER_MASS_UNIT_CGS, HYDROGEN_MASS_FRACTION, PROTON_MASS_G, TIME_UNIT_S,
};
use integrate::{CoolingReport, CoolingSolver};
use seed::SeedCooling;
use std::sync::Arc;
use table::CoolingTable;

/// Radiative cooling of the gas in the step: the seed's cooling function
/// integrated at fixed density over each kick, in internal units outside.
#[derive(Clone, Debug)]
pub struct Cooling {
    /// The cooling function (direct solution).
    pub model: SeedCooling,
    /// Its table below 10^4 K, used in the step (`None`: the direct solution).
    pub table: Option<Arc<CoolingTable>>,
    /// The integration scheme.
    pub solver: CoolingSolver,
    /// Temperature of the energy floor for atomic gas [K] (seed: 100 K).
    pub floor_k: f64,
    /// Adiabatic index γ.
    pub gamma: f64,
}

impl Cooling {
    /// The seed's cooling (tabulated, HD off) with an energy floor at `floor_k` for atomic gas.
    pub fn new(floor_k: f64, gamma: f64) -> Self {
        Self::with_options(floor_k, gamma, false, true)
    }

    /// The seed's cooling with HD when `hd`, tabulated when `tabulated`.
    pub fn with_options(floor_k: f64, gamma: f64, hd: bool, tabulated: bool) -> Self {
        let model = SeedCooling::with_hd(hd);
        let table = tabulated.then(CoolingTable::shared);
        Self {
            model,
            table,
            solver: CoolingSolver::default(),
            floor_k,
            gamma,
        }
    }

    /// The energy floor [(km/s)²]: u of atomic gas at `floor_k` (molecular gas
    /// with the same u is at ≈ 1.9 × floor_k, the seed's ~186 K for 100 K).
    pub fn u_floor(&self) -> f64 {
        crate::core::units::u_of_temperature(self.floor_k, self.gamma)
    }

    /// Entropy after `dt` [internal time] of cooling at fixed density ρ
    /// [internal], starting from A with the viscous dA/dt `da_visc`, for gas of
    /// [Fe/H] `feh` and H2 fraction `f_h2` (eqs. 4.29–4.30).
    pub fn cool_entropy(
        &self,
        a: f64,
        rho: f64,
        da_visc: f64,
        dt: f64,
        feh: f64,
        f_h2: f64,
    ) -> f64 {
        self.cool_entropy_report(a, rho, da_visc, dt, feh, f_h2).0
    }

    /// [`Cooling::cool_entropy`] with what the integration did.
    pub fn cool_entropy_report(
        &self,
        a: f64,
        rho: f64,
        da_visc: f64,
        dt: f64,
        feh: f64,
        f_h2: f64,
    ) -> (f64, CoolingReport) {
        let g = self.gamma;
        let to_u = rho.powf(g - 1.0) / (g - 1.0);
        let rho_cgs = rho * DENSITY_UNIT_CGS;
        let n_h = HYDROGEN_MASS_FRACTION * rho_cgs / PROTON_MASS_G;
        let u0 = a * to_u * ENERGY_PER_MASS_UNIT_CGS;
        let heat = da_visc * to_u * ENERGY_PER_MASS_UNIT_CGS / TIME_UNIT_S;
        let floor = self.u_floor() * ENERGY_PER_MASS_UNIT_CGS;
        let temperature =
            |u: f64| crate::core::units::temperature_k_h2(u / ENERGY_PER_MASS_UNIT_CGS, g, f_h2);
        // The integration monomorphised for each Λ (no boxed closure per
        // update, and Λ inlined into the root finding).
        fn advance(
            solver: &CoolingSolver,
            (u0, dt, heat, floor): (f64, f64, f64, f64),
            temperature: impl Fn(f64) -> f64,
            rho_cgs: f64,
            lambda: impl Fn(f64) -> f64,
        ) -> (f64, CoolingReport) {
            let rate = |u: f64| lambda(temperature(u)) / rho_cgs;
            solver.advance(u0, dt, heat, floor, rate)
        }
        let at = (u0, dt * TIME_UNIT_S, heat, floor);
        let (u, rep) = match &self.table {
            Some(tab) => {
                let lambda = tab.at_density(&self.model, n_h, f_h2, feh);
                advance(&self.solver, at, temperature, rho_cgs, lambda)
            }
            None => advance(&self.solver, at, temperature, rho_cgs, |t| {
                self.model.lambda(t, n_h, f_h2, feh)
            }),
        };
        (u / ENERGY_PER_MASS_UNIT_CGS / to_u, rep)
    }
}
