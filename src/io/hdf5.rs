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

/// Run information written to the `Header` group and the SWIFT metadata groups.
#[derive(Clone, Copy, Debug)]
pub struct Header<'a> {
    /// Simulated time [internal time units].
    pub time: f64,
    /// Step number.
    pub step: u64,
    /// The run's resolved configuration: physics flags, γ, the `Parameters`
    /// and `Provenance` groups.
    pub cfg: &'a crate::config::Config,
}

/// The cubic spline's support over SWIFT's smoothing length h (SWIFT's
/// "Kernel gamma"): `SmoothingLengths` is baryon's support divided by it.
pub const SWIFT_KERNEL_GAMMA: f64 = 1.825742;

/// How the binary was made and run, for the `Provenance` group: code version,
/// git commit (at build time), the command line.
pub fn provenance() -> [(&'static str, String); 3] {
    let quote = |a: String| {
        if a.is_empty() || a.contains(|c: char| c.is_whitespace() || "'\"$\\".contains(c)) {
            format!("'{}'", a.replace('\'', "'\\''"))
        } else {
            a
        }
    };
    [
        ("Code Version", env!("CARGO_PKG_VERSION").to_string()),
        ("Git Revision", env!("BARYON_GIT_COMMIT").to_string()),
        (
            "Command line",
            std::env::args().map(quote).collect::<Vec<_>>().join(" "),
        ),
    ]
}

/// The configuration as SWIFT's `Parameters` group holds its own: one string
/// attribute per key, `section:key` (nested tables joined with `:`).
fn flat_parameters(cfg: &crate::config::Config) -> Vec<(String, String)> {
    fn walk(prefix: &str, v: &toml::Value, out: &mut Vec<(String, String)>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}:{k}")
                    };
                    walk(&key, v, out);
                }
            }
            toml::Value::String(s) => out.push((prefix.to_string(), s.clone())),
            other => out.push((prefix.to_string(), other.to_string())),
        }
    }
    let mut out = vec![];
    if let Ok(v) = toml::Value::try_from(cfg) {
        walk("", &v, &mut out);
    }
    out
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
    use crate::core::scene::Module;
    let e = lib(path);
    let f = hdf5::File::create(path).map_err(&e)?;
    let cfg = h.cfg;
    let counts: Vec<u32> = (0..6)
        .map(|k| TYPES.get(k).map_or(0, |&s| p.count(s) as u32))
        .collect();
    // An isolated galaxy has no box: BoxSize is the side of the cube centred
    // on the origin that holds every particle (yt's bounding box, SWIFT's cell).
    let extent = p
        .pos
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs().max_element()));
    let box_size = if extent > 0.0 {
        2.0 * extent * (1.0 + 1e-6)
    } else {
        1.0
    };
    let hd = f.create_group("Header").map_err(&e)?;
    // SWIFT's layout: numbers as one-element arrays (GADGET readers take both).
    attr_slice(&hd, "NumPart_ThisFile", &counts).map_err(&e)?;
    attr_slice(&hd, "NumPart_Total", &counts).map_err(&e)?;
    attr_slice(&hd, "NumPart_Total_HighWord", &[0u32; 6]).map_err(&e)?;
    attr_slice(&hd, "MassTable", &[0.0f64; 6]).map_err(&e)?;
    attr_slice(&hd, "InitialMassTable", &[0.0f64; 6]).map_err(&e)?;
    let present: Vec<i32> = counts.iter().map(|&c| (c > 0) as i32).collect();
    attr_slice(&hd, "CanHaveTypes", &present).map_err(&e)?;
    attr_slice(&hd, "BoxSize", &[box_size; 3]).map_err(&e)?;
    for (name, v) in [
        ("Time", h.time),
        ("Redshift", 0.0),
        ("Scale-factor", 1.0),
        ("Omega0", 0.0),
        ("OmegaLambda", 0.0),
        ("HubbleParam", 1.0),
        ("Gamma", cfg.hydro.gamma),
        // GADGET's unit names, as yt's `unit_base` takes them.
        ("UnitLength_in_cm", KPC_CM),
        ("UnitMass_in_g", MASS_UNIT_G),
        ("UnitVelocity_in_cm_per_s", KMS_CM_S),
    ] {
        attr_slice(&hd, name, &[v]).map_err(&e)?;
    }
    for (name, v) in [
        ("Dimension", 3i32),
        ("NumFilesPerSnapshot", 1),
        ("ThisFile", 0),
        ("Flag_Entropy_ICs", 0),
        ("Flag_Sfr", cfg.has(Module::StarFormation) as i32),
        ("Flag_Cooling", cfg.has(Module::Cooling) as i32),
        ("Flag_Feedback", cfg.has(Module::Feedback) as i32),
        ("Flag_StellarAge", 1),
        ("Flag_Metals", 1),
        ("Flag_DoublePrecision", 1),
    ] {
        attr_slice(&hd, name, &[v]).map_err(&e)?;
    }
    attr_slice(&hd, "Step", &[h.step]).map_err(&e)?;
    for (name, v) in [
        ("Code", "baryon"),
        ("RunName", cfg.scene.name.as_str()),
        ("OutputType", "FullVolume"),
        ("SelectOutput", "Default"),
    ] {
        ascii(&hd, name, v).map_err(&e)?;
    }
    // SWIFT's unit groups: its five names only (swiftsimio reads nothing else there).
    for group in ["Units", "InternalCodeUnits"] {
        let units = f.create_group(group).map_err(&e)?;
        for (name, v) in [
            ("Unit length in cgs (U_L)", KPC_CM),
            ("Unit mass in cgs (U_M)", MASS_UNIT_G),
            ("Unit time in cgs (U_t)", TIME_UNIT_S),
            ("Unit current in cgs (U_I)", 1.0),
            ("Unit temperature in cgs (U_T)", 1.0),
        ] {
            attr_slice(&units, name, &[v]).map_err(&e)?;
        }
    }
    let cosmo = f.create_group("Cosmology").map_err(&e)?;
    attr_slice(&cosmo, "Cosmological run", &[0i32]).map_err(&e)?;
    for (name, v) in [("Scale-factor", 1.0), ("Redshift", 0.0)] {
        attr_slice(&cosmo, name, &[v]).map_err(&e)?;
    }
    let policy = f.create_group("Policy").map_err(&e)?;
    for (name, m) in [
        ("self gravity", Module::Gravity),
        ("hydrodynamics", Module::Hydro),
        ("cooling", Module::Cooling),
        ("star formation", Module::StarFormation),
        ("feedback", Module::Feedback),
        ("molecular hydrogen", Module::H2),
    ] {
        attr_slice(&policy, name, &[cfg.has(m) as i32]).map_err(&e)?;
    }
    let hydro = f.create_group("HydroScheme").map_err(&e)?;
    attr_slice(&hydro, "Adiabatic index", &[cfg.hydro.gamma]).map_err(&e)?;
    attr_slice(&hydro, "Kernel gamma", &[SWIFT_KERNEL_GAMMA]).map_err(&e)?;
    ascii(
        &hydro,
        "Scheme",
        "Entropy-conserving SPH (Springel & Hernquist 2002)",
    )
    .map_err(&e)?;
    ascii(&hydro, "Kernel function", "Cubic spline (M4)").map_err(&e)?;
    let params = f.create_group("Parameters").map_err(&e)?;
    for (k, v) in flat_parameters(cfg) {
        text(&params, &k, &v).map_err(&e)?;
    }
    let code = f.create_group("Code").map_err(&e)?;
    ascii(&code, "Code", "baryon").map_err(&e)?;
    let prov = f.create_group("Provenance").map_err(&e)?;
    for (name, v) in provenance() {
        if name != "Command line" {
            ascii(&code, name, &v).map_err(&e)?;
        }
        text(&prov, name, &v).map_err(&e)?;
    }
    attr_slice(&prov, "Run seed", &[cfg.scene.seed]).map_err(&e)?;
    let toml = toml::to_string(cfg).unwrap_or_default();
    text(&prov, "Configuration", &toml).map_err(&e)?;
    cells(&f, p, box_size).map_err(&e)?;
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
                    .map(|i| Hydro::u_from_entropy(cfg.hydro.gamma, gas.entropy[i], gas.rho[i]))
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
                // SWIFT's names for the same data (hard links: no copy), and
                // its smoothing length h = support / kernel gamma.
                link_swift(
                    &g,
                    &[
                        ("Density", "Densities"),
                        ("InternalEnergy", "InternalEnergies"),
                        ("Metallicity", "MetalMassFractions"),
                    ],
                )
                .map_err(&e)?;
                let h_swift: Vec<f64> = gas.h[..n].iter().map(|h| h / SWIFT_KERNEL_GAMMA).collect();
                dataset(
                    &g,
                    "SmoothingLengths",
                    &h_swift,
                    &[n],
                    KPC_CM,
                    "SWIFT's smoothing length h = kernel support / kernel gamma (1.825742, cubic spline) [kpc]",
                )
                .map_err(&e)?;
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
                link_swift(
                    &g,
                    &[
                        ("StellarFormationTime", "BirthTimes"),
                        ("Metallicity", "MetalMassFractions"),
                    ],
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

fn attr_slice<T: hdf5::H5Type>(g: &hdf5::Location, name: &str, v: &[T]) -> hdf5::Result<()> {
    g.new_attr::<T>().shape(v.len()).create(name)?.write_raw(v)
}

fn text(loc: &hdf5::Location, name: &str, v: &str) -> hdf5::Result<()> {
    let s: VarLenUnicode = v.parse().map_err(|e| hdf5::Error::from(format!("{e}")))?;
    loc.new_attr::<VarLenUnicode>()
        .create(name)?
        .write_scalar(&s)
}

/// SWIFT's single top-level cell holding every particle (pynbody's SWIFT
/// reader and swiftsimio's masks read `Cells`): centred on the origin.
fn cells(f: &hdf5::File, p: &Particles, box_size: f64) -> hdf5::Result<()> {
    let c = f.create_group("Cells")?;
    let meta = c.create_group("Meta-data")?;
    attr_slice(&meta, "dimension", &[1i32; 3])?;
    attr_slice(&meta, "size", &[box_size; 3])?;
    attr_slice(&meta, "nr_cells", &[1i32])?;
    c.new_dataset::<f64>()
        .shape([1, 3])
        .create("Centres")?
        .write_raw(&[0.0f64; 3])?;
    for sub in ["Counts", "OffsetsInFile", "Files"] {
        let g = c.create_group(sub)?;
        for (k, &s) in TYPES.iter().enumerate() {
            let n = p.count(s) as i64;
            if n > 0 {
                let v = if sub == "Counts" { n } else { 0 };
                g.new_dataset::<i64>()
                    .shape([1])
                    .create(format!("PartType{k}").as_str())?
                    .write_raw(&[v])?;
            }
        }
    }
    Ok(())
}

/// Hard links under SWIFT's dataset names (`(gadget, swift)` pairs).
fn link_swift(g: &hdf5::Group, names: &[(&str, &str)]) -> hdf5::Result<()> {
    for (from, to) in names {
        g.link_hard(from, to)?;
    }
    Ok(())
}

/// A short string as a fixed-length ASCII attribute (what SWIFT writes, and
/// what yt's readers decode).
fn ascii(loc: &hdf5::Location, name: &str, v: &str) -> hdf5::Result<()> {
    let s = hdf5::types::FixedAscii::<256>::from_ascii(v.as_bytes())
        .map_err(|e| hdf5::Error::from(format!("{name}: {e}")))?;
    loc.new_attr::<hdf5::types::FixedAscii<256>>()
        .create(name)?
        .write_scalar(&s)
}

/// The exponents of (U_M, U_L, U_t) of a cgs conversion factor, for SWIFT's
/// unit attributes (swiftsimio and pynbody rebuild the unit from them).
fn exponents(cgs: f64) -> [f64; 3] {
    [
        (KPC_CM, [0.0, 1.0, 0.0]),
        (KMS_CM_S, [0.0, 1.0, -1.0]),
        (MASS_UNIT_G, [1.0, 0.0, 0.0]),
        (DENSITY_UNIT_CGS, [1.0, -3.0, 0.0]),
        (ENERGY_PER_MASS_UNIT_CGS, [0.0, 2.0, -2.0]),
        (TIME_UNIT_S, [0.0, 0.0, 1.0]),
    ]
    .iter()
    .find(|(c, _)| *c == cgs && cgs != 1.0)
    .map_or([0.0; 3], |(_, x)| *x)
}

/// A dataset of `shape` with SWIFT's unit attributes.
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
    let [m, l, t] = exponents(cgs);
    let expression = [("U_M", m), ("U_L", l), ("U_t", t)]
        .iter()
        .filter(|(_, x)| *x != 0.0)
        .map(|(u, x)| format!("{u}^{x}"))
        .collect::<Vec<_>>()
        .join(" ");
    text(
        &d,
        "Expression for physical CGS units",
        &format!("{expression} [ cgs ]"),
    )?;
    for (a, x) in [
        ("U_M exponent", m),
        ("U_L exponent", l),
        ("U_t exponent", t),
        ("U_I exponent", 0.0),
        ("U_T exponent", 0.0),
        ("a-scale exponent", 0.0),
        ("h-scale exponent", 0.0),
        (
            "Conversion factor to CGS (not including cosmological corrections)",
            cgs,
        ),
        (
            "Conversion factor to physical CGS (including cosmological corrections)",
            cgs,
        ),
    ] {
        attr_slice(&d, a, &[x])?;
    }
    attr_slice(&d, "Value stored as physical", &[1i32])?;
    attr_slice(&d, "Property can be converted to comoving", &[0i32])?;
    Ok(())
}

