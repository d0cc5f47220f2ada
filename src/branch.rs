//! Branching a run: the state at one step copied into variants, each its own
//! simulation with run-time parameter overrides and module switches (H2,
//! cooling, star formation, feedback on or off), each with the outputs of a
//! run in `DIR/<variant>/`, all advanced in lockstep of simulated time.
//!
//! A variant is exactly a run resumed from the checkpoint at the branch step
//! with its overrides ([`Variant::apply`] is the one place both go through),
//! and the variants share nothing but the cores: the order in which they are
//! stepped changes no bit of any of them.

use crate::config::Config;
use crate::core::particles::Species;
use crate::core::scene::Module;
use crate::core::sim::{CoolingState, SimState, Simulation, StepReport};
use crate::outputs::Options;
use crate::params::{Apply, Value};
use crate::runner::Runner;
use std::path::{Path, PathBuf};

/// The variant that continues the run as it was (no overrides).
pub const BASE: &str = crate::config::BASE_VARIANT;

/// The file in a branched run's folder that lists its variants.
pub const MANIFEST: &str = "branches.toml";

/// Modules a branch may switch on or off (gravity and SPH shape the state
/// itself: the forces, bins and smoothing lengths the branch inherits).
pub const SWITCHABLE: [Module; 4] = [
    Module::Cooling,
    Module::H2,
    Module::StarFormation,
    Module::Feedback,
];

/// Run-time parameter values, `(name, value)`, as a runner and a checkpoint hold them.
pub type Values = Vec<(String, f64)>;

/// One change a variant makes to the state it branches from.
#[derive(Clone, Debug, PartialEq)]
pub enum Override {
    /// A run-time physics parameter (a row of [`crate::params::SPECS`] that
    /// goes into the simulation) set to a value [its unit].
    Param {
        /// Parameter name (`section.key`).
        name: &'static str,
        /// New value.
        value: f64,
    },
    /// A module switched on (with the scene's settings) or off.
    Module {
        /// The module.
        module: Module,
        /// On or off.
        on: bool,
    },
}

/// A variant: its name (the folder and namespace it gets) and its overrides.
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    /// Name: a letter, then letters, digits or `_`.
    pub name: String,
    /// What it changes, in the order given.
    pub overrides: Vec<Override>,
    /// The text it was parsed from (`name:key=value,...`).
    pub text: String,
}

/// A name usable as a folder and as a ROS 2 name token.
fn valid_name(s: &str) -> bool {
    let mut c = s.chars();
    c.next().is_some_and(|f| f.is_ascii_alphabetic())
        && c.all(|x| x.is_ascii_alphanumeric() || x == '_')
}

/// `0.1` → `0p1`, `-2` → `m2`: a value as part of a name.
fn name_part(v: &str) -> String {
    v.chars()
        .filter_map(|c| match c {
            '.' => Some('p'),
            '-' => Some('m'),
            '+' => None,
            c if c.is_ascii_alphanumeric() || c == '_' => Some(c),
            _ => Some('_'),
        })
        .collect()
}

impl Variant {
    /// The variant that changes nothing.
    pub fn base() -> Self {
        Self {
            name: BASE.into(),
            overrides: Vec::new(),
            text: String::new(),
        }
    }

