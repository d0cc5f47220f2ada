//! `baryon ic`: make a scene's initial conditions (the galaxy sampled, relaxed
//! and cached), optionally written as an HDF5 file.

use baryon::config::Config;
use std::path::PathBuf;
use std::time::Instant;

pub fn make_ic(path: PathBuf, set: Vec<String>, out: Option<PathBuf>) -> anyhow::Result<()> {
    let cfg = Config::load(&path, &set)?;
    let started = Instant::now();
    let mut p = baryon::setup::initial_conditions(&cfg)?;
    let counts: Vec<String> = baryon::core::particles::Species::ALL
        .iter()
        .map(|&s| format!("{} {}", s.name(), p.count(s)))
        .collect();
    println!(
        "{}: {} particles ({}), {:.1e} M☉, in {:.1} s",
        cfg.scene.name,
        p.len(),
        counts.join(", "),
        p.total_mass() * baryon::core::units::MASS_UNIT_MSUN,
        started.elapsed().as_secs_f64()
    );
    if let baryon::config::IcConfig::SbGalaxy {
        relax_myr,
        cache_dir,
        ..
    } = &cfg.ic
    {
        if *relax_myr > 0.0 {
            println!(
                "relaxed {relax_myr} Myr; cached in {}",
                cache_dir.join(baryon::setup::ic_cache_name(&cfg)).display()
            );
        }
    }
    if let Some(out) = out {
        #[cfg(feature = "hdf5")]
        {
            baryon::core::scene::gas::fill_densities(&mut p, &cfg.ic.boundary());
            let header = baryon::io::hdf5::Header {
                time: 0.0,
                step: 0,
                cfg: &cfg,
            };
            baryon::io::hdf5::write(&out, &p, &header)?;
            println!(
                "written to {} (use [ic] kind = \"file\", path = \"{}\")",
                out.display(),
                out.display()
            );
        }
        #[cfg(not(feature = "hdf5"))]
        anyhow::bail!("--out {}: this build has no `hdf5` feature", out.display());
    }
    #[cfg(not(feature = "hdf5"))]
    let _ = &mut p;
    Ok(())
}
