//! Writing a snapshot or an IC file: the header, SWIFT's metadata groups and
//! provenance, the cell index, one group per species with its cgs factors,
//! SWIFT's names as hard links; atomic (a temporary file renamed).

use super::*;
use crate::core::particles::{Particles, Species};
use crate::core::units::{
    DENSITY_UNIT_CGS, ENERGY_PER_MASS_UNIT_CGS, KMS_CM_S, KPC_CM, MASS_UNIT_G, TIME_UNIT_S,
};
use glam::DVec3;
use hdf5::types::VarLenUnicode;
use std::path::Path;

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
pub(super) fn flat_parameters(cfg: &crate::config::Config) -> Vec<(String, String)> {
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

pub(super) fn write_to(path: &Path, p: &Particles, h: &Header) -> Result<(), Hdf5Error> {
    let e = lib(path);
    let f = hdf5::File::create(path).map_err(&e)?;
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
    write_header(&f, h, &counts, box_size, &e)?;
    write_metadata(&f, h.cfg, &e)?;
    cells(&f, p, box_size).map_err(&e)?;
    write_particles(&f, p, h.cfg, &e)
}

/// The `Header` group: GADGET's and SWIFT's attributes.
pub(super) fn write_header(
    f: &hdf5::File,
    h: &Header,
    counts: &[u32],
    box_size: f64,
    e: &impl Fn(hdf5::Error) -> Hdf5Error,
) -> Result<(), Hdf5Error> {
    use crate::core::scene::Module;
    let cfg = h.cfg;
    let hd = f.create_group("Header").map_err(e)?;
    // SWIFT's layout: numbers as one-element arrays (GADGET readers take both).
    attr_slice(&hd, "NumPart_ThisFile", &counts).map_err(e)?;
    attr_slice(&hd, "NumPart_Total", &counts).map_err(e)?;
    attr_slice(&hd, "NumPart_Total_HighWord", &[0u32; 6]).map_err(e)?;
    attr_slice(&hd, "MassTable", &[0.0f64; 6]).map_err(e)?;
    attr_slice(&hd, "InitialMassTable", &[0.0f64; 6]).map_err(e)?;
    let present: Vec<i32> = counts.iter().map(|&c| (c > 0) as i32).collect();
    attr_slice(&hd, "CanHaveTypes", &present).map_err(e)?;
    attr_slice(&hd, "BoxSize", &[box_size; 3]).map_err(e)?;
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
        attr_slice(&hd, name, &[v]).map_err(e)?;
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
        attr_slice(&hd, name, &[v]).map_err(e)?;
    }
    attr_slice(&hd, "Step", &[h.step]).map_err(e)?;
    for (name, v) in [
        ("Code", "baryon"),
        ("RunName", cfg.scene.name.as_str()),
        ("OutputType", "FullVolume"),
        ("SelectOutput", "Default"),
    ] {
        ascii(&hd, name, v).map_err(e)?;
    }
    Ok(())
}

