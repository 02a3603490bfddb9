//! Where the shared third-party data lives (`../shared/data` beside the repository).
//!
//! `SURFGRASP_DATA` overrides the location. Tests that need the data call [`require`]: when the
//! folder is missing it returns `None` (the test is skipped with a message) unless
//! `SURFGRASP_REQUIRE_DATA` is set or `CI` is `true`, in which case it panics, so that CI can
//! never pass by skipping.

use std::path::PathBuf;

/// The data folder, if it exists.
pub fn data_dir() -> Option<PathBuf> {
    let dir = match std::env::var_os("SURFGRASP_DATA") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    dir.is_dir().then_some(dir)
}

/// Whether missing data must fail rather than skip.
pub fn data_required() -> bool {
    std::env::var_os("SURFGRASP_REQUIRE_DATA").is_some_and(|v| !v.is_empty() && v != "0")
        || std::env::var("CI").is_ok_and(|v| v == "true")
}

/// The path of `sub` inside the data folder, or `None` (with a note on stderr) when the data is
/// absent and not required. Panics when it is required but missing.
pub fn require(sub: &str) -> Option<PathBuf> {
    let found = data_dir().map(|d| d.join(sub)).filter(|p| p.exists());
    match found {
        Some(p) => Some(p),
        None if data_required() => panic!(
            "shared data {sub} not found (set SURFGRASP_DATA to the shared/data folder); \
             it is required under CI=true or SURFGRASP_REQUIRE_DATA"
        ),
        None => {
            eprintln!("skipping: shared data {sub} not found (set SURFGRASP_DATA)");
            None
        }
    }
}
