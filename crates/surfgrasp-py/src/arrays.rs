//! NumPy arrays as OpenCV hands them over, read as the grey images the library takes.
//!
//! Accepted: 2-D `uint8` or `uint16`; 3-D with 1 channel (the same), 3 channels (BGR) or 4
//! (BGRA), converted to grey with OpenCV's own fixed-point weights (`cv2.cvtColor(...,
//! COLOR_BGR2GRAY)`, ITU-R BT.601: `Y = (3735 B + 19235 G + 9798 R + 2^14) >> 15`). Any
//! strides: a C-contiguous 2-D array is read in place, anything else (slices, views, colour)
//! is copied once into a contiguous buffer. Everything else is a `TypeError` (another dtype)
//! or a `ValueError` (another shape), naming the argument.

use numpy::{
    PyArrayDescrMethods, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use std::borrow::Cow;

/// A grey image borrowed from (or, where it had to be converted, copied out of) an array.
pub enum Gray<'a> {
    U8 {
        width: usize,
        height: usize,
        pixels: Cow<'a, [u8]>,
    },
    U16 {
        width: usize,
        height: usize,
        pixels: Cow<'a, [u16]>,
    },
}

impl Gray<'_> {
    /// An owned library image (one copy where the pixels were borrowed).
    pub fn to_image(&self) -> surfgrasp::GrayImage {
        match self {
            Gray::U8 {
                width,
                height,
                pixels,
            } => surfgrasp::GrayImage::U8 {
                width: *width,
                height: *height,
                pixels: pixels.to_vec(),
            },
            Gray::U16 {
                width,
                height,
                pixels,
            } => surfgrasp::GrayImage::U16 {
                width: *width,
                height: *height,
                pixels: pixels.to_vec(),
            },
        }
    }

    pub fn size(&self) -> (usize, usize) {
        match self {
            Gray::U8 { width, height, .. } | Gray::U16 { width, height, .. } => (*width, *height),
        }
    }
}

/// The arrays an argument was read from, kept alive (and borrowed read-only) while their
/// pixels are in use.
pub enum Source<'py> {
    U8x2(PyReadonlyArray2<'py, u8>),
    U16x2(PyReadonlyArray2<'py, u16>),
    U8x3(PyReadonlyArray3<'py, u8>),
    U16x3(PyReadonlyArray3<'py, u16>),
}

impl<'py> Source<'py> {
    /// Reads `obj` (the argument named `what`) as an image array, or says what is wrong with it.
    pub fn new(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Self> {
        let src = Self::read(obj, what)?;
        let (width, height) = src.size();
        let pixels = (width as u64).saturating_mul(height as u64);
        let limit = surfgrasp::image_io::max_pixels();
        if pixels > limit {
            return Err(PyValueError::new_err(format!(
                "{what}: {width}x{height} is {:.1} Mpx, more than the limit of {:.1} Mpx per image (surfgrasp.set_max_image_mpx raises it)",
                pixels as f64 / 1e6,
                limit as f64 / 1e6
            )));
        }
        Ok(src)
    }

    /// `(width, height)` in pixels.
    fn size(&self) -> (usize, usize) {
        let shape = match self {
            Source::U8x2(a) => a.shape(),
            Source::U16x2(a) => a.shape(),
            Source::U8x3(a) => a.shape(),
            Source::U16x3(a) => a.shape(),
        };
        (shape[1], shape[0])
    }

    fn read(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Self> {
        if let Ok(a) = obj.extract::<PyReadonlyArray2<'py, u8>>() {
            return Ok(Source::U8x2(a));
        }
        if let Ok(a) = obj.extract::<PyReadonlyArray2<'py, u16>>() {
            return Ok(Source::U16x2(a));
        }
        let channels_ok = |shape: &[usize]| matches!(shape.get(2), Some(1 | 3 | 4));
        if let Ok(a) = obj.extract::<PyReadonlyArray3<'py, u8>>() {
            if channels_ok(a.shape()) {
                return Ok(Source::U8x3(a));
            }
        }
        if let Ok(a) = obj.extract::<PyReadonlyArray3<'py, u16>>() {
            if channels_ok(a.shape()) {
                return Ok(Source::U16x3(a));
            }
        }
        Err(refusal(obj, what))
    }

    /// The grey image: borrowed for a C-contiguous 2-D array, converted otherwise.
    pub fn gray(&self) -> Gray<'_> {
        let (width, height) = self.size();
        let u8 = |pixels| Gray::U8 {
            width,
            height,
            pixels,
        };
        let u16 = |pixels| Gray::U16 {
            width,
            height,
            pixels,
        };
        match self {
            Source::U8x2(a) => u8(row_major(a)),
            Source::U16x2(a) => u16(row_major(a)),
            Source::U8x3(a) => u8(Cow::Owned(to_gray(
                &a.as_array(),
                |v| v as u32,
                |y| y as u8,
            ))),
            Source::U16x3(a) => u16(Cow::Owned(to_gray(
                &a.as_array(),
                |v| v as u32,
                |y| y as u16,
            ))),
        }
    }
}

