//! Reading a snapshot or IC file of any unit system declared in a `Units`
//! group (SWIFT's names), converted to internal units, every dataset checked.

use super::write::number;
use super::*;
use crate::core::particles::{Particles, Species};
use crate::core::space::Boundary;
use crate::core::units::{KMS_CM_S, KPC_CM, MASS_UNIT_G, TIME_UNIT_S};
use glam::DVec3;
use std::path::Path;

/// Unit conversions from a file's units to the internal ones.
pub(super) struct Scale {
    pub(crate) length: f64,
    pub(crate) mass: f64,
    pub(crate) velocity: f64,
    pub(crate) time: f64,
}

impl Scale {
    pub(crate) fn of(f: &hdf5::File) -> Self {
        let get = |g: &hdf5::Group, n: &str| number(g, n);
        let internal = Scale {
            length: 1.0,
            mass: 1.0,
            velocity: 1.0,
            time: 1.0,
        };
        let Ok(u) = f.group("Units") else {
            return internal;
        };
        match (
            get(&u, "Unit length in cgs (U_L)"),
            get(&u, "Unit mass in cgs (U_M)"),
            get(&u, "Unit time in cgs (U_t)"),
        ) {
            (Some(l), Some(m), Some(t)) => Scale {
                length: l / KPC_CM,
                mass: m / MASS_UNIT_G,
                velocity: (l / t) / KMS_CM_S,
                time: t / TIME_UNIT_S,
            },
            _ => internal,
        }
    }
}

/// Initial conditions read from a file: the particles and the time they are at.
pub struct Loaded {
    /// Particles, gas with the entropy of its `InternalEnergy` at the code's
    /// own SPH density.
    pub particles: Particles,
    /// Header `Time` [internal time units] (0 without a header).
    pub time: f64,
}

