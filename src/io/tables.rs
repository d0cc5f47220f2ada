//! The seed's galaxy diagnostics (ch. 5) written as tables while a run goes:
//! at every snapshot time the radial profiles (figs. 5.2, 5.10, 5.16, 5.22),
//! the mass-weighted temperature–density histogram (fig. 5.7) and the
//! Kennicutt–Schmidt polar grid (figs. 5.19–5.20); every `fourier_every`
//! the m = 2 Fourier mode of gas and stars per annulus (eqs. 5.11–5.13, fig. 5.6)
//! and the stars born since the last time with where they were born (the
//! seed counts outer-disc star formation by birth radius, ch. 5 §3.3).
//!
//! Files in `<run>/diagnostics/` (CSV, one header line, rows appended):
//! `profiles.csv`, `phase.csv`, `ks.csv`, `vertical.csv`, `fourier_m2.csv`,
//! `births.csv`.
//! Surface densities are in M☉ pc⁻², SFR surface densities in M☉ yr⁻¹ kpc⁻²;
//! HI and H2 are hydrogen masses (X = 0.76 of the gas), "gas" is all of it.

use crate::core::diagnostics::galaxy::{
    centre, fourier_modes, half_density_height, ks_grid, surface_density,
};
use crate::core::particles::{Particles, Species};
use crate::core::star_formation::SFR_WINDOW_MYR;
use crate::core::units::{
    internal_to_myr, myr_to_internal, n_h_cm3, temperature_k_h2, HYDROGEN_MASS_FRACTION,
    MASS_UNIT_MSUN,
};
use crate::observe::{Cadence, Frame, Observer};
use glam::DVec3;
use std::io::Write;
use std::path::Path;

/// Radial bins of the profiles [kpc]: 0.5 kpc wide out to 20 kpc.
fn profile_edges() -> Vec<f64> {
    (0..=40).map(|k| 0.5 * k as f64).collect()
}

/// The stellar species: disc, bulge and the stars formed in the run.
const STARS: [Species; 3] = [Species::Disc, Species::Bulge, Species::NewStars];

/// One table file, created with its header or continued.
struct Table(std::io::BufWriter<std::fs::File>);

impl Table {
    /// Creates `dir/name`, or for a run resumed at `resume_myr` keeps the rows
    /// up to that time (the rows after it are about to be redone). Rows carry
    /// t_myr to 4 decimals, so "up to" allows the half unit of that rounding.
    fn open(
        dir: &Path,
        name: &str,
        header: &str,
        resume_myr: Option<f64>,
    ) -> std::io::Result<Self> {
        Self::open_within(dir, name, header, resume_myr, 0.5e-4)
    }

    /// [`Table::open`] for rows whose first column has `half_unit` as its
    /// rounding.
    fn open_within(
        dir: &Path,
        name: &str,
        header: &str,
        resume_myr: Option<f64>,
        half_unit: f64,
    ) -> std::io::Result<Self> {
        let path = dir.join(name);
        Ok(Table(match resume_myr {
            None => crate::io::create_csv(&path, header)?,
            Some(t) => crate::io::continue_csv(&path, header, |first| {
                first.parse::<f64>().is_ok_and(|r| r <= t + half_unit)
            })?,
        }))
    }
}

/// Writes the galaxy tables: every `snapshot_every` and every `fourier_every` of
/// simulated time [internal units] (the first step at or after each multiple).
pub struct GalaxyTables {
    snapshots: Cadence,
    fourier_cadence: Cadence,
    profiles: Table,
    vertical: Table,
    phase: Table,
    ks: Table,
    fourier: Table,
    births: Table,
    /// The stars born up to this time [internal] are in `births`.
    births_until: f64,
}

