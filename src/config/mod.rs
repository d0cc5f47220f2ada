//! Scene files: TOML → typed configuration, with errors that name the key.
//!
//! Every section rejects unknown keys; every value is checked against its allowed
//! range by [`Config::validate`]. Keys carry their units in their names
//! (`softening_kpc`, `end_myr`). `--set a.b=value` overrides edit the parsed table
//! before it is typed, so they are checked exactly like the file.

use crate::core::h2::{self, H2Params};
use crate::core::hydro::sph::{self as hydro, HydroParams};
use crate::core::range::Range;
use crate::core::scene::Module;
use crate::core::space::Boundary;
use crate::core::star_formation::{self, SfParams};
use crate::core::{feedback, gravity};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

mod ic;
pub use ic::{IcConfig, ListedParticle};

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
    /// A fork of the run into variants (none by default).
    #[serde(default)]
    pub branch: BranchConfig,
}

/// The variant of a branched run that continues the run as it was (no
/// overrides): its folder, its line in the recordings' plots.
pub const BASE_VARIANT: &str = "base";

/// `[branch]`: fork the run at one time into `base` and variants, as
/// `baryon run --branch-at-myr T --variant ...` does (the command line wins).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct BranchConfig {
    /// Simulated time of the fork [Myr] (none: no fork).
    pub at_myr: Option<f64>,
    /// The variants, each `[NAME:]KEY=VALUE[,KEY=VALUE...]` (run-time physics
    /// parameters and module switches `h2 = on|off`, ...).
    pub variants: Vec<String>,
    /// The variants side by side on `/baryon/comparison` and in
    /// `comparison.csv` every this much simulated time [Myr] (default 1), in (0, 1e5].
    pub compare_every_myr: f64,
}

impl Default for BranchConfig {
    fn default() -> Self {
        Self {
            at_myr: None,
            variants: Vec::new(),
            compare_every_myr: 1.0,
        }
    }
}

impl BranchConfig {
    /// Checks `[branch]`: a time ≥ 0 with at least one variant, or neither.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let Some(t) = self.at_myr {
            check(
                t.is_finite() && t >= 0.0,
                "branch.at_myr",
                t,
                "a time >= 0 [Myr]",
            )?;
        }
        check(
            self.compare_every_myr > 0.0 && self.compare_every_myr <= 1e5,
            "branch.compare_every_myr",
            self.compare_every_myr,
            "a time in (0, 1e5] [Myr]",
        )?;
        check(
            self.at_myr.is_some() != self.variants.is_empty(),
            "branch.variants",
            format!("{:?}", self.variants),
            "at least one variant with branch.at_myr, none without it",
        )
    }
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
    /// If a router (rmw_zenohd binds that port) or another node already listens on the first,
    /// the node connects to it and listens on a free port of the same host, as rmw_zenoh nodes do.
    pub zenoh_listen: Vec<String>,
    /// Endpoints to connect to (a `zenohd` router in client mode; default none).
    pub zenoh_connect: Vec<String>,
    /// A standard Zenoh JSON5 configuration file for the session (default none;
    /// `ZENOH_SESSION_CONFIG_URI` as rmw_zenoh reads it; `--zenoh-config FILE`):
    /// it replaces `zenoh_mode`, `zenoh_listen` and `zenoh_connect`, multicast
    /// scouting stays off unless it says otherwise; `ZENOH_CONFIG_OVERRIDE`
    /// (`key=value;...`) applies on top either way.
    pub zenoh_config: Option<String>,
    /// ROS domain id, the first chunk of every key expression (default `ROS_DOMAIN_ID`
    /// from the environment, else 0), in [0, 232].
    pub domain_id: u16,
    /// Node name (default `baryon`; `--ros-args -r __node:=NAME` sets it).
    pub node_name: String,
    /// Namespace of the node (default `/`; `--ros-args -r __ns:=/NS` sets it).
    pub namespace: String,
    /// Prefix of the topics: `~` (default) the node's full name (`/baryon/gas`,
    /// `/NS/baryon/gas` in a namespace), a relative name under the namespace,
    /// or an absolute one as it is.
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
            zenoh_config: None,
            domain_id: 0,
            node_name: "baryon".into(),
            namespace: "/".into(),
            topic_prefix: "~".into(),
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
    /// Largest number of particles in a gravity-tree leaf (default 32), in [1, 64].
    pub leaf_size: usize,
    /// Largest number of particles sharing one gravity walk (default 256), in
    /// [leaf_size, 4096].
    pub group_size: usize,
    /// Rebuild the gravity and gas trees once forces were computed on them for
    /// this fraction of their particles since the build, and refit them to the
    /// drifted positions at the other steps (GADGET-2's
    /// `TreeDomainUpdateFrequency`; default 0.1, in [0, 10]; 0 rebuilds every step).
    pub tree_rebuild_fraction: f64,
}