    /// Parses `[NAME:]KEY=VALUE[,KEY=VALUE...]`: KEY a run-time physics
    /// parameter (`feedback.efficiency=0.1`) or a switchable module
    /// (`h2=off`, `feedback=on`). Without a name one is made of the
    /// overrides (`feedback_efficiency_0p1`, `no_h2`). Ranges are checked
    /// against the scene by [`Variant::config`].
    pub fn parse(text: &str) -> Result<Self, String> {
        let (name, body) = match text.split_once(':') {
            Some((n, b)) => (Some(n.trim().to_string()), b),
            None => (None, text),
        };
        let mut overrides = Vec::new();
        let mut parts = Vec::new();
        for item in body.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (key, value) = item
                .split_once('=')
                .map(|(k, v)| (k.trim(), v.trim()))
                .ok_or_else(|| format!("`{item}` is not KEY=VALUE"))?;
            if let Some(module) = Module::from_name(key) {
                if !SWITCHABLE.contains(&module) {
                    return Err(format!(
                        "{key} cannot be switched in a branch (the state's forces, bins and smoothing lengths are made with it); switchable: {}",
                        SWITCHABLE.map(Module::name).join(", ")
                    ));
                }
                let on = match value {
                    "on" | "true" => true,
                    "off" | "false" => false,
                    _ => return Err(format!("{key} takes on or off, not `{value}`")),
                };
                parts.push(format!("{}{key}", if on { "with_" } else { "no_" }));
                overrides.push(Override::Module { module, on });
                continue;
            }
            let spec = crate::params::spec(key).ok_or_else(|| {
                let names: Vec<&str> = crate::params::SPECS
                    .iter()
                    .filter(|s| matches!(s.apply, Apply::Sim(_)))
                    .map(|s| s.name)
                    .collect();
                format!(
                    "unknown variant key {key}; a variant takes the run-time physics parameters ({}) and module switches ({} = on|off)",
                    names.join(", "),
                    SWITCHABLE.map(Module::name).join(", ")
                )
            })?;
            if !matches!(spec.apply, Apply::Sim(_)) {
                return Err(format!(
                    "{key} is not a physics parameter; set it on the variant's running node"
                ));
            }
            let v: f64 = value
                .parse()
                .map_err(|_| format!("{key} takes a number, not `{value}`"))?;
            parts.push(format!("{}_{}", key.replace('.', "_"), name_part(value)));
            overrides.push(Override::Param {
                name: spec.name,
                value: v,
            });
        }
        if overrides.is_empty() {
            return Err(format!("variant `{text}` changes nothing"));
        }
        let name = name.unwrap_or_else(|| parts.join("__"));
        if !valid_name(&name) || name == BASE {
            return Err(format!(
                "variant name `{name}`: a letter, then letters, digits or _ (and not `{BASE}`, the run continued as it is)"
            ));
        }
        Ok(Self {
            name,
            overrides,
            text: text.to_string(),
        })
    }

    /// The scene configuration of this variant: `base` with the modules
    /// switched and the parameters set, validated like a scene file (the
    /// modules' rules), each parameter against its range and module.
    pub fn config(&self, base: &Config) -> Result<Config, String> {
        let mut modules = base.scene.modules.clone();
        let mut sets = Vec::new();
        for o in &self.overrides {
            match *o {
                Override::Module { module, on } => {
                    modules.retain(|m| m != module.name());
                    if on {
                        modules.push(module.name().to_string());
                    }
                }
                Override::Param { name, value } => sets.push(format!("{name}={value:?}")),
            }
        }
        let listed: Vec<String> = modules.iter().map(|m| format!("{m:?}")).collect();
        sets.push(format!("scene.modules=[{}]", listed.join(", ")));
        let text = toml::to_string(base).map_err(|e| e.to_string())?;
        let cfg = unbranched(&Config::from_toml(&text, &sets).map_err(|e| e.to_string())?);
        for o in &self.overrides {
            if let Override::Param { name, value } = *o {
                crate::params::validate(&cfg, name, Value::Double(value))?;
            }
        }
        Ok(cfg)
    }

    /// The variant's simulation from `state` (the branch step) and the
    /// run-time `parameters` there: modules switched (a module switched on
    /// takes the scene's settings; H2 switched off leaves every gas particle
    /// molecule-free, as a run without it has them), then the parameters
    /// applied as a run-time change applies them. Returns the simulation,
    /// its parameter values and the variant's configuration.
    pub fn apply(
        &self,
        mut state: SimState,
        parameters: &[(String, f64)],
        base: &Config,
    ) -> Result<(Simulation, Values, Config), String> {
        let cfg = self.config(base)?;
        let physics = crate::setup::physics(&cfg);
        let gamma = state
            .hydro
            .map_or(crate::core::units::GAMMA_MONATOMIC, |h| h.params.gamma);
        for o in &self.overrides {
            let Override::Module { module, on } = *o else {
                continue;
            };
            // A module already in the requested state keeps its run-time values.
            let present = match module {
                Module::H2 => state.h2.is_some(),
                Module::Cooling => state.cooling.is_some(),
                Module::StarFormation => state.star_formation.is_some(),
                _ => state.feedback.is_some(),
            };
            if present == on {
                continue;
            }
            match module {
                Module::H2 => {
                    state.h2 = physics.h2;
                    if !on {
                        let ng = state.particles.count(Species::Gas);
                        state.particles.gas.h2_fraction[..ng].fill(0.0);
                    }
                }
                Module::Cooling => {
                    state.cooling = physics.cooling_floor_k.map(|floor_k| CoolingState {
                        floor_k,
                        gamma,
                        hd: physics.cooling_hd,
                        solver: Default::default(),
                    })
                }
                Module::StarFormation => state.star_formation = physics.star_formation,
                _ => state.feedback = physics.feedback,
            }
        }
        let mut sim = Simulation::from_state(state);
        // The values as they were, less those of modules now off, plus the
        // scene's for modules now on, then the overrides.
        let mut values: Vec<(String, f64)> = parameters
            .iter()
            .filter(|(n, _)| {
                crate::params::spec(n)
                    .and_then(|s| s.needs)
                    .is_none_or(|m| cfg.has(m))
            })
            .cloned()
            .collect();
        for (n, v) in crate::params::initial_values(&cfg) {
            if !values.iter().any(|(k, _)| k == n) {
                values.push((n.to_string(), v.as_f64()));
            }
        }
        for o in &self.overrides {
            if let Override::Param { name, value } = *o {
                if let Some(Apply::Sim(apply)) = crate::params::spec(name).map(|s| s.apply) {
                    apply(&mut sim, value);
                }
                match values.iter_mut().find(|(n, _)| n == name) {
                    Some(p) => p.1 = value,
                    None => values.push((name.to_string(), value)),
                }
            }
        }
        Ok((sim, values, cfg))
    }
}