impl GalaxyTables {
    /// Opens the tables in `dir/diagnostics`, continued after time `resume`
    /// [internal] for a resumed run (the rows after it dropped, the cadences
    /// as the uninterrupted run has them); intervals in Myr (`snapshot_every_myr`:
    /// the profile, KS, phase and vertical tables).
    pub fn create(
        dir: &Path,
        snapshot_every_myr: f64,
        fourier_every_myr: f64,
        resume: Option<f64>,
    ) -> std::io::Result<Self> {
        let resume_myr = resume.map(internal_to_myr);
        // The births recorded before a resume are those up to the last
        // Fourier time at or before it (the ones after are recorded again).
        let every = myr_to_internal(fourier_every_myr);
        let births_until = resume.map(|t| {
            if every > 0.0 {
                (t / every + 1e-9).floor() * every
            } else {
                t
            }
        });
        let d = dir.join("diagnostics");
        std::fs::create_dir_all(&d)?;
        Ok(Self {
            snapshots: Cadence::starting(myr_to_internal(snapshot_every_myr), resume),
            fourier_cadence: Cadence::starting(myr_to_internal(fourier_every_myr), resume),
            profiles: Table::open(
                &d,
                "profiles.csv",
                "t_myr,r_in_kpc,r_out_kpc,sigma_gas,sigma_hi,sigma_h2,sigma_stars,sigma_new_stars,sigma_sfr,sfr_msun_per_yr",
                resume_myr,
            )?,
            vertical: Table::open(
                &d,
                "vertical.csv",
                "t_myr,r_in_kpc,r_out_kpc,z_half_kpc,frac_beyond_z_half,frac_beyond_1kpc,sigma_z_km_s",
                resume_myr,
            )?,
            phase: Table::open(&d, "phase.csv", "t_myr,log_nh_lo,log_t_lo,mass_fraction", resume_myr)?,
            ks: Table::open(
                &d,
                "ks.csv",
                "t_myr,r_in_kpc,r_out_kpc,cell,sigma_h,sigma_hi,sigma_h2,sigma_sfr",
                resume_myr,
            )?,
            fourier: Table::open(
                &d,
                "fourier_m2.csv",
                "t_myr,component,r_in_kpc,r_out_kpc,amplitude,phase_rad",
                resume_myr,
            )?,
            births: Table::open_within(
                &d,
                "births.csv",
                "t_birth_myr,t_seen_myr,id,r_kpc,z_kpc,mass_msun,metallicity_feh",
                births_until.map(internal_to_myr),
                0.5e-9,
            )?,
            births_until: births_until.unwrap_or(f64::NEG_INFINITY),
        })
    }

    /// The stars born after the last call up to time `t` [internal], with
    /// their radius and height about the centre `c` now: at most one Fourier
    /// interval after their birth, so within v × 1 Myr (~0.2 kpc) of where
    /// they were born.
    fn write_births(&mut self, p: &Particles, c: DVec3, t: f64) -> std::io::Result<()> {
        let r = p.range(Species::NewStars);
        let t_myr = internal_to_myr(t);
        let mut born: Vec<usize> = (0..r.len())
            .filter(|&k| {
                let b = p.stars.birth_time[k];
                b > self.births_until && b <= t
            })
            .collect();
        // In birth order (ids break ties): the same rows on any number of ranks.
        born.sort_by(|&a, &b| {
            p.stars.birth_time[a]
                .total_cmp(&p.stars.birth_time[b])
                .then(p.id[r.start + a].cmp(&p.id[r.start + b]))
        });
        for k in born {
            let i = r.start + k;
            let d = p.pos[i] - c;
            writeln!(
                self.births.0,
                "{:.9},{t_myr:.4},{},{:.5},{:.5},{:.6e},{:.4}",
                internal_to_myr(p.stars.birth_time[k]),
                p.id[i],
                d.truncate().length(),
                d.z,
                p.mass[i] * MASS_UNIT_MSUN,
                p.stars.metallicity[k]
            )?;
        }
        self.births_until = t;
        Ok(())
    }

