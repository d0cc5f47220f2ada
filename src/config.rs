//! Scene files: TOML → typed configuration, with errors that name the key.
//!
//! Every section rejects unknown keys; every value is checked against its allowed
//! range by [`Config::validate`]. Keys carry their units in their names
//! (`softening_kpc`, `end_myr`). `--set a.b=value` overrides edit the parsed table
//! before it is typed, so they are checked exactly like the file.

use crate::core::h2::{self, H2Params};
use crate::core::hydro::sph::{self as hydro, HydroParams};
use crate::core::particles::Species;
use crate::core::range::Range;
use crate::core::scene::Module;
use crate::core::space::Boundary;
use crate::core::star_formation::{self, SfParams};
use crate::core::{feedback, gravity};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A configuration problem, naming the key, the value and what is allowed.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The TOML is malformed.
    #[error("{0}")]
    Syntax(String),
    /// A key is unknown, missing or of the wrong type.
    #[error("{key}: {message}")]
    Schema {
        /// Dotted key path.
        key: String,
        /// What serde said.
        message: String,
    },
    /// A value is outside its allowed range.
    #[error("{key} = {value} is not allowed: expected {allowed}")]
    Invalid {
        /// Dotted key path.
        key: String,
        /// The value given.
        value: String,
        /// The allowed values.
        allowed: String,
    },
    /// The initial-condition file is unusable.
    #[error("ic.path: {0}")]
    InitialConditions(String),
    /// A `--set` override is not of the form key=value.
    #[error("--set {0}: expected key=value, e.g. gravity.opening_angle=0.5")]
    Override(String),
}

/// `gravity.solver`: how forces are summed.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum GravitySolver {
    /// Barnes–Hut octree (default).
    #[default]
    Tree,
    /// Direct summation, O(N²).
    Direct,
}

/// `gravity.opening`: the tree's opening criterion.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum OpeningCriterion {
    /// l/d < θ (default).
    #[default]
    Geometric,
    /// GADGET's relative criterion on the force error.
    Relative,
}

/// `feedback.model`: how a new star's supernova energy reaches the gas.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FeedbackKind {
    /// Kicks along the radial direction (the seed's fiducial, default).
    #[default]
    KineticMomentum,
    /// Heating with cooling switched off for a while.
    Thermal,
    /// Kicks with the kicked gas decoupled from the hydrodynamics for a while.
    KineticDecoupled,
}

/// `live.zenoh_mode`.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ZenohMode {
    /// Listens on `zenoh_listen`, no router needed (default).
    #[default]
    Peer,
    /// Connects to a router at `zenoh_connect`.
    Client,
}

impl ZenohMode {
    /// The name Zenoh's configuration uses (`peer`, `client`).
    pub fn name(self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Client => "client",
        }
    }
}

/// A whole scene file.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Name, seed and physics modules of the scene.
    pub scene: SceneConfig,
    /// Initial conditions.
    pub ic: IcConfig,
    /// Gravity solver settings.
    #[serde(default)]
    pub gravity: GravityConfig,
    /// SPH settings (used when the scene lists `hydro`).
    #[serde(default)]
    pub hydro: HydroConfig,
    /// Radiative cooling settings (used when the scene lists `cooling`).
    #[serde(default)]
    pub cooling: CoolingConfig,
    /// Molecular fraction settings (used when the scene lists `h2`).
    #[serde(default)]
    pub h2: H2Params,
    /// Star formation settings (used when the scene lists `star_formation`).
    #[serde(default)]
    pub star_formation: StarFormationConfig,
    /// Feedback settings (used when the scene lists `feedback`).
    #[serde(default)]
    pub feedback: FeedbackConfig,
    /// Time integration and run length.
    #[serde(default)]
    pub time: TimeConfig,
    /// Output files.
    #[serde(default)]
    pub output: OutputConfig,
    /// The live node: topics, endpoints, rates.
    #[serde(default)]
    pub live: LiveConfig,
}