/// Reads initial conditions (or a snapshot) from `path`, checking every value:
/// `Coordinates`, `Velocities` (N × 3) and `Masses` (N, or the header's
/// `MassTable`) are required for each type present, `InternalEnergy` for gas;
/// `ParticleIDs`, `Metallicity`, `H2Fraction`, `SmoothingLength`,
/// `StellarFormationTime` are used when present. Gas entropies come from the
/// internal energy at the SPH density computed here (N_ngb = 50).
pub fn read(path: &Path, gamma: f64, boundary: &Boundary) -> Result<Loaded, Hdf5Error> {
    let e = lib(path);
    if !path.exists() {
        return Err(Hdf5Error::Content {
            path: path.into(),
            message: "no such file".into(),
        });
    }
    let f = hdf5::File::open(path).map_err(&e)?;
    let sc = Scale::of(&f);
    let header = f.group("Header").ok();
    let mass_table: Vec<f64> = header
        .as_ref()
        .and_then(|h| h.attr("MassTable").ok())
        .and_then(|a| a.read_raw::<f64>().ok())
        .unwrap_or_default();
    let time = header
        .as_ref()
        .and_then(|h| number(h, "Time"))
        .unwrap_or(0.0)
        * sc.time;
    let total: Option<Vec<u64>> = header
        .as_ref()
        .and_then(|h| h.attr("NumPart_Total").ok())
        .and_then(|a| a.read_raw::<u64>().ok());
    let reader = Reader { path };
    let mut p = Particles::new();
    let mut next_id = 0u64;
    let mut gas_u = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for (k, &s) in TYPES.iter().enumerate() {
        let group = format!("PartType{k}");
        let Ok(g) = f.group(&group) else {
            if let Some(t) = &total {
                if t.get(k).copied().unwrap_or(0) > 0 {
                    return Err(Hdf5Error::Missing {
                        path: path.into(),
                        dataset: group,
                        why: "the header's NumPart_Total counts particles of this type",
                    });
                }
            }
            continue;
        };
        let pos = reader.vec3(&g, &group, "Coordinates", sc.length)?;
        let n = pos.len();
        if let Some(t) = &total {
            if t.get(k).copied().unwrap_or(0) != n as u64 {
                return Err(Hdf5Error::Content {
                    path: path.into(),
                    message: format!(
                        "Header NumPart_Total[{k}] = {} but {group}/Coordinates has {n} rows",
                        t.get(k).copied().unwrap_or(0)
                    ),
                });
            }
        }
        let vel = reader.vec3(&g, &group, "Velocities", sc.velocity)?;
        reader.rows(&group, "Velocities", vel.len(), n)?;
        let mass = match reader.opt(&g, &group, "Masses", n, sc.mass)? {
            Some(m) => m,
            None => match mass_table.get(k) {
                Some(&m) if m > 0.0 => vec![m * sc.mass; n],
                _ => {
                    return Err(Hdf5Error::Missing {
                        path: path.into(),
                        dataset: format!("{group}/Masses"),
                        why: "the header's MassTable gives no mass for this type",
                    })
                }
            },
        };
        reader.check(&group, "Masses", &mass, |m| m > 0.0, "a positive mass")?;
        let ids: Vec<u64> = match g.dataset("ParticleIDs") {
            Ok(d) => {
                let v = d.read_raw::<u64>().map_err(&e)?;
                reader.rows(&group, "ParticleIDs", v.len(), n)?;
                v
            }
            Err(_) => (0..n as u64).map(|i| next_id + i).collect(),
        };
        for &id in &ids {
            if !seen.insert(id) {
                return Err(Hdf5Error::Content {
                    path: path.into(),
                    message: format!("ParticleIDs: {id} appears twice"),
                });
            }
            next_id = next_id.max(id + 1);
        }
        match s {
            Species::Gas => {
                let u = reader
                    .opt(&g, &group, "InternalEnergy", n, sc.velocity * sc.velocity)?
                    .ok_or_else(|| Hdf5Error::Missing {
                        path: path.into(),
                        dataset: format!("{group}/InternalEnergy"),
                        why: "gas needs its thermal state",
                    })?;
                reader.check(&group, "InternalEnergy", &u, |x| x >= 0.0, "u >= 0")?;
                let h = reader.opt(&g, &group, "SmoothingLength", n, sc.length)?;
                if let Some(h) = &h {
                    reader.check(&group, "SmoothingLength", h, |x| x > 0.0, "h > 0")?;
                }
                if let Some(rho) =
                    reader.opt(&g, &group, "Density", n, sc.mass / sc.length.powi(3))?
                {
                    reader.check(&group, "Density", &rho, |x| x >= 0.0, "a density >= 0")?;
                }
                let z = reader.opt(&g, &group, "Metallicity", n, 1.0)?;
                if let Some(z) = &z {
                    reader.check(
                        &group,
                        "Metallicity",
                        z,
                        |x| (0.0..=1.0).contains(&x),
                        "a mass fraction in [0, 1]",
                    )?;
                }
                let f2 = reader.opt(&g, &group, "H2Fraction", n, 1.0)?;
                if let Some(f2) = &f2 {
                    reader.check(
                        &group,
                        "H2Fraction",
                        f2,
                        |x| (0.0..=1.0).contains(&x),
                        "a fraction in [0, 1]",
                    )?;
                }
                let m0 = reader.opt(&g, &group, "InitialMasses", n, sc.mass)?;
                let h_guess = h.unwrap_or_else(|| vec![guess_h(&pos, 50); n]);
                for i in 0..n {
                    p.push_gas(ids[i], mass[i], pos[i], vel[i], 0.0, h_guess[i]);
                    p.gas.metallicity[i] = z.as_ref().map_or(0.0, |z| feh_of(z[i]));
                    p.gas.h2_fraction[i] = f2.as_ref().map_or(0.0, |f| f[i]);
                    if let Some(m0) = &m0 {
                        p.gas.initial_mass[i] = m0[i].max(mass[i]);
                    }
                }
                gas_u = u;
            }
            Species::NewStars => {
                let birth = reader.opt(&g, &group, "StellarFormationTime", n, sc.time)?;
                if let Some(b) = &birth {
                    reader.check(
                        &group,
                        "StellarFormationTime",
                        b,
                        |x| x <= time,
                        "a time of birth before the header's Time",
                    )?;
                }
                let z = reader.opt(&g, &group, "Metallicity", n, 1.0)?;
                for i in 0..n {
                    p.push_new_star(
                        ids[i],
                        mass[i],
                        pos[i],
                        vel[i],
                        // Stars without a birth time are taken as old: no UV, no feedback.
                        birth.as_ref().map_or(f64::NEG_INFINITY, |b| b[i]),
                        z.as_ref().map_or(0.0, |z| feh_of(z[i])),
                    );
                }
            }
            _ => {
                for i in 0..n {
                    p.push(s, ids[i], mass[i], pos[i], vel[i]);
                }
            }
        }
    }
    if p.is_empty() {
        return Err(Hdf5Error::Content {
            path: path.into(),
            message: "no PartType0..4 group with particles".into(),
        });
    }
    if !gas_u.is_empty() {
        crate::core::scene::gas::entropy_for_energies(&mut p, boundary, gamma, &gas_u);
    }
    Ok(Loaded { particles: p, time })
}