/// SWIFT's metadata groups (units, cosmology, policy, hydro scheme, the
/// parameters, the code) and the `Provenance` group.
pub(super) fn write_metadata(
    f: &hdf5::File,
    cfg: &crate::config::Config,
    e: &impl Fn(hdf5::Error) -> Hdf5Error,
) -> Result<(), Hdf5Error> {
    use crate::core::scene::Module;
    // SWIFT's unit groups: its five names only (swiftsimio reads nothing else there).
    for group in ["Units", "InternalCodeUnits"] {
        let units = f.create_group(group).map_err(e)?;
        for (name, v) in [
            ("Unit length in cgs (U_L)", KPC_CM),
            ("Unit mass in cgs (U_M)", MASS_UNIT_G),
            ("Unit time in cgs (U_t)", TIME_UNIT_S),
            ("Unit current in cgs (U_I)", 1.0),
            ("Unit temperature in cgs (U_T)", 1.0),
        ] {
            attr_slice(&units, name, &[v]).map_err(e)?;
        }
    }
    let cosmo = f.create_group("Cosmology").map_err(e)?;
    attr_slice(&cosmo, "Cosmological run", &[0i32]).map_err(e)?;
    for (name, v) in [("Scale-factor", 1.0), ("Redshift", 0.0)] {
        attr_slice(&cosmo, name, &[v]).map_err(e)?;
    }
    let policy = f.create_group("Policy").map_err(e)?;
    for (name, m) in [
        ("self gravity", Module::Gravity),
        ("hydrodynamics", Module::Hydro),
        ("cooling", Module::Cooling),
        ("star formation", Module::StarFormation),
        ("feedback", Module::Feedback),
        ("molecular hydrogen", Module::H2),
    ] {
        attr_slice(&policy, name, &[cfg.has(m) as i32]).map_err(e)?;
    }
    let hydro = f.create_group("HydroScheme").map_err(e)?;
    attr_slice(&hydro, "Adiabatic index", &[cfg.hydro.gamma]).map_err(e)?;
    attr_slice(&hydro, "Kernel gamma", &[SWIFT_KERNEL_GAMMA]).map_err(e)?;
    ascii(
        &hydro,
        "Scheme",
        "Entropy-conserving SPH (Springel & Hernquist 2002)",
    )
    .map_err(e)?;
    ascii(&hydro, "Kernel function", "Cubic spline (M4)").map_err(e)?;
    let params = f.create_group("Parameters").map_err(e)?;
    for (k, v) in flat_parameters(cfg) {
        text(&params, &k, &v).map_err(e)?;
    }
    let code = f.create_group("Code").map_err(e)?;
    ascii(&code, "Code", "baryon").map_err(e)?;
    let prov = f.create_group("Provenance").map_err(e)?;
    for (name, v) in provenance() {
        if name != "Command line" {
            ascii(&code, name, &v).map_err(e)?;
        }
        text(&prov, name, &v).map_err(e)?;
    }
    attr_slice(&prov, "Run seed", &[cfg.scene.seed]).map_err(e)?;
    let toml = toml::to_string(cfg).unwrap_or_default();
    text(&prov, "Configuration", &toml).map_err(e)?;
    Ok(())
}

/// One `PartTypeN` group per species present.
pub(super) fn write_particles(
    f: &hdf5::File,
    p: &Particles,
    cfg: &crate::config::Config,
    e: &impl Fn(hdf5::Error) -> Hdf5Error,
) -> Result<(), Hdf5Error> {
    for (k, &s) in TYPES.iter().enumerate() {
        let r = p.range(s);
        if r.is_empty() {
            continue;
        }
        let g = f.create_group(&format!("PartType{k}")).map_err(e)?;
        let flat = |v: &[DVec3]| -> Vec<f64> { v.iter().flat_map(|x| x.to_array()).collect() };
        let vec3 = |name: &str, v: &[DVec3], cgs: f64, what: &str| {
            dataset(&g, name, &flat(v), &[v.len(), 3], cgs, what)
        };
        vec3("Coordinates", &p.pos[r.clone()], KPC_CM, "position [kpc]").map_err(e)?;
        vec3("Velocities", &p.vel[r.clone()], KMS_CM_S, "velocity [km/s]").map_err(e)?;
        let n = r.len();
        dataset(
            &g,
            "Masses",
            &p.mass[r.clone()],
            &[n],
            MASS_UNIT_G,
            "mass [1e10 Msun]",
        )
        .map_err(e)?;
        dataset(
            &g,
            "ParticleIDs",
            &p.id[r.clone()],
            &[n],
            1.0,
            "unique identifier",
        )
        .map_err(e)?;
        match s {
            Species::Gas => write_gas(&g, p, n, cfg.hydro.gamma, e)?,
            Species::NewStars => write_new_stars(&g, p, n, e)?,
            _ => {}
        }
    }
    Ok(())
}