/// Allowed `live.publish_every` [steps].
pub const PUBLISH_EVERY_RANGE: (i64, i64) = (1, 1_000_000);
/// Allowed `live.cloud_max_points` [points per cloud].
pub const CLOUD_MAX_POINTS_RANGE: (i64, i64) = (1, 10_000_000);

/// `[live]`: what the node publishes, where, and how often.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct LiveConfig {
    /// Publish over ROS 2 / Zenoh (default true).
    pub enabled: bool,
    /// Also publish over DDS, for stock ROS 2 nodes (default false: DDS discovery
    /// multicasts on every interface).
    pub dds: bool,
    /// Zenoh mode: `"peer"` (default, listens on `zenoh_listen`, no router needed)
    /// or `"client"` (connects to a router at `zenoh_connect`).
    pub zenoh_mode: ZenohMode,
    /// Endpoints a peer listens on (default `["tcp/127.0.0.1:7447"]`; loopback only by default).
    pub zenoh_listen: Vec<String>,
    /// Endpoints to connect to (a `zenohd` router in client mode; default none).
    pub zenoh_connect: Vec<String>,
    /// ROS domain id, the first chunk of every key expression (default 0), in [0, 232].
    pub domain_id: u16,
    /// Node name (default `baryon`).
    pub node_name: String,
    /// Prefix of the topics (default `/baryon`: `/baryon/gas`, `/baryon/sfr`, ...).
    pub topic_prefix: String,
    /// Publish every this many steps (default 1).
    pub publish_every: u64,
    /// Publish instead every this much simulated time [Myr] (default 0: by steps), in [0, 1e5].
    pub publish_every_myr: f64,
    /// Most points in each published cloud (default 50 000), chosen reproducibly by id.
    pub cloud_max_points: usize,
    /// Simulated Myr per ROS second on `/clock` and in message stamps (default 1).
    pub clock_myr_per_second: f64,
    /// Frame id of the clouds (default `galaxy`; positions in kpc).
    pub frame_id: String,
}

impl Default for LiveConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            dds: false,
            zenoh_mode: ZenohMode::Peer,
            zenoh_listen: vec!["tcp/127.0.0.1:7447".into()],
            zenoh_connect: vec![],
            domain_id: 0,
            node_name: "baryon".into(),
            topic_prefix: "/baryon".into(),
            publish_every: 1,
            publish_every_myr: 0.0,
            cloud_max_points: 50_000,
            clock_myr_per_second: 1.0,
            frame_id: "galaxy".into(),
        }
    }
}

/// `[scene]`: what is simulated.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SceneConfig {
    /// Scene name, used for the default output folder.
    pub name: String,
    /// Seed of every random draw of the run (default 1).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Physics modules switched on, e.g. `["gravity"]`; modules not listed cost nothing.
    #[serde(default)]
    pub modules: Vec<String>,
}

fn default_seed() -> u64 {
    1
}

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

/// `[cooling]`: radiative cooling (seed ch. 4 §3).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CoolingConfig {
    /// Temperature of the energy floor for atomic gas [K] (default 100, the seed's), in [1, 1e4].
    pub floor_k: f64,
    /// HD cooling with x_HD = 1e-5 x_H2 (default false, as in the seed's runs).
    pub hd: bool,
}

impl Default for CoolingConfig {
    fn default() -> Self {
        Self {
            floor_k: 100.0,
            hd: false,
        }
    }
}

/// `[star_formation]`: stochastic star formation (seed ch. 4 §5).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct StarFormationConfig {
    /// Efficiency per free-fall time c* (default 0.1), in [0, 1].
    pub efficiency: f64,
    /// Density threshold n_H,min [cm⁻³] (default 0.1), in [1e-3, 1e6].
    pub threshold_nh_cm3: f64,
    /// Largest temperature of star-forming gas [K] (default 3e4), in [10, 1e9].
    pub t_max_k: f64,
    /// Star particles spawned per gas particle N_g→* (default 4), in [1, 64].
    pub stars_per_gas: u32,
    /// Only gas in a converging flow (∇·v < 0) forms stars (default true, the seed's criterion).
    pub converging_flow: bool,
}

