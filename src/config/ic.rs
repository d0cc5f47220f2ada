//! `[ic]`: the initial conditions of a scene, chosen by `kind`, with the
//! ranges of each kind's keys and the boundary they imply.

use super::{check, int_in, number_in, positive, ConfigError};
use crate::core::particles::Species;
use crate::core::space::Boundary;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// One particle of `[ic] kind = "particles"`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ListedParticle {
    /// Species: gas, dark_matter, disc, bulge or new_stars.
    pub species: String,
    /// Mass [1e10 M☉].
    pub mass_1e10msun: f64,
    /// Position [kpc].
    pub pos_kpc: [f64; 3],
    /// Velocity [km/s] (default 0).
    #[serde(default)]
    pub vel_km_s: [f64; 3],
    /// Temperature of a gas particle [K] (default 1e4).
    #[serde(default = "default_listed_t")]
    pub temperature_k: f64,
}

fn default_listed_t() -> f64 {
    1e4
}

/// `[ic]`: the initial conditions, chosen by `kind`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum IcConfig {
    /// A Plummer sphere in equilibrium.
    Plummer {
        /// Number of particles.
        n: usize,
        /// Total mass [1e10 M☉].
        mass_1e10msun: f64,
        /// Scale radius a [kpc].
        scale_radius_kpc: f64,
        /// Truncation radius in scale radii (default 30).
        #[serde(default = "default_truncation")]
        truncation_radii: f64,
    },
    /// Two bodies on a Kepler orbit, started at apocentre.
    Kepler {
        /// Mass of body 1 [1e10 M☉].
        mass_1_1e10msun: f64,
        /// Mass of body 2 [1e10 M☉].
        mass_2_1e10msun: f64,
        /// Semi-major axis [kpc].
        semi_major_axis_kpc: f64,
        /// Eccentricity in [0, 1).
        eccentricity: f64,
    },
    /// Particles listed one by one (`[[ic.particles]]`), for the small and
    /// extreme cases: one body, two, coincident particles, a lonely one.
    Particles {
        /// The particles.
        particles: Vec<ListedParticle>,
    },
    /// Particles from an HDF5 file in the GADGET/SWIFT layout (a snapshot of
    /// a run, or `baryon ic --out`); the run starts at the header's `Time`.
    File {
        /// The file (relative to the working directory).
        path: PathBuf,
    },
    /// A uniform periodic gas box (at rest, or moving as a whole).
    GasBox {
        /// Particles per side.
        n_side: usize,
        /// Box side [kpc] (default 1).
        #[serde(default = "one")]
        size_kpc: f64,
        /// Density [1e10 M☉/kpc³] (default 1).
        #[serde(default = "one")]
        density: f64,
        /// Pressure [1e10 M☉/kpc³ (km/s)²] (default 1).
        #[serde(default = "one")]
        pressure: f64,
        /// Bulk velocity [km/s] (default [0, 0, 0]).
        #[serde(default)]
        velocity_km_s: [f64; 3],
    },
    /// The Sod shock tube along x in a periodic [0, 2) × w × w box (internal units),
    /// w = 1 / tiles_per_length, each side tiled with a glass.
    Sod {
        /// Glass tiles per unit length (3: ≈ 32 particles per unit length on the dense side).
        tiles_per_length: usize,
        /// Particles in a dense-side glass tile (default 1216; the thin side has 1/8).
        #[serde(default = "default_glass")]
        glass_particles: usize,
    },
    /// The Sedov–Taylor point explosion in a periodic box of density 1.
    Sedov {
        /// Particles per side.
        n_side: usize,
        /// Box side [kpc] (default 1).
        #[serde(default = "one")]
        size_kpc: f64,
        /// Explosion energy [1e10 M☉ (km/s)²] (default 1).
        #[serde(default = "one")]
        energy: f64,
        /// Ambient thermal energy over the explosion energy (default 1e-6).
        #[serde(default = "default_ambient")]
        ambient_fraction: f64,
    },
    /// One gas particle per combination of the listed densities, temperatures,
    /// metallicities and H2 fractions, cooling at fixed density (module `cooling` alone).
    CoolingBox {
        /// Hydrogen number densities [cm⁻³].
        n_h_cm3: Vec<f64>,
        /// Initial temperatures [K].
        temperature_k: Vec<f64>,
        /// Metallicities [Fe/H] (default [0]).
        #[serde(default = "zero_list")]
        metallicity_feh: Vec<f64>,
        /// H2 mass fractions of the hydrogen (default [0]).
        #[serde(default = "zero_list")]
        h2_fraction: Vec<f64>,
    },
    /// A static sech² gas layer with young star clusters in its mid-plane, for
    /// the molecular fraction and the UV field (modules `h2`, optionally `cooling`).
    H2Slab {
        /// Gas particles per side in x and y (default 24).
        #[serde(default = "default_slab_side")]
        n_side: usize,
        /// Gas particle layers in z (default 24).
        #[serde(default = "default_slab_side")]
        n_layers: usize,
        /// Side of the square patch [kpc] (default 4).
        #[serde(default = "default_slab_size")]
        size_kpc: f64,
        /// Scale height z0 of ρ ∝ sech²(z/z0) [kpc] (default 0.1).
        #[serde(default = "default_slab_z0")]
        scale_height_kpc: f64,
        /// Mid-plane hydrogen density [cm⁻³] (default 10).
        #[serde(default = "default_slab_nh")]
        n_h_mid_cm3: f64,
        /// Gas temperature [K] (default 100).
        #[serde(default = "default_slab_t")]
        temperature_k: f64,
        /// [Fe/H] at the patch centre (default 0).
        #[serde(default)]
        metallicity_feh: f64,
        /// Radial [Fe/H] gradient [dex/kpc] (default −0.1, seed eq. 5.10).
        #[serde(default = "default_gradient")]
        metallicity_gradient_dex_per_kpc: f64,
        /// Young star clusters in the mid-plane (default 8).
        #[serde(default = "default_clusters")]
        clusters: usize,
        /// Mass of each cluster [M☉] (default 1e5).
        #[serde(default = "default_cluster_mass")]
        cluster_mass_msun: f64,
        /// Initial cluster ages uniform in [0, this) [Myr] (default 10).
        #[serde(default = "default_age_spread")]
        age_spread_myr: f64,
    },
    /// A uniform dense periodic gas box with a standing velocity wave
    /// v_x = A sin(2π x/L), so that half of it converges: for star formation.
    SfBox {
        /// Particles per side (default 16).
        #[serde(default = "default_sf_side")]
        n_side: usize,
        /// Box side [kpc] (default 1).
        #[serde(default = "one")]
        size_kpc: f64,
        /// Hydrogen density [cm⁻³] (default 10).
        #[serde(default = "default_slab_nh")]
        n_h_cm3: f64,
        /// Temperature [K] (default 100).
        #[serde(default = "default_slab_t")]
        temperature_k: f64,
        /// Amplitude A of the velocity wave [km/s] (default 1).
        #[serde(default = "one")]
        wave_km_s: f64,
    },
    /// One star of `star_mass_msun` born at t = 0 in a uniform periodic gas box
    /// at rest: its feedback is given at the start.
    FeedbackBlast {
        /// Particles per side (default 16).
        #[serde(default = "default_sf_side")]
        n_side: usize,
        /// Box side [kpc] (default 1).
        #[serde(default = "one")]
        size_kpc: f64,
        /// Hydrogen density [cm⁻³] (default 1).
        #[serde(default = "one")]
        n_h_cm3: f64,
        /// Temperature [K] (default 1e4).
        #[serde(default = "default_blast_t")]
        temperature_k: f64,
        /// Mass of the star [M☉] (default 1e6).
        #[serde(default = "default_blast_mass")]
        star_mass_msun: f64,
    },
    /// The Sb disc galaxy of the seed (ch. 5 §1, table 5.1): Miyamoto–Nagai
    /// stellar and gas discs, Plummer bulge and halo.
    SbGalaxy {
        /// Gas particles, and as many stars (disc + bulge) and dark-matter ones (default 40 000).
        #[serde(default = "default_galaxy_n")]
        n_per_type: usize,
        /// Toomre Q of both discs (default 1, seed).
        #[serde(default = "one")]
        toomre_q: f64,
        /// Discs sampled inside this cylindrical radius [kpc] (default 40).
        #[serde(default = "default_galaxy_rmax")]
        disc_r_max_kpc: f64,
        /// `"table"` (default): each component has table 5.1's mass, over its
        /// profile inside the truncation; `"truncated"`: only the profile's
        /// mass inside (the gas disc then has 6.45e9 of the table's 9e9 M☉).
        #[serde(default)]
        component_masses: crate::core::scene::galaxy::ComponentMasses,
        /// Gas temperature [K] (default 100, seed).
        #[serde(default = "default_slab_t")]
        gas_temperature_k: f64,
        /// [Fe/H] at the centre (default 0.5, seed eq. 5.10).
        #[serde(default = "default_galaxy_feh")]
        metallicity_feh: f64,
        /// [Fe/H] gradient [dex/kpc] (default −0.1, seed eq. 5.10).
        #[serde(default = "default_gradient")]
        metallicity_gradient_dex_per_kpc: f64,
        /// Relaxation with gravity alone before the start [Myr] (default 300, seed ch. 5 §1.4), in [0, 1e4].
        #[serde(default = "default_relax")]
        relax_myr: f64,
        /// Folder of relaxed initial conditions, one file per set of IC parameters
        /// (default `out/ic-cache`): a relaxation is done once.
        #[serde(default = "default_ic_cache")]
        cache_dir: PathBuf,
    },
    /// The Evrard collapse of a cold ρ ∝ 1/r gas sphere (needs gravity).
    Evrard {
        /// Approximate number of particles.
        n: usize,
        /// Mass [1e10 M☉] (default 1).
        #[serde(default = "one")]
        mass_1e10msun: f64,
        /// Radius [kpc] (default 1).
        #[serde(default = "one")]
        radius_kpc: f64,
        /// Initial specific energy in units of G M / R (default 0.05).
        #[serde(default = "default_evrard_u")]
        u_over_gm_r: f64,
    },
}