impl Default for GravityConfig {
    fn default() -> Self {
        Self {
            solver: GravitySolver::Tree,
            opening: OpeningCriterion::Geometric,
            opening_angle: 0.7,
            relative_tolerance: 0.0025,
            softening_kpc: 0.01,
            leaf_size: crate::core::tree::TreeShape::GRAVITY.leaf_size,
            group_size: crate::core::tree::TreeShape::GRAVITY.group_size,
            tree_rebuild_fraction: crate::core::tree::DEFAULT_REBUILD_FRACTION,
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
    /// Write a stats.csv row every this many steps, and at every synchronised
    /// step (default 1). The potentials, which only the energies read, are
    /// computed on those steps alone (GADGET-2 computes them only for its
    /// energy statistics): the steps between skip them, 10–15% of the gravity.
    pub stats_every: u64,
    /// Exact energies in every stats row (default true: the tree is walked for
    /// the potentials of the inactive particles at every row); false: exact at
    /// synchronised steps and after a parameter change, elsewhere each
    /// particle's potential as its last force computation on a row's step
    /// left it (SWIFT's statistics take each particle's last one), which
    /// saves a tree walk per row.
    pub exact_energies: bool,
    /// Record the published topics to `run.mcap` (default true).
    pub mcap: bool,
    /// Record particles and time series to `run.rrd` for the Rerun viewer (default true).
    pub rerun: bool,
    /// Record every this many steps to the MCAP and Rerun recordings (default 1):
    /// the stats and scalar topics.
    pub record_every: u64,
    /// Particle clouds in the recordings every this much simulated time [Myr]
    /// (default 1; 0: at every recorded step), in [0, 1e5]. The live topics
    /// are not affected.
    pub record_every_myr: f64,
    /// Most points per recorded cloud, per species group (default 15 000; the
    /// live topics have `live.cloud_max_points`), in [1, 1e7].
    pub record_max_points: usize,
    /// Write `checkpoint.bin` every this many minutes of wall time (default 30;
    /// 0: only when the run ends or is interrupted), in [0, 1e5].
    pub checkpoint_every_minutes: f64,
    /// Write `snapshot_NNNN.hdf5` (GADGET/SWIFT layout) every this many Myr of
    /// simulated time (default 0: none), in [0, 1e5].
    pub snapshot_every_myr: f64,
    /// Write the galaxy diagnostics tables to `diagnostics/` at each snapshot
    /// time, or every `tables_every_myr` (default false; the profiles, KS
    /// grid, phase and vertical tables need one of the two > 0; the Fourier
    /// modes and the births have their own cadence).
    pub galaxy_tables: bool,
    /// Interval of the profile, KS, phase and vertical tables [Myr] (default
    /// 0: at the snapshot times), in [0, 1e5]: the seed's KS diagrams pool 50
    /// times from 200 to 700 Myr, every 10 Myr, without a snapshot each.
    pub tables_every_myr: f64,
    /// Interval of the m = 2 Fourier modes in `diagnostics/fourier_m2.csv`
    /// [Myr] (default 1, as the seed), in [0, 1e5].
    pub fourier_every_myr: f64,
}

impl OutputConfig {
    /// The interval of the snapshot-time galaxy tables [Myr] (0: none).
    pub fn tables_interval_myr(&self) -> f64 {
        if self.tables_every_myr > 0.0 {
            self.tables_every_myr
        } else {
            self.snapshot_every_myr
        }
    }
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            dir: None,
            stats_every: 1,
            exact_energies: true,
            mcap: true,
            rerun: true,
            record_every: 1,
            record_every_myr: 1.0,
            record_max_points: 15_000,
            checkpoint_every_minutes: 30.0,
            snapshot_every_myr: 0.0,
            galaxy_tables: false,
            tables_every_myr: 0.0,
            fourier_every_myr: 1.0,
        }
    }
}

