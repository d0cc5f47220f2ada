//! Snapshots and initial-condition files in the HDF5 layout of GADGET and SWIFT:
//! a `Header` group of attributes, one `PartTypeN` group per species, and a
//! `Units` group with the cgs values of the internal units, so that h5py,
//! pynbody, yt and swiftsimio read them.
//!
//! Species map to GADGET's types: gas → `PartType0`, dark matter → 1, disc
//! stars → 2, bulge stars → 3, stars formed during the run → 4. Datasets are in
//! internal units (kpc, km/s, 1e10 M☉, 1e10 M☉ kpc⁻³, (km/s)²; time in
//! kpc/(km/s) ≈ 0.978 Gyr), each with its cgs conversion factor as an attribute.
//! Reading accepts any unit system declared in a `Units` group (SWIFT's names)
//! and converts; without one the file is taken to be in the internal units.

use crate::core::hydro::sph::Hydro;
use crate::core::particles::{Particles, Species};
use crate::core::space::Boundary;
use crate::core::units::{
    DENSITY_UNIT_CGS, ENERGY_PER_MASS_UNIT_CGS, KMS_CM_S, KPC_CM, MASS_UNIT_G, TIME_UNIT_S,
};
use glam::DVec3;
use hdf5::types::VarLenUnicode;
use std::path::{Path, PathBuf};

/// Solar metal mass fraction used to turn [Fe/H] into GADGET's `Metallicity`
/// (Asplund et al. 2009).
pub const SOLAR_METAL_MASS_FRACTION: f64 = 0.0134;

