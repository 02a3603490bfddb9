//! OpenCV FileStorage files, as `cv::FileStorage` writes them from `stereoCalibrate` /
//! `stereoRectify` (OpenCV's `samples/cpp/stereo_calib.cpp` writes `intrinsics.yml` with
//! M1 D1 M2 D2 and `extrinsics.yml` with R T R1 R2 P1 P2 Q): YAML with the `%YAML:1.0`
//! (OpenCV 4) or `%YAML 1.2` (OpenCV 5) header and `!!opencv-matrix` nodes, or the XML flavour
//! (`<opencv_storage>`, `type_id="opencv-matrix"`).
//!
//! Only top-level matrices and scalars are read; nested maps and sequences are skipped. `R, T`
//! keep OpenCV's meaning (left frame to right frame) and `T` is taken in metres.

use crate::geometry::rigid;
use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Matrix3, Rotation3, Vector3};
use yaml_rust2::Yaml;

use super::yaml::{self, number};
use crate::error::{Error, Result};
use crate::geometry::camera::Camera;
use crate::geometry::rotation;
use crate::stereo::rig::StereoRig;

/// A top-level FileStorage value.
#[derive(Clone, Debug, PartialEq)]
pub enum FsValue {
    /// An `opencv-matrix`, row-major (values unchecked: NaN is reported on access).
    Matrix {
        rows: usize,
        cols: usize,
        data: Vec<f64>,
    },
    /// A number, or a plain list of numbers.
    Numbers(Vec<f64>),
}

/// The top-level entries of one or more FileStorage files, each with the file it came from.
#[derive(Clone, Debug, Default)]
pub struct FileStorage {
    pub entries: BTreeMap<String, (FsValue, String)>,
}

/// Whether `text` looks like an OpenCV FileStorage file.
pub fn is_filestorage(text: &str) -> bool {
    let t = text.trim_start();
    // OpenCV 4's `%YAML:1.0` is OpenCV's alone; a `%YAML 1.2` header is ordinary YAML (our own
    // format may carry it too), so OpenCV 5 files are told by their matrix nodes.
    t.starts_with("%YAML:") || text.contains("!!opencv-matrix") || text.contains("<opencv_storage>")
}