fn one() -> f64 {
    1.0
}

fn zero_list() -> Vec<f64> {
    vec![0.0]
}

fn default_glass() -> usize {
    1216
}

fn default_ambient() -> f64 {
    1e-6
}

fn default_evrard_u() -> f64 {
    0.05
}

fn default_relax() -> f64 {
    300.0
}

fn default_ic_cache() -> PathBuf {
    PathBuf::from("out/ic-cache")
}

fn default_galaxy_n() -> usize {
    40_000
}

fn default_galaxy_rmax() -> f64 {
    40.0
}

fn default_galaxy_feh() -> f64 {
    0.5
}

fn default_sf_side() -> usize {
    16
}

fn default_blast_t() -> f64 {
    1e4
}

fn default_blast_mass() -> f64 {
    1e6
}

fn default_slab_side() -> usize {
    24
}

fn default_slab_size() -> f64 {
    4.0
}

fn default_slab_z0() -> f64 {
    0.1
}

fn default_slab_nh() -> f64 {
    10.0
}

fn default_slab_t() -> f64 {
    100.0
}

fn default_gradient() -> f64 {
    -0.1
}

fn default_clusters() -> usize {
    8
}

fn default_cluster_mass() -> f64 {
    1e5
}

fn default_age_spread() -> f64 {
    10.0
}