/// The configuration of the variant `name` of `scene`'s fork at the start
/// (`[branch]` with `at_myr` 0), to run alone as a run of its own (`base`:
/// the scene unforked): a variant forked at the start is that run, so the
/// seed's grid can go as separate jobs (one `mpirun` each, a job array) and
/// its folders sit where the branched run puts them, `OUT/<name>/`.
pub fn alone(scene: &Config, name: &str) -> Result<Config, String> {
    let b = &scene.branch;
    if b.variants.is_empty() {
        return Err("the scene has no [branch] variants".into());
    }
    if b.at_myr.is_none_or(|t| t > 0.0) {
        return Err(format!(
            "its variants fork from the running scene at {} Myr, not at the start: only a fork at the start (branch.at_myr = 0) makes each variant a run of its own",
            b.at_myr.unwrap_or(f64::NAN)
        ));
    }
    if name == BASE {
        return Ok(unbranched(scene));
    }
    match b
        .variants
        .iter()
        .filter_map(|t| Variant::parse(t).ok())
        .find(|v| v.name == name)
    {
        Some(v) => v.config(scene),
        None => Err(format!(
            "no variant {name} in [branch] (it has {})",
            variant_names(scene).join(", ")
        )),
    }
}

/// The names of `base` and of the variants of `scene`'s `[branch]` that parse.
pub fn variant_names(scene: &Config) -> Vec<String> {
    std::iter::once(BASE.to_string())
        .chain(
            scene
                .branch
                .variants
                .iter()
                .filter_map(|t| Variant::parse(t).ok().map(|v| v.name)),
        )
        .collect()
}

/// `cfg` without its fork (`[branch]` keeps only its comparison interval):
/// the configuration in a variant's folder, which is not forked again when
/// the folder is resumed.
pub fn unbranched(cfg: &Config) -> Config {
    let mut c = cfg.clone();
    c.branch = crate::config::BranchConfig {
        compare_every_myr: cfg.branch.compare_every_myr,
        ..Default::default()
    };
    c
}

/// What `branches.toml` holds: where and how a run was branched.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Manifest {
    /// Step of the first fork.
    pub step: u64,
    /// Simulated time of the first fork [Myr].
    pub time_myr: f64,
    /// The variants, each in the folder of its name.
    pub variant: Vec<ManifestEntry>,
}

/// One variant in [`Manifest`].
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ManifestEntry {
    /// Name (and folder).
    pub name: String,
    /// Its overrides as given (empty for [`BASE`]).
    pub overrides: String,
    /// Step it was forked at (from `base`'s state).
    #[serde(default)]
    pub step: u64,
    /// Simulated time it was forked at [Myr].
    #[serde(default)]
    pub time_myr: f64,
}

impl Manifest {
    /// The manifest of the branched run in `dir`, if it is one.
    pub fn read(dir: &Path) -> std::io::Result<Option<Self>> {
        let path = dir.join(MANIFEST);
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path)?;
        toml::from_str(&text)
            .map(Some)
            .map_err(|e| std::io::Error::other(format!("reading {}: {e}", path.display())))
    }

    fn write(&self, dir: &Path) -> std::io::Result<()> {
        let text = toml::to_string(self).map_err(std::io::Error::other)?;
        std::fs::create_dir_all(dir)?;
        crate::io::checkpoint::write_atomically(&dir.join(MANIFEST), text.as_bytes())
    }
}

/// One variant of a branched run, running.
pub struct Branch {
    /// Its name.
    pub name: String,
    /// Its folder.
    pub dir: PathBuf,
    /// Its run, with its own outputs.
    pub runner: Runner,
    /// Its end time [internal].
    pub t_end: f64,
    /// How it ended (`None` while it runs).
    pub outcome: Option<std::io::Result<()>>,
}

/// Copies what the run in `from` wrote up to now into the variant folder
/// `to` (stats.csv, the diagnostics tables, the snapshots as hard links
/// where the file system allows), so that the folder reads as a whole run;
/// its outputs then continue these files as a resumed run does.
fn seed_folder(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for entry in std::fs::read_dir(from)? {
        let entry = entry?;
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let (src, dst) = (entry.path(), to.join(&*name));
        if name == "stats.csv" {
            std::fs::copy(&src, &dst)?;
        } else if name.starts_with("snapshot_") && name.ends_with(".hdf5") {
            let _ = std::fs::remove_file(&dst);
            if std::fs::hard_link(&src, &dst).is_err() {
                std::fs::copy(&src, &dst)?;
            }
        } else if name == "diagnostics" && src.is_dir() {
            std::fs::create_dir_all(&dst)?;
            for f in std::fs::read_dir(&src)? {
                let f = f?;
                std::fs::copy(f.path(), dst.join(f.file_name()))?;
            }
        }
    }
    Ok(())
}

