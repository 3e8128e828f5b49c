//! Layered configuration: `config/default.toml` (compiled in), then `--config` files
//! (later wins), then `--set section.key=value` overrides.
//!
//! Every problem is collected before anything runs — unknown keys, wrong types and
//! out-of-range values — and reported all at once, each naming the key, the value and
//! what is expected.
//!
//! Each stage's parameters live in a `FooConfig` struct in that stage's module; this
//! module only merges, type-checks and validates.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use dtm_core::config::{Checker, ConfigIssue, Validate};

/// The built-in defaults: every tunable parameter, with its unit and range.
pub const DEFAULT_TOML: &str = include_str!("../config/default.toml");

/// Errors of this module.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A config file could not be read.
    #[error("cannot read config file {path}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A config file is not valid TOML.
    #[error("config file {path} is not valid TOML: {message}")]
    Syntax {
        /// The file.
        path: String,
        /// The parser's message.
        message: String,
    },
    /// A `--set` argument is not `section.key=value`.
    #[error("--set {0:?}: expected section.key=value")]
    BadSet(String),
    /// One or more values are wrong; every one is listed.
    #[error("{} configuration problem(s):\n  {}", .0.len(), .0.iter().map(|i| i.to_string()).collect::<Vec<_>>().join("\n  "))]
    Invalid(Vec<ConfigIssue>),
}

/// The whole effective configuration.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Input decoding and image sequences.
    pub input: crate::media::InputConfig,
    /// Links between stages.
    pub links: crate::runtime::LinksConfig,
    /// The per-pixel background model (paper 2.1).
    pub background: crate::segment::BackgroundConfig,
    /// Mask clean-up and the silhouette's contour.
    pub silhouette: crate::segment::SilhouetteConfig,
    /// Critical points, the DTM, tracking and update (paper 2.2–3.2).
    pub dtm: crate::dtm::DtmConfig,
    /// Correspondence and motion retargeting (paper 4.1).
    pub retarget: crate::retarget::RetargetConfig,
    /// Backward RBF texture mapping (paper 4.2).
    pub warp: crate::warp::WarpConfig,
    /// Video encoding of outputs.
    pub encoder: crate::media::EncoderConfig,
    /// Output composition options.
    pub output: crate::media::OutputConfig,
    /// Camera capture (`live --device /dev/videoN`).
    pub camera: crate::camera::CameraConfig,
    /// Live runs: links, preview, virtual camera, config watching.
    pub live: crate::pipeline::LiveConfig,
}

impl Validate for Config {
    fn validate(&self, _section: &str, c: &mut Checker) {
        self.input.validate("input", c);
        self.links.validate("links", c);
        self.background.validate("background", c);
        self.silhouette.validate("silhouette", c);
        self.dtm.validate("dtm", c);
        self.retarget.validate("retarget", c);
        self.warp.validate("warp", c);
        self.encoder.validate("encoder", c);
        self.output.validate("output", c);
        self.camera.validate("camera", c);
        self.live.validate("live", c);
    }
}

/// Builds a [`Config`] from layers.
#[derive(Debug, Clone)]
pub struct ConfigLoader {
    defaults: toml::Table,
    merged: toml::Table,
    issues: Vec<ConfigIssue>,
}

impl Default for ConfigLoader {
    fn default() -> Self {
        Self::new()
    }
}

impl ConfigLoader {
    /// Starts from the built-in defaults.
    pub fn new() -> Self {
        let defaults: toml::Table = DEFAULT_TOML
            .parse()
            .expect("config/default.toml is valid TOML");
        Self {
            merged: defaults.clone(),
            defaults,
            issues: Vec::new(),
        }
    }

