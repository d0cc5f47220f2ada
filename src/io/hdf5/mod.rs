//! Snapshots and initial-condition files in the HDF5 layout of GADGET and SWIFT:
//! a `Header` group of attributes, one `PartTypeN` group per species, and a
//! `Units` group with the cgs values of the internal units, so that h5py,
//! pynbody, yt and swiftsimio read them.
//!
//! Species map to GADGET's types: gas → `PartType0`, dark matter → 1, disc
//! stars → 2, bulge stars → 3, stars formed during the run → 4. Datasets are in
//! internal units (kpc, km/s, 1e10 M☉, 1e10 M☉ kpc⁻³, (km/s)²; time in
//! kpc/(km/s) ≈ 0.978 Gyr), each with its cgs conversion factor as an attribute.
//! Reading accepts any unit system declared in a `Units` group (SWIFT's names)
//! and converts; without one the file is taken to be in the internal units.

mod read;
mod write;
mod writer;

pub use read::{read, Loaded};
pub use write::{write, Header};
pub use writer::{write_simulation, SnapshotWriter};

use crate::core::particles::Species;

use std::path::{Path, PathBuf};

/// Solar metal mass fraction used to turn [Fe/H] into GADGET's `Metallicity`
/// (Asplund et al. 2009).
pub const SOLAR_METAL_MASS_FRACTION: f64 = 0.0134;

/// What went wrong reading or writing an HDF5 file.
#[derive(Debug, thiserror::Error)]
pub enum Hdf5Error {
    /// The HDF5 library refused an operation.
    #[error("{path}: {message}")]
    Library {
        /// The file.
        path: PathBuf,
        /// What the library said.
        message: String,
    },
    /// A required dataset is absent.
    #[error("{path}: dataset {dataset} is missing ({why})")]
    Missing {
        /// The file.
        path: PathBuf,
        /// Dataset path inside the file.
        dataset: String,
        /// Why it is needed.
        why: &'static str,
    },
    /// A dataset has the wrong shape.
    #[error("{path}: dataset {dataset} has shape {got:?}, expected {expected}")]
    Shape {
        /// The file.
        path: PathBuf,
        /// Dataset path inside the file.
        dataset: String,
        /// The shape found.
        got: Vec<usize>,
        /// The shape wanted.
        expected: String,
    },
    /// A value is not allowed.
    #[error("{path}: {dataset}[{index}] = {value} is not allowed: expected {allowed}")]
    Value {
        /// The file.
        path: PathBuf,
        /// Dataset path inside the file.
        dataset: String,
        /// Row of the bad value.
        index: usize,
        /// The value found.
        value: f64,
        /// The allowed values.
        allowed: &'static str,
    },
    /// The file holds no particle at all, or contradicts itself.
    #[error("{path}: {message}")]
    Content {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// The species stored in `PartType{k}`, k = 0..4.
const TYPES: [Species; 5] = [
    Species::Gas,
    Species::DarkMatter,
    Species::Disc,
    Species::Bulge,
    Species::NewStars,
];

fn lib(path: &Path) -> impl Fn(hdf5::Error) -> Hdf5Error + '_ {
    move |e| Hdf5Error::Library {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Z = Z☉ 10^[Fe/H].
fn metal_fraction(feh: f64) -> f64 {
    SOLAR_METAL_MASS_FRACTION * 10f64.powf(feh)
}

/// [Fe/H] = log10(Z / Z☉) (−∞ for metal-free gas).
fn feh_of(z: f64) -> f64 {
    (z / SOLAR_METAL_MASS_FRACTION).log10()
}