impl FileStorage {
    /// Parses one file (YAML or XML, told apart by content).
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let file = path.display().to_string();
        let mut fs = FileStorage::default();
        let mut put = |k: String, v: FsValue| {
            fs.entries.insert(k, (v, file.clone()));
        };
        if text.trim_start().starts_with("<?xml") || text.contains("<opencv_storage>") {
            let doc = roxmltree::Document::parse(text)
                .map_err(|e| Error::file(&file, format!("not valid XML: {e}")))?;
            let root = doc.root_element();
            if root.tag_name().name() != "opencv_storage" {
                return Err(Error::file(
                    &file,
                    format!(
                        "the XML root is <{}>, not <opencv_storage>",
                        root.tag_name().name()
                    ),
                ));
            }
            for el in root.children().filter(|n| n.is_element()) {
                let key = el.tag_name().name().to_string();
                if el.attribute("type_id") == Some("opencv-matrix") {
                    let field = |name: &str| {
                        el.children()
                            .find(|c| c.tag_name().name() == name)
                            .and_then(|c| c.text())
                            .ok_or_else(|| {
                                Error::key(&file, &key, format!("matrix without <{name}>"))
                            })
                    };
                    let dim = |name: &str| -> Result<usize> {
                        field(name)?.trim().parse().map_err(|_| {
                            Error::key(&file, format!("{key}.{name}"), "not a positive integer")
                        })
                    };
                    let (rows, cols) = (dim("rows")?, dim("cols")?);
                    let data = numbers(field("data")?)
                        .ok_or_else(|| Error::key(&file, format!("{key}.data"), "not numbers"))?;
                    put(key, FsValue::Matrix { rows, cols, data });
                } else if el.children().all(|c| c.is_text()) {
                    if let Some(v) = el.text().and_then(numbers) {
                        put(key, FsValue::Numbers(v));
                    }
                }
            }
            return Ok(fs);
        }
        let doc = yaml::parse(text, path)?;
        let Yaml::Hash(map) = &doc else {
            unreachable!("yaml::parse returns mappings only")
        };
        for (k, v) in map {
            let Some(key) = k.as_str() else { continue };
            let node = yaml::Node {
                yaml: v,
                file: &file,
                key: key.to_string(),
            };
            match v {
                Yaml::Hash(_) if node.has("rows") && node.has("data") => {
                    let rows = node.get("rows")?.positive_usize()?;
                    let cols = node.get("cols")?.positive_usize()?;
                    let data = list_allowing_nan(&node.get("data")?)?;
                    put(key.to_string(), FsValue::Matrix { rows, cols, data });
                }
                Yaml::Real(_) | Yaml::Integer(_) => put(
                    key.to_string(),
                    FsValue::Numbers(vec![number(v).unwrap_or(f64::NAN)]),
                ),
                Yaml::Array(items) if items.iter().all(|y| number(y).is_some()) => put(
                    key.to_string(),
                    FsValue::Numbers(items.iter().filter_map(number).collect()),
                ),
                _ => {}
            }
        }
        Ok(fs)
    }

    /// Reads and parses a file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::limits::read_text(path, crate::limits::FileKind::Text)?;
        FileStorage::parse(&text, path)
    }

    /// Adds another file's entries; a key in both is an error (which one would be meant?).
    pub fn merge(mut self, other: FileStorage) -> Result<Self> {
        for (k, (v, file)) in other.entries {
            if let Some((_, first)) = self.entries.get(&k) {
                return Err(Error::inconsistent(format!(
                    "key {k} is in both {first} and {file}"
                )));
            }
            self.entries.insert(k, (v, file));
        }
        Ok(self)
    }

    /// The file name to blame for a missing key: every file given, joined.
    fn files(&self) -> String {
        let mut f: Vec<&str> = self.entries.values().map(|(_, f)| f.as_str()).collect();
        f.sort();
        f.dedup();
        if f.is_empty() {
            "the rig file".into()
        } else {
            f.join(" + ")
        }
    }

    /// The finite values of matrix `key`, row-major, checking that its element count is one of
    /// `counts` (shapes `r x c` and `c x r` alike: OpenCV writes vectors either way).
    pub fn values(&self, key: &str, counts: &[usize]) -> Result<Vec<f64>> {
        let Some((v, file)) = self.entries.get(key) else {
            return Err(Error::missing_key(self.files(), key));
        };
        let (data, shape) = match v {
            FsValue::Matrix { rows, cols, data } => {
                if rows.checked_mul(*cols) != Some(data.len()) {
                    return Err(Error::key(
                        file,
                        key,
                        format!("a {rows}x{cols} matrix with {} values", data.len()),
                    ));
                }
                (data, format!("{rows}x{cols}"))
            }
            FsValue::Numbers(d) => (d, format!("{} numbers", d.len())),
        };
        if !counts.contains(&data.len()) {
            let expected = counts
                .iter()
                .map(|c| c.to_string())
                .collect::<Vec<_>>()
                .join(" or ");
            return Err(Error::key(
                file,
                key,
                format!("expected {expected} values, found {shape}"),
            ));
        }
        if let Some(i) = data.iter().position(|v| !v.is_finite()) {
            return Err(Error::key(
                file,
                key,
                format!("value {i} is not finite ({})", data[i]),
            ));
        }
        Ok(data.clone())
    }

    fn has(&self, key: &str) -> bool {
        self.entries.contains_key(key)
    }

    /// The image size, when the file records it (`image_width`/`image_height`, `imageSize`,
    /// `image_size` or `width`/`height`); `None` leaves it to be taken from the images.
    pub fn image_size(&self) -> Result<Option<(usize, usize)>> {
        let pair = if self.has("image_width") || self.has("image_height") {
            [
                self.values("image_width", &[1])?[0],
                self.values("image_height", &[1])?[0],
            ]
        } else if let Some(k) = ["imageSize", "image_size"]
            .into_iter()
            .find(|k| self.has(k))
        {
            let v = self.values(k, &[2])?;
            [v[0], v[1]]
        } else if self.has("width") && self.has("height") {
            [
                self.values("width", &[1])?[0],
                self.values("height", &[1])?[0],
            ]
        } else {
            return Ok(None);
        };
        if pair.iter().any(|&v| v < 1.0 || v.fract() != 0.0) {
            return Err(Error::file(
                self.files(),
                format!(
                    "image size {}x{} is not two positive integers",
                    pair[0], pair[1]
                ),
            ));
        }
        Ok(Some((pair[0] as usize, pair[1] as usize)))
    }

    /// A camera from camera matrix `k_key` and distortion `d_key` (4, 5, 8, 12 or 14
    /// coefficients; the rational model's k4-k6 are supported, the thin-prism and tilt terms
    /// beyond the eighth must be zero).
    pub fn camera(&self, k_key: &str, d_key: &str, size: Option<(usize, usize)>) -> Result<Camera> {
        let k = self.values(k_key, &[9])?;
        let file = &self.entries[k_key].1;
        if k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || (k[8] - 1.0).abs() > 1e-12 {
            return Err(Error::key(
                file,
                k_key,
                "not a camera matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]]",
            ));
        }
        let d = self.values(d_key, &[4, 5, 8, 12, 14])?;
        if d.iter().skip(8).any(|&v| v != 0.0) {
            return Err(Error::key(
                &self.entries[d_key].1,
                d_key,
                "thin-prism or tilt coefficients (beyond k6) are non-zero; they are not supported",
            ));
        }
        let (width, height) = size.unwrap_or((0, 0));
        Ok(Camera::from_opencv(&k, &d, width, height))
    }

    /// The stereo rig of keys M1 D1 M2 D2 R T (R as a 3x3 matrix or a 3-vector in Rodrigues
    /// form).
    pub fn rig(&self) -> Result<StereoRig> {
        let size = self.image_size()?;
        let left = self.camera("M1", "D1", size)?;
        let right = self.camera("M2", "D2", size)?;
        let r = self.values("R", &[9, 3])?;
        let rotation = if r.len() == 9 {
            rotation::checked_rotation(Matrix3::from_row_slice(&r))
                .map_err(|e| Error::key(&self.entries["R"].1, "R", e.to_string()))?
        } else {
            Rotation3::new(Vector3::new(r[0], r[1], r[2]))
        };
        let t = self.values("T", &[3])?;
        StereoRig::new(
            left,
            right,
            rigid(rotation, Vector3::new(t[0], t[1], t[2])),
            &self.files(),
        )
    }
}

