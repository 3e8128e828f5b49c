//! Layered configuration: `config/default.toml` (compiled in), then `--config` files
//! (later wins), then `--set section.key=value` overrides.
//!
//! Every problem is collected before anything runs — unknown keys, wrong types and
//! out-of-range values — and reported all at once, each naming the key, the value and
//! what is expected.
//!
//! Each stage's parameters live in a `FooConfig` struct in that stage's module; this
//! module only merges, type-checks and validates.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use dtm_core::config::{Checker, ConfigIssue, Documented, ParamValue, Validate};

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

/// The first lines of `config/default.toml`; the rest is written by the sections.
const DEFAULT_TOML_HEADER: &str = "\
# dtm-retarget — every tunable parameter, with its unit and valid range.
# Override with `--config FILE` (repeatable, later wins) and `--set section.key=value`.
# `dtm-retarget config` prints the effective configuration.
# This file is written from the parameters' declarations (`params!` in each section's
# module): change those, then `DTM_BLESS=1 cargo test --lib default_toml` rewrites it.
";

/// The sections, each listed once: the struct of the whole configuration, its
/// validation, its deserialisation section by section, and `config/default.toml`.
macro_rules! sections {
    ($($(#[doc = $doc:literal])* $name:ident: $ty:ty,)*) => {
        /// The whole effective configuration.
        #[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
        #[serde(deny_unknown_fields)]
        pub struct Config {
            $($(#[doc = $doc])* pub $name: $ty,)*
        }

        impl Validate for Config {
            fn validate(&self, _section: &str, c: &mut Checker) {
                $(self.$name.validate(stringify!($name), c);)*
            }
        }

        impl Config {
            /// `config/default.toml` as the parameters' declarations write it.
            pub fn default_toml() -> String {
                let mut out = String::from(DEFAULT_TOML_HEADER);
                $(
                    out.push('\n');
                    <$ty as Documented>::write_toml(stringify!($name), &mut out);
                )*
                out
            }
        }

        impl ConfigLoader {
            /// Deserialises the merged layers section by section into `cfg`, so that a
            /// bad value in one section does not hide the problems of the others.
            fn read_sections(&self, cfg: &mut Config, issues: &mut Vec<ConfigIssue>) {
                $(
                    if let Some(v) = self.merged.get(stringify!($name)) {
                        let defaults = self.defaults.get(stringify!($name));
                        section_into(&mut cfg.$name, stringify!($name), v, defaults, issues);
                    }
                )*
            }
        }
    };
}

sections! {
    /// Input decoding and image sequences.
    input: crate::media::InputConfig,
    /// Links between stages.
    links: crate::runtime::LinksConfig,
    /// The per-pixel background model (paper 2.1).
    background: crate::segment::BackgroundConfig,
    /// Mask clean-up and the silhouette's contour.
    silhouette: crate::segment::SilhouetteConfig,
    /// Critical points, the DTM, tracking and update (paper 2.2–3.2).
    dtm: crate::dtm::DtmConfig,
    /// Correspondence and motion retargeting (paper 4.1).
    retarget: crate::retarget::RetargetConfig,
    /// Backward RBF texture mapping (paper 4.2).
    warp: crate::warp::WarpConfig,
    /// Video encoding of outputs.
    encoder: crate::media::EncoderConfig,
    /// Output composition options.
    output: crate::media::OutputConfig,
    /// Camera capture (`live --device /dev/videoN`).
    camera: crate::camera::CameraConfig,
    /// Live runs: links, preview, virtual camera, config watching.
    live: crate::pipeline::LiveConfig,
}

/// Builds a [`Config`] from layers.
#[derive(Debug, Clone)]
pub struct ConfigLoader {
    defaults: toml::Table,
    merged: toml::Table,
    issues: Vec<ConfigIssue>,
    /// Where each key's value came from (`FILE:LINE` or `--set`), for the messages.
    origins: HashMap<String, String>,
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
            origins: HashMap::new(),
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

    /// Adds a layer given as TOML text; `origin` names it in messages (with the line
    /// of each key: `origin:LINE`).
    pub fn add_str(&mut self, text: &str, origin: &str) -> Result<&mut Self, ConfigError> {
        let table: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| ConfigError::Syntax {
                    path: match e.span() {
                        Some(sp) => format!("{origin}:{}", line_of(text, sp.start)),
                        None => origin.to_string(),
                    },
                    message: e.message().trim().replace('\n', "; "),
                })?;
        let lines = key_lines(text);
        self.add_layer(table, &|key| match lines.get(key) {
            Some(l) => format!("{origin}:{l}"),
            None => origin.to_string(),
        });
        Ok(self)
    }

    /// Adds a layer given as a parsed table.
    pub fn add_table(&mut self, table: toml::Table, origin: &str) {
        self.add_layer(table, &|_| origin.to_string());
    }

    fn add_layer(&mut self, table: toml::Table, origin_of: &dyn Fn(&str) -> String) {
        let defaults = self.defaults.clone();
        let mut m = Merge {
            origin_of,
            issues: &mut self.issues,
            origins: &mut self.origins,
        };
        m.merge(&mut self.merged, &defaults, table, "");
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
        self.read_sections(&mut cfg, &mut issues);
        let mut c = Checker::new();
        cfg.validate("", &mut c);
        issues.extend(c.into_issues());
        for i in &mut issues {
            if i.origin == UNKNOWN_ORIGIN {
                i.origin = self.origin_of(&i.key);
            }
        }
        if issues.is_empty() {
            Ok(cfg)
        } else {
            Err(ConfigError::Invalid(issues))
        }
    }

    /// Where `key`'s value came from: its layer (`FILE:LINE`, `--set`), or the
    /// built-in defaults.
    fn origin_of(&self, key: &str) -> String {
        self.origins
            .get(key)
            .cloned()
            .unwrap_or_else(|| "the built-in defaults".to_string())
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
                    expected: plain_words(e.message()),
                    origin: UNKNOWN_ORIGIN.into(),
                });
            }
        }
    }
    if issues.len() == before {
        issues.push(ConfigIssue {
            key: name.into(),
            value: "(section)".into(),
            expected: plain_words(err.message()),
            origin: UNKNOWN_ORIGIN.into(),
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

/// Deep-merges layers into the merged table, checking every key against the defaults.
struct Merge<'a> {
    origin_of: &'a dyn Fn(&str) -> String,
    issues: &'a mut Vec<ConfigIssue>,
    origins: &'a mut HashMap<String, String>,
}

impl Merge<'_> {
    fn merge(
        &mut self,
        dst: &mut toml::Table,
        defaults: &toml::Table,
        layer: toml::Table,
        prefix: &str,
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
                self.issue(
                    key,
                    &v,
                    format!("a known key (known here: {})", known.join(", ")),
                );
                continue;
            };
            match (def, v) {
                (toml::Value::Table(dt), toml::Value::Table(vt)) => {
                    let sub = dst
                        .entry(k.clone())
                        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                    if let toml::Value::Table(st) = sub {
                        self.merge(st, dt, vt, &key);
                    }
                }
                (toml::Value::Float(_), toml::Value::Integer(i)) => {
                    self.origins.insert(key.clone(), (self.origin_of)(&key));
                    dst.insert(k, toml::Value::Float(i as f64));
                }
                (d, v) if std::mem::discriminant(d) == std::mem::discriminant(&v) => {
                    self.origins.insert(key.clone(), (self.origin_of)(&key));
                    dst.insert(k, v);
                }
                (d, v) => {
                    let expected = format!("{} (like the default {})", type_name(d), show(d));
                    self.issue(key, &v, expected);
                }
            }
        }
    }

    fn issue(&mut self, key: String, v: &toml::Value, expected: String) {
        let origin = (self.origin_of)(&key);
        self.issues.push(ConfigIssue {
            key,
            value: show(v),
            expected,
            origin,
        });
    }
}