/// The pixels in row-major order: borrowed when the array is C-contiguous (`as_slice` alone
/// would also hand out a Fortran-ordered buffer, in column order), copied otherwise.
pub fn row_major<'a, T: numpy::Element + Copy>(a: &'a PyReadonlyArray2<'_, T>) -> Cow<'a, [T]> {
    match a.as_slice() {
        Ok(s) if a.is_c_contiguous() => Cow::Borrowed(s),
        _ => Cow::Owned(a.as_array().iter().copied().collect()),
    }
}

/// OpenCV's BGR(A) to grey for integer images (`cvtColor`'s `RGB2Gray`, OpenCV 4 and 5:
/// BT.601 weights in 15-bit fixed point, rounded): `(3735 B + 19235 G + 9798 R + 2^14) >> 15`,
/// exact in 32 bits for 16-bit input (`32768 * 65535 < 2^32`); checked equal to `cv2.cvtColor`
/// pixel for pixel in the tests. One channel is copied as it is; a fourth (alpha) is ignored.
fn to_gray<T: Copy, U>(
    a: &numpy::ndarray::ArrayView3<'_, T>,
    widen: impl Fn(T) -> u32,
    narrow: impl Fn(u32) -> U,
) -> Vec<U> {
    let (h, w, c) = a.dim();
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let v = if c == 1 {
                widen(a[[y, x, 0]])
            } else {
                let (b, g, r) = (
                    widen(a[[y, x, 0]]),
                    widen(a[[y, x, 1]]),
                    widen(a[[y, x, 2]]),
                );
                (3735 * b + 19235 * g + 9798 * r + (1 << 14)) >> 15
            };
            out.push(narrow(v));
        }
    }
    out
}

/// The error for an argument that is not an image array: `TypeError` for something that is
/// not an array or has another dtype, `ValueError` for a shape other than (H, W) or (H, W, C)
/// with C in 1, 3, 4.
fn refusal(obj: &Bound<'_, PyAny>, what: &str) -> PyErr {
    let Ok(arr) = obj.cast::<PyUntypedArray>() else {
        let ty = obj
            .get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "?".into());
        return PyTypeError::new_err(format!(
            "{what}: expected a NumPy array (uint8 or uint16), got {ty}"
        ));
    };
    let dtype = arr
        .dtype()
        .str()
        .map(|s| s.to_string())
        .unwrap_or_else(|_| "?".into());
    let shape = arr.shape().to_vec();
    let (is_u8, is_u16) = (
        arr.dtype().is_equiv_to(&numpy::dtype::<u8>(obj.py())),
        arr.dtype().is_equiv_to(&numpy::dtype::<u16>(obj.py())),
    );
    if !(is_u8 || is_u16) {
        return PyTypeError::new_err(format!(
            "{what}: dtype {dtype} is not accepted: give uint8 or uint16 (as OpenCV's SURF, which takes 8-bit images; convert floats with np.clip and astype)"
        ));
    }
    PyValueError::new_err(format!(
        "{what}: shape {shape:?} is not an image: give (height, width) grey, or (height, width, 3) BGR, (height, width, 4) BGRA or (height, width, 1)"
    ))
}

/// A keep-mask (`mask` argument): 2-D `uint8` of the image's size, non-zero where points may
/// be kept, as OpenCV's.
pub fn mask_of<'py>(
    obj: Option<&Bound<'py, PyAny>>,
    size: (usize, usize),
) -> PyResult<Option<PyReadonlyArray2<'py, u8>>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    let m = obj.extract::<PyReadonlyArray2<'py, u8>>().map_err(|_| {
        PyTypeError::new_err(
            "mask: expected a 2-D uint8 NumPy array (non-zero where points may be kept)",
        )
    })?;
    let (h, w) = (m.shape()[0], m.shape()[1]);
    if (w, h) != size {
        return Err(PyValueError::new_err(format!(
            "mask: shape ({h}, {w}) differs from the image's ({}, {})",
            size.1, size.0
        )));
    }
    Ok(Some(m))
}
