//! From a scene's configuration to a running simulation: the initial
//! conditions (generated, listed, or read from an HDF5 file — the only reader
//! of IC files; relaxed galaxies kept in the IC cache), and the core's
//! physics and time parameters. The configuration itself holds data and
//! validation only.

use crate::config::{Config, ConfigError, IcConfig, ListedParticle};
use crate::config::{GravitySolver, OpeningCriterion};
use crate::core::gravity::Opening;
use crate::core::gravity::{GravityModel, GravityParams};
use crate::core::hydro::sph::HydroParams;
use crate::core::particles::{Particles, Species};
use crate::core::scene::galaxy::{sb_galaxy, GalaxyParams};
use crate::core::scene::gas::{
    cooling_box, evrard, gas_box, sedov, sod, CoolingBoxParams, EvrardParams, GasBoxParams,
    SedovParams, SodParams,
};
use crate::core::scene::kepler::{kepler, KeplerParams};
use crate::core::scene::plummer::{plummer, PlummerParams};
use crate::core::scene::slab::{h2_slab, SlabParams};
use crate::core::scene::star_forming::{feedback_blast, sf_box, UniformGas};
use crate::core::scene::Module;
use crate::core::sim::{Physics, Simulation, TimeParams};
use crate::core::star_formation::SfParams;
use crate::core::tree::TreeShape;
use crate::core::units::myr_to_internal;
use glam::DVec3;
use std::path::Path;

/// The gravity model and parameters of the scene (model `None` when the
/// scene does not list `gravity`).
pub fn gravity(cfg: &Config) -> (GravityModel, GravityParams) {
    let g = &cfg.gravity;
    let model = if !cfg.has(Module::Gravity) {
        GravityModel::None
    } else if g.solver == GravitySolver::Direct {
        GravityModel::Direct
    } else {
        GravityModel::Tree
    };
    let opening = if g.opening == OpeningCriterion::Relative {
        Opening::Relative {
            alpha: g.relative_tolerance,
            theta_fallback: g.opening_angle,
        }
    } else {
        Opening::Geometric {
            theta: g.opening_angle,
        }
    };
    (
        model,
        GravityParams {
            softening: g.softening_kpc,
            opening,
            shape: TreeShape {
                leaf_size: g.leaf_size,
                group_size: g.group_size,
                rebuild_fraction: g.tree_rebuild_fraction,
            },
        },
    )
}

/// Time-integration parameters in internal units.
pub fn time_params(cfg: &Config) -> TimeParams {
    TimeParams {
        eta: cfg.time.eta,
        dt_max: myr_to_internal(cfg.time.max_dt_myr),
        reorder_every: cfg.time.reorder_every,
    }
}

/// Samples (or reads) the initial conditions.
pub fn initial_conditions(cfg: &Config) -> Result<Particles, ConfigError> {
    initial_state(cfg).map(|(p, _)| p)
}

/// The initial conditions and the time they start at [internal units]:
/// 0 for generated scenes, the header's `Time` for a file.
pub fn initial_state(cfg: &Config) -> Result<(Particles, f64), ConfigError> {
    if let IcConfig::File { path } = &cfg.ic {
        #[cfg(feature = "hdf5")]
        {
            let l = crate::io::hdf5::read(path, cfg.hydro.gamma, &cfg.ic.boundary())
                .map_err(|e| ConfigError::InitialConditions(e.to_string()))?;
            return Ok((l.particles, l.time));
        }
        #[cfg(not(feature = "hdf5"))]
        return Err(ConfigError::InitialConditions(format!(
            "{}: this build has no `hdf5` feature",
            path.display()
        )));
    }
    Ok((generated(cfg), 0.0))
}