/// The origin of an issue found after merging, until [`ConfigLoader::build`] names it.
const UNKNOWN_ORIGIN: &str = "config";

/// The 1-based line of byte `at` in `text`.
fn line_of(text: &str, at: usize) -> usize {
    text.as_bytes()[..at.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The line of each `key = value` of a TOML text, by dotted key (`section.key`).
/// Enough for messages: keys inside inline tables are not listed.
fn key_lines(text: &str) -> HashMap<String, usize> {
    let mut lines = HashMap::new();
    let mut section = String::new();
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.starts_with('[') {
            let name = l.trim_start_matches('[').split(']').next().unwrap_or("");
            section = name.trim().to_string();
        } else if let Some((k, _)) = l.split_once('=').filter(|_| !l.starts_with('#')) {
            let k = k.trim().trim_matches('"');
            let key = if section.is_empty() {
                k.to_string()
            } else {
                format!("{section}.{k}")
            };
            lines.entry(key).or_insert(i + 1);
        }
    }
    lines
}

/// serde's message in the user's words: `unknown variant `x`, expected `a` or `b``
/// becomes `one of "a", "b"`; `expected u8` becomes a range.
fn plain_words(message: &str) -> String {
    let m = message.trim();
    if let Some((_, exp)) = m
        .split_once("unknown variant")
        .and_then(|(_, r)| r.split_once("expected "))
    {
        let names: Vec<String> = exp
            .split('`')
            .enumerate()
            .filter(|(i, _)| i % 2 == 1)
            .map(|(_, n)| format!("\"{n}\""))
            .collect();
        if !names.is_empty() {
            return format!("one of {}", names.join(", "));
        }
    }
    for (ty, range) in [
        ("u8", "a whole number in [0, 255]"),
        ("u16", "a whole number in [0, 65535]"),
        ("u32", "a whole number in [0, 4294967295]"),
        ("u64", "a whole number of at least 0"),
        ("usize", "a whole number of at least 0"),
        ("i32", "a whole number"),
        ("i64", "a whole number"),
        ("f32", "a number"),
        ("f64", "a number"),
        ("a boolean", "true or false"),
        ("a sequence", "an array"),
    ] {
        if m.ends_with(&format!("expected {ty}")) {
            return range.to_string();
        }
    }
    m.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `config/default.toml` is what the declarations write; `DTM_BLESS=1` rewrites it.
    #[test]
    fn default_toml_is_generated_from_the_declarations() {
        let generated = Config::default_toml();
        if std::env::var_os("DTM_BLESS").is_some() {
            let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/default.toml");
            std::fs::write(path, &generated).expect("write config/default.toml");
            return;
        }
        if generated != DEFAULT_TOML {
            let line = generated
                .lines()
                .zip(DEFAULT_TOML.lines())
                .position(|(a, b)| a != b)
                .unwrap_or(generated.lines().count().min(DEFAULT_TOML.lines().count()));
            panic!(
                "config/default.toml differs from the declarations at line {}; \
                 run `DTM_BLESS=1 cargo test --lib default_toml` to rewrite it",
                line + 1
            );
        }
    }

    /// Every word an enumeration parameter lists reads back (serde) as the variant that
    /// writes it, so the names declared by `param_choices!` are serde's.
    #[test]
    fn every_choice_reads_back_as_itself() {
        fn check<T: ParamValue + serde::de::DeserializeOwned>() {
            assert!(!T::choices().is_empty());
            for w in T::choices() {
                let v = T::deserialize(toml::Value::String(w.to_string()))
                    .unwrap_or_else(|e| panic!("{w}: {e}"));
                assert_eq!(v.to_toml(), format!("{w:?}"));
            }
        }
        check::<crate::runtime::LinkPolicy>();
        check::<crate::dtm::Measurement>();
        check::<crate::retarget::Transfer>();
        check::<crate::retarget::MotionModel>();
        check::<crate::retarget::SizeMeasure>();
        check::<crate::retarget::Smoothing>();
        check::<crate::warp::WarpMethod>();
        check::<crate::warp::RbfKernel>();
        check::<crate::warp::Outside>();
        check::<crate::media::MkvCodec>();
        check::<crate::media::BackgroundMode>();
        check::<crate::camera::VirtualFormat>();
    }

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

    #[test]
    fn every_problem_names_its_file_and_line_in_plain_words() {
        let mut l = ConfigLoader::new();
        l.add_str(
            "# a comment\n[retarget]\nmotion = \"meshy\"\n\n[dtm]\nlambda = -5\n[silhouette]\nopen_radius_px = -1\n",
            "my.toml",
        )
        .unwrap();
        l.add_set("warp.matte_soften_px=-3").unwrap();
        let ConfigError::Invalid(issues) = l.build().unwrap_err() else {
            panic!("expected Invalid")
        };
        let line = |k: &str| {
            let i = issues.iter().find(|i| i.key == k).expect(k);
            i.to_string()
        };
        let motion = line("retarget.motion");
        assert!(motion.starts_with("my.toml:3: "), "{motion}");
        assert!(
            motion.ends_with("expected one of \"mesh\", \"rigid_parts\""),
            "{motion}"
        );
        let lambda = line("dtm.lambda");
        assert!(lambda.starts_with("my.toml:6: "), "{lambda}");
        let open = line("silhouette.open_radius_px");
        assert!(open.starts_with("my.toml:8: "), "{open}");
        assert!(!open.contains("u32"), "{open}");
        assert!(line("warp.matte_soften_px").starts_with("--set: "));
    }

    #[test]
    fn a_syntax_error_names_its_line() {
        let mut l = ConfigLoader::new();
        let Err(ConfigError::Syntax { path, .. }) = l.add_str("[dtm]\nlambda = = 3\n", "s.toml")
        else {
            panic!("expected a syntax error")
        };
        assert_eq!(path, "s.toml:2");
    }
}
