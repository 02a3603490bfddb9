//! A ROS 2 parameters file as the node's flags: `ros2 run ... --ros-args --params-file`'s
//! layout, with the node's name (or `/**`, every node) at the top:
//!
//! ```yaml
//! surfgrasp:
//!   ros__parameters:
//!     target: [box.model, tin.model]   # a list repeats the flag
//!     rig: rig.yaml
//!     sync_slop: 0.02
//!     reliable: true                   # true gives the flag, false leaves it out
//! ```
//!
//! Each key is a flag's name with `_` for `-`; the command line parses the result, so an
//! unknown key or a bad value is the same error as the flag's, named with the file.

use std::path::Path;

use anyhow::{bail, Result};
use yaml_rust2::Yaml;

/// The flags the file gives the node `node_name`.
pub fn flags(path: &Path, node_name: &str) -> Result<Vec<String>> {
    let text = surfgrasp::limits::read_text(path, surfgrasp::limits::FileKind::Text)?;
    flags_of(&text, node_name)
}

fn scalar(key: &str, v: &Yaml) -> Result<String> {
    Ok(match v {
        Yaml::String(s) => s.clone(),
        Yaml::Integer(i) => i.to_string(),
        Yaml::Real(r) => r.clone(),
        _ => bail!("parameter {key}: expected a string, a number or a list of them"),
    })
}

/// The flags of a parameters file's text. Parsed by the library's YAML reader, so the file
/// has the same limits on nodes and nesting as a rig file: an alias bomb or a deep nesting is
/// refused before it is expanded.
pub fn flags_of(text: &str, node_name: &str) -> Result<Vec<String>> {
    // The caller names the file; the reader's error says what is wrong with it.
    let doc = surfgrasp::calib_io::yaml::parse(text, Path::new("")).map_err(|e| match e {
        surfgrasp::Error::File { problem, .. } => anyhow::anyhow!("{problem}"),
        e => anyhow::anyhow!("{e}"),
    })?;
    let Yaml::Hash(root) = &doc else {
        bail!("expected `{node_name}: ros__parameters: ...` at the top");
    };
    let mut out = Vec::new();
    let mut matched = false;
    for key in [
        node_name.to_string(),
        format!("/{node_name}"),
        "/**".to_string(),
    ] {
        let Some(section) = root.get(&Yaml::String(key.clone())) else {
            continue;
        };
        matched = true;
        let Yaml::Hash(params) = &section["ros__parameters"] else {
            bail!("{key}: expected a `ros__parameters` map");
        };
        for (k, v) in params {
            let Some(k) = k.as_str() else {
                bail!("{key}: parameter names must be strings");
            };
            if k == "params_file" {
                bail!("parameter params_file: a parameters file cannot name another");
            }
            let flag = format!("--{}", k.replace('_', "-"));
            match v {
                Yaml::Boolean(true) => out.push(flag),
                Yaml::Boolean(false) => {}
                Yaml::Array(items) => {
                    for item in items {
                        out.push(flag.clone());
                        out.push(scalar(k, item)?);
                    }
                }
                v => {
                    out.push(flag);
                    out.push(scalar(k, v)?);
                }
            }
        }
    }
    if !matched {
        bail!("no section for node {node_name:?} (expected `{node_name}:` or `/**:` at the top)");
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_become_flags() {
        let text = "surfgrasp:\n  ros__parameters:\n    target: [a.model, b.png]\n    rig: rig.yaml\n    sync_slop: 0.02\n    max_instances: 3\n    reliable: true\n    no_tracking: false\n";
        let f = flags_of(text, "surfgrasp").unwrap();
        let want = [
            "--target",
            "a.model",
            "--target",
            "b.png",
            "--rig",
            "rig.yaml",
            "--sync-slop",
            "0.02",
            "--max-instances",
            "3",
            "--reliable",
        ];
        assert_eq!(f, want);
    }

    #[test]
    fn the_node_name_or_every_node_selects_the_section() {
        let text = "/**:\n  ros__parameters:\n    reliable: true\nother:\n  ros__parameters:\n    rig: x\n";
        assert_eq!(flags_of(text, "surfgrasp").unwrap(), ["--reliable"]);
        let e = flags_of("other:\n  ros__parameters: {}\n", "surfgrasp").unwrap_err();
        assert!(
            e.to_string().contains("no section for node \"surfgrasp\""),
            "{e}"
        );
    }

    #[test]
    fn bad_files_say_what_is_wrong() {
        for (text, why) in [
            ("surfgrasp: 3\n", "ros__parameters"),
            (
                "surfgrasp:\n  ros__parameters:\n    target: {a: 1}\n",
                "parameter target",
            ),
            (
                "surfgrasp:\n  ros__parameters:\n    params_file: x\n",
                "cannot name another",
            ),
            ("[1, 2", "not valid YAML"),
            ("- 1\n", "expected a YAML mapping"),
        ] {
            let e = flags_of(text, "surfgrasp").unwrap_err().to_string();
            assert!(e.contains(why), "{e} should say {why}");
        }
    }

    /// A few hundred bytes of nested aliases (which the loader would copy into 9^9, some
    /// 4 x 10^8 nodes) and a nesting far deeper than any parameters file are refused, not loaded.
    #[test]
    fn costly_files_are_refused_before_they_are_loaded() {
        let mut bomb = String::from("a0: &a0 [x, x, x, x, x, x, x, x, x]\n");
        for i in 1..9 {
            let p = i - 1;
            bomb += &format!(
                "a{i}: &a{i} [*a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}]\n"
            );
        }
        bomb += "surfgrasp:\n  ros__parameters:\n    target: *a8\n";
        let deep = format!("{}x\n", "- ".repeat(200_000));
        let flow = format!("surfgrasp: {}{}\n", "[".repeat(10_000), "]".repeat(10_000));
        for (text, why) in [
            (bomb, "nodes"),
            (deep, "nests deeper"),
            (flow, "recursion limit"),
        ] {
            let e = flags_of(&text, "surfgrasp").unwrap_err().to_string();
            assert!(e.contains(why), "{e} should say {why}");
        }
    }
}