/// The variants side by side every `branch.compare_every_myr`: each
/// branch's row (SFR, gas mass, H2 and cold fractions) at its first step at
/// or after each multiple of the interval, sent (to `/baryon/comparison`,
/// the MCAP and `comparison.csv`) once every branch that runs then has
/// passed it, so that the rows of one message are of one time.
struct Compare {
    every: f64,
    /// The same interval [Myr], the rows' times its exact multiples.
    every_myr: f64,
    /// Per branch: its cadence and the time it joined [internal].
    cadence: Vec<(crate::observe::Cadence, f64)>,
    /// Rows waiting for the slowest branch, by multiple.
    rows: std::collections::BTreeMap<u64, Vec<(usize, [f64; 4])>>,
    csv: std::io::BufWriter<std::fs::File>,
}

/// The header of `comparison.csv`.
const COMPARISON_HEADER: &str =
    "t_myr,variant,sfr_msun_per_yr,gas_mass_msun,h2_fraction,cold_fraction";

impl Compare {
    /// `dir/comparison.csv` anew, or (`resumed_at`, the earliest time the
    /// branches resume from [internal]) continued with the rows up to then.
    fn open(dir: &Path, every_myr: f64, resumed_at: Option<f64>) -> std::io::Result<Self> {
        let path = dir.join("comparison.csv");
        let csv = match resumed_at {
            None => crate::io::create_csv(&path, COMPARISON_HEADER),
            Some(t) => {
                let t_myr = crate::core::units::internal_to_myr(t);
                crate::io::continue_csv(&path, COMPARISON_HEADER, |first| {
                    first
                        .parse::<f64>()
                        .is_ok_and(|x| x <= t_myr * (1.0 + 1e-12))
                })
            }
        }
        .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
        Ok(Self {
            every: crate::core::units::myr_to_internal(every_myr),
            every_myr,
            cadence: Vec::new(),
            rows: Default::default(),
            csv,
        })
    }

    /// A branch joins at time `t` [internal]: its first row at the next multiple after it.
    fn join(&mut self, t: f64) {
        let c = crate::observe::Cadence::starting(self.every, Some(t));
        self.cadence.push((c, t));
    }

    /// After a step of branch `i`: its row, if a multiple has come.
    fn after_step(&mut self, i: usize, b: &Branch) {
        let t = b.runner.sim.time();
        let Some((cadence, _)) = self.cadence.get_mut(i) else {
            return;
        };
        if cadence.due(t) {
            let c = b.runner.sim.census();
            let row = [
                c.sfr_msun_per_yr,
                c.gas_mass_msun,
                c.h2_fraction,
                c.cold_fraction,
            ];
            self.rows
                .entry(cadence.index(t))
                .or_default()
                .push((i, row));
        }
    }

    /// Sends every multiple all branches have passed (or ended before, or
    /// joined after), in order.
    fn send(
        &mut self,
        branches: &[Branch],
        scene: &Config,
        shared: &mut Shared,
    ) -> std::io::Result<()> {
        use crate::interfaces::messages::{BranchComparison, Header, RosMessage, Time};
        use std::io::Write;
        while let Some((&k, _)) = self.rows.first_key_value() {
            let t = k as f64 * self.every;
            let passed = branches.iter().enumerate().all(|(j, b)| {
                let joined = self.cadence.get(j).map_or(f64::INFINITY, |c| c.1);
                b.outcome.is_some()
                    || b.runner.reached(b.t_end)
                    || joined > t
                    || b.runner.sim.time() >= t - 1e-9 * self.every
            });
            if !passed {
                break;
            }
            let mut rows = self.rows.pop_first().map(|(_, r)| r).unwrap_or_default();
            rows.sort_by_key(|r| r.0);
            let t_myr = k as f64 * self.every_myr;
            let mut msg = BranchComparison {
                header: Header {
                    stamp: Time::from_secs_f64(t_myr / scene.live.clock_myr_per_second),
                    frame_id: scene.live.frame_id.clone(),
                },
                t_myr,
                ..Default::default()
            };
            for (j, r) in rows {
                writeln!(
                    self.csv,
                    "{t_myr:.9e},{},{:.9e},{:.9e},{:.9e},{:.9e}",
                    branches[j].name, r[0], r[1], r[2], r[3]
                )?;
                msg.variant.push(branches[j].name.clone());
                msg.sfr_msun_per_yr.push(r[0]);
                msg.gas_mass_msun.push(r[1]);
                msg.h2_fraction.push(r[2]);
                msg.cold_fraction.push(r[3]);
            }
            self.csv.flush()?;
            shared.compare(t_myr, msg.to_cdr())?;
        }
        Ok(())
    }
}

