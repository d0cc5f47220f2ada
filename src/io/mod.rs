//! The files of a run: `stats.csv`, the diagnostics tables, HDF5 snapshots and
//! initial-condition files (feature `hdf5`), the checkpoint, and the cooling
//! table kept between processes.

pub mod checkpoint;
pub mod cooling_cache;
#[cfg(feature = "hdf5")]
pub mod hdf5;
pub mod stats_csv;
pub mod tables;

use std::io::Write;
use std::path::Path;

/// Creates (replaces) the CSV file `path` holding `header`, written at once so
/// that a kill in the first seconds leaves a file that starts with it, and a
/// full disk is an error at the start.
pub fn create_csv(path: &Path, header: &str) -> std::io::Result<std::io::BufWriter<std::fs::File>> {
    let mut f = std::fs::File::create(path)?;
    writeln!(f, "{header}")?;
    Ok(std::io::BufWriter::new(f))
}

/// Continues the CSV file `path` of a resumed run: keeps its header and the
/// complete rows whose first field `keep` accepts (those written before the
/// checkpoint; the rows after it are about to be redone, and a partial last
/// line is dropped), rewritten through a renamed temporary, then opened for
/// appending. A missing or empty file starts again with `header`.
pub fn continue_csv(
    path: &Path,
    header: &str,
    keep: impl Fn(&str) -> bool,
) -> std::io::Result<std::io::BufWriter<std::fs::File>> {
    let old = std::fs::read_to_string(path).unwrap_or_default();
    let mut kept = String::new();
    for (k, line) in old.split_inclusive('\n').enumerate() {
        if !line.ends_with('\n') {
            break;
        }
        if k == 0 || keep(line.split(',').next().unwrap_or("")) {
            kept.push_str(line);
        }
    }
    if kept.is_empty() {
        kept = format!("{header}\n");
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    std::fs::write(&tmp, kept)?;
    std::fs::rename(&tmp, path)?;
    let f = std::fs::OpenOptions::new().append(true).open(path)?;
    Ok(std::io::BufWriter::new(f))
}