    /// Adds a config file layer.
    pub fn add_file(&mut self, path: &Path) -> Result<&mut Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        self.add_str(&text, &path.display().to_string())
    }

    /// Adds a layer given as TOML text; `origin` names it in messages.
    pub fn add_str(&mut self, text: &str, origin: &str) -> Result<&mut Self, ConfigError> {
        let table: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| ConfigError::Syntax {
                    path: origin.to_string(),
                    message: e.message().to_string(),
                })?;
        self.add_table(table, origin);
        Ok(self)
    }

    /// Adds a layer given as a parsed table.
    pub fn add_table(&mut self, table: toml::Table, origin: &str) {
        let defaults = self.defaults.clone();
        merge_checked(
            &mut self.merged,
            &defaults,
            table,
            "",
            origin,
            &mut self.issues,
        );
    }

    /// Adds one `section.key=value` override. The value is read as TOML, or as a
    /// plain string when it is not valid TOML (so `warp.method=piecewise_affine` works).
    pub fn add_set(&mut self, assignment: &str) -> Result<&mut Self, ConfigError> {
        let table = parse_assignment(assignment)?;
        self.add_table(table, "--set");
        Ok(self)
    }

    /// The merged table (after the layers so far).
    pub fn table(&self) -> &toml::Table {
        &self.merged
    }

    /// Type-checks, deserialises and validates; every problem at once.
    pub fn build(&self) -> Result<Config, ConfigError> {
        let mut issues = self.issues.clone();
        let mut cfg = Config::default();
        // Deserialise section by section, so that a bad value in one section does not
        // hide the problems of the others; within a failing section, key by key, so
        // that one bad value does not hide the next.
        macro_rules! section {
            ($name:ident) => {
                if let Some(v) = self.merged.get(stringify!($name)) {
                    section_into(
                        &mut cfg.$name,
                        stringify!($name),
                        v,
                        self.defaults.get(stringify!($name)),
                        &mut issues,
                    );
                }
            };
        }
        section!(input);
        section!(links);
        section!(background);
        section!(silhouette);
        section!(dtm);
        section!(retarget);
        section!(warp);
        section!(encoder);
        section!(output);
        section!(camera);
        section!(live);
        let mut c = Checker::new();
        cfg.validate("", &mut c);
        issues.extend(c.into_issues());
        if issues.is_empty() {
            Ok(cfg)
        } else {
            Err(ConfigError::Invalid(issues))
        }
    }

    /// Convenience: defaults, then `files`, then `sets`.
    pub fn load(files: &[PathBuf], sets: &[String]) -> Result<Config, ConfigError> {
        let mut l = Self::new();
        for f in files {
            l.add_file(f)?;
        }
        for s in sets {
            l.add_set(s)?;
        }
        l.build()
    }
}

/// Deserialises one section into `slot`. When that fails, every key is tried alone
/// over the defaults, and each key that fails on its own is reported (a section-level
/// issue only when no single key is to blame).
fn section_into<T: serde::de::DeserializeOwned>(
    slot: &mut T,
    name: &str,
    merged: &toml::Value,
    defaults: Option<&toml::Value>,
    issues: &mut Vec<ConfigIssue>,
) {
    let err = match merged.clone().try_into::<T>() {
        Ok(s) => {
            *slot = s;
            return;
        }
        Err(e) => e,
    };
    let before = issues.len();
    if let (toml::Value::Table(m), Some(toml::Value::Table(d))) = (merged, defaults) {
        for (k, v) in m {
            let mut one = d.clone();
            one.insert(k.clone(), v.clone());
            if let Err(e) = toml::Value::Table(one).try_into::<T>() {
                issues.push(ConfigIssue {
                    key: format!("{name}.{k}"),
                    value: show(v),
                    expected: e.message().trim().to_string(),
                    origin: "config".into(),
                });
            }
        }
    }
    if issues.len() == before {
        issues.push(ConfigIssue {
            key: name.into(),
            value: "(section)".into(),
            expected: err.message().trim().to_string(),
            origin: "config".into(),
        });
    }
}

/// Parses `a.b.c=value` into a nested table.
pub fn parse_assignment(assignment: &str) -> Result<toml::Table, ConfigError> {
    let (key, raw) = assignment
        .split_once('=')
        .ok_or_else(|| ConfigError::BadSet(assignment.into()))?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|p| p.trim().is_empty()) {
        return Err(ConfigError::BadSet(assignment.into()));
    }
    let raw = raw.trim();
    let value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(raw.into())),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let mut parts: Vec<&str> = key.split('.').map(str::trim).collect();
    let last = parts.pop().expect("non-empty key");
    let mut leaf = toml::Table::new();
    leaf.insert(last.to_string(), value);
    let mut table = leaf;
    while let Some(p) = parts.pop() {
        let mut t = toml::Table::new();
        t.insert(p.to_string(), toml::Value::Table(table));
        table = t;
    }
    Ok(table)
}

fn type_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

fn show(v: &toml::Value) -> String {
    let s = v.to_string();
    // Cut at a character boundary: a value may hold any UTF-8 (found by fuzzing).
    match s.char_indices().nth(60) {
        Some((cut, _)) => format!("{}…", &s[..cut]),
        None => s,
    }
}

