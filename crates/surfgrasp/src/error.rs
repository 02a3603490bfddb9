//! The library's errors: what went wrong, with the file, key, line or value at fault. The
//! `Display` of each is the one-line message the command line prints after `error: `.
//!
//! A target that is not found is not an error: it is a result
//! ([`crate::localisation::NotFound`]), with its reason.

use std::path::PathBuf;

use crate::geometry::View;

/// The crate's error type.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written. (The underlying error is part of the message
    /// rather than a `source`, so that printing the error chain does not repeat it.)
    #[error("{path}: {err}")]
    Io { path: PathBuf, err: std::io::Error },
    /// An image file could not be decoded.
    #[error("{path}: {reason}")]
    Decode { path: PathBuf, reason: String },
    /// SURF refused an image (empty, smaller than its smallest filter) or a parameter;
    /// `context` names the image.
    #[error("{context}: {err}")]
    Surf {
        context: String,
        err: surfgrasp_surf::SurfError,
    },
    /// A file as a whole is not what it should be: not valid YAML, XML or JSON, not a
    /// format this library reads, a corrupt model.
    #[error("{file}: {problem}")]
    File { file: String, problem: String },
    /// A key of a calibration, robot or manifest file holds a bad value.
    #[error("{file}: key {key}: {problem}")]
    Key {
        file: String,
        key: String,
        problem: String,
    },
    /// A key that a file must have is absent.
    #[error("{file}: key {key} is missing")]
    MissingKey { file: String, key: String },
    /// A line of a table (the calibration point pairs) holds a bad value.
    #[error("{file}: line {line}: {problem}")]
    Line {
        file: String,
        line: usize,
        problem: String,
    },
    /// A line of a list of stereo pairs could not be read.
    #[error("{list}: cannot read line {line}: {err}")]
    PairListRead {
        list: String,
        line: usize,
        err: std::io::Error,
    },
    /// A line of a list of stereo pairs is not `LEFT RIGHT`.
    #[error("{list} line {line}: {problem}")]
    PairList {
        list: String,
        line: usize,
        problem: String,
    },
    /// A camera or rig that cannot work as calibrated (a non-finite or negative intrinsic,
    /// a zero baseline); `what` names the file and the camera.
    #[error("{what}: {problem}")]
    Camera { what: String, problem: String },
    /// Inputs that do not go together: rig files that cannot be combined, unequal lists of
    /// left and right images, no input at all.
    #[error("{problem}")]
    Inconsistent { problem: String },
    /// The left and right images differ in size, and the rig does not say which is right.
    #[error("{left} is {}x{} px but {right} is {}x{}: the left and right images differ in size", left_size.0, left_size.1, right_size.0, right_size.1)]
    ImagesDiffer {
        left: String,
        left_size: (usize, usize),
        right: String,
        right_size: (usize, usize),
    },
    /// An image whose size is not the one its camera was calibrated for.
    #[error("{image}: image is {}x{} px but {rig} calibrates the {view} camera for {}x{}", size.0, size.1, calibrated.0, calibrated.1)]
    NotCalibratedSize {
        image: String,
        size: (usize, usize),
        rig: String,
        view: View,
        calibrated: (usize, usize),
    },
    /// A stream's image whose size is not that of the stream's first image of its view, when
    /// the rig gives no calibration size: one camera matrix cannot hold for both sizes.
    #[error("{image}: image is {}x{} px but the stream's first {view} image, {first}, is {}x{} and {rig} gives no calibration size, so its camera matrix cannot fit both", size.0, size.1, first_size.0, first_size.1)]
    StreamSizeChanged {
        image: String,
        size: (usize, usize),
        first: String,
        first_size: (usize, usize),
        rig: String,
        view: View,
    },
    /// A pixel buffer that does not hold `width * height` pixels.
    #[error("{}a {width}x{height} image needs {} pixels, got {actual}", context.as_deref().map(|c| format!("{c}: ")).unwrap_or_default(), width * height)]
    PixelCount {
        context: Option<String>,
        width: usize,
        height: usize,
        actual: usize,
    },
    /// A target image without a single feature: nothing could ever be recognised.
    #[error("{name}: the target has no features (a blank or featureless image?); lower --threshold or use a textured target")]
    FeaturelessTarget { name: String },
    /// A setting outside its accepted range.
    #[error("{name} must be {expected}, got {value}")]
    Parameter {
        name: &'static str,
        expected: &'static str,
        value: String,
    },
    /// Too few calibration views show the whole board (`cols x rows` inner corners) in both
    /// images.
    #[error("{}; calibration needs at least {needed}", if *used == 0 { format!("the {}x{} board was not found whole in both images of any view", board.0, board.1) } else { format!("only {used} view(s) show the whole {}x{} board in both images", board.0, board.1) })]
    TooFewViews {
        used: usize,
        needed: usize,
        board: (usize, usize),
    },
    /// A calibration that could not be computed from its data (a fit that does not converge,
    /// too few equations for the unknowns); `problem` says what the data lacked.
    #[error("{problem}")]
    Calibration { problem: String },
}

impl Error {
    /// Wraps a SURF error with the name of the image it concerns.
    pub fn surf(context: impl std::fmt::Display, source: surfgrasp_surf::SurfError) -> Self {
        Error::Surf {
            context: context.to_string(),
            err: source,
        }
    }

    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, err: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            err,
        }
    }

    /// A problem with `file` as a whole.
    pub fn file(file: impl std::fmt::Display, problem: impl Into<String>) -> Self {
        Error::File {
            file: file.to_string(),
            problem: problem.into(),
        }
    }

    /// A bad value at `key` of `file`.
    pub fn key(
        file: impl std::fmt::Display,
        key: impl Into<String>,
        problem: impl Into<String>,
    ) -> Self {
        Error::Key {
            file: file.to_string(),
            key: key.into(),
            problem: problem.into(),
        }
    }

    /// `key` is absent from `file`.
    pub fn missing_key(file: impl std::fmt::Display, key: impl Into<String>) -> Self {
        Error::MissingKey {
            file: file.to_string(),
            key: key.into(),
        }
    }

    /// A camera or rig from `what` that cannot work as given.
    pub fn camera(what: impl std::fmt::Display, problem: impl std::fmt::Display) -> Self {
        Error::Camera {
            what: what.to_string(),
            problem: problem.to_string(),
        }
    }

    /// Inputs that do not go together.
    pub fn inconsistent(problem: impl Into<String>) -> Self {
        Error::Inconsistent {
            problem: problem.into(),
        }
    }
}

/// Shorthand for results of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
