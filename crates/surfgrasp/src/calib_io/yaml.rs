//! Typed, error-naming access to a YAML document: every lookup knows its file and key path, so
//! a missing or bad value is reported as `rig.yaml: left.fx: missing` rather than a default or
//! a panic. (yaml-rust2 parses; serde would also work but reports non-finite values and
//! "one of" choices poorly.)

use std::collections::HashMap;
use std::path::Path;

use nalgebra::Matrix3;
use yaml_rust2::{Yaml, YamlLoader};

use crate::error::{Error, Result};

/// Parses YAML text into its first document. OpenCV's `%YAML:1.0` header line (not valid
/// YAML: the directive needs a space) and OpenCV 5's `%YAML 1.2` are dropped first.
pub fn parse(text: &str, path: &Path) -> Result<Yaml> {
    let body = if text.trim_start().starts_with("%YAML") {
        text.trim_start()
            .split_once('\n')
            .map_or("", |(_, rest)| rest)
    } else {
        text
    };
    check_cost(body, path)?;
    let docs = YamlLoader::load_from_str(body)
        .map_err(|e| Error::file(path.display(), format!("not valid YAML: {e}")))?;
    match docs.into_iter().next() {
        Some(y @ Yaml::Hash(_)) => Ok(y),
        _ => Err(Error::file(
            path.display(),
            "expected a YAML mapping of keys to values",
        )),
    }
}

/// Most nodes a YAML file may expand to, every alias counted at the full size of what it
/// names (**100,000**, a thousand times any calibration file; some 10 MB once loaded). The
/// loader copies an alias's node for each use, so a "billion laughs" file of a few hundred bytes (nine levels of nine
/// aliases) would expand to 10^9 nodes and take the machine's memory.
pub const MAX_YAML_NODES: u64 = 100_000;

/// Deepest nesting of sequences and mappings accepted (**64**; calibration files nest 3 deep).
pub const MAX_YAML_DEPTH: usize = 64;

/// Refuses text whose document would expand beyond [`MAX_YAML_NODES`] or nest beyond
/// [`MAX_YAML_DEPTH`], from the parser's events alone (aliases are not expanded here: each
/// anchor's size is counted once, where it is defined). Syntax errors are left to the loader,
/// which reports them with their place.
fn check_cost(body: &str, path: &Path) -> Result<()> {
    use yaml_rust2::parser::{Event, Parser};
    let refuse = |why: String| Err(Error::file(path.display(), why));
    let mut parser = Parser::new_from_str(body);
    let mut anchored: HashMap<usize, u64> = HashMap::new();
    // Open collections: their anchor and the nodes counted in them so far.
    let mut open: Vec<(usize, u64)> = Vec::new();
    let mut total = 0u64;
    loop {
        let Ok((event, _)) = parser.next_token() else {
            return Ok(());
        };
        let closed = match event {
            Event::StreamEnd => return Ok(()),
            Event::Scalar(_, _, anchor, _) => Some((anchor, 1)),
            Event::Alias(id) => Some((0, anchored.get(&id).copied().unwrap_or(1))),
            Event::SequenceStart(anchor, _) | Event::MappingStart(anchor, _) => {
                open.push((anchor, 1));
                if open.len() > MAX_YAML_DEPTH {
                    return refuse(format!(
                        "nests deeper than {MAX_YAML_DEPTH} levels: refused"
                    ));
                }
                None
            }
            Event::SequenceEnd | Event::MappingEnd => open.pop(),
            _ => None,
        };
        let Some((anchor, nodes)) = closed else {
            continue;
        };
        if anchor > 0 {
            anchored.insert(anchor, nodes);
        }
        let count = match open.last_mut() {
            Some(parent) => &mut parent.1,
            None => &mut total,
        };
        *count = count.saturating_add(nodes);
        if *count > MAX_YAML_NODES {
            return refuse(format!(
                "expands to more than {MAX_YAML_NODES} nodes through its aliases: refused"
            ));
        }
    }
}

/// The value of a numeric scalar. Besides YAML's `.nan` / `.inf` spellings, OpenCV's
/// `.Nan` / `.Inf` are read as numbers, so that they are reported as non-finite rather than
/// as text.
pub fn number(y: &Yaml) -> Option<f64> {
    match y {
        Yaml::Real(_) => y.as_f64(),
        Yaml::Integer(i) => Some(*i as f64),
        Yaml::String(s) => match s.as_str() {
            ".Nan" | ".NaN" | ".nan" | ".NAN" => Some(f64::NAN),
            ".Inf" | "+.Inf" => Some(f64::INFINITY),
            "-.Inf" => Some(f64::NEG_INFINITY),
            _ => None,
        },
        _ => None,
    }
}

/// A node of a document with its file and key path, for error messages.
pub struct Node<'a> {
    pub yaml: &'a Yaml,
    pub file: &'a str,
    pub key: String,
}

impl<'a> Node<'a> {
    /// The document's root.
    pub fn root(yaml: &'a Yaml, file: &'a str) -> Self {
        Node {
            yaml,
            file,
            key: String::new(),
        }
    }