impl Default for StarFormationConfig {
    fn default() -> Self {
        let d = SfParams::default();
        Self {
            efficiency: d.efficiency,
            threshold_nh_cm3: d.threshold_nh_cm3,
            t_max_k: d.t_max_k,
            stars_per_gas: d.stars_per_gas,
            converging_flow: d.converging_flow,
        }
    }
}

/// `[feedback]`: supernova feedback (seed ch. 4 §6).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct FeedbackConfig {
    /// `"kinetic_momentum"` (default, the seed's fiducial), `"thermal"` or `"kinetic_decoupled"`.
    pub model: FeedbackKind,
    /// Efficiency α_fb: fraction of the 1e51 erg per SNII (per 100 M☉) given to the gas (default 0.1), in [0, 1].
    pub efficiency: f64,
    /// Thermal model: cooling off on heated gas for this long [Myr] (default 30), in [0, 1e4].
    pub cooling_off_myr: f64,
    /// Decoupled model: longest decoupling [Myr] (default 10), in [0, 1e4].
    pub decoupled_max_myr: f64,
    /// Decoupled model: recoupled below this n_H [cm⁻³] (default 0.1), in [0, 1e6].
    pub recouple_nh_cm3: f64,
    /// Only about this many neighbours get feedback, each with probability N/N_ngb (default 0: all), in [0, 1000].
    pub neighbours: u32,
    /// Feedback doubled (at most 1e51 erg per SN) for stars born above this n_H [cm⁻³] (default 0: off), in [0, 1e8].
    pub dense_boost_nh_cm3: f64,
}

impl Default for FeedbackConfig {
    fn default() -> Self {
        Self {
            model: FeedbackKind::KineticMomentum,
            efficiency: 0.1,
            cooling_off_myr: 30.0,
            decoupled_max_myr: 10.0,
            recouple_nh_cm3: 0.1,
            neighbours: 0,
            dense_boost_nh_cm3: 0.0,
        }
    }
}

/// `[hydro]`: SPH accuracy knobs (seed ch. 3 §3.2.2).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct HydroConfig {
    /// Neighbour number: the kernel holds N_ngb initial gas-particle masses (default 50), in [8, 500].
    pub neighbours: f64,
    /// Adiabatic index γ (default 5/3), in (1, 3].
    pub gamma: f64,
    /// Monaghan viscosity α (default 0.8), in [0, 5].
    pub viscosity_alpha: f64,
    /// Balsara switch against shear viscosity (default true).
    pub balsara: bool,
    /// Courant factor C of Δt = C h / max v_sig, h the kernel support (default 0.3), in [0.01, 1].
    pub courant: f64,
    /// Relative tolerance on the kernel mass of the h iteration (default 1e-4), in [1e-10, 0.1].
    pub h_tolerance: f64,
    /// Largest smoothing length [kpc] (default 100).
    pub h_max_kpc: f64,
    /// Time-step limiter: neighbour bins differ by at most this many (default 2, a factor 4;
    /// Saitoh & Makino 2009); 0 switches the limiter off.
    pub limiter_bins: u8,
}

impl Default for HydroConfig {
    fn default() -> Self {
        let d = HydroParams::default();
        Self {
            neighbours: d.n_ngb,
            gamma: d.gamma,
            viscosity_alpha: d.alpha,
            balsara: d.balsara,
            courant: d.courant,
            h_tolerance: d.h_tolerance,
            h_max_kpc: 100.0,
            limiter_bins: 2,
        }
    }
}

/// `[gravity]`: solver and accuracy knobs.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct GravityConfig {
    /// `"tree"` (default) or `"direct"`.
    pub solver: GravitySolver,
    /// `"geometric"` (default, l/d < θ) or `"relative"` (GADGET's criterion).
    pub opening: OpeningCriterion,
    /// Opening angle θ of the geometric criterion (default 0.7), in [0.05, 1.2].
    pub opening_angle: f64,
    /// Tolerance α of the relative criterion (default 0.0025), in (0, 0.1].
    pub relative_tolerance: f64,
    /// Plummer-equivalent softening ε [kpc] (default 0.01); the spline support is 2.8 ε.
    pub softening_kpc: f64,
    /// Largest number of particles in a tree leaf (default 8).
    pub leaf_size: usize,
    /// Largest number of particles sharing one walk (default 64).
    pub group_size: usize,
}