/// A run and, once it is forked, its variants side by side: `base` (the
/// run as it was, which keeps its live node `/baryon` and its place in the
/// recordings) first, then each variant with its node `/baryon/<name>` and
/// its subtree of the same recordings, each with its folder `DIR/<name>/`.
/// Unforked, the one branch is the run itself in `DIR`.
pub struct Family {
    /// The branches; the first is the run, then `base`.
    pub branches: Vec<Branch>,
    /// The outputs they share.
    pub shared: Shared,
    /// The run's folder.
    pub dir: PathBuf,
    /// The scene configuration of the run (the variants' base).
    pub scene: Config,
    /// Whether the run has been forked.
    pub forked: bool,
    checkpoints: bool,
    manifest: Manifest,
    compare: Option<Compare>,
}

/// What a fork did: the variants made and those refused with the reason.
#[derive(Clone, Debug, Default)]
pub struct Forked {
    /// Names of the variants made.
    pub accepted: Vec<String>,
    /// `SPEC: reason` of each variant refused.
    pub refused: Vec<String>,
    /// Step of the state they start from.
    pub step: u64,
    /// Simulated time of that state [Myr].
    pub time_myr: f64,
    /// What each new variant's outputs say (where they publish).
    pub notes: Vec<String>,
}

impl Family {
    /// The run `runner` of `scene` in `dir`, with the shared outputs
    /// [`crate::outputs::attach_run`] gave it, not yet forked.
    pub fn new(runner: Runner, shared: Shared, scene: &Config, dir: &Path, opts: &Options) -> Self {
        let mut f = Self::empty(shared, scene, dir, opts);
        f.branches.push(Branch {
            name: BASE.into(),
            dir: dir.to_path_buf(),
            t_end: crate::core::units::myr_to_internal(scene.time.end_myr),
            runner,
            outcome: None,
        });
        f
    }

    fn empty(shared: Shared, scene: &Config, dir: &Path, opts: &Options) -> Self {
        Self {
            branches: Vec::new(),
            shared,
            dir: dir.to_path_buf(),
            scene: scene.clone(),
            forked: false,
            checkpoints: opts.checkpoints,
            manifest: Manifest::default(),
            compare: None,
        }
    }

    /// Forks the running `base` at its current step into `variants` (each
    /// `[NAME:]KEY=VALUE,...`; refused ones are said with their reason and
    /// the others made). The first fork moves the run's folder files to
    /// `DIR/base/` (continued there from the trunk's) and writes the state at
    /// the branch to `DIR/checkpoint.bin`; every variant's folder is seeded
    /// with `base`'s files so far.
    pub fn fork(&mut self, variants: &[String]) -> std::io::Result<Forked> {
        let mut out = Forked::default();
        let made = self.admit(variants, &mut out);
        if made.is_empty() {
            let sim = &self.branches[0].runner.sim;
            out.step = sim.step;
            out.time_myr = crate::core::units::internal_to_myr(sim.time());
            return Ok(out);
        }
        if !self.forked {
            self.move_base()?;
        }
        let t_now = self.branches[0].runner.sim.time();
        let base = &mut self.branches[0];
        // base's folder covers its state: the variants start from its files.
        base.runner.flush()?;
        let state = base.runner.sim.state();
        let parameters = base.runner.parameters.clone();
        let base_dir = base.dir.clone();
        let t_end = base.t_end;
        out.step = state.step;
        out.time_myr = crate::core::units::internal_to_myr(state.timeline.time(state.ti_current));
        for v in made {
            let (sim, values, cfg) = v
                .apply(state.clone(), &parameters, &self.scene)
                .map_err(std::io::Error::other)?;
            let vdir = self.dir.join(&v.name);
            seed_folder(&base_dir, &vdir).map_err(|e| {
                std::io::Error::new(e.kind(), format!("preparing {}: {e}", vdir.display()))
            })?;
            let mut runner = Runner::resumed(sim, values, cfg.output.stats_every);
            let notes = self.shared.attach_variant(
                &v.name,
                &cfg,
                &vdir,
                &mut runner,
                true,
                self.checkpoints,
            )?;
            out.notes
                .extend(notes.into_iter().map(|n| format!("[{}] {n}", v.name)));
            if let Some((path, _)) = &runner.checkpoint {
                crate::io::checkpoint::save(path, &runner.sim, &runner.parameters)?;
            }
            self.manifest.variant.push(ManifestEntry {
                name: v.name.clone(),
                overrides: v.text.clone(),
                step: out.step,
                time_myr: out.time_myr,
            });
            out.accepted.push(v.name.clone());
            self.branches.push(Branch {
                name: v.name,
                dir: vdir,
                runner,
                t_end: t_end.min(crate::core::units::myr_to_internal(cfg.time.end_myr)),
                outcome: None,
            });
            if let Some(c) = &mut self.compare {
                c.join(t_now);
            }
        }
        self.manifest.write(&self.dir)?;
        Ok(out)
    }

    /// The variants of `texts` that parse, are new and that the scene can
    /// take; the others go to `out.refused` with their reason.
    fn admit(&self, texts: &[String], out: &mut Forked) -> Vec<Variant> {
        let mut made: Vec<Variant> = Vec::new();
        for text in texts {
            let admitted = Variant::parse(text).and_then(|v| {
                if self.branches.iter().any(|b| b.name == v.name)
                    || made.iter().any(|m| m.name == v.name)
                {
                    return Err(format!("a variant named {} exists", v.name));
                }
                v.config(&self.scene).map(|_| v)
            });
            match admitted {
                Ok(v) => made.push(v),
                Err(e) => out.refused.push(format!("{text}: {e}")),
            }
        }
        made
    }

