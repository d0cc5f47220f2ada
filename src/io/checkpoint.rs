//! Checkpoints: the simulation state (`core::sim::SimState`) and the current
//! run-time parameter values, in one bincode file written atomically (a
//! temporary file, synced, then renamed over the old one), so that a kill at
//! any moment leaves the previous checkpoint usable. `baryon run --resume DIR`
//! continues from `DIR/checkpoint.bin` bit-identically.

use crate::core::sim::{SimState, Simulation};
use std::io::Write;
use std::path::Path;

/// Format version written in every checkpoint.
pub const VERSION: u32 = 6;

/// What a checkpoint holds.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Checkpoint {
    /// Format version ([`VERSION`]).
    pub version: u32,
    /// The simulation state.
    pub state: SimState,
    /// Current value of every run-time parameter.
    pub parameters: Vec<(String, f64)>,
}

/// A checkpoint that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be read.
    #[error("reading checkpoint {path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The file is not a checkpoint of this version.
    #[error("checkpoint {path} does not decode (version {VERSION} expected): {reason}")]
    Decode {
        /// File.
        path: String,
        /// Cause.
        reason: String,
    },
}

/// Writes the checkpoint of `sim` to `path` atomically.
pub fn save(path: &Path, sim: &Simulation, parameters: &[(String, f64)]) -> std::io::Result<()> {
    save_state(path, sim.state(), parameters)
}

/// Writes a checkpoint of `state` to `path` atomically.
pub fn save_state(
    path: &Path,
    state: SimState,
    parameters: &[(String, f64)],
) -> std::io::Result<()> {
    write_atomically(path, &encode(state, parameters)?)
}

/// Writes a checkpoint of `state` to `path`, or, if that fails (a full disk,
/// a folder that became unwritable), to the system's temporary folder; returns
/// where it went, or both errors.
pub fn save_state_anywhere(
    path: &Path,
    state: SimState,
    parameters: &[(String, f64)],
) -> std::io::Result<std::path::PathBuf> {
    let bytes = encode(state, parameters)?;
    let Err(first) = write_atomically(path, &bytes) else {
        return Ok(path.to_path_buf());
    };
    // A partial temporary file only takes space the fallback may need.
    let _ = std::fs::remove_file(path.with_extension("bin.tmp"));
    let fallback =
        std::env::temp_dir().join(format!("baryon-checkpoint-{}.bin", std::process::id()));
    match write_atomically(&fallback, &bytes) {
        Ok(()) => Ok(fallback),
        Err(second) => Err(std::io::Error::new(
            first.kind(),
            format!(
                "saving the checkpoint: {} ({first}), then {} ({second})",
                path.display(),
                fallback.display()
            ),
        )),
    }
}

/// The bytes of a checkpoint of `state`.
fn encode(state: SimState, parameters: &[(String, f64)]) -> std::io::Result<Vec<u8>> {
    let cp = Checkpoint {
        version: VERSION,
        state,
        parameters: parameters.to_vec(),
    };
    bincode::serialize(&cp).map_err(std::io::Error::other)
}

/// Writes `bytes` to `path` through a synced temporary file renamed over it.
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    let tmp = path.with_file_name(name);
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// Reads a checkpoint.
pub fn load(path: &Path) -> Result<Checkpoint, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.display().to_string(),
        source,
    })?;
    // The version comes first (bincode's u32 prefix): an older file is named
    // as such rather than failing somewhere inside the state.
    if let Ok(v) = bincode::deserialize::<u32>(&bytes) {
        if v != VERSION {
            return Err(CheckpointError::Decode {
                path: path.display().to_string(),
                reason: format!(
                    "written in format version {v} by another baryon; run it with that \
                     version, or start again from the scene"
                ),
            });
        }
    }
    let cp: Checkpoint = bincode::deserialize(&bytes).map_err(|e| CheckpointError::Decode {
        path: path.display().to_string(),
        reason: e.to_string(),
    })?;
    if cp.version != VERSION {
        return Err(CheckpointError::Decode {
            path: path.display().to_string(),
            reason: format!("version {}", cp.version),
        });
    }
    Ok(cp)
}
