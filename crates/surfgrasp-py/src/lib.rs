//! The native half of the `surfgrasp` Python package (`surfgrasp._native`): thin bindings of
//! the SURF crate and of the library's locate entry point. The Python half
//! (`python/surfgrasp`) gives them OpenCV's conventions (`SURF_create`, `cv2.KeyPoint`) and
//! the native API's result types.

mod arrays;
mod errors;
mod features;
mod locate;

use pyo3::prelude::*;

/// The largest image accepted, in megapixels (default 64): arrays handed over, and image files
/// a model is built from. Above it an image is refused before any work (the detector's
/// buffers take about 12 bytes per pixel).
#[pyfunction]
fn set_max_image_mpx(mpx: f64) -> PyResult<()> {
    if !(mpx.is_finite() && mpx > 0.0) {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "max image size must be a positive number of megapixels, got {mpx}"
        )));
    }
    surfgrasp::image_io::set_max_pixels((mpx * 1e6) as u64);
    Ok(())
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_function(wrap_pyfunction!(features::detect, m)?)?;
    m.add_function(wrap_pyfunction!(features::describe, m)?)?;
    m.add_function(wrap_pyfunction!(features::to_gray, m)?)?;
    m.add_function(wrap_pyfunction!(set_max_image_mpx, m)?)?;
    m.add("KEYPOINT_COLUMNS", features::KEYPOINT_COLUMNS.to_vec())?;
    m.add_class::<locate::Model>()?;
    m.add_class::<locate::Rig>()?;
    m.add_class::<locate::Locator>()?;
    m.add_class::<locate::Stream>()?;
    m.add("Error", py.get_type::<errors::Error>())?;
    m.add("FileError", py.get_type::<errors::FileError>())?;
    m.add(
        "CalibrationError",
        py.get_type::<errors::CalibrationError>(),
    )?;
    Ok(())
}