    /// The first fork: the trunk's state at the branch in `DIR/checkpoint.bin`,
    /// its folder files ended, and `base` continuing them in `DIR/base/`.
    fn move_base(&mut self) -> std::io::Result<()> {
        let base = &mut self.branches[0];
        let bdir = self.dir.join(BASE);
        base.runner.end_folder()?;
        seed_folder(&self.dir, &bdir).map_err(|e| {
            std::io::Error::new(e.kind(), format!("preparing {}: {e}", bdir.display()))
        })?;
        crate::outputs::attach_folder(
            &unbranched(&self.scene),
            &bdir,
            &mut base.runner,
            true,
            self.checkpoints,
        )?;
        if let Some((path, _)) = &base.runner.checkpoint {
            crate::io::checkpoint::save(path, &base.runner.sim, &base.runner.parameters)?;
        }
        base.dir = bdir;
        let sim = &base.runner.sim;
        self.manifest = Manifest {
            step: sim.step,
            time_myr: crate::core::units::internal_to_myr(sim.time()),
            variant: vec![ManifestEntry {
                name: BASE.into(),
                overrides: String::new(),
                step: sim.step,
                time_myr: crate::core::units::internal_to_myr(sim.time()),
            }],
        };
        self.forked = true;
        let t = base.runner.sim.time();
        let mut c = Compare::open(&self.dir, self.scene.branch.compare_every_myr, None)?;
        c.join(t);
        self.compare = Some(c);
        Ok(())
    }

    /// A fork at the start: `base` and each variant a fresh run of its own
    /// configuration from the initial conditions (the seed's grid), so a
    /// variant equals `baryon run` of the scene with its values set. The
    /// shared outputs are the run's, in `dir`; each variant's folder is
    /// `dir/<name>/`.
    pub fn fork_at_start(
        scene: &Config,
        dir: &Path,
        variants: &[String],
        opts: &Options,
    ) -> std::io::Result<(Self, Forked)> {
        let fresh = |cfg: &Config| -> std::io::Result<Runner> {
            let sim = crate::setup::simulation(cfg).map_err(std::io::Error::other)?;
            Ok(Runner::new(sim, cfg.output.stats_every).with_parameters_of(cfg))
        };
        let mut runner = fresh(scene)?;
        let (shared, mut notes) = crate::outputs::attach_shared(scene, dir, &mut runner, opts)?;
        let mut family = Self::new(runner, shared, scene, dir, opts);
        let bdir = dir.join(BASE);
        let base = &mut family.branches[0];
        crate::outputs::attach_folder(
            &unbranched(scene),
            &bdir,
            &mut base.runner,
            false,
            opts.checkpoints,
        )?;
        base.runner.start()?;
        base.dir = bdir;
        family.forked = true;
        family.manifest.variant.push(ManifestEntry {
            name: BASE.into(),
            overrides: String::new(),
            step: 0,
            time_myr: crate::core::units::internal_to_myr(base.runner.sim.time()),
        });
        let mut out = Forked {
            time_myr: crate::core::units::internal_to_myr(base.runner.sim.time()),
            ..Default::default()
        };
        family.manifest.time_myr = out.time_myr;
        for v in family.admit(variants, &mut out) {
            let cfg = v.config(scene).map_err(std::io::Error::other)?;
            let vdir = dir.join(&v.name);
            let mut runner = fresh(&cfg)?;
            let n = family.shared.attach_variant(
                &v.name,
                &cfg,
                &vdir,
                &mut runner,
                false,
                opts.checkpoints,
            )?;
            notes.extend(n.into_iter().map(|n| format!("[{}] {n}", v.name)));
            runner.start()?;
            family.manifest.variant.push(ManifestEntry {
                name: v.name.clone(),
                overrides: v.text.clone(),
                step: 0,
                time_myr: out.time_myr,
            });
            out.accepted.push(v.name.clone());
            family.branches.push(Branch {
                name: v.name,
                dir: vdir,
                t_end: crate::core::units::myr_to_internal(cfg.time.end_myr),
                runner,
                outcome: None,
            });
        }
        let mut c = Compare::open(dir, scene.branch.compare_every_myr, None)?;
        for b in &mut family.branches {
            if let Some((path, _)) = &b.runner.checkpoint {
                crate::io::checkpoint::save(path, &b.runner.sim, &b.runner.parameters)?;
            }
            // The initial state is on a multiple: its row is the first.
            c.cadence
                .push((crate::observe::Cadence::new(c.every), b.runner.sim.time()));
            let i = c.cadence.len() - 1;
            c.after_step(i, b);
        }
        family.compare = Some(c);
        family.manifest.write(dir)?;
        out.notes = notes;
        Ok((family, out))
    }

