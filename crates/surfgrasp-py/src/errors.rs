//! The library's errors as Python exceptions: `surfgrasp.Error` and its subclasses for what
//! the inputs hold (files, keys, calibrations), `ValueError` for images and settings that SURF
//! refuses. Each message is the library's, naming the file, key or value at fault.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::PyErr;
use surfgrasp::Error as LibError;

create_exception!(
    surfgrasp,
    Error,
    PyException,
    "Base class of the errors surfgrasp raises for inputs it cannot use."
);
create_exception!(
    surfgrasp,
    FileError,
    Error,
    "A file that cannot be read or is not what it should be (the message names the file, and the key or line at fault)."
);
create_exception!(
    surfgrasp,
    CalibrationError,
    Error,
    "A rig or camera that cannot work as calibrated, or images that do not fit it."
);

/// The exception for `e`.
pub fn to_py(e: LibError) -> PyErr {
    let msg = e.to_string();
    match e {
        LibError::Io { .. }
        | LibError::Decode { .. }
        | LibError::File { .. }
        | LibError::Key { .. }
        | LibError::MissingKey { .. }
        | LibError::Line { .. }
        | LibError::PairList { .. }
        | LibError::PairListRead { .. } => FileError::new_err(msg),
        LibError::Surf { .. }
        | LibError::PixelCount { .. }
        | LibError::Parameter { .. }
        | LibError::FeaturelessTarget { .. } => PyValueError::new_err(msg),
        LibError::Camera { .. }
        | LibError::ImagesDiffer { .. }
        | LibError::NotCalibratedSize { .. }
        | LibError::StreamSizeChanged { .. } => CalibrationError::new_err(msg),
        _ => Error::new_err(msg),
    }
}
