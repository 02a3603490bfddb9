//! What one input may cost: the largest file of each kind that is read, and the largest image
//! that is decoded. Every reader of outside bytes goes through these, so a hostile or mistaken
//! input (a 20 GB "rig file", `/dev/zero`, a PNG declaring 20000 x 20000 pixels) is refused
//! with an error naming the file, the limit and the command-line flag that raises it, before
//! its cost is paid.
//!
//! | input | default | flag |
//! |---|---|---|
//! | image, declared size | [`DEFAULT_MAX_PIXELS`] (64 Mpx) | `--max-image-mpx` |
//! | image file | 16 bytes per allowed pixel + 64 MiB | `--max-image-mpx` |
//! | model file | [`DEFAULT_MAX_MODEL_BYTES`] (256 MiB) | `--max-model-mb` |
//! | rig, robot, calibration-pair and synth manifest files | [`DEFAULT_MAX_TEXT_BYTES`] (16 MiB) | `--max-rig-mb` |
//!
//! Others are fixed: a line of a `--pairs` list
//! ([`locator::MAX_PAIR_LINE_BYTES`](crate::locator::MAX_PAIR_LINE_BYTES)), the nodes and
//! nesting of a YAML file ([`calib_io::yaml`](crate::calib_io::yaml)), and the keypoints kept
//! per image ([`surfgrasp_surf::DEFAULT_MAX_KEYPOINTS`], a detector setting).
//!
//! The limits are process-wide (files are read in many places, and one limit holds for all);
//! they are atomics, so setting one from any thread is safe.

use std::io::Read;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Error, Result};

/// The largest image decoded by default, in pixels per file: 64 Mpx, above every camera a
/// robot cell uses for this (a 12 Mpx frame is common, 50 Mpx rare). A 16-bit grey image at the
/// limit takes 128 MB, the detector's integral image 512 MB more.
pub const DEFAULT_MAX_PIXELS: u64 = 64_000_000;

/// The largest model file read by default: 256 MiB. A model stores about 700 bytes of JSON per
/// feature (a 64-value descriptor), so this is some 350,000 features; a 640x480 target gives
/// about 2,000. Parsed, a model takes less memory than its file.
pub const DEFAULT_MAX_MODEL_BYTES: u64 = 256 << 20;

/// The largest rig, robot or calibration-pair file read by default: 16 MiB. Such files are
/// written by people and calibration tools and are a few kilobytes.
pub const DEFAULT_MAX_TEXT_BYTES: u64 = 16 << 20;

static MAX_PIXELS: AtomicU64 = AtomicU64::new(DEFAULT_MAX_PIXELS);
static MAX_MODEL_BYTES: AtomicU64 = AtomicU64::new(DEFAULT_MAX_MODEL_BYTES);
static MAX_TEXT_BYTES: AtomicU64 = AtomicU64::new(DEFAULT_MAX_TEXT_BYTES);

/// Sets the largest image, in pixels, decoded from now on.
pub fn set_max_pixels(n: u64) {
    MAX_PIXELS.store(n, Ordering::Relaxed);
}

/// The largest image, in pixels, that is decoded.
pub fn max_pixels() -> u64 {
    MAX_PIXELS.load(Ordering::Relaxed)
}

/// Sets the largest model file, in bytes, read from now on.
pub fn set_max_model_bytes(n: u64) {
    MAX_MODEL_BYTES.store(n, Ordering::Relaxed);
}

/// The largest model file, in bytes, that is read.
pub fn max_model_bytes() -> u64 {
    MAX_MODEL_BYTES.load(Ordering::Relaxed)
}

/// Sets the largest rig, robot or calibration-pair file, in bytes, read from now on.
pub fn set_max_text_bytes(n: u64) {
    MAX_TEXT_BYTES.store(n, Ordering::Relaxed);
}

/// The largest rig, robot or calibration-pair file, in bytes, that is read.
pub fn max_text_bytes() -> u64 {
    MAX_TEXT_BYTES.load(Ordering::Relaxed)
}

/// Refuses a declared size of `w` x `h` pixels above [`max_pixels`], before anything of that
/// size is allocated: the message every reader of a declared size gives, `what` first ("the
/// image declares"), then the size, the limit and the flag that raises it.
pub fn check_declared_pixels(what: &str, w: u64, h: u64) -> std::result::Result<(), String> {
    let max = max_pixels();
    if w.saturating_mul(h) <= max {
        return Ok(());
    }
    Err(format!(
        "{what} {w}x{h} pixels ({:.1} Mpx), more than the limit of {} Mpx (raise it with --max-image-mpx)",
        w as f64 * h as f64 / 1e6,
        max as f64 / 1e6
    ))
}

/// The largest image file, in bytes: 16 bytes per allowed pixel (four 32-bit float channels,
/// the widest uncompressed layout the decoders read) and 64 MiB of headers and slack.
pub fn max_image_file_bytes() -> u64 {
    max_pixels().saturating_mul(16).saturating_add(64 << 20)
}