    /// Resumes every variant of the branched run in `dir` from its own
    /// checkpoint (`sets` overriding each one's configuration, e.g. the end
    /// time); the shared recordings start anew in `dir` as a resumed run's
    /// (`run-from-step-N`, N `base`'s step).
    pub fn resume(
        dir: &Path,
        manifest: Manifest,
        sets: &[String],
        opts: &Options,
    ) -> Result<(Self, Vec<String>), Box<dyn std::error::Error + Send + Sync>> {
        let mut family: Option<Self> = None;
        let mut notes = Vec::new();
        for e in &manifest.variant {
            let vdir = dir.join(&e.name);
            let cfg = Config::load(&vdir.join("config.toml"), sets)?;
            let cp = crate::io::checkpoint::load(&vdir.join("checkpoint.bin"))?;
            let sim = Simulation::from_state(cp.state);
            let mut runner = Runner::resumed(sim, cp.parameters, cfg.output.stats_every);
            let f = match &mut family {
                None => {
                    // base: the run's shared outputs, its files in dir/base.
                    let (shared, n) = crate::outputs::attach_shared(&cfg, dir, &mut runner, opts)?;
                    notes.extend(n);
                    let mut f = Self::empty(shared, &cfg, dir, opts);
                    f.forked = true;
                    crate::outputs::attach_folder(
                        &cfg,
                        &vdir,
                        &mut runner,
                        true,
                        opts.checkpoints,
                    )?;
                    family.insert(f)
                }
                Some(f) => {
                    let n = f.shared.attach_variant(
                        &e.name,
                        &cfg,
                        &vdir,
                        &mut runner,
                        true,
                        opts.checkpoints,
                    )?;
                    notes.extend(n.into_iter().map(|n| format!("[{}] {n}", e.name)));
                    f
                }
            };
            f.branches.push(Branch {
                name: e.name.clone(),
                dir: vdir.clone(),
                t_end: crate::core::units::myr_to_internal(cfg.time.end_myr),
                runner,
                outcome: None,
            });
        }
        let mut family = family.ok_or("the manifest lists no variant")?;
        family.manifest = manifest;
        let t0 = family
            .branches
            .iter()
            .map(|b| b.runner.sim.time())
            .fold(f64::INFINITY, f64::min);
        let mut c = Compare::open(dir, family.scene.branch.compare_every_myr, Some(t0))?;
        for b in &family.branches {
            c.join(b.runner.sim.time());
        }
        family.compare = Some(c);
        Ok((family, notes))
    }

    /// Runs the family to its end: [`run_lockstep`], with a fork at the
    /// first step at or after `scheduled` = (time [internal], variants) and
    /// at each branch request of the live service (answered with what was
    /// forked, or refused).
    pub fn run(
        &mut self,
        stop: &std::sync::atomic::AtomicBool,
        mut scheduled: Option<(f64, Vec<String>)>,
        requests: Option<&BranchRequests>,
        mut on_fork: impl FnMut(&Forked),
        mut progress: impl FnMut(&[Branch], usize, &StepReport),
    ) -> std::io::Result<()> {
        loop {
            // The scheduled fork, at base's first step at or after its time
            // (none once base has reached its end).
            let base = &self.branches[0].runner;
            let end = self.branches[0].t_end;
            if let Some((_, variants)) = scheduled
                .take_if(|(t, _)| base.reached(*t))
                .filter(|_| !base.reached(end))
            {
                let f = self.fork(&variants)?;
                on_fork(&f);
            }
            #[cfg(feature = "ros2")]
            if let Some(rx) = requests {
                while let Ok((request, answer)) = rx.try_recv() {
                    let base = &self.branches[0];
                    let f = if base.outcome.is_some() || base.runner.reached(base.t_end) {
                        Forked {
                            refused: request
                                .variants
                                .iter()
                                .map(|v| format!("{v}: base has reached its end"))
                                .collect(),
                            ..Default::default()
                        }
                    } else {
                        self.fork(&request.variants)?
                    };
                    on_fork(&f);
                    let _ = answer.send(crate::interfaces::messages::BranchResponse {
                        accepted: f.accepted.clone(),
                        refused: f.refused.clone(),
                        step: f.step,
                        time_myr: f.time_myr,
                    });
                }
            }
            #[cfg(not(feature = "ros2"))]
            let _ = requests;
            let until = scheduled.as_ref().map(|(t, _)| *t);
            let compare = &mut self.compare;
            let stepped = step_furthest_behind(
                &mut self.branches,
                stop,
                until,
                &mut |b: &[Branch], i, r: &StepReport| {
                    if let Some(c) = compare.as_mut() {
                        c.after_step(i, &b[i]);
                    }
                    progress(b, i, r)
                },
            );
            if let Some(c) = &mut self.compare {
                c.send(&self.branches, &self.scene, &mut self.shared)?;
            }
            if !stepped {
                break;
            }
        }
        for b in self.branches.iter_mut().filter(|b| b.outcome.is_none()) {
            b.outcome = Some(b.runner.end(Ok(())));
        }
        if let Some(c) = &mut self.compare {
            c.send(&self.branches, &self.scene, &mut self.shared)?;
        }
        Ok(())
    }
}