fn default_truncation() -> f64 {
    30.0
}

impl IcConfig {
    /// The boundary conditions of the scene: periodic for the test boxes, open otherwise.
    pub fn boundary(&self) -> Boundary {
        match self {
            IcConfig::SfBox { size_kpc, .. } | IcConfig::FeedbackBlast { size_kpc, .. } => {
                Boundary::Periodic {
                    size: DVec3::splat(*size_kpc),
                }
            }
            IcConfig::GasBox { size_kpc, .. } | IcConfig::Sedov { size_kpc, .. } => {
                Boundary::Periodic {
                    size: DVec3::splat(*size_kpc),
                }
            }
            IcConfig::Sod {
                tiles_per_length, ..
            } => {
                let w = 1.0 / *tiles_per_length as f64;
                Boundary::Periodic {
                    size: DVec3::new(2.0, w, w),
                }
            }
            _ => Boundary::Open,
        }
    }
}

impl IcConfig {
    /// Checks `[ic]`: every value of the chosen kind in its range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        match self {
            IcConfig::Plummer {
                n,
                mass_1e10msun,
                scale_radius_kpc,
                truncation_radii,
            } => {
                check(
                    *n >= 1 && *n <= 1 << 28,
                    "ic.n",
                    n,
                    "an integer in [1, 2^28]",
                )?;
                positive("ic.mass_1e10msun", *mass_1e10msun)?;
                positive("ic.scale_radius_kpc", *scale_radius_kpc)?;
                check(
                    truncation_radii.is_finite() && *truncation_radii >= 1.0,
                    "ic.truncation_radii",
                    truncation_radii,
                    "a number >= 1",
                )?;
            }
            IcConfig::Kepler {
                mass_1_1e10msun,
                mass_2_1e10msun,
                semi_major_axis_kpc,
                eccentricity,
            } => {
                positive("ic.mass_1_1e10msun", *mass_1_1e10msun)?;
                positive("ic.mass_2_1e10msun", *mass_2_1e10msun)?;
                positive("ic.semi_major_axis_kpc", *semi_major_axis_kpc)?;
                check(
                    (0.0..1.0).contains(eccentricity),
                    "ic.eccentricity",
                    eccentricity,
                    "a number in [0, 1)",
                )?;
            }
            IcConfig::GasBox {
                n_side,
                size_kpc,
                density,
                pressure,
                velocity_km_s,
            } => {
                int_in("ic.n_side", *n_side, 4, 512)?;
                positive("ic.size_kpc", *size_kpc)?;
                positive("ic.density", *density)?;
                check(
                    pressure.is_finite() && *pressure >= 0.0,
                    "ic.pressure",
                    pressure,
                    "a finite number >= 0",
                )?;
                check(
                    velocity_km_s.iter().all(|v| v.is_finite()),
                    "ic.velocity_km_s",
                    format!("{velocity_km_s:?}"),
                    "three finite numbers",
                )?;
            }
            IcConfig::Sod {
                tiles_per_length,
                glass_particles,
            } => {
                int_in("ic.tiles_per_length", *tiles_per_length, 1, 64)?;
                check(
                    (800..=100_000).contains(glass_particles),
                    "ic.glass_particles",
                    glass_particles,
                    "an integer in [800, 100000] (the thin-side tile, 1/8 of it, must be wider than two of its smoothing lengths)",
                )?;
            }
            IcConfig::Sedov {
                n_side,
                size_kpc,
                energy,
                ambient_fraction,
            } => {
                int_in("ic.n_side", *n_side, 8, 512)?;
                positive("ic.size_kpc", *size_kpc)?;
                positive("ic.energy", *energy)?;
                check(
                    *ambient_fraction > 0.0 && *ambient_fraction <= 1.0,
                    "ic.ambient_fraction",
                    ambient_fraction,
                    "a number in (0, 1]",
                )?;
            }
            IcConfig::CoolingBox {
                n_h_cm3,
                temperature_k,
                metallicity_feh,
                h2_fraction,
            } => {
                let lists: [(&str, &Vec<f64>, f64, f64); 4] = [
                    ("ic.n_h_cm3", n_h_cm3, 1e-8, 1e8),
                    ("ic.temperature_k", temperature_k, 1.0, 1e10),
                    ("ic.metallicity_feh", metallicity_feh, -10.0, 1.0),
                    ("ic.h2_fraction", h2_fraction, 0.0, 1.0),
                ];
                for (key, list, lo, hi) in lists {
                    check(
                        !list.is_empty() && list.iter().all(|v| (lo..=hi).contains(v)),
                        key,
                        format!("{list:?}"),
                        &format!("a non-empty list of numbers in [{lo}, {hi}]"),
                    )?;
                }
            }
            IcConfig::SbGalaxy {
                n_per_type,
                toomre_q,
                disc_r_max_kpc,
                gas_temperature_k,
                metallicity_feh,
                metallicity_gradient_dex_per_kpc,
                relax_myr,
                ..
            } => {
                int_in("ic.n_per_type", *n_per_type, 100, 1 << 24)?;
                check(
                    *toomre_q > 0.0 && *toomre_q <= 10.0,
                    "ic.toomre_q",
                    toomre_q,
                    "a number in (0, 10]",
                )?;
                number_in("ic.disc_r_max_kpc", *disc_r_max_kpc, 1.0, 500.0)?;
                number_in("ic.gas_temperature_k", *gas_temperature_k, 1.0, 1e9)?;
                number_in("ic.metallicity_feh", *metallicity_feh, -10.0, 1.0)?;
                number_in(
                    "ic.metallicity_gradient_dex_per_kpc",
                    *metallicity_gradient_dex_per_kpc,
                    -10.0,
                    10.0,
                )?;
                number_in("ic.relax_myr", *relax_myr, 0.0, 1e4)?;
            }
            IcConfig::SfBox {
                n_side,
                size_kpc,
                n_h_cm3,
                temperature_k,
                wave_km_s,
            } => {
                int_in("ic.n_side", *n_side, 4, 512)?;
                positive("ic.size_kpc", *size_kpc)?;
                number_in("ic.n_h_cm3", *n_h_cm3, 1e-6, 1e8)?;
                number_in("ic.temperature_k", *temperature_k, 1.0, 1e9)?;
                number_in("ic.wave_km_s", *wave_km_s, 0.0, 1e4)?;
            }
            IcConfig::FeedbackBlast {
                n_side,
                size_kpc,
                n_h_cm3,
                temperature_k,
                star_mass_msun,
            } => {
                int_in("ic.n_side", *n_side, 4, 512)?;
                positive("ic.size_kpc", *size_kpc)?;
                number_in("ic.n_h_cm3", *n_h_cm3, 1e-6, 1e8)?;
                number_in("ic.temperature_k", *temperature_k, 1.0, 1e9)?;
                check(
                    *star_mass_msun > 0.0 && *star_mass_msun <= 1e12,
                    "ic.star_mass_msun",
                    star_mass_msun,
                    "a number in (0, 1e12]",
                )?;
            }
            IcConfig::H2Slab {
                n_side,
                n_layers,
                size_kpc,
                scale_height_kpc,
                n_h_mid_cm3,
                temperature_k,
                metallicity_feh,
                metallicity_gradient_dex_per_kpc,
                clusters,
                cluster_mass_msun,
                age_spread_myr,
            } => {
                int_in("ic.n_side", *n_side, 2, 1024)?;
                int_in("ic.n_layers", *n_layers, 2, 1024)?;
                positive("ic.size_kpc", *size_kpc)?;
                positive("ic.scale_height_kpc", *scale_height_kpc)?;
                number_in("ic.n_h_mid_cm3", *n_h_mid_cm3, 1e-6, 1e6)?;
                number_in("ic.temperature_k", *temperature_k, 1.0, 1e9)?;
                number_in("ic.metallicity_feh", *metallicity_feh, -10.0, 1.0)?;
                number_in(
                    "ic.metallicity_gradient_dex_per_kpc",
                    *metallicity_gradient_dex_per_kpc,
                    -10.0,
                    10.0,
                )?;
                int_in("ic.clusters", *clusters, 0, 1_000_000)?;
                number_in("ic.cluster_mass_msun", *cluster_mass_msun, 0.0, 1e12)?;
                number_in("ic.age_spread_myr", *age_spread_myr, 0.0, 1e4)?;
            }
            IcConfig::Particles { particles } => {
                check(
                    !particles.is_empty(),
                    "ic.particles",
                    "[]",
                    "at least one particle",
                )?;
                for (k, q) in particles.iter().enumerate() {
                    let key = |f: &str| format!("ic.particles[{k}].{f}");
                    check(
                        Species::ALL.iter().any(|s| s.name() == q.species),
                        &key("species"),
                        format!("\"{}\"", q.species),
                        "one of gas, dark_matter, disc, bulge, new_stars",
                    )?;
                    check(
                        q.mass_1e10msun > 0.0 && q.mass_1e10msun.is_finite(),
                        &key("mass_1e10msun"),
                        q.mass_1e10msun,
                        "a positive number",
                    )?;
                    check(
                        q.pos_kpc
                            .iter()
                            .chain(&q.vel_km_s)
                            .all(|x| x.is_finite() && x.abs() <= 1e7),
                        &key("pos_kpc"),
                        format!("{:?} / {:?}", q.pos_kpc, q.vel_km_s),
                        "finite positions and velocities within 1e7 kpc and km/s",
                    )?;
                    number_in(&key("temperature_k"), q.temperature_k, 1.0, 1e10)?;
                }
            }
            IcConfig::File { path } => {
                check(
                    cfg!(feature = "hdf5"),
                    "ic.kind",
                    "\"file\"",
                    "a generated scene: this build has no `hdf5` feature",
                )?;
                check(
                    path.is_file(),
                    "ic.path",
                    path.display(),
                    "an existing HDF5 file",
                )?;
            }
            IcConfig::Evrard {
                n,
                mass_1e10msun,
                radius_kpc,
                u_over_gm_r,
            } => {
                int_in("ic.n", *n, 100, 1 << 26)?;
                positive("ic.mass_1e10msun", *mass_1e10msun)?;
                positive("ic.radius_kpc", *radius_kpc)?;
                positive("ic.u_over_gm_r", *u_over_gm_r)?;
            }
        }
        Ok(())
    }
}