fn list_allowing_nan(node: &yaml::Node<'_>) -> Result<Vec<f64>> {
    let Yaml::Array(items) = node.yaml else {
        return Err(node.err("expected a list of numbers"));
    };
    items
        .iter()
        .map(|y| number(y).ok_or_else(|| node.err("expected a list of numbers")))
        .collect()
}

/// Whitespace-separated numbers (XML matrix data); OpenCV writes NaN as `.Nan`.
fn numbers(text: &str) -> Option<Vec<f64>> {
    text.split_whitespace()
        .map(|t| match t {
            ".Nan" | ".nan" | "nan" => Some(f64::NAN),
            ".Inf" | ".inf" => Some(f64::INFINITY),
            "-.Inf" | "-.inf" => Some(f64::NEG_INFINITY),
            _ => t.parse().ok(),
        })
        .collect()
}

/// One matrix in OpenCV's YAML layout.
fn yaml_matrix(key: &str, rows: usize, cols: usize, data: &[f64]) -> String {
    let vals: Vec<String> = data.iter().map(|v| format!("{v:e}")).collect();
    format!(
        "{key}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [ {} ]\n",
        vals.join(", ")
    )
}

/// A rig as OpenCV FileStorage YAML (`%YAML:1.0`, readable by `cv::FileStorage` and by
/// [`FileStorage::rig`]): image size, M1 D1 M2 D2 R T, then any `extra` matrices (R1 R2 P1 P2
/// Q from rectification, say).
pub fn rig_yaml(rig: &StereoRig, extra: &[(&str, usize, usize, Vec<f64>)]) -> String {
    // nalgebra stores column-major; FileStorage rows are row-major.
    let k = |c: &Camera| c.intrinsic_matrix().transpose().as_slice().to_vec();
    let mut s = String::from("%YAML:1.0\n---\n");
    s += &format!(
        "image_width: {}\nimage_height: {}\n",
        rig.left.width, rig.left.height
    );
    s += &yaml_matrix("M1", 3, 3, &k(&rig.left));
    let d = |c: &Camera| {
        let mut v = c.distortion.to_vec();
        if c.rational.iter().any(|&k| k != 0.0) {
            v.extend_from_slice(&c.rational);
        }
        v
    };
    s += &yaml_matrix("D1", 1, d(&rig.left).len(), &d(&rig.left));
    s += &yaml_matrix("M2", 3, 3, &k(&rig.right));
    s += &yaml_matrix("D2", 1, d(&rig.right).len(), &d(&rig.right));
    let r = rig.extrinsics.rotation.matrix();
    let rv: Vec<f64> = (0..3)
        .flat_map(|i| (0..3).map(move |j| r[(i, j)]))
        .collect();
    s += &yaml_matrix("R", 3, 3, &rv);
    s += &yaml_matrix("T", 3, 1, rig.extrinsics.translation.vector.as_slice());
    for (key, rows, cols, data) in extra {
        s += &yaml_matrix(key, *rows, *cols, data);
    }
    s
}
