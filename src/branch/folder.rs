//! A branched run's folder: the manifest of its variants (`branches.toml`),
//! a running variant, and each variant's folder seeded with what the run
//! wrote before the fork.

use super::*;
use crate::runner::Runner;
use std::path::{Path, PathBuf};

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

    pub(crate) fn write(&self, dir: &Path) -> std::io::Result<()> {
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
pub(super) fn seed_folder(from: &Path, to: &Path) -> std::io::Result<()> {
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
