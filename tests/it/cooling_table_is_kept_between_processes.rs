//! The cooling table kept on disk (`io::cooling_cache`): a store without the
//! table gets the freshly built one; a store holding it gives it back equal
//! bit for bit without a rebuild; a damaged file, or a table from other
//! physics (probe cells that differ from this build's), is refused and
//! replaced by a rebuild; and writing a table removes older tables' files.

use baryon::core::cooling::table::{CoolingTable, TableStore};
use baryon::io::cooling_cache::FileStore;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// A store that counts what it is asked.
struct Counting<S> {
    inner: S,
    loads: AtomicUsize,
    hits: AtomicUsize,
    saves: AtomicUsize,
}

impl<S: TableStore> Counting<S> {
    fn new(inner: S) -> Self {
        Self {
            inner,
            loads: AtomicUsize::new(0),
            hits: AtomicUsize::new(0),
            saves: AtomicUsize::new(0),
        }
    }
    fn counts(&self) -> [usize; 3] {
        [&self.loads, &self.hits, &self.saves].map(|c| c.load(Ordering::SeqCst))
    }
}

impl<S: TableStore> TableStore for Counting<S> {
    fn load(&self, fingerprint: u64) -> Option<Vec<f32>> {
        self.loads.fetch_add(1, Ordering::SeqCst);
        let got = self.inner.load(fingerprint);
        if got.is_some() {
            self.hits.fetch_add(1, Ordering::SeqCst);
        }
        got
    }
    fn save(&self, fingerprint: u64, cells: &[f32]) {
        self.saves.fetch_add(1, Ordering::SeqCst);
        self.inner.save(fingerprint, cells)
    }
}

/// A store in memory that hands out whatever it was given.
struct Memory(Mutex<Option<Vec<f32>>>);

impl TableStore for Memory {
    fn load(&self, _: u64) -> Option<Vec<f32>> {
        self.0.lock().unwrap().clone()
    }
    fn save(&self, _: u64, cells: &[f32]) {
        *self.0.lock().unwrap() = Some(cells.to_vec());
    }
}

#[test]
fn cooling_table_is_kept_between_processes() {
    let reference = CoolingTable::shared();
    let dir = std::env::temp_dir().join(format!("baryon-cooling-cache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let older = dir.join("cooling-table-0123456789abcdef.bin");
    std::fs::write(&older, b"an older build's table").unwrap();
    let store = Counting::new(FileStore { dir: dir.clone() });

    // An empty store: built, equal to the process's own build, and saved.
    let built = CoolingTable::from_store(&store);
    assert_eq!(built, *reference);
    assert_eq!(store.counts(), [1, 0, 1]);
    let file = store.inner.path(CoolingTable::fingerprint());
    assert!(file.exists(), "no table file at {}", file.display());
    assert!(!older.exists(), "the older table's file was not removed");

    // Read back: the same table, no rebuild.
    let loaded = CoolingTable::from_store(&store);
    assert_eq!(loaded, *reference);
    assert_eq!(store.counts(), [2, 1, 1]);

    // One damaged byte in the cells: refused, rebuilt, saved again.
    let mut bytes = std::fs::read(&file).unwrap();
    let k = bytes.len() / 2 + 1;
    bytes[k] ^= 0x10;
    std::fs::write(&file, &bytes).unwrap();
    let rebuilt = CoolingTable::from_store(&store);
    assert_eq!(rebuilt, *reference);
    assert_eq!(store.counts(), [3, 1, 2]);
    // ... and a truncated file too.
    std::fs::write(&file, &bytes[..bytes.len() - 4]).unwrap();
    assert_eq!(CoolingTable::from_store(&store), *reference);
    assert_eq!(store.counts(), [4, 1, 3]);

    // A table of the right size from other physics (every value shifted by
    // 1e-3 dex, as an edit to a rate would): its probe cells differ, so it
    // is refused and replaced.
    let shifted: Vec<f32> = reference.cells().iter().map(|q| q + 1e-3).collect();
    let other = Memory(Mutex::new(Some(shifted)));
    assert_eq!(CoolingTable::from_store(&other), *reference);
    assert_eq!(other.0.lock().unwrap().as_deref(), Some(reference.cells()));
    std::fs::remove_dir_all(&dir).unwrap();
}