pub(crate) fn invalid(key: &str, value: impl std::fmt::Display, allowed: &str) -> ConfigError {
    ConfigError::Invalid {
        key: key.into(),
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

pub(crate) fn check(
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
pub(crate) fn int_in(key: &str, v: usize, lo: usize, hi: usize) -> Result<(), ConfigError> {
    check(
        (lo..=hi).contains(&v),
        key,
        v,
        &format!("an integer in [{lo}, {hi}]"),
    )
}

/// A number key in the closed interval [lo, hi].
pub(crate) fn number_in(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    check(
        (lo..=hi).contains(&v),
        key,
        v,
        &format!("a number in [{lo}, {hi}]"),
    )
}

/// A number key in a parameter's [`Range`].
pub(crate) fn in_range(key: &str, v: f64, r: Range) -> Result<(), ConfigError> {
    check(r.contains(v), key, v, &format!("a number in {r}"))
}

pub(crate) fn positive(key: &str, v: f64) -> Result<(), ConfigError> {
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
        let token = |t: &str| {
            let mut c = t.chars();
            c.next()
                .is_some_and(|f| f.is_ascii_alphabetic() || f == '_')
                && c.all(|x| x.is_ascii_alphanumeric() || x == '_')
        };
        let path = |p: &str| p.split('/').all(token);
        check(
            token(&self.node_name),
            "live.node_name",
            &self.node_name,
            "a ROS name: a letter or _, then letters, digits or _",
        )?;
        check(
            self.namespace == "/" || self.namespace.strip_prefix('/').is_some_and(&path),
            "live.namespace",
            &self.namespace,
            "/ or an absolute ROS namespace such as /lab/run1",
        )?;
        check(
            self.topic_prefix == "~"
                || path(
                    self.topic_prefix
                        .strip_prefix('/')
                        .unwrap_or(&self.topic_prefix),
                ),
            "live.topic_prefix",
            &self.topic_prefix,
            "~ (the node's full name), or a relative or absolute ROS name",
        )?;
        Ok(())
    }

    /// The node's full name, e.g. `/baryon` or `/lab/baryon`.
    pub fn node_fqn(&self) -> String {
        join_ros(&self.namespace, &self.node_name)
    }

    /// The resolved prefix of the topics (`~` the node's full name, a
    /// relative one under the namespace).
    pub fn prefix(&self) -> String {
        match self.topic_prefix.as_str() {
            "~" => self.node_fqn(),
            p if p.starts_with('/') => p.to_string(),
            p => join_ros(&self.namespace, p),
        }
    }

    /// The node of the run itself (`variant` `None`) or of one variant of a
    /// branched run: its namespace, its name and its topics' prefix (a
    /// variant's node is `<node>/<variant>`, its topics under `<prefix>/<variant>`).
    pub fn node_of(&self, variant: Option<&str>) -> (String, String, String) {
        match variant {
            None => (
                self.namespace.clone(),
                self.node_name.clone(),
                self.prefix(),
            ),
            Some(v) => (
                self.node_fqn(),
                v.to_string(),
                format!("{}/{v}", self.prefix()),
            ),
        }
    }
}

/// `ns` and `name` joined as ROS names are (`/` + `a` = `/a`, `/x` + `a` = `/x/a`).
fn join_ros(ns: &str, name: &str) -> String {
    format!("{}/{name}", ns.trim_end_matches('/'))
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
        in_range(
            "gravity.tree_rebuild_fraction",
            g.tree_rebuild_fraction,
            crate::core::tree::REBUILD_FRACTION_RANGE,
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
        number_in("output.tables_every_myr", self.tables_every_myr, 0.0, 1e5)?;
        number_in("output.record_every_myr", self.record_every_myr, 0.0, 1e5)?;
        int_in(
            "output.record_max_points",
            self.record_max_points,
            1,
            10_000_000,
        )?;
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
        Self::domain_from_environment(&mut table, std::env::var("ROS_DOMAIN_ID").ok().as_deref())?;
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

    /// `live.domain_id` from `ROS_DOMAIN_ID` (as every ROS 2 node takes it) where
    /// neither the file nor an override sets it; an empty variable is unset.
    fn domain_from_environment(
        table: &mut toml::Table,
        env: Option<&str>,
    ) -> Result<(), ConfigError> {
        let Some(text) = env.map(str::trim).filter(|t| !t.is_empty()) else {
            return Ok(());
        };
        let live = table
            .entry("live")
            .or_insert_with(|| toml::Value::Table(Default::default()));
        let Some(live) = live.as_table_mut() else {
            return Ok(());
        };
        if live.contains_key("domain_id") {
            return Ok(());
        }
        let id: u16 = text.parse().ok().filter(|&d| d <= 232).ok_or_else(|| {
            invalid(
                "ROS_DOMAIN_ID (environment)",
                text,
                "an integer in [0, 232]",
            )
        })?;
        live.insert("domain_id".into(), toml::Value::Integer(id.into()));
        Ok(())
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
        self.branch.validate()?;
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