impl Default for GravityConfig {
    fn default() -> Self {
        Self {
            solver: GravitySolver::Tree,
            opening: OpeningCriterion::Geometric,
            opening_angle: 0.7,
            relative_tolerance: 0.0025,
            softening_kpc: 0.01,
            leaf_size: 8,
            group_size: 64,
        }
    }
}

/// `[time]`: integration accuracy and run length.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TimeConfig {
    /// Simulated time at which the run stops [Myr] (default 100).
    pub end_myr: f64,
    /// Longest time step [Myr] (default 1).
    pub max_dt_myr: f64,
    /// η of Δt = sqrt(2 η ε / |a|) (default 0.025, GADGET's).
    pub eta: f64,
    /// Reorder particles along the Morton curve every this many steps (default 64; 0 never).
    pub reorder_every: u64,
}

impl Default for TimeConfig {
    fn default() -> Self {
        Self {
            end_myr: 100.0,
            max_dt_myr: 1.0,
            eta: 0.025,
            reorder_every: 64,
        }
    }
}

/// `[output]`: where and how often files are written.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Output folder (default `out/<scene name>`).
    pub dir: Option<PathBuf>,
    /// Write a stats.csv row every this many steps, and at every synchronised step (default 1).
    pub stats_every: u64,
    /// Record the published topics to `run.mcap` (default true).
    pub mcap: bool,
    /// Record particles and time series to `run.rrd` for the Rerun viewer (default true).
    pub rerun: bool,
    /// Record every this many steps to the MCAP and Rerun recordings (default 1).
    pub record_every: u64,
    /// Write `checkpoint.bin` every this many minutes of wall time (default 30;
    /// 0: only when the run ends or is interrupted), in [0, 1e5].
    pub checkpoint_every_minutes: f64,
    /// Write `snapshot_NNNN.hdf5` (GADGET/SWIFT layout) every this many Myr of
    /// simulated time (default 0: none), in [0, 1e5].
    pub snapshot_every_myr: f64,
    /// Write the galaxy diagnostics tables to `diagnostics/` at each snapshot
    /// time (default false; needs `snapshot_every_myr` > 0 for all but the
    /// Fourier modes).
    pub galaxy_tables: bool,
    /// Interval of the m = 2 Fourier modes in `diagnostics/fourier_m2.csv`
    /// [Myr] (default 1, as the seed), in [0, 1e5].
    pub fourier_every_myr: f64,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            dir: None,
            stats_every: 1,
            mcap: true,
            rerun: true,
            record_every: 1,
            checkpoint_every_minutes: 30.0,
            snapshot_every_myr: 0.0,
            galaxy_tables: false,
            fourier_every_myr: 1.0,
        }
    }
}

fn invalid(key: &str, value: impl std::fmt::Display, allowed: &str) -> ConfigError {
    ConfigError::Invalid {
        key: key.into(),
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

fn check(
    ok: bool,
    key: &str,
    value: impl std::fmt::Display,
    allowed: &str,
) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(invalid(key, value, allowed))
    }
}

/// An integer key in [lo, hi].
fn int_in(key: &str, v: usize, lo: usize, hi: usize) -> Result<(), ConfigError> {
    check(
        (lo..=hi).contains(&v),
        key,
        v,
        &format!("an integer in [{lo}, {hi}]"),
    )
}

/// A number key in the closed interval [lo, hi].
fn number_in(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    check(
        (lo..=hi).contains(&v),
        key,
        v,
        &format!("a number in [{lo}, {hi}]"),
    )
}

/// A number key in a parameter's [`Range`].
fn in_range(key: &str, v: f64, r: Range) -> Result<(), ConfigError> {
    check(r.contains(v), key, v, &format!("a number in {r}"))
}