/// Deep-merges `layer` into `dst`, checking every key against `defaults`.
fn merge_checked(
    dst: &mut toml::Table,
    defaults: &toml::Table,
    layer: toml::Table,
    prefix: &str,
    origin: &str,
    issues: &mut Vec<ConfigIssue>,
) {
    for (k, v) in layer {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        let Some(def) = defaults.get(&k) else {
            let mut known: Vec<&str> = defaults.keys().map(|s| s.as_str()).collect();
            known.sort();
            issues.push(ConfigIssue {
                key,
                value: show(&v),
                expected: format!(
                    "a known key (unknown key; known here: {})",
                    known.join(", ")
                ),
                origin: origin.into(),
            });
            continue;
        };
        match (def, v) {
            (toml::Value::Table(dt), toml::Value::Table(vt)) => {
                let sub = dst
                    .entry(k.clone())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                if let toml::Value::Table(st) = sub {
                    merge_checked(st, dt, vt, &key, origin, issues);
                }
            }
            (toml::Value::Float(_), toml::Value::Integer(i)) => {
                dst.insert(k, toml::Value::Float(i as f64));
            }
            (d, v) if std::mem::discriminant(d) == std::mem::discriminant(&v) => {
                dst.insert(k, v);
            }
            (d, v) => issues.push(ConfigIssue {
                key,
                value: show(&v),
                expected: format!("{} (like the default {})", type_name(d), show(d)),
                origin: origin.into(),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_parse_and_match_the_rust_defaults() {
        let cfg = ConfigLoader::new().build().expect("defaults are valid");
        assert_eq!(
            cfg,
            Config::default(),
            "config/default.toml and the Default impls disagree"
        );
    }

    #[test]
    fn every_problem_is_reported_at_once() {
        let mut l = ConfigLoader::new();
        l.add_str(
            "[background]\nnot_a_key = 1\n[nope]\nx = 2\n[links]\ncapacity_frames = \"many\"\n",
            "test.toml",
        )
        .unwrap();
        l.add_set("links.capacity_frames=0").unwrap();
        let err = l.build().unwrap_err();
        let ConfigError::Invalid(issues) = err else {
            panic!("expected Invalid")
        };
        let keys: Vec<&str> = issues.iter().map(|i| i.key.as_str()).collect();
        assert!(keys.contains(&"background.not_a_key"), "{keys:?}");
        assert!(keys.contains(&"nope"), "{keys:?}");
        assert!(keys.contains(&"links.capacity_frames"), "{keys:?}");
        assert!(issues.len() >= 4, "{issues:?}");
    }

    #[test]
    fn every_bad_value_in_one_section_is_reported() {
        // A negative count used to hide the bad enum after it (one issue per section).
        let mut l = ConfigLoader::new();
        l.add_str(
            "[links]\ncapacity_frames = -1\npolicy = \"sometimes\"\n[background]\nlearn_frames = -5\n",
            "t.toml",
        )
        .unwrap();
        let ConfigError::Invalid(issues) = l.build().unwrap_err() else {
            panic!("expected Invalid")
        };
        let keys: Vec<&str> = issues.iter().map(|i| i.key.as_str()).collect();
        for k in [
            "links.capacity_frames",
            "links.policy",
            "background.learn_frames",
        ] {
            assert!(keys.contains(&k), "{k} in {issues:?}");
        }
    }

    #[test]
    fn long_non_ascii_values_are_shortened_without_panicking() {
        // Found by fuzz/config_toml: the cut fell inside a multi-byte character.
        let mut l = ConfigLoader::new();
        let text = format!("[nope]\nx = \"{}\"\n", "a→".repeat(40));
        l.add_str(&text, "t.toml").unwrap();
        l.add_set(&format!("links.policy={}", "é".repeat(70)))
            .unwrap();
        let ConfigError::Invalid(issues) = l.build().unwrap_err() else {
            panic!("expected Invalid")
        };
        assert!(issues.iter().any(|i| i.value.ends_with('…')), "{issues:?}");
    }

    #[test]
    fn set_accepts_bare_strings_and_numbers() {
        let t = parse_assignment("links.policy=drop_oldest").unwrap();
        assert_eq!(t["links"]["policy"].as_str(), Some("drop_oldest"));
        let t = parse_assignment("a.b.c=3").unwrap();
        assert_eq!(t["a"]["b"]["c"].as_integer(), Some(3));
        assert!(parse_assignment("novalue").is_err());
        assert!(parse_assignment(".x=1").is_err());
    }
}
