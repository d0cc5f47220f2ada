//! The cooling table kept on disk between processes: a run, a resume, a
//! benchmark or a test that needs the metal-line table (about a second of
//! both cores to tabulate) reads it back in milliseconds instead.
//!
//! One file, `cooling-table-<fingerprint>.bin`, in `$BARYON_CACHE_DIR`, else
//! `$XDG_CACHE_HOME/baryon`, else `~/.cache/baryon` (an empty
//! `BARYON_CACHE_DIR` turns the cache off). The fingerprint covers the
//! table's layout, the sources it is computed from and a thousand probe
//! cells computed afresh at every start, which the file must match bit for
//! bit, and a checksum guards the rest; a file that fails either is ignored
//! and replaced. Writing a new table
//! removes the older ones, so the folder holds one table (~20 MB).

use crate::core::cooling::table::{set_store, TableStore};
use std::path::{Path, PathBuf};

/// First bytes of a table file.
const MAGIC: &[u8; 8] = b"baryonCT";
/// Bytes before the cells: the magic, the fingerprint, the number of cells
/// and the checksum of the cells' bytes.
const HEADER: usize = 32;

/// A hash of `body` (eight bytes at a time), so that a damaged file is not read.
fn checksum(body: &[u8]) -> u64 {
    use crate::core::mix::mix64;
    let mut words = body.chunks_exact(8);
    let mut h = body.len() as u64;
    for w in &mut words {
        h = mix64(h ^ u64::from_le_bytes(w.try_into().unwrap()));
    }
    for &b in words.remainder() {
        h = mix64(h ^ b as u64);
    }
    h
}

/// The folder of the cache from the environment; `None` when it is turned off
/// or no home is known.
pub fn default_dir() -> Option<PathBuf> {
    if let Some(d) = std::env::var_os("BARYON_CACHE_DIR") {
        return (!d.is_empty()).then(|| PathBuf::from(d));
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME").filter(|d| !d.is_empty()) {
        return Some(PathBuf::from(d).join("baryon"));
    }
    std::env::var_os("HOME")
        .filter(|d| !d.is_empty())
        .map(|h| PathBuf::from(h).join(".cache").join("baryon"))
}

/// Makes the process's cooling table come from (and go to) [`default_dir`];
/// does nothing when the cache is off or a store was already set.
pub fn install() {
    if let Some(dir) = default_dir() {
        set_store(Box::new(FileStore { dir }));
    }
}

/// Tables as files in one folder.
#[derive(Clone, Debug)]
pub struct FileStore {
    /// The folder.
    pub dir: PathBuf,
}

impl FileStore {
    /// The file of the table with this fingerprint.
    pub fn path(&self, fingerprint: u64) -> PathBuf {
        self.dir
            .join(format!("cooling-table-{fingerprint:016x}.bin"))
    }

    fn write(&self, fingerprint: u64, cells: &[f32]) -> std::io::Result<PathBuf> {
        std::fs::create_dir_all(&self.dir)?;
        let body: Vec<u8> = cells.iter().flat_map(|c| c.to_le_bytes()).collect();
        let mut bytes = Vec::with_capacity(HEADER + body.len());
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&fingerprint.to_le_bytes());
        bytes.extend_from_slice(&(cells.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&checksum(&body).to_le_bytes());
        bytes.extend_from_slice(&body);
        // Renamed into place, so that a process reading it at the same time
        // never sees half a file (two writing at once could tear it: the
        // checksum then refuses it and the next run writes it again).
        let path = self.path(fingerprint);
        crate::io::checkpoint::write_atomically(&path, &bytes)?;
        remove_others(&self.dir, &path);
        Ok(path)
    }
}

/// Removes the folder's other table files (older builds' tables).
fn remove_others(dir: &Path, keep: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let name = e.file_name();
        let name = name.to_string_lossy();
        if p != keep && name.starts_with("cooling-table-") && name.ends_with(".bin") {
            let _ = std::fs::remove_file(&p);
        }
    }
}

impl TableStore for FileStore {
    fn load(&self, fingerprint: u64) -> Option<Vec<f32>> {
        let bytes = std::fs::read(self.path(fingerprint)).ok()?;
        let (head, body) = bytes.split_at_checked(HEADER)?;
        let word = |i: usize| u64::from_le_bytes(head[i..i + 8].try_into().unwrap());
        if &head[..8] != MAGIC
            || word(8) != fingerprint
            || word(16).checked_mul(4) != Some(body.len() as u64)
            || word(24) != checksum(body)
        {
            return None;
        }
        Some(
            body.chunks_exact(4)
                .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
                .collect(),
        )
    }

    fn save(&self, fingerprint: u64, cells: &[f32]) {
        match self.write(fingerprint, cells) {
            Ok(path) => tracing::info!("cooling table kept in {} for later runs", path.display()),
            Err(e) => tracing::warn!(
                "cooling table not kept in {}: {e} (each run tabulates it again)",
                self.dir.display()
            ),
        }
    }
}