/// A first smoothing length [kpc] holding about `n_ngb` neighbours at the mean
/// density of the particles' bounding box.
pub(super) fn guess_h(pos: &[DVec3], n_ngb: usize) -> f64 {
    let (lo, hi) = pos
        .iter()
        .fold((DVec3::MAX, DVec3::MIN), |(a, b), x| (a.min(*x), b.max(*x)));
    let v = (hi - lo).max(DVec3::splat(1e-3)).element_product();
    (3.0 * n_ngb as f64 * v / (4.0 * std::f64::consts::PI * pos.len() as f64)).cbrt()
}

pub(super) struct Reader<'a> {
    pub(crate) path: &'a Path,
}

impl Reader<'_> {
    pub(crate) fn shape_err(
        &self,
        group: &str,
        name: &str,
        got: Vec<usize>,
        expected: String,
    ) -> Hdf5Error {
        Hdf5Error::Shape {
            path: self.path.into(),
            dataset: format!("{group}/{name}"),
            got,
            expected,
        }
    }

    pub(crate) fn rows(
        &self,
        group: &str,
        name: &str,
        got: usize,
        n: usize,
    ) -> Result<(), Hdf5Error> {
        if got != n {
            return Err(self.shape_err(
                group,
                name,
                vec![got],
                format!("{n} rows like Coordinates"),
            ));
        }
        Ok(())
    }

    pub(crate) fn check(
        &self,
        group: &str,
        name: &str,
        v: &[f64],
        ok: impl Fn(f64) -> bool,
        allowed: &'static str,
    ) -> Result<(), Hdf5Error> {
        // NaN and +inf never pass; −inf only where `ok` allows it (birth times).
        match v
            .iter()
            .position(|&x| x.is_nan() || x == f64::INFINITY || !ok(x))
        {
            Some(i) => Err(Hdf5Error::Value {
                path: self.path.into(),
                dataset: format!("{group}/{name}"),
                index: i,
                value: v[i],
                allowed,
            }),
            None => Ok(()),
        }
    }

    /// An N × 3 dataset, finite, times `scale`.
    pub(crate) fn vec3(
        &self,
        g: &hdf5::Group,
        group: &str,
        name: &str,
        scale: f64,
    ) -> Result<Vec<DVec3>, Hdf5Error> {
        let d = g.dataset(name).map_err(|_| Hdf5Error::Missing {
            path: self.path.into(),
            dataset: format!("{group}/{name}"),
            why: "every particle type needs positions and velocities",
        })?;
        let shape = d.shape();
        if shape.len() != 2 || shape[1] != 3 {
            return Err(self.shape_err(group, name, shape, "N x 3".into()));
        }
        let v = d.read_raw::<f64>().map_err(lib(self.path))?;
        for (i, x) in v.iter().enumerate() {
            if !x.is_finite() {
                return Err(Hdf5Error::Value {
                    path: self.path.into(),
                    dataset: format!("{group}/{name}"),
                    index: i / 3,
                    value: *x,
                    allowed: "a finite number",
                });
            }
        }
        Ok(v.chunks_exact(3)
            .map(|c| DVec3::new(c[0], c[1], c[2]) * scale)
            .collect())
    }

    /// An optional N-vector, times `scale`.
    pub(crate) fn opt(
        &self,
        g: &hdf5::Group,
        group: &str,
        name: &str,
        n: usize,
        scale: f64,
    ) -> Result<Option<Vec<f64>>, Hdf5Error> {
        let Ok(d) = g.dataset(name) else {
            return Ok(None);
        };
        let shape = d.shape();
        if shape != [n] {
            return Err(self.shape_err(group, name, shape, format!("[{n}] like Coordinates")));
        }
        let v = d.read_raw::<f64>().map_err(lib(self.path))?;
        Ok(Some(v.into_iter().map(|x| x * scale).collect()))
    }
}
