//! Branching a run: the state at one step copied into variants, each its own
//! simulation with run-time parameter overrides and module switches (H2,
//! cooling, star formation, feedback on or off), each with the outputs of a
//! run in `DIR/<variant>/`, all advanced in lockstep of simulated time.
//!
//! A variant is exactly a run resumed from the checkpoint at the branch step
//! with its overrides ([`Variant::apply`] is the one place both go through),
//! and the variants share nothing but the cores: the order in which they are
//! stepped changes no bit of any of them.

mod compare;
mod family;
mod folder;
mod lockstep;
mod variant;

use compare::Compare;
pub use family::{Family, Forked};
pub use folder::{Branch, Manifest, ManifestEntry};
pub use lockstep::run_lockstep;
use lockstep::step_furthest_behind;
pub use variant::{alone, unbranched, variant_names, Override, Values, Variant, SWITCHABLE};

/// The variant that continues the run as it was (no overrides).
pub const BASE: &str = crate::config::BASE_VARIANT;

/// The file in a branched run's folder that lists its variants.
pub const MANIFEST: &str = "branches.toml";

pub use crate::outputs::BranchRequests;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::core::scene::Module;
    use std::path::Path;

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