pub use crate::outputs::BranchRequests;
use crate::outputs::Shared;

/// Steps the running branch furthest behind in simulated time (ties to the
/// first listed; `base` not past `until`, a fork scheduled there), ending it
/// alone if its step fails; false when none is left to step or `stop` is set.
fn step_furthest_behind(
    branches: &mut [Branch],
    stop: &std::sync::atomic::AtomicBool,
    until: Option<f64>,
    progress: &mut impl FnMut(&[Branch], usize, &StepReport),
) -> bool {
    if stop.load(std::sync::atomic::Ordering::Relaxed) {
        return false;
    }
    let next = branches
        .iter()
        .enumerate()
        .filter(|(i, b)| {
            b.outcome.is_none()
                && !b.runner.reached(b.t_end)
                && (*i > 0 || until.is_none_or(|t| !b.runner.reached(t)))
        })
        .min_by(|(i, a), (j, b)| {
            a.runner
                .sim
                .time()
                .total_cmp(&b.runner.sim.time())
                .then(i.cmp(j))
        })
        .map(|(i, _)| i);
    let Some(i) = next else { return false };
    let b = &mut branches[i];
    let stepped = b.runner.tick().and_then(|r| {
        b.runner.checkpoint_if_due()?;
        Ok(r)
    });
    match stepped {
        Ok(Some(r)) => progress(branches, i, &r),
        Ok(None) => {}
        Err(e) => b.outcome = Some(b.runner.end(Err(e))),
    }
    true
}

/// Runs every branch to its end time in lockstep of simulated time: the
/// branch furthest behind steps next (ties to the first listed), so no branch
/// is ever more than one of its steps ahead of another. A branch whose step
/// fails ends alone (recordings closed, its last good state saved) and the
/// others go on; `stop` (Ctrl-C) ends them all. `progress` sees each step
/// with its branch's index. Every branch's outcome is then set.
pub fn run_lockstep(
    branches: &mut [Branch],
    stop: &std::sync::atomic::AtomicBool,
    mut progress: impl FnMut(usize, &StepReport),
) {
    while step_furthest_behind(
        branches,
        stop,
        None,
        &mut |_: &[Branch], i, r: &StepReport| progress(i, r),
    ) {}
    for b in branches.iter_mut().filter(|b| b.outcome.is_none()) {
        b.outcome = Some(b.runner.end(Ok(())));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Names are made of the overrides, switches and values parse, and each
    /// kind of bad variant is refused with its reason.
    #[test]
    fn variants_parse_or_say_why_not() {
        let v = Variant::parse("feedback.efficiency=0.1, h2=off").unwrap();
        assert_eq!(v.name, "feedback_efficiency_0p1__no_h2");
        assert_eq!(
            v.overrides,
            [
                Override::Param {
                    name: "feedback.efficiency",
                    value: 0.1
                },
                Override::Module {
                    module: Module::H2,
                    on: false
                }
            ]
        );
        assert_eq!(Variant::parse("hot:hydro.courant=0.2").unwrap().name, "hot");
        for (text, reason) in [
            ("hydro=off", "cannot be switched in a branch"),
            ("h2=maybe", "takes on or off"),
            ("nope=1", "unknown variant key nope"),
            ("run.paused=true", "not a physics parameter"),
            ("feedback.efficiency=lots", "takes a number"),
            ("base:h2=off", "not `base`"),
            ("9lives:h2=off", "a letter, then"),
            ("x:", "changes nothing"),
        ] {
            let e = Variant::parse(text).unwrap_err();
            assert!(e.contains(reason), "{text}: {e}");
        }
    }

    /// The seed's grid file: seven variants besides base, each a valid
    /// variant of the scene, with the modules and values of ch. 5's runs
    /// (the scene writes snapshots: a build with HDF5).
    #[test]
    #[cfg(feature = "hdf5")]
    fn the_grid_scene_is_the_seeds_grid() {
        let cfg = Config::load(Path::new("config/sb_galaxy_grid.toml"), &[]).unwrap();
        assert_eq!(cfg.branch.at_myr, Some(0.0));
        let mut grid = vec![(0.01, true)];
        for t in &cfg.branch.variants {
            let v = Variant::parse(t).unwrap();
            let c = v.config(&cfg).unwrap();
            assert!(
                c.branch.variants.is_empty(),
                "a variant does not fork again"
            );
            grid.push((c.feedback.efficiency, c.has(Module::H2)));
        }
        grid.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let mut seed: Vec<(f64, bool)> = [0.0, 0.01, 0.1, 0.4]
            .iter()
            .flat_map(|&a| [(a, false), (a, true)])
            .collect();
        seed.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(grid, seed);
    }
}
