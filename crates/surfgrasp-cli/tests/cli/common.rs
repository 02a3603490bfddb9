//! Helpers shared by the command line's tests: running the binary, reading its JSON, paths and
//! temporary folders.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

/// The `surfgrasp` binary built for these tests.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_surfgrasp"))
}

/// Runs the binary with `args` and returns what it did.
pub fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

/// Runs the binary, asserts success and returns its standard output.
pub fn ok(args: &[&str]) -> String {
    let out = run(args);
    assert!(
        out.status.success(),
        "{args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8 output")
}

/// Runs the binary, asserts success and parses its standard output as one JSON value.
pub fn json(args: &[&str]) -> Value {
    serde_json::from_str(&ok(args)).expect("one JSON object")
}

/// Asserts a clean failure: a non-zero exit, no panic, and an error message on standard error
/// that names `must_name` and says `must_say` (compared in lower case).
pub fn failure(out: &Output, must_name: &str, must_say: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "expected failure, got success; stderr: {err}"
    );
    assert!(!err.contains("panicked"), "panic: {err}");
    assert!(
        err.contains(must_name),
        "error does not name {must_name}: {err}"
    );
    assert!(
        err.to_lowercase().contains(must_say),
        "error does not say {must_say}: {err}"
    );
}

/// A fresh temporary folder for one test, removed when the returned guard is dropped: keep
/// it in a variable for as long as the test uses the folder.
pub fn temp_dir() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("surfgrasp-cli-test-")
        .tempdir()
        .expect("a temporary folder")
}

/// A path as the `&str` argument the binary takes.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

/// A file of the shared fixtures (`fixtures/` at the workspace root).
pub fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(rel)
}

/// An `[x, y, z]` array of the JSON output.
pub fn xyz(v: &Value) -> [f64; 3] {
    let a = v.as_array().expect("an [x, y, z] array");
    assert_eq!(a.len(), 3, "{v}");
    [0, 1, 2].map(|i| a[i].as_f64().expect("a number"))
}

/// Euclidean distance.
pub fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}