fn generated(cfg: &Config) -> Particles {
    match &cfg.ic {
        IcConfig::File { .. } => unreachable!("read by initial_state"),
        IcConfig::Particles { particles } => listed(cfg, particles),
        IcConfig::Plummer {
            n,
            mass_1e10msun,
            scale_radius_kpc,
            truncation_radii,
        } => plummer(
            &PlummerParams {
                n: *n,
                mass: *mass_1e10msun,
                scale_radius: *scale_radius_kpc,
                truncation: *truncation_radii,
            },
            cfg.scene.seed,
        ),
        IcConfig::Kepler {
            mass_1_1e10msun,
            mass_2_1e10msun,
            semi_major_axis_kpc,
            eccentricity,
        } => kepler(&KeplerParams {
            mass_1: *mass_1_1e10msun,
            mass_2: *mass_2_1e10msun,
            semi_major_axis: *semi_major_axis_kpc,
            eccentricity: *eccentricity,
        }),
        IcConfig::GasBox {
            n_side,
            size_kpc,
            density,
            pressure,
            velocity_km_s,
        } => {
            gas_box(&GasBoxParams {
                n_side: *n_side,
                size: *size_kpc,
                density: *density,
                pressure: *pressure,
                velocity: DVec3::from_array(*velocity_km_s),
                gamma: cfg.hydro.gamma,
            })
            .0
        }
        IcConfig::Sod {
            tiles_per_length,
            glass_particles,
        } => {
            sod(&SodParams {
                tiles_per_length: *tiles_per_length,
                glass_particles: *glass_particles,
                gamma: cfg.hydro.gamma,
                ..Default::default()
            })
            .0
        }
        IcConfig::Sedov {
            n_side,
            size_kpc,
            energy,
            ambient_fraction,
        } => {
            sedov(&SedovParams {
                n_side: *n_side,
                size: *size_kpc,
                energy: *energy,
                ambient_fraction: *ambient_fraction,
                gamma: cfg.hydro.gamma,
                ..Default::default()
            })
            .0
        }
        IcConfig::CoolingBox {
            n_h_cm3,
            temperature_k,
            metallicity_feh,
            h2_fraction,
        } => cooling_box(&CoolingBoxParams {
            n_h_cm3: n_h_cm3.clone(),
            temperature_k: temperature_k.clone(),
            metallicity_feh: metallicity_feh.clone(),
            h2_fraction: h2_fraction.clone(),
            gamma: cfg.hydro.gamma,
        }),
        IcConfig::SbGalaxy {
            n_per_type,
            toomre_q,
            disc_r_max_kpc,
            component_masses,
            gas_temperature_k,
            metallicity_feh,
            metallicity_gradient_dex_per_kpc,
            relax_myr,
            cache_dir,
        } => {
            let gp = GalaxyParams {
                n_per_type: *n_per_type,
                toomre_q: *toomre_q,
                disc_r_max: *disc_r_max_kpc,
                gas_temperature_k: *gas_temperature_k,
                metallicity: (*metallicity_feh, *metallicity_gradient_dex_per_kpc),
                gamma: cfg.hydro.gamma,
                softening: cfg.gravity.softening_kpc,
                seed: cfg.scene.seed,
                relax_myr: *relax_myr,
                masses: *component_masses,
                ..Default::default()
            };
            if *relax_myr > 0.0 {
                cached_ic(&cache_dir.join(ic_cache_name(cfg)), || sb_galaxy(&gp))
            } else {
                sb_galaxy(&gp)
            }
        }
        IcConfig::SfBox {
            n_side,
            size_kpc,
            n_h_cm3,
            temperature_k,
            wave_km_s,
        } => {
            sf_box(
                &uniform_gas(cfg, *n_side, *size_kpc, *n_h_cm3, *temperature_k),
                *wave_km_s,
            )
            .0
        }
        IcConfig::FeedbackBlast {
            n_side,
            size_kpc,
            n_h_cm3,
            temperature_k,
            star_mass_msun,
        } => {
            feedback_blast(
                &uniform_gas(cfg, *n_side, *size_kpc, *n_h_cm3, *temperature_k),
                *star_mass_msun,
            )
            .0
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
        } => h2_slab(&SlabParams {
            n_side: *n_side,
            n_layers: *n_layers,
            size_kpc: *size_kpc,
            scale_height_kpc: *scale_height_kpc,
            n_h_mid_cm3: *n_h_mid_cm3,
            temperature_k: *temperature_k,
            metallicity_feh: *metallicity_feh,
            metallicity_gradient_dex_per_kpc: *metallicity_gradient_dex_per_kpc,
            clusters: *clusters,
            cluster_mass_msun: *cluster_mass_msun,
            age_spread_myr: *age_spread_myr,
            gamma: cfg.hydro.gamma,
            seed: cfg.scene.seed,
        }),
        IcConfig::Evrard {
            n,
            mass_1e10msun,
            radius_kpc,
            u_over_gm_r,
        } => evrard(&EvrardParams {
            n: *n,
            mass: *mass_1e10msun,
            radius: *radius_kpc,
            u_over_gm_r: *u_over_gm_r,
            gamma: cfg.hydro.gamma,
        }),
    }
}

/// File name of this scene's relaxed initial conditions in the cache: a
/// hash (FNV-1a) of everything they depend on (not the scene's name, so
/// that scenes differing only in their physics share them).
pub fn ic_cache_name(cfg: &Config) -> String {
    let mut key = toml::to_string(&cfg.ic).unwrap_or_default();
    key.push_str(&format!(
        "|{}|{}|{}|{}",
        cfg.gravity.softening_kpc,
        cfg.hydro.gamma,
        cfg.scene.seed,
        env!("CARGO_PKG_VERSION")
    ));
    let h = crate::core::mix::fnv1a(key.bytes());
    format!("relaxed-{h:016x}.bin")
}