    fn write_fourier(&mut self, p: &Particles, c: DVec3, t_myr: f64) -> std::io::Result<()> {
        let edges = profile_edges();
        for (name, species) in [("gas", &[Species::Gas][..]), ("stars", &STARS[..])] {
            let (pos, m) = p.positions_and_masses(p.indices_of(species));
            if pos.is_empty() {
                continue;
            }
            for (k, mode) in fourier_modes(&pos, &m, c, &edges, 2).iter().enumerate() {
                writeln!(
                    self.fourier.0,
                    "{t_myr:.4},{name},{},{},{:.6e},{:.6}",
                    edges[k],
                    edges[k + 1],
                    mode.amplitude,
                    mode.phase
                )?;
            }
        }
        Ok(())
    }

    fn write_snapshot(&mut self, f: &Frame, c: DVec3, t_myr: f64) -> std::io::Result<()> {
        // The state at the frame's time, as the HDF5 snapshots hold it (the
        // vertical dispersions take velocities at now, not mid-step).
        let p = f.particles_now();
        let gamma = f.sim.gamma();
        let edges = profile_edges();
        let g = p.range(Species::Gas);
        let gpos = &p.pos[g.clone()];
        let gm = &p.mass[g.clone()];
        let f2 = &p.gas.h2_fraction;
        let m_hi: Vec<f64> = gm
            .iter()
            .zip(f2)
            .map(|(m, f)| m * HYDROGEN_MASS_FRACTION * (1.0 - f))
            .collect();
        let m_h2: Vec<f64> = gm
            .iter()
            .zip(f2)
            .map(|(m, f)| m * HYDROGEN_MASS_FRACTION * f)
            .collect();
        let m_h: Vec<f64> = gm.iter().map(|m| m * HYDROGEN_MASS_FRACTION).collect();
        let (spos, sm) = p.positions_and_masses(p.indices_of(&STARS));
        let ns = p.range(Species::NewStars);
        let t = f.sim.time();
        let window = myr_to_internal(SFR_WINDOW_MYR);
        let (ypos, ym) = p.positions_and_masses(
            ns.clone()
                .zip(p.star_ages(t))
                .filter(|&(_, a)| a < window)
                .map(|(i, _)| i),
        );
        // [1e10 M☉ kpc⁻²] → [M☉ pc⁻²]
        let to_pc2 = MASS_UNIT_MSUN / 1e6;
        let sd = |pos: &[DVec3], m: &[f64]| surface_density(pos, m, c, &edges);
        let (s_gas, s_hi, s_h2) = (sd(gpos, gm), sd(gpos, &m_hi), sd(gpos, &m_h2));
        let (s_st, s_new, s_young) = (
            sd(&spos, &sm),
            sd(&p.pos[ns.clone()], &p.mass[ns.clone()]),
            sd(&ypos, &ym),
        );
        for k in 0..edges.len() - 1 {
            let area_kpc2 = std::f64::consts::PI * (edges[k + 1].powi(2) - edges[k].powi(2));
            let sigma_sfr = s_young[k] * MASS_UNIT_MSUN / (SFR_WINDOW_MYR * 1e6);
            writeln!(
                self.profiles.0,
                "{t_myr:.4},{},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
                edges[k],
                edges[k + 1],
                s_gas[k] * to_pc2,
                s_hi[k] * to_pc2,
                s_h2[k] * to_pc2,
                s_st[k] * to_pc2,
                s_new[k] * to_pc2,
                sigma_sfr,
                sigma_sfr * area_kpc2
            )?;
        }
        // Vertical structure of the gas per 1 kpc annulus.
        let vedges: Vec<f64> = (0..=20).map(|k| k as f64).collect();
        let mut bins: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> =
            vec![Default::default(); vedges.len() - 1];
        for (i, x) in gpos.iter().enumerate() {
            let d = *x - c;
            let k = vedges.partition_point(|&e| e <= d.truncate().length());
            if k >= 1 && k < vedges.len() {
                bins[k - 1].0.push(d.z.abs());
                bins[k - 1].1.push(gm[i]);
                bins[k - 1].2.push(p.vel[g.start + i].z);
            }
        }
        for (k, (z, m, vz)) in bins.iter().enumerate() {
            let mt: f64 = m.iter().sum();
            if mt <= 0.0 {
                continue;
            }
            let zh = half_density_height(z, m);
            let beyond = |h: f64| {
                z.iter()
                    .zip(m)
                    .filter(|(&zi, _)| zi > h)
                    .fold(0.0, |a, (_, &mi)| a + mi)
                    / mt
            };
            let mean = vz.iter().zip(m).map(|(v, mi)| v * mi).sum::<f64>() / mt;
            let var = vz
                .iter()
                .zip(m)
                .map(|(v, mi)| mi * (v - mean).powi(2))
                .sum::<f64>()
                / mt;
            writeln!(
                self.vertical.0,
                "{t_myr:.4},{},{},{},{},{:.6e},{:.4}",
                vedges[k],
                vedges[k + 1],
                zh.map_or("nan".into(), |h| format!("{h:.5}")),
                zh.map_or("nan".into(), |h| format!("{:.6e}", beyond(h))),
                beyond(1.0),
                var.sqrt()
            )?;
        }
        // Mass-weighted temperature–density histogram, 0.1 dex cells.
        let total: f64 = gm.iter().sum();
        if total > 0.0 && f.sim.has_thermal_gas() {
            let mut cells = std::collections::BTreeMap::<(i32, i32), f64>::new();
            for i in 0..gm.len() {
                let u =
                    crate::core::hydro::eos::u_from_entropy(gamma, p.gas.entropy[i], p.gas.rho[i]);
                let tk = temperature_k_h2(u, gamma, f2[i]);
                let nh = n_h_cm3(p.gas.rho[i]);
                if tk > 0.0 && nh > 0.0 {
                    let key = (
                        (nh.log10() * 10.0).floor() as i32,
                        (tk.log10() * 10.0).floor() as i32,
                    );
                    *cells.entry(key).or_default() += gm[i] / total;
                }
            }
            for ((a, b), w) in cells {
                writeln!(
                    self.phase.0,
                    "{t_myr:.4},{:.1},{:.1},{w:.6e}",
                    a as f64 / 10.0,
                    b as f64 / 10.0
                )?;
            }
        }
        // The Kennicutt–Schmidt polar grid: 40 × 20 cells out to 20 kpc.
        let grid = |m: &[f64]| ks_grid((gpos, m), (&ypos, &ym), c, 40, 20, 20.0, SFR_WINDOW_MYR);
        let (kh, khi, kh2) = (grid(&m_h), grid(&m_hi), grid(&m_h2));
        for (j, cell) in kh.iter().enumerate() {
            writeln!(
                self.ks.0,
                "{t_myr:.4},{},{},{j},{:.6e},{:.6e},{:.6e},{:.6e}",
                cell.r.0,
                cell.r.1,
                cell.sigma_gas,
                khi[j].sigma_gas,
                kh2[j].sigma_gas,
                cell.sigma_sfr
            )?;
        }
        Ok(())
    }
}

impl Observer for GalaxyTables {
    fn name(&self) -> &str {
        "diagnostics tables"
    }

    fn on_frame(&mut self, f: &Frame) -> std::io::Result<()> {
        let t = f.sim.time();
        let fourier = self.fourier_cadence.due(t);
        let snap = self.snapshots.due(t);
        if !fourier && !snap {
            return Ok(());
        }
        // Over ranks every rank's particles, gathered on rank 0.
        let c = centre(f.particles());
        let t_myr = internal_to_myr(t);
        if fourier {
            self.write_fourier(f.particles(), c, t_myr)?;
            self.write_births(f.particles(), c, t)?;
        }
        if snap {
            self.write_snapshot(f, c, t_myr)?;
        }
        Ok(())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.finish()
    }

    fn finish(&mut self) -> std::io::Result<()> {
        for t in [
            &mut self.profiles,
            &mut self.vertical,
            &mut self.phase,
            &mut self.ks,
            &mut self.fourier,
            &mut self.births,
        ] {
            t.0.flush()?;
        }
        Ok(())
    }
}