fn positive(key: &str, v: f64) -> Result<(), ConfigError> {
    check(v.is_finite() && v > 0.0, key, v, "a finite number > 0")
}

impl SceneConfig {
    /// Checks `[scene]`: a name, known modules.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            !self.name.is_empty(),
            "scene.name",
            "\"\"",
            "a non-empty name",
        )?;
        for m in &self.modules {
            if Module::from_name(m).is_none() {
                let names: Vec<&str> = Module::ALL.iter().map(|m| m.name()).collect();
                return Err(invalid(
                    "scene.modules",
                    format!("\"{m}\""),
                    &format!("one of {names:?}"),
                ));
            }
        }
        Ok(())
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

impl HydroConfig {
    /// Checks `[hydro]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let h = self;
        number_in("hydro.neighbours", h.neighbours, 8.0, 500.0)?;
        check(
            h.gamma > 1.0 && h.gamma <= 3.0,
            "hydro.gamma",
            h.gamma,
            "a number in (1, 3]",
        )?;
        in_range(
            "hydro.viscosity_alpha",
            h.viscosity_alpha,
            hydro::VISCOSITY_ALPHA_RANGE,
        )?;
        in_range("hydro.courant", h.courant, hydro::COURANT_RANGE)?;
        number_in("hydro.h_tolerance", h.h_tolerance, 1e-10, 0.1)?;
        positive("hydro.h_max_kpc", h.h_max_kpc)?;
        int_in("hydro.limiter_bins", h.limiter_bins as usize, 0, 20)?;
        Ok(())
    }
}

impl CoolingConfig {
    /// Checks `[cooling]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        number_in("cooling.floor_k", self.floor_k, 1.0, 1e4)?;
        Ok(())
    }
}

impl LiveConfig {
    /// Checks `[live]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let (lo, hi) = PUBLISH_EVERY_RANGE;
        int_in(
            "live.publish_every",
            self.publish_every as usize,
            lo as usize,
            hi as usize,
        )?;
        let (lo, hi) = CLOUD_MAX_POINTS_RANGE;
        int_in(
            "live.cloud_max_points",
            self.cloud_max_points,
            lo as usize,
            hi as usize,
        )?;
        number_in("live.publish_every_myr", self.publish_every_myr, 0.0, 1e5)?;
        Ok(())
    }
}

impl StarFormationConfig {
    /// Checks `[star_formation]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let c = self;
        in_range(
            "star_formation.efficiency",
            c.efficiency,
            star_formation::EFFICIENCY_RANGE,
        )?;
        in_range(
            "star_formation.threshold_nh_cm3",
            c.threshold_nh_cm3,
            star_formation::THRESHOLD_NH_CM3_RANGE,
        )?;
        number_in("star_formation.t_max_k", c.t_max_k, 10.0, 1e9)?;
        int_in(
            "star_formation.stars_per_gas",
            c.stars_per_gas as usize,
            1,
            64,
        )?;
        Ok(())
    }
}

impl FeedbackConfig {
    /// Checks `[feedback]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let f = self;
        in_range(
            "feedback.efficiency",
            f.efficiency,
            feedback::EFFICIENCY_RANGE,
        )?;
        number_in("feedback.cooling_off_myr", f.cooling_off_myr, 0.0, 1e4)?;
        number_in("feedback.decoupled_max_myr", f.decoupled_max_myr, 0.0, 1e4)?;
        number_in("feedback.recouple_nh_cm3", f.recouple_nh_cm3, 0.0, 1e6)?;
        int_in("feedback.neighbours", f.neighbours as usize, 0, 1000)?;
        number_in(
            "feedback.dense_boost_nh_cm3",
            f.dense_boost_nh_cm3,
            0.0,
            1e8,
        )?;
        Ok(())
    }
}