/// The kinds of file that have a size limit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileKind {
    /// An image (target or scene).
    Image,
    /// A saved target model (an argument that may be a model or an image is held to the
    /// limit of what its content is: [`read_file_of_kinds`]).
    Model,
    /// A rig, robot, calibration-pair or synth manifest file.
    Text,
}

impl FileKind {
    /// The limit, in bytes, and the flag that raises it.
    pub fn limit(self) -> (u64, &'static str) {
        match self {
            FileKind::Image => (max_image_file_bytes(), "--max-image-mpx"),
            FileKind::Model => (max_model_bytes(), "--max-model-mb"),
            FileKind::Text => (max_text_bytes(), "--max-rig-mb"),
        }
    }

    fn noun(self) -> &'static str {
        match self {
            FileKind::Image => "image file",
            FileKind::Model => "model file",
            FileKind::Text => "file",
        }
    }
}

/// Reads a whole file of `kind`, refusing one larger than its limit. The size is checked from
/// the file's metadata first, and the read itself stops one byte past the limit, so a file
/// that grows, a pipe or a device such as `/dev/zero` cannot be read without end.
pub fn read_file(path: &Path, kind: FileKind) -> Result<Vec<u8>> {
    let (limit, flag) = kind.limit();
    read_at_most(path, limit, kind.noun(), flag)
}

/// [`read_file`] for a file that is one of `kinds`, told from its content by `kind_of`: read
/// up to the largest of their limits, then held to the limit of the kind it is.
pub fn read_file_of_kinds(
    path: &Path,
    kinds: &[FileKind],
    kind_of: impl Fn(&[u8]) -> FileKind,
) -> Result<Vec<u8>> {
    let (largest, flag) = kinds
        .iter()
        .map(|k| k.limit())
        .max_by_key(|(limit, _)| *limit)
        .expect("at least one kind");
    let bytes = read_at_most(path, largest, "file", flag)?;
    let kind = kind_of(&bytes);
    let (limit, flag) = kind.limit();
    if bytes.len() as u64 > limit {
        let size = Some(bytes.len() as u64);
        return Err(too_large(path, kind.noun(), size, limit, flag));
    }
    Ok(bytes)
}

/// The refusal of a file of `size` bytes (`None`: one that did not end within the limit).
fn too_large(path: &Path, noun: &str, size: Option<u64>, limit: u64, flag: &str) -> Error {
    let limit = megabytes(limit);
    let what = match size {
        Some(n) => format!(
            "the {noun} is {}, more than the limit of {limit}",
            megabytes(n)
        ),
        None => format!("the {noun} does not end within the limit of {limit}"),
    };
    Error::file(path.display(), format!("{what} (raise it with {flag})"))
}

fn read_at_most(path: &Path, limit: u64, noun: &str, flag: &str) -> Result<Vec<u8>> {
    let too_large = |size: Option<u64>| too_large(path, noun, size, limit, flag);
    let file = std::fs::File::open(path).map_err(|err| Error::io(path, err))?;
    let declared = file.metadata().map(|m| m.len()).unwrap_or(0);
    if declared > limit {
        return Err(too_large(Some(declared)));
    }
    let mut bytes = Vec::with_capacity(declared as usize);
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|err| Error::io(path, err))?;
    if bytes.len() as u64 > limit {
        return Err(too_large(None));
    }
    Ok(bytes)
}

/// A byte count for messages: in MB (10^6 bytes, as the flags take it) with one decimal, or in
/// bytes below 0.1 MB.
fn megabytes(bytes: u64) -> String {
    if bytes < 100_000 {
        format!("{bytes} bytes")
    } else {
        format!("{:.1} MB", bytes as f64 / 1e6)
    }
}

/// Reads a text file of `kind` (UTF-8, a leading byte-order mark kept) under its limit.
pub fn read_text(path: &Path, kind: FileKind) -> Result<String> {
    let bytes = read_file(path, kind)?;
    String::from_utf8(bytes).map_err(|_| Error::file(path.display(), "not a text file (not UTF-8)"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_over_its_limit_is_refused_naming_the_file_the_limit_and_the_flag() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("big.yaml");
        std::fs::write(&path, vec![b'#'; 2000]).unwrap();
        let err = read_at_most(&path, 1000, "file", "--max-rig-mb")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("big.yaml")
                && err.contains("2000 bytes")
                && err.contains("1000 bytes")
                && err.contains("--max-rig-mb"),
            "{err}"
        );
        assert_eq!(
            read_at_most(&path, 2000, "file", "--x").unwrap().len(),
            2000
        );
    }

    #[cfg(unix)]
    #[test]
    fn an_endless_device_is_read_only_to_one_byte_past_the_limit() {
        // /dev/zero reports a size of 0 and never ends.
        let err = read_at_most(Path::new("/dev/zero"), 1 << 20, "file", "--max-rig-mb")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("does not end within the limit of 1.0 MB"),
            "{err}"
        );
    }
}