/// What went wrong reading or writing an HDF5 file.
#[derive(Debug, thiserror::Error)]
pub enum Hdf5Error {
    /// The HDF5 library refused an operation.
    #[error("{path}: {message}")]
    Library {
        /// The file.
        path: PathBuf,
        /// What the library said.
        message: String,
    },
    /// A required dataset is absent.
    #[error("{path}: dataset {dataset} is missing ({why})")]
    Missing {
        /// The file.
        path: PathBuf,
        /// Dataset path inside the file.
        dataset: String,
        /// Why it is needed.
        why: &'static str,
    },
    /// A dataset has the wrong shape.
    #[error("{path}: dataset {dataset} has shape {got:?}, expected {expected}")]
    Shape {
        /// The file.
        path: PathBuf,
        /// Dataset path inside the file.
        dataset: String,
        /// The shape found.
        got: Vec<usize>,
        /// The shape wanted.
        expected: String,
    },
    /// A value is not allowed.
    #[error("{path}: {dataset}[{index}] = {value} is not allowed: expected {allowed}")]
    Value {
        /// The file.
        path: PathBuf,
        /// Dataset path inside the file.
        dataset: String,
        /// Row of the bad value.
        index: usize,
        /// The value found.
        value: f64,
        /// The allowed values.
        allowed: &'static str,
    },
    /// The file holds no particle at all, or contradicts itself.
    #[error("{path}: {message}")]
    Content {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// The species stored in `PartType{k}`, k = 0..4.
const TYPES: [Species; 5] = [
    Species::Gas,
    Species::DarkMatter,
    Species::Disc,
    Species::Bulge,
    Species::NewStars,
];

/// Run information written to the `Header` group.
#[derive(Clone, Copy, Debug)]
pub struct Header {
    /// Simulated time [internal time units].
    pub time: f64,
    /// Step number.
    pub step: u64,
    /// Adiabatic index of the gas.
    pub gamma: f64,
    /// Star formation on (GADGET's `Flag_Sfr`).
    pub star_formation: bool,
    /// Cooling on (`Flag_Cooling`).
    pub cooling: bool,
    /// Feedback on (`Flag_Feedback`).
    pub feedback: bool,
}

fn lib(path: &Path) -> impl Fn(hdf5::Error) -> Hdf5Error + '_ {
    move |e| Hdf5Error::Library {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Writes `p` to `path` (through a temporary file renamed at the end, so a
/// reader never sees half a snapshot). Gas must have its density (`gas.rho`),
/// which sets `InternalEnergy` from the entropy.
pub fn write(path: &Path, p: &Particles, header: &Header) -> Result<(), Hdf5Error> {
    let tmp = path.with_extension("hdf5.tmp");
    write_to(&tmp, p, header)?;
    std::fs::rename(&tmp, path).map_err(|e| Hdf5Error::Library {
        path: path.to_path_buf(),
        message: format!("renaming {}: {e}", tmp.display()),
    })
}

fn write_to(path: &Path, p: &Particles, h: &Header) -> Result<(), Hdf5Error> {
    let e = lib(path);
    let f = hdf5::File::create(path).map_err(&e)?;
    let counts: Vec<u32> = (0..6)
        .map(|k| TYPES.get(k).map_or(0, |&s| p.count(s) as u32))
        .collect();
    let hd = f.create_group("Header").map_err(&e)?;
    attr_slice(&hd, "NumPart_ThisFile", &counts).map_err(&e)?;
    attr_slice(&hd, "NumPart_Total", &counts).map_err(&e)?;
    attr_slice(&hd, "NumPart_Total_HighWord", &[0u32; 6]).map_err(&e)?;
    attr_slice(&hd, "MassTable", &[0.0f64; 6]).map_err(&e)?;
    for (name, v) in [
        ("Time", h.time),
        ("Redshift", 0.0),
        ("BoxSize", 0.0),
        ("Omega0", 0.0),
        ("OmegaLambda", 0.0),
        ("HubbleParam", 1.0),
        ("Gamma", h.gamma),
        ("UnitLength_in_cm", KPC_CM),
        ("UnitMass_in_g", MASS_UNIT_G),
        ("UnitVelocity_in_cm_per_s", KMS_CM_S),
    ] {
        attr(&hd, name, v).map_err(&e)?;
    }
    for (name, v) in [
        ("NumFilesPerSnapshot", 1i32),
        ("Flag_Sfr", h.star_formation as i32),
        ("Flag_Cooling", h.cooling as i32),
        ("Flag_Feedback", h.feedback as i32),
        ("Flag_StellarAge", 1),
        ("Flag_Metals", 1),
        ("Flag_DoublePrecision", 1),
    ] {
        attr(&hd, name, v).map_err(&e)?;
    }
    attr(&hd, "Step", h.step).map_err(&e)?;
    text(&hd, "Code", "baryon").map_err(&e)?;
    let units = f.create_group("Units").map_err(&e)?;
    for (name, v) in [
        ("Unit length in cgs (U_L)", KPC_CM),
        ("Unit mass in cgs (U_M)", MASS_UNIT_G),
        ("Unit time in cgs (U_t)", TIME_UNIT_S),
        ("Unit current in cgs (U_I)", 1.0),
        ("Unit temperature in cgs (U_T)", 1.0),
        // GADGET's names, which pynbody reads from this group.
        ("UnitLength_in_cm", KPC_CM),
        ("UnitMass_in_g", MASS_UNIT_G),
        ("UnitVelocity_in_cm_per_s", KMS_CM_S),
        ("UnitTime_in_s", TIME_UNIT_S),
    ] {
        attr(&units, name, v).map_err(&e)?;
    }
    for (k, &s) in TYPES.iter().enumerate() {
        let r = p.range(s);
        if r.is_empty() {
            continue;
        }
        let g = f.create_group(&format!("PartType{k}")).map_err(&e)?;
        let flat = |v: &[DVec3]| -> Vec<f64> { v.iter().flat_map(|x| x.to_array()).collect() };
        let vec3 = |name: &str, v: &[DVec3], cgs: f64, what: &str| {
            dataset(&g, name, &flat(v), &[v.len(), 3], cgs, what)
        };
        vec3("Coordinates", &p.pos[r.clone()], KPC_CM, "position [kpc]").map_err(&e)?;
        vec3("Velocities", &p.vel[r.clone()], KMS_CM_S, "velocity [km/s]").map_err(&e)?;
        let n = r.len();
        dataset(
            &g,
            "Masses",
            &p.mass[r.clone()],
            &[n],
            MASS_UNIT_G,
            "mass [1e10 Msun]",
        )
        .map_err(&e)?;
        dataset(
            &g,
            "ParticleIDs",
            &p.id[r.clone()],
            &[n],
            1.0,
            "unique identifier",
        )
        .map_err(&e)?;
        match s {
            Species::Gas => {
                let gas = &p.gas;
                let u: Vec<f64> = (0..n)
                    .map(|i| Hydro::u_from_entropy(h.gamma, gas.entropy[i], gas.rho[i]))
                    .collect();
                let z: Vec<f64> = gas.metallicity.iter().map(|&f| metal_fraction(f)).collect();
                for (name, v, cgs, what) in [
                    (
                        "Density",
                        &gas.rho,
                        DENSITY_UNIT_CGS,
                        "SPH density [1e10 Msun/kpc^3]",
                    ),
                    (
                        "InternalEnergy",
                        &u,
                        ENERGY_PER_MASS_UNIT_CGS,
                        "specific internal energy [(km/s)^2]",
                    ),
                    (
                        "SmoothingLength",
                        &gas.h,
                        KPC_CM,
                        "kernel support radius h (GADGET convention: W = 0 beyond h) [kpc]",
                    ),
                    (
                        "Entropy",
                        &gas.entropy,
                        1.0,
                        "entropic function A = P / rho^gamma [internal]",
                    ),
                    (
                        "Metallicity",
                        &z,
                        1.0,
                        "metal mass fraction, Z_sun = 0.0134 times 10^[Fe/H]",
                    ),
                    (
                        "H2Fraction",
                        &gas.h2_fraction,
                        1.0,
                        "mass fraction of the hydrogen in H2",
                    ),
                    (
                        "InitialMasses",
                        &gas.initial_mass,
                        MASS_UNIT_G,
                        "mass at the start of the run [1e10 Msun]",
                    ),
                ] {
                    dataset(&g, name, &v[..n], &[n], cgs, what).map_err(&e)?;
                }
            }
            Species::NewStars => {
                let z: Vec<f64> = p
                    .stars
                    .metallicity
                    .iter()
                    .map(|&f| metal_fraction(f))
                    .collect();
                dataset(
                    &g,
                    "StellarFormationTime",
                    &p.stars.birth_time,
                    &[n],
                    TIME_UNIT_S,
                    "time of birth [kpc/(km/s)]",
                )
                .map_err(&e)?;
                dataset(
                    &g,
                    "Metallicity",
                    &z,
                    &[n],
                    1.0,
                    "metal mass fraction inherited from the gas",
                )
                .map_err(&e)?;
            }
            _ => {}
        }
    }
    f.close().map_err(&e)
}

/// Z = Z☉ 10^[Fe/H].
fn metal_fraction(feh: f64) -> f64 {
    SOLAR_METAL_MASS_FRACTION * 10f64.powf(feh)
}

/// [Fe/H] = log10(Z / Z☉) (−∞ for metal-free gas).
fn feh_of(z: f64) -> f64 {
    (z / SOLAR_METAL_MASS_FRACTION).log10()
}

fn attr<T: hdf5::H5Type>(g: &hdf5::Group, name: &str, v: T) -> hdf5::Result<()> {
    g.new_attr::<T>().create(name)?.write_scalar(&v)
}

fn attr_slice<T: hdf5::H5Type>(g: &hdf5::Group, name: &str, v: &[T]) -> hdf5::Result<()> {
    g.new_attr::<T>().shape(v.len()).create(name)?.write_raw(v)
}

fn text(loc: &hdf5::Location, name: &str, v: &str) -> hdf5::Result<()> {
    let s: VarLenUnicode = v.parse().map_err(|e| hdf5::Error::from(format!("{e}")))?;
    loc.new_attr::<VarLenUnicode>()
        .create(name)?
        .write_scalar(&s)
}

/// A dataset of `shape` with SWIFT's and pynbody's unit attributes.
fn dataset<T: hdf5::H5Type>(
    g: &hdf5::Group,
    name: &str,
    v: &[T],
    shape: &[usize],
    cgs: f64,
    what: &str,
) -> hdf5::Result<()> {
    let d = g.new_dataset::<T>().shape(shape).create(name)?;
    d.write_raw(v)?;
    text(&d, "Description", what)?;
    // The unit in the form pynbody parses (EAGLE's VarDescription).
    let unit = [
        (KPC_CM, "U_L"),
        (KMS_CM_S, "U_V"),
        (MASS_UNIT_G, "U_M"),
        (DENSITY_UNIT_CGS, "U_M U_L^-3 "),
        (ENERGY_PER_MASS_UNIT_CGS, "U_V^2 "),
        (TIME_UNIT_S, "U_T"),
    ]
    .iter()
    .find(|(c, _)| *c == cgs && cgs != 1.0)
    .map_or("", |(_, u)| u);
    text(&d, "VarDescription", &format!("{what}: {unit}"))?;
    for (a, x) in [
        (
            "Conversion factor to CGS (not including cosmological corrections)",
            cgs,
        ),
        ("CGSConversionFactor", cgs),
        ("h-scale-exponent", 0.0),
        ("aexp-scale-exponent", 0.0),
    ] {
        d.new_attr::<f64>().create(a)?.write_scalar(&x)?;
    }
    Ok(())
}

/// Unit conversions from a file's units to the internal ones.
struct Scale {
    length: f64,
    mass: f64,
    velocity: f64,
    time: f64,
}

impl Scale {
    fn of(f: &hdf5::File) -> Self {
        let get = |g: &hdf5::Group, n: &str| g.attr(n).and_then(|a| a.read_scalar::<f64>()).ok();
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
        .and_then(|h| h.attr("Time").ok())
        .and_then(|a| a.read_scalar::<f64>().ok())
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
fn guess_h(pos: &[DVec3], n_ngb: usize) -> f64 {
    let (lo, hi) = pos
        .iter()
        .fold((DVec3::MAX, DVec3::MIN), |(a, b), x| (a.min(*x), b.max(*x)));
    let v = (hi - lo).max(DVec3::splat(1e-3)).element_product();
    (3.0 * n_ngb as f64 * v / (4.0 * std::f64::consts::PI * pos.len() as f64)).cbrt()
}

struct Reader<'a> {
    path: &'a Path,
}

impl Reader<'_> {
    fn shape_err(&self, group: &str, name: &str, got: Vec<usize>, expected: String) -> Hdf5Error {
        Hdf5Error::Shape {
            path: self.path.into(),
            dataset: format!("{group}/{name}"),
            got,
            expected,
        }
    }

    fn rows(&self, group: &str, name: &str, got: usize, n: usize) -> Result<(), Hdf5Error> {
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

    fn check(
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
    fn vec3(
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
    fn opt(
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

/// Writes `snapshot_NNNN.hdf5` to a run's folder at the first step at or
/// after each multiple k of the interval (NNNN = k).
pub struct SnapshotWriter {
    dir: PathBuf,
    cadence: crate::observe::Cadence,
}

impl SnapshotWriter {
    /// Snapshots every `every_myr` of simulated time into `dir`, for a run
    /// resumed at time `resume` [internal] the first after it.
    pub fn new(dir: &Path, every_myr: f64, resume: Option<f64>) -> Self {
        let every = crate::core::units::myr_to_internal(every_myr);
        Self {
            dir: dir.to_path_buf(),
            cadence: crate::observe::Cadence::starting(every, resume),
        }
    }
}

/// Writes the state of `sim` to `path`.
pub fn write_simulation(path: &Path, sim: &crate::core::sim::Simulation) -> Result<(), Hdf5Error> {
    write(
        path,
        &sim.particles,
        &Header {
            time: sim.time(),
            step: sim.step,
            gamma: sim.gamma(),
            star_formation: sim.star_formation.is_some(),
            cooling: sim.cooling.is_some(),
            feedback: sim.feedback.is_some(),
        },
    )
}

impl crate::observe::Observer for SnapshotWriter {
    fn name(&self) -> &str {
        "snapshot_NNNN.hdf5"
    }

    fn on_frame(&mut self, f: &crate::observe::Frame) -> std::io::Result<()> {
        let t = f.sim.time();
        if !self.cadence.due(t) {
            return Ok(());
        }
        let path = self
            .dir
            .join(format!("snapshot_{:04}.hdf5", self.cadence.index(t)));
        write_simulation(&path, f.sim).map_err(std::io::Error::other)
    }
}
