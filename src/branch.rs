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
pub const BASE: &str = "base";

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
        let mut cfg = Config::from_toml(&text, &sets).map_err(|e| e.to_string())?;
        // A variant is not forked again when its folder is resumed.
        cfg.branch = Default::default();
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

/// What `branches.toml` holds: where and how a run was branched.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Manifest {
    /// Step of the branch.
    pub step: u64,
    /// Simulated time of the branch [Myr].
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

/// Copies what the trunk in `from` wrote up to the branch into the variant
/// folder `to` (stats.csv, the diagnostics tables, the snapshots as hard
/// links where the file system allows), so that the folder reads as a whole
/// run; its outputs then continue these files as a resumed run does.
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

/// A variant's runner with every output `opts` asks for in `dir` (continued
/// as a resumed run's when `resume`, else new), the live node only for
/// [`BASE`]. Returns the notes to tell the user, prefixed with the variant's name.
fn branch_runner(
    name: &str,
    sim: Simulation,
    parameters: Values,
    cfg: &Config,
    dir: &Path,
    opts: &Options,
    resume: bool,
) -> std::io::Result<(Branch, Vec<String>)> {
    let mut runner = Runner::new(sim, cfg.output.stats_every);
    runner.parameters = parameters;
    let opts = Options {
        resume,
        live: opts.live && name == BASE,
        ..opts.clone()
    };
    let notes = crate::outputs::attach(cfg, dir, &mut runner, &opts)?
        .into_iter()
        .map(|n| format!("[{name}] {n}"))
        .collect();
    let branch = Branch {
        name: name.to_string(),
        dir: dir.to_path_buf(),
        t_end: crate::core::units::myr_to_internal(cfg.time.end_myr),
        runner,
        outcome: None,
    };
    Ok((branch, notes))
}

/// What a fork starts its variants from.
#[derive(Clone, Copy, Debug)]
pub enum Origin<'a> {
    /// A run's state and its run-time parameter values at the branch step.
    State(&'a SimState, &'a [(String, f64)]),
    /// The scene's initial conditions: each variant a fresh run of its own
    /// configuration (a fork at the start, as the seed's grid is run), so a
    /// variant equals `baryon run` of the scene with its values set.
    Start,
}

/// Forks the run of `base` in `dir` from `origin` into [`BASE`] and
/// `variants`, each in `dir/<name>/` with its outputs (from a state: seeded
/// with the trunk's files and continued) and a checkpoint at once, and writes
/// the manifest. A variant that cannot be made is refused with its reason in
/// the notes and the others go on.
pub fn fork(
    origin: Origin,
    base: &Config,
    dir: &Path,
    variants: &[Variant],
    opts: &Options,
) -> std::io::Result<(Vec<Branch>, Vec<String>)> {
    let mut notes = Vec::new();
    let mut branches: Vec<Branch> = Vec::new();
    let mut entries = Vec::new();
    let all = std::iter::once(Variant::base()).chain(variants.iter().cloned());
    for v in all {
        if branches.iter().any(|b| b.name == v.name) {
            notes.push(format!(
                "variant {} refused: a variant of that name exists",
                v.name
            ));
            continue;
        }
        let made = match origin {
            Origin::State(state, parameters) => v.apply(state.clone(), parameters, base),
            Origin::Start => v.config(base).and_then(|cfg| {
                let sim = crate::setup::simulation(&cfg).map_err(|e| e.to_string())?;
                let values = crate::params::initial_values(&cfg)
                    .into_iter()
                    .map(|(n, x)| (n.to_string(), x.as_f64()))
                    .collect();
                Ok((sim, values, cfg))
            }),
        };
        let (sim, values, cfg) = match made {
            Ok(x) => x,
            Err(e) => {
                notes.push(format!("variant {} ({}) refused: {e}", v.name, v.text));
                continue;
            }
        };
        let vdir = dir.join(&v.name);
        let resume = matches!(origin, Origin::State(..));
        if resume {
            seed_folder(dir, &vdir).map_err(|e| {
                std::io::Error::new(e.kind(), format!("preparing {}: {e}", vdir.display()))
            })?;
        }
        let (mut branch, n) = branch_runner(&v.name, sim, values, &cfg, &vdir, opts, resume)?;
        if !resume {
            branch.runner.start()?;
        }
        if let Some((path, _)) = &branch.runner.checkpoint {
            crate::io::checkpoint::save(path, &branch.runner.sim, &branch.runner.parameters)?;
        }
        notes.extend(n);
        entries.push(ManifestEntry {
            name: v.name.clone(),
            overrides: v.text.clone(),
        });
        branches.push(branch);
    }
    let sim = branches.first().map(|b| &b.runner.sim);
    let manifest = Manifest {
        step: sim.map_or(0, |s| s.step),
        time_myr: sim.map_or(0.0, |s| crate::core::units::internal_to_myr(s.time())),
        variant: entries,
    };
    let text = toml::to_string(&manifest).map_err(std::io::Error::other)?;
    std::fs::create_dir_all(dir)?;
    std::fs::write(dir.join(MANIFEST), text)?;
    Ok((branches, notes))
}

/// Resumes every variant of the branched run in `dir` from its own
/// checkpoint (`sets` overriding each one's configuration, e.g. the end time).
pub fn resume(
    dir: &Path,
    manifest: &Manifest,
    sets: &[String],
    opts: &Options,
) -> Result<(Vec<Branch>, Vec<String>), Box<dyn std::error::Error + Send + Sync>> {
    let mut branches = Vec::new();
    let mut notes = Vec::new();
    for e in &manifest.variant {
        let vdir = dir.join(&e.name);
        let cfg = Config::load(&vdir.join("config.toml"), sets)?;
        let cp = crate::io::checkpoint::load(&vdir.join("checkpoint.bin"))?;
        let sim = Simulation::from_state(cp.state);
        let (b, n) = branch_runner(&e.name, sim, cp.parameters, &cfg, &vdir, opts, true)?;
        branches.push(b);
        notes.extend(n);
    }
    Ok((branches, notes))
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
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        let next = branches
            .iter()
            .enumerate()
            .filter(|(_, b)| b.outcome.is_none() && !b.runner.reached(b.t_end))
            .min_by(|(i, a), (j, b)| {
                a.runner
                    .sim
                    .time()
                    .total_cmp(&b.runner.sim.time())
                    .then(i.cmp(j))
            })
            .map(|(i, _)| i);
        let Some(i) = next else { break };
        let b = &mut branches[i];
        let stepped = b.runner.tick().and_then(|r| {
            if let Some(r) = r {
                progress(i, &r);
            }
            b.runner.checkpoint_if_due()
        });
        if let Err(e) = stepped {
            b.outcome = Some(b.runner.end(Err(e)));
        }
    }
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
    /// variant of the scene, with the modules and values of ch. 5's runs.
    #[test]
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
