//! Middlebury's `calib.txt` (Stereo Evaluation v3, 2014 datasets): `key=value` lines with
//! `cam0=[f 0 cx0; 0 f cy; 0 0 1]`, `cam1=[...]`, `doffs` (= cx1 - cx0), `baseline` in
//! millimetres, `width`, `height`. The pair is rectified: `R = I`, `T = (-baseline, 0, 0)`, and
//! the depth of disparity d is `Z = baseline f / (d + doffs)`.

use crate::geometry::rigid;
use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Rotation3, Vector3};

use crate::error::{Error, Result};
use crate::geometry::camera::Camera;
use crate::stereo::rig::StereoRig;

/// Whether a text is a Middlebury calib.txt.
pub fn is_calib_txt(text: &str) -> bool {
    text.lines().any(|l| l.trim_start().starts_with("cam0="))
}

/// Parses a calib.txt into a rig.
pub fn parse(text: &str, path: &Path) -> Result<StereoRig> {
    let file = path.display().to_string();
    let bad = |key: &str, why: &str| Error::key(&file, key, why);
    let mut kv = HashMap::new();
    for line in text.lines() {
        if let Some((k, v)) = line.split_once('=') {
            kv.insert(k.trim().to_string(), v.trim().to_string());
        }
    }
    let get = |key: &str| {
        kv.get(key)
            .map(String::as_str)
            .ok_or_else(|| Error::missing_key(&file, key))
    };
    let num = |key: &str| -> Result<f64> {
        let v: f64 = get(key)?
            .parse()
            .map_err(|_| bad(key, "expected a number"))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(bad(key, "not a finite number"))
        }
    };
    let size = |key: &str| -> Result<usize> {
        get(key)?
            .parse::<usize>()
            .ok()
            .filter(|&v| v > 0)
            .ok_or_else(|| bad(key, "expected a positive integer"))
    };
    let cam = |key: &str| -> Result<[f64; 9]> {
        let v = get(key)?;
        let inner = v
            .strip_prefix('[')
            .and_then(|s| s.strip_suffix(']'))
            .ok_or_else(|| bad(key, "expected [fx 0 cx; 0 fy cy; 0 0 1]"))?;
        let vals: Vec<f64> = inner
            .split([';', ' ', '\t'])
            .filter(|t| !t.is_empty())
            .map(|t| t.parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| bad(key, "expected nine numbers"))?;
        let m: [f64; 9] = vals
            .try_into()
            .map_err(|_| bad(key, "expected nine numbers"))?;
        if m.iter().any(|v| !v.is_finite()) {
            return Err(bad(key, "has a non-finite value"));
        }
        if m[3] != 0.0 || m[6] != 0.0 || m[7] != 0.0 || m[8] != 1.0 {
            return Err(bad(key, "not a camera matrix [f 0 cx; 0 f cy; 0 0 1]"));
        }
        Ok(m)
    };
    let (c0, c1) = (cam("cam0")?, cam("cam1")?);
    let (doffs, baseline_mm) = (num("doffs")?, num("baseline")?);
    let (width, height) = (size("width")?, size("height")?);
    if ((c1[2] - c0[2]) - doffs).abs() > 0.01 {
        return Err(bad(
            "doffs",
            &format!(
                "{doffs} disagrees with cam1's cx - cam0's cx = {}",
                c1[2] - c0[2]
            ),
        ));
    }
    if (c0[5] - c1[5]).abs() > 1e-9 || (c0[4] - c1[4]).abs() > 1e-9 {
        return Err(bad(
            "cam1",
            "fy and cy differ from cam0's: the pair is not rectified",
        ));
    }
    if baseline_mm <= 0.0 {
        return Err(bad("baseline", "must be positive (millimetres)"));
    }
    let to_cam = |m: &[f64; 9]| Camera {
        skew: m[1],
        ..Camera::pinhole(m[0], m[4], m[2], m[5], width, height)
    };
    StereoRig::new(
        to_cam(&c0),
        to_cam(&c1),
        rigid(
            Rotation3::identity(),
            Vector3::new(-baseline_mm / 1000.0, 0.0, 0.0),
        ),
        &file,
    )
}