/// The gas's own datasets, with SWIFT's names as hard links.
pub(super) fn write_gas(
    g: &hdf5::Group,
    p: &Particles,
    n: usize,
    gamma: f64,
    e: &impl Fn(hdf5::Error) -> Hdf5Error,
) -> Result<(), Hdf5Error> {
    let gas = &p.gas;
    let u: Vec<f64> = (0..n)
        .map(|i| crate::core::hydro::eos::u_from_entropy(gamma, gas.entropy[i], gas.rho[i]))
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
        dataset(g, name, &v[..n], &[n], cgs, what).map_err(e)?;
    }
    // SWIFT's names for the same data (hard links: no copy), and
    // its smoothing length h = support / kernel gamma.
    link_swift(
        g,
        &[
            ("Density", "Densities"),
            ("InternalEnergy", "InternalEnergies"),
            ("Metallicity", "MetalMassFractions"),
        ],
    )
    .map_err(e)?;
    let h_swift: Vec<f64> = gas.h[..n].iter().map(|h| h / SWIFT_KERNEL_GAMMA).collect();
    dataset(
        g,
        "SmoothingLengths",
        &h_swift,
        &[n],
        KPC_CM,
        "SWIFT's smoothing length h = kernel support / kernel gamma (1.825742, cubic spline) [kpc]",
    )
    .map_err(e)?;
    Ok(())
}

/// The new stars' own datasets, with SWIFT's names as hard links.
pub(super) fn write_new_stars(
    g: &hdf5::Group,
    p: &Particles,
    n: usize,
    e: &impl Fn(hdf5::Error) -> Hdf5Error,
) -> Result<(), Hdf5Error> {
    let z: Vec<f64> = p
        .stars
        .metallicity
        .iter()
        .map(|&f| metal_fraction(f))
        .collect();
    dataset(
        g,
        "StellarFormationTime",
        &p.stars.birth_time,
        &[n],
        TIME_UNIT_S,
        "time of birth [kpc/(km/s)]",
    )
    .map_err(e)?;
    dataset(
        g,
        "Metallicity",
        &z,
        &[n],
        1.0,
        "metal mass fraction inherited from the gas",
    )
    .map_err(e)?;
    link_swift(
        g,
        &[
            ("StellarFormationTime", "BirthTimes"),
            ("Metallicity", "MetalMassFractions"),
        ],
    )
    .map_err(e)?;
    Ok(())
}

pub(super) fn attr_slice<T: hdf5::H5Type>(
    g: &hdf5::Location,
    name: &str,
    v: &[T],
) -> hdf5::Result<()> {
    g.new_attr::<T>().shape(v.len()).create(name)?.write_raw(v)
}

pub(super) fn text(loc: &hdf5::Location, name: &str, v: &str) -> hdf5::Result<()> {
    let s: VarLenUnicode = v.parse().map_err(|e| hdf5::Error::from(format!("{e}")))?;
    loc.new_attr::<VarLenUnicode>()
        .create(name)?
        .write_scalar(&s)
}

/// SWIFT's single top-level cell holding every particle (pynbody's SWIFT
/// reader and swiftsimio's masks read `Cells`): centred on the origin.
pub(super) fn cells(f: &hdf5::File, p: &Particles, box_size: f64) -> hdf5::Result<()> {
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
pub(super) fn link_swift(g: &hdf5::Group, names: &[(&str, &str)]) -> hdf5::Result<()> {
    for (from, to) in names {
        g.link_hard(from, to)?;
    }
    Ok(())
}

/// A short string as a fixed-length ASCII attribute (what SWIFT writes, and
/// what yt's readers decode).
pub(super) fn ascii(loc: &hdf5::Location, name: &str, v: &str) -> hdf5::Result<()> {
    let s = hdf5::types::FixedAscii::<256>::from_ascii(v.as_bytes())
        .map_err(|e| hdf5::Error::from(format!("{name}: {e}")))?;
    loc.new_attr::<hdf5::types::FixedAscii<256>>()
        .create(name)?
        .write_scalar(&s)
}

/// The exponents of (U_M, U_L, U_t) of a cgs conversion factor, for SWIFT's
/// unit attributes (swiftsimio and pynbody rebuild the unit from them).
pub(super) fn exponents(cgs: f64) -> [f64; 3] {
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
pub(super) fn dataset<T: hdf5::H5Type>(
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
pub(super) fn number(g: &hdf5::Group, name: &str) -> Option<f64> {
    let a = g.attr(name).ok()?;
    a.read_raw::<f64>().ok()?.first().copied()
}