/// The particles of `[ic] kind = "particles"`, gas with the entropy of its
/// temperature at its SPH density (N_ngb = 50, or all the gas there is).
fn listed(cfg: &Config, list: &[ListedParticle]) -> Particles {
    let mut p = Particles::new();
    let mut u = Vec::new();
    let extent = list
        .iter()
        .map(|q| DVec3::from_array(q.pos_kpc).length())
        .fold(1.0f64, f64::max);
    for s in Species::ALL {
        for (id, q) in list
            .iter()
            .enumerate()
            .filter(|(_, q)| q.species == s.name())
        {
            let (x, v) = (DVec3::from_array(q.pos_kpc), DVec3::from_array(q.vel_km_s));
            match s {
                Species::Gas => {
                    p.push_gas(id as u64, q.mass_1e10msun, x, v, 0.0, 0.1 * extent);
                    u.push(crate::core::units::u_of_temperature(
                        q.temperature_k,
                        cfg.hydro.gamma,
                    ));
                }
                Species::NewStars => {
                    p.push_new_star(id as u64, q.mass_1e10msun, x, v, f64::NEG_INFINITY, 0.0)
                }
                _ => p.push(s, id as u64, q.mass_1e10msun, x, v),
            }
        }
    }
    if !u.is_empty() {
        crate::core::scene::gas::entropy_for_energies(
            &mut p,
            &cfg.ic.boundary(),
            cfg.hydro.gamma,
            &u,
        );
    }
    p
}

fn uniform_gas(cfg: &Config, n_side: usize, size: f64, n_h: f64, t: f64) -> UniformGas {
    UniformGas {
        n_side,
        size_kpc: size,
        n_h_cm3: n_h,
        temperature_k: t,
        gamma: cfg.hydro.gamma,
    }
}

/// SPH parameters in internal units (`None` when the scene has no `hydro`).
pub fn hydro_params(cfg: &Config) -> Option<HydroParams> {
    let h = &cfg.hydro;
    cfg.has(Module::Hydro).then(|| HydroParams {
        n_ngb: h.neighbours,
        gamma: h.gamma,
        alpha: h.viscosity_alpha,
        balsara: h.balsara,
        courant: h.courant,
        h_tolerance: h.h_tolerance,
        h_max: h.h_max_kpc,
        limiter_bins: (h.limiter_bins > 0).then_some(h.limiter_bins),
        shape: TreeShape {
            rebuild_fraction: cfg.gravity.tree_rebuild_fraction,
            ..TreeShape::GAS
        },
    })
}

/// Everything the core needs to know of the scene's physics.
pub fn physics(cfg: &Config) -> Physics {
    let (gravity_model, gravity) = gravity(cfg);
    Physics {
        gravity_model,
        gravity,
        hydro: hydro_params(cfg),
        boundary: cfg.ic.boundary(),
        cooling_floor_k: cfg.has(Module::Cooling).then_some(cfg.cooling.floor_k),
        cooling_hd: cfg.cooling.hd,
        h2: cfg.has(Module::H2).then_some(cfg.h2),
        star_formation: cfg.has(Module::StarFormation).then(|| {
            let c = &cfg.star_formation;
            SfParams {
                efficiency: c.efficiency,
                threshold_nh_cm3: c.threshold_nh_cm3,
                t_max_k: c.t_max_k,
                stars_per_gas: c.stars_per_gas,
                converging_flow: c.converging_flow,
                seed: cfg.scene.seed,
            }
        }),
        feedback: cfg
            .has(Module::Feedback)
            .then(|| cfg.feedback.params(cfg.scene.seed)),
    }
}

/// The simulation at its start.
pub fn simulation(cfg: &Config) -> Result<Simulation, ConfigError> {
    let (p, t_begin) = initial_state(cfg)?;
    Ok(Simulation::with_physics(
        p,
        physics(cfg),
        time_params(cfg),
        t_begin,
    ))
}

/// Initial conditions from the cache file `path`, or made by `make` and stored
/// there (atomically: a unique temporary file, then renamed) for the next run.
fn cached_ic(path: &Path, make: impl FnOnce() -> Particles) -> Particles {
    if let Ok(bytes) = std::fs::read(path) {
        if let Ok(p) = bincode::deserialize::<Particles>(&bytes) {
            tracing::info!("initial conditions from {}", path.display());
            return p;
        }
    }
    tracing::info!(
        "making the relaxed initial conditions (once: they are then kept in {}); the relaxation takes minutes at 3 x 40 000",
        path.display()
    );
    let started = std::time::Instant::now();
    let p = make();
    tracing::info!(
        "initial conditions made in {:.0} s",
        started.elapsed().as_secs_f64()
    );
    if let Some(dir) = path.parent() {
        let _ = std::fs::create_dir_all(dir);
    }
    if let Ok(bytes) = bincode::serialize(&p) {
        let tmp = path.with_extension(format!("tmp{}", std::process::id()));
        if std::fs::write(&tmp, bytes).is_ok() && std::fs::rename(&tmp, path).is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
    }
    p
}