impl GravityConfig {
    /// Checks `[gravity]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let g = self;
        in_range(
            "gravity.opening_angle",
            g.opening_angle,
            gravity::OPENING_ANGLE_RANGE,
        )?;
        check(
            g.relative_tolerance > 0.0 && g.relative_tolerance <= 0.1,
            "gravity.relative_tolerance",
            g.relative_tolerance,
            "a number in (0, 0.1]",
        )?;
        positive("gravity.softening_kpc", g.softening_kpc)?;
        check(
            (1..=64).contains(&g.leaf_size),
            "gravity.leaf_size",
            g.leaf_size,
            "an integer in [1, 64]",
        )?;
        check(
            g.group_size >= g.leaf_size && g.group_size <= 4096,
            "gravity.group_size",
            g.group_size,
            "an integer in [gravity.leaf_size, 4096]",
        )?;
        Ok(())
    }
}

impl TimeConfig {
    /// Checks `[time]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let t = self;
        positive("time.end_myr", t.end_myr)?;
        positive("time.max_dt_myr", t.max_dt_myr)?;
        check(
            t.eta > 0.0 && t.eta <= 10.0,
            "time.eta",
            t.eta,
            "a number in (0, 10]",
        )?;
        Ok(())
    }
}

impl OutputConfig {
    /// Checks `[output]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            self.stats_every >= 1,
            "output.stats_every",
            self.stats_every,
            "an integer >= 1",
        )?;
        check(
            self.record_every >= 1,
            "output.record_every",
            self.record_every,
            "an integer >= 1",
        )?;
        number_in(
            "output.checkpoint_every_minutes",
            self.checkpoint_every_minutes,
            0.0,
            1e5,
        )?;
        number_in(
            "output.snapshot_every_myr",
            self.snapshot_every_myr,
            0.0,
            1e5,
        )?;
        number_in("output.fourier_every_myr", self.fourier_every_myr, 0.0, 1e5)?;
        #[cfg(not(feature = "hdf5"))]
        check(
            self.snapshot_every_myr == 0.0,
            "output.snapshot_every_myr",
            self.snapshot_every_myr,
            "0: this build has no `hdf5` feature",
        )?;
        Ok(())
    }
}

/// Checks `[h2]` (the core's [`H2Params`]).
fn validate_h2(q: &H2Params) -> Result<(), ConfigError> {
    in_range("h2.uv_scale", q.uv_scale, h2::UV_SCALE_RANGE)?;
    number_in(
        "h2.fuv_luminosity_erg_s_msun",
        q.fuv_luminosity_erg_s_msun,
        0.0,
        1e40,
    )?;
    check(
        q.young_age_myr > 0.0 && q.young_age_myr <= 1e4,
        "h2.young_age_myr",
        q.young_age_myr,
        "a number in (0, 1e4]",
    )?;
    number_in("h2.t_max_k", q.t_max_k, 10.0, 1e9)?;
    check(
        q.opening_angle > 0.0 && q.opening_angle <= 1.2,
        "h2.opening_angle",
        q.opening_angle,
        "a number in (0, 1.2]",
    )?;
    Ok(())
}