    fn yaml(&self) -> &'a Yaml {
        self.yaml
    }
    fn file(&self) -> &'a str {
        self.file
    }
    fn key(&self) -> &str {
        &self.key
    }

    pub fn err(&self, what: &str) -> Error {
        if self.key().is_empty() {
            Error::file(self.file(), what)
        } else {
            Error::key(self.file(), self.key(), what)
        }
    }

    pub fn path_of(&self, k: &str) -> String {
        if self.key().is_empty() {
            k.to_string()
        } else {
            format!("{}.{k}", self.key())
        }
    }

    /// Whether the mapping has key `k`.
    pub fn has(&self, k: &str) -> bool {
        !self.yaml()[k].is_badvalue()
    }

    /// Child `k`, or `None` when absent.
    pub fn opt(&self, k: &str) -> Option<Node<'a>> {
        let y = &self.yaml()[k];
        (!y.is_badvalue()).then(|| Node {
            yaml: y,
            file: self.file(),
            key: self.path_of(k),
        })
    }

    /// Child `k`; an error naming the key when absent.
    pub fn get(&self, k: &str) -> Result<Node<'a>> {
        self.opt(k)
            .ok_or_else(|| Error::missing_key(self.file(), self.path_of(k)))
    }

    /// The value as a finite number.
    pub fn f64(&self) -> Result<f64> {
        let v = number(self.yaml()).ok_or_else(|| self.err("expected a number"))?;
        if !v.is_finite() {
            return Err(self.err(&format!("{v} is not a finite number")));
        }
        Ok(v)
    }

    /// The value as a positive integer (image sizes, matrix shapes).
    pub fn positive_usize(&self) -> Result<usize> {
        match self.yaml() {
            Yaml::Integer(i) if *i > 0 => Ok(*i as usize),
            _ => Err(self.err("expected a positive integer")),
        }
    }

    pub fn str(&self) -> Result<&'a str> {
        self.yaml()
            .as_str()
            .ok_or_else(|| self.err("expected a string"))
    }

    /// The value as a list of finite numbers, of length `n` when given.
    pub fn f64_list(&self, n: Option<usize>) -> Result<Vec<f64>> {
        let Yaml::Array(items) = self.yaml() else {
            return Err(self.err("expected a list of numbers"));
        };
        if let Some(n) = n {
            if items.len() != n {
                return Err(self.err(&format!("expected {n} numbers, found {}", items.len())));
            }
        }
        items
            .iter()
            .enumerate()
            .map(|(i, y)| {
                Node {
                    yaml: y,
                    file: self.file(),
                    key: format!("{}[{i}]", self.key()),
                }
                .f64()
            })
            .collect()
    }

    /// A 3x3 matrix written as three rows of three, or as nine numbers row-major.
    pub fn matrix3(&self) -> Result<Matrix3<f64>> {
        let v: Vec<f64> = match self.yaml() {
            Yaml::Array(rows)
                if rows.len() == 3 && rows.iter().all(|r| matches!(r, Yaml::Array(_))) =>
            {
                let mut v = Vec::with_capacity(9);
                for (i, r) in rows.iter().enumerate() {
                    v.extend(
                        Node {
                            yaml: r,
                            file: self.file(),
                            key: format!("{}[{i}]", self.key()),
                        }
                        .f64_list(Some(3))?,
                    );
                }
                v
            }
            _ => self.f64_list(Some(9)).map_err(|_| {
                self.err("expected a 3x3 matrix: three rows of three numbers, or nine numbers")
            })?,
        };
        Ok(Matrix3::from_row_slice(&v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn laughs(levels: usize) -> String {
        let mut t = format!("a0: &a0 [{}]\n", ["lol"; 9].join(","));
        for i in 1..levels {
            t += &format!(
                "a{i}: &a{i} [{}]\n",
                vec![format!("*a{}", i - 1); 9].join(",")
            );
        }
        t + &format!("left: *a{}\n", levels - 1)
    }

    /// A file whose aliases expand to 9^10 nodes is refused, naming the file and the limit;
    /// the same construction three levels deep (9^4 nodes, aliases used as YAML means them)
    /// loads, with every alias expanded.
    #[test]
    fn aliases_are_bounded_by_what_they_expand_to() {
        let p = Path::new("laughs.yaml");
        let e = parse(&laughs(10), p).unwrap_err().to_string();
        assert!(
            e.contains("laughs.yaml") && e.contains(&format!("{MAX_YAML_NODES} nodes")),
            "{e}"
        );
        let y = parse(&laughs(3), p).unwrap();
        let left = &y["left"];
        assert_eq!(left.as_vec().unwrap().len(), 9);
        assert_eq!(left[0][0][0].as_str(), Some("lol"));
    }

    #[test]
    fn nesting_is_bounded() {
        let deep = format!("a: {}1{}\n", "[".repeat(100), "]".repeat(100));
        let e = parse(&deep, Path::new("deep.yaml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("deep.yaml") && e.contains("64 levels"), "{e}");
        let fine = format!("a: {}1{}\n", "[".repeat(10), "]".repeat(10));
        assert!(parse(&fine, Path::new("fine.yaml")).is_ok());
    }
}