/// A number attribute, scalar (GADGET) or one-element array (SWIFT).
fn number(g: &hdf5::Group, name: &str) -> Option<f64> {
    let a = g.attr(name).ok()?;
    a.read_raw::<f64>().ok()?.first().copied()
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
    /// The run's configuration, for the files' metadata and provenance.
    cfg: crate::config::Config,
}

impl SnapshotWriter {
    /// Snapshots every `cfg.output.snapshot_every_myr` of simulated time into `dir`, for a run
    /// resumed at time `resume` [internal] the first after it.
    pub fn new(dir: &Path, cfg: &crate::config::Config, resume: Option<f64>) -> Self {
        let every = crate::core::units::myr_to_internal(cfg.output.snapshot_every_myr);
        Self {
            dir: dir.to_path_buf(),
            cadence: crate::observe::Cadence::starting(every, resume),
            cfg: cfg.clone(),
        }
    }
}

/// Writes the state of `sim`, a run of `cfg`, to `path`, as it is at the
/// current time ([`Simulation::at_current_time`](crate::core::sim::Simulation::at_current_time)).
pub fn write_simulation(
    path: &Path,
    sim: &crate::core::sim::Simulation,
    cfg: &crate::config::Config,
) -> Result<(), Hdf5Error> {
    write(
        path,
        &sim.at_current_time(&sim.particles),
        &Header {
            time: sim.time(),
            step: sim.step,
            cfg,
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
        // Over ranks every rank's particles, gathered on rank 0 (the only
        // rank whose observers run), in the one-process layout.
        let header = Header {
            time: t,
            step: f.sim.step,
            cfg: &self.cfg,
        };
        write(&path, f.particles_now(), &header).map_err(std::io::Error::other)
    }
}