impl Config {
    /// Reads, overrides and validates a scene file.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, overrides)
    }

    /// Parses, overrides and validates scene-file text.
    pub fn from_toml(text: &str, overrides: &[String]) -> Result<Config, ConfigError> {
        let mut table: toml::Table =
            toml::from_str(text).map_err(|e| ConfigError::Syntax(e.to_string()))?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        let cfg: Config =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let key = e.path().to_string();
                ConfigError::Schema {
                    key: if key == "." {
                        "(top level)".into()
                    } else {
                        key
                    },
                    message: e.into_inner().to_string().trim().to_string(),
                }
            })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks every value against its allowed range, section by section, then
    /// the rules across sections.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.scene.validate()?;
        self.ic.validate()?;
        self.hydro.validate()?;
        self.cooling.validate()?;
        self.live.validate()?;
        self.star_formation.validate()?;
        self.feedback.validate()?;
        validate_h2(&self.h2)?;
        self.gravity.validate()?;
        self.time.validate()?;
        self.output.validate()?;
        self.module_rules()
    }

    /// The rules across sections: which modules need which, and which initial
    /// conditions allow which modules.
    fn module_rules(&self) -> Result<(), ConfigError> {
        for m in [Module::StarFormation, Module::Feedback] {
            if self.has(m) && !self.has(Module::Hydro) {
                return Err(invalid(
                    "scene.modules",
                    format!("{:?}", self.scene.modules),
                    &format!(
                        "\"hydro\" with \"{}\" (it reads SPH densities and neighbours)",
                        m.name()
                    ),
                ));
            }
        }
        // Feedback comes from stars born in the run; only scenes that start
        // with such stars (feedback_blast, a file with PartType4) do without.
        let born_stars = matches!(
            self.ic,
            IcConfig::FeedbackBlast { .. } | IcConfig::File { .. }
        );
        if self.has(Module::Feedback) && !self.has(Module::StarFormation) && !born_stars {
            return Err(invalid(
                "scene.modules",
                format!("{:?}", self.scene.modules),
                "\"star_formation\" with \"feedback\" (feedback comes from the stars formed), except for feedback_blast and file initial conditions",
            ));
        }
        let is_box = matches!(self.ic, IcConfig::CoolingBox { .. });
        let is_slab = matches!(self.ic, IcConfig::H2Slab { .. });
        for m in [Module::Cooling, Module::H2] {
            if self.has(m) && !self.has(Module::Hydro) && !is_box && !is_slab {
                return Err(invalid(
                    "scene.modules",
                    format!("{:?}", self.scene.modules),
                    &format!("\"hydro\" with \"{}\" (gas densities come from SPH), except for the static scenes cooling_box and h2_slab", m.name()),
                ));
            }
        }
        // The molecular fraction acts on the gas only through cooling (and the
        // static slab exists to measure it alone).
        if self.has(Module::H2) && !self.has(Module::Cooling) && !is_slab {
            return Err(invalid(
                "scene.modules",
                format!("{:?}", self.scene.modules),
                "\"cooling\" with \"h2\" (f_H2 acts on the gas through the H2 cooling), except for the static h2_slab",
            ));
        }
        if is_slab
            && (self.has(Module::Hydro) || self.has(Module::Gravity) || !self.has(Module::H2))
        {
            return Err(invalid(
                "scene.modules",
                format!("{:?}", self.scene.modules),
                "[\"h2\"] or [\"h2\", \"cooling\"] for ic.kind = \"h2_slab\" (its gas is static)",
            ));
        }
        if is_box && (self.has(Module::Hydro) || self.has(Module::Gravity)) {
            return Err(invalid(
                "scene.modules",
                format!("{:?}", self.scene.modules),
                "[\"cooling\"] alone for ic.kind = \"cooling_box\" (its particles cool at fixed density)",
            ));
        }
        if self.has(Module::Gravity) && self.ic.boundary() != Boundary::Open {
            return Err(invalid(
                "scene.modules",
                "[\"gravity\", ...]",
                "no \"gravity\" with a periodic box (sod, sedov, gas_box): periodic gravity needs Ewald sums, which baryon does not have",
            ));
        }
        Ok(())
    }

    /// True when the scene lists `m` among its modules.
    pub fn has(&self, m: Module) -> bool {
        self.scene.modules.iter().any(|s| s == m.name())
    }

    /// The output folder: `output.dir`, or `out/<scene name>`.
    pub fn output_dir(&self) -> PathBuf {
        self.output
            .dir
            .clone()
            .unwrap_or_else(|| PathBuf::from("out").join(&self.scene.name))
    }
}

/// Sets `a.b.c = value` in a TOML table; the value is parsed as TOML, or taken
/// as a string when it does not parse.
fn apply_override(table: &mut toml::Table, spec: &str) -> Result<(), ConfigError> {
    let (key, value) = spec
        .split_once('=')
        .ok_or_else(|| ConfigError::Override(spec.into()))?;
    let key = key.trim();
    if key.is_empty() {
        return Err(ConfigError::Override(spec.into()));
    }
    let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {}", value.trim()))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.trim().to_string()));
    let parts: Vec<&str> = key.split('.').collect();
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry.as_table_mut().ok_or_else(|| ConfigError::Schema {
            key: key.into(),
            message: format!("`{p}` is not a table"),
        })?;
    }
    t.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}
