//! Validation of config sections: every problem collected, each naming its key, value
//! and what is expected. Each section's `FooConfig` lives in its own module and
//! implements [`Validate`]; the application merges the layers and reports.

use std::fmt;

/// One problem found in a configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigIssue {
    /// Dotted key, e.g. `background.learning_rate`.
    pub key: String,
    /// The offending value as written (or a short description).
    pub value: String,
    /// What was expected instead.
    pub expected: String,
    /// Where the value came from (a file name, `--set`, or `default`).
    pub origin: String,
}

impl fmt::Display for ConfigIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: {} = {}: expected {}",
            self.origin, self.key, self.value, self.expected
        )
    }
}

/// Collects range and value problems while validating config structs.
#[derive(Debug, Default)]
pub struct Checker {
    issues: Vec<ConfigIssue>,
}

impl Checker {
    /// A new, empty checker.
    pub fn new() -> Self {
        Self::default()
    }

    /// Records a problem.
    pub fn issue(&mut self, key: &str, value: impl fmt::Display, expected: impl fmt::Display) {
        self.issues.push(ConfigIssue {
            key: key.to_string(),
            value: value.to_string(),
            expected: expected.to_string(),
            origin: "config".into(),
        });
    }

    /// Checks `lo <= value <= hi` (also rejects NaN).
    pub fn range<T: PartialOrd + fmt::Display + Copy>(
        &mut self,
        key: &str,
        value: T,
        lo: T,
        hi: T,
    ) {
        if !(value >= lo && value <= hi) {
            self.issue(key, value, format!("a value in [{lo}, {hi}]"));
        }
    }

    /// Checks that `value` is one of `allowed`.
    pub fn one_of(&mut self, key: &str, value: &str, allowed: &[&str]) {
        if !allowed.contains(&value) {
            self.issue(key, format!("{value:?}"), format!("one of {allowed:?}"));
        }
    }

    /// The problems found so far.
    pub fn issues(&self) -> &[ConfigIssue] {
        &self.issues
    }

    /// Consumes the checker.
    pub fn into_issues(self) -> Vec<ConfigIssue> {
        self.issues
    }
}

/// Implemented by every config section: report every out-of-range value.
pub trait Validate {
    /// Adds a problem to `c` for every bad value; `section` prefixes the keys.
    fn validate(&self, section: &str, c: &mut Checker);
}

/// A value a parameter can hold, as it is written in a TOML file.
pub trait ParamValue {
    /// The value in TOML syntax.
    fn to_toml(&self) -> String;
    /// The words an enumeration accepts (empty for anything else).
    fn choices() -> &'static [&'static str] {
        &[]
    }
}

macro_rules! display_param {
    ($($t:ty),*) => {$(
        impl ParamValue for $t {
            fn to_toml(&self) -> String {
                self.to_string()
            }
        }
    )*};
}
display_param!(u8, u32, u64, usize, bool);

impl ParamValue for f64 {
    fn to_toml(&self) -> String {
        // Debug keeps a decimal point or an exponent (`30.0`, `1e-6`): a TOML float.
        format!("{self:?}")
    }
}

impl ParamValue for String {
    fn to_toml(&self) -> String {
        format!("{self:?}")
    }
}

impl<T: ParamValue> ParamValue for Vec<T> {
    fn to_toml(&self) -> String {
        self.as_slice().to_toml()
    }
}

impl<T: ParamValue, const N: usize> ParamValue for [T; N] {
    fn to_toml(&self) -> String {
        self.as_slice().to_toml()
    }
}

impl<T: ParamValue> ParamValue for [T] {
    fn to_toml(&self) -> String {
        let items: Vec<String> = self.iter().map(ParamValue::to_toml).collect();
        format!("[{}]", items.join(", "))
    }
}

/// A config section whose parameters were declared with [`params!`]: it can write
/// itself, documented, as `config/default.toml` shows it.
pub trait Documented: Default {
    /// Appends `[section]`, the section's doc and every key with its doc, unit, range
    /// and default value to `out`.
    fn write_toml(section: &str, out: &mut String);
}

/// Appends `doc` (one `///` line each) as TOML comment lines.
#[doc(hidden)]
pub fn write_doc_lines(out: &mut String, doc: &[&str]) {
    for line in doc {
        out.push('#');
        out.push_str(line.trim_end());
        out.push('\n');
    }
}

/// The "Unit: …. Range: …." comment line of a parameter (nothing when it has neither).
#[doc(hidden)]
pub fn write_unit_range(out: &mut String, unit: &str, range: Option<String>) {
    let mut parts = Vec::new();
    if !unit.is_empty() {
        parts.push(format!("Unit: {unit}."));
    }
    if let Some(r) = range {
        parts.push(format!("Range: {r}."));
    }
    if !parts.is_empty() {
        out.push_str("# ");
        out.push_str(&parts.join(" "));
        out.push('\n');
    }
}

/// The words as `"a" | "b" | "c"`.
#[doc(hidden)]
pub fn choice_text(words: &[&str]) -> String {
    let quoted: Vec<String> = words.iter().map(|w| format!("{w:?}")).collect();
    quoted.join(" | ")
}

/// Declares the words of an enumeration parameter once: its TOML value and the list
/// shown as its range. The names must be serde's (a test of the application checks
/// that each one reads back as the variant that writes it).
///
/// ```
/// # use serde::{Deserialize, Serialize};
/// #[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
/// #[serde(rename_all = "snake_case")]
/// pub enum Fill { Clamp, Transparent }
/// dtm_core::param_choices!(Fill { Clamp => "clamp", Transparent => "transparent" });
/// use dtm_core::config::ParamValue;
/// assert_eq!(Fill::Transparent.to_toml(), "\"transparent\"");
/// assert_eq!(Fill::choices(), &["clamp", "transparent"]);
/// ```
#[macro_export]
macro_rules! param_choices {
    ($e:ident { $($v:ident => $name:literal),+ $(,)? }) => {
        impl $crate::config::ParamValue for $e {
            fn to_toml(&self) -> String {
                match self {
                    $($e::$v => format!("{:?}", $name),)+
                }
            }
            fn choices() -> &'static [&'static str] {
                &[$($name),+]
            }
        }
    };
}

/// Declares a config section once: each parameter's name, type, default, unit, range
/// and doc. From it come the struct (serde, `deny_unknown_fields`, missing keys take
/// their defaults), `Default`, [`Validate`] (every value out of its range reported) and
/// [`Documented`] (the section as `config/default.toml` writes it).
///
/// Each parameter is `name: Type = default; "unit"; (check)` after its doc, where the
/// unit may be `""` and the check is `(range LO, HI)` (inclusive), `(choice)` (an
/// enumeration with [`param_choices!`]: serde rejects other words), `(one_of "a", "b")`
/// (a string among these), `(one_of_list LIST)` (the same with a `&[&str]`) or `(any)`. `also f;` after the fields adds checks across
/// fields: `fn f(&Self, section: &str, &mut Checker)`.
///
/// ```
/// dtm_core::params! {
///     /// A demo section.
///     pub struct DemoConfig {
///         /// Frames learnt first.
///         learn_frames: u32 = 30; "frames"; (range 1, 1000);
///         /// The codec.
///         codec: String = "h264".into(); ""; (one_of "h264", "ffv1");
///     }
/// }
/// use dtm_core::config::{Checker, Documented, Validate};
/// let mut c = Checker::new();
/// DemoConfig { learn_frames: 0, codec: "x".into() }.validate("demo", &mut c);
/// assert_eq!(c.issues().len(), 2);
/// let mut toml = String::new();
/// DemoConfig::write_toml("demo", &mut toml);
/// assert!(toml.contains("# Unit: frames. Range: [1, 1000].\nlearn_frames = 30\n"));
/// ```
#[macro_export]
macro_rules! params {
    (
        $(#[doc = $sdoc:literal])*
        pub struct $s:ident {
            $(
                $(#[doc = $doc:literal])*
                $field:ident : $ty:ty = $default:expr ; $unit:literal ; $check:tt ;
            )*
        }
        $(also $also:path ;)?
    ) => {
        $(#[doc = $sdoc])*
        #[derive(Clone, Debug, PartialEq, ::serde::Serialize, ::serde::Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $s {
            $(
                $(#[doc = $doc])*
                pub $field: $ty,
            )*
        }

        impl Default for $s {
            fn default() -> Self {
                Self { $($field: $default,)* }
            }
        }

        impl $crate::config::Validate for $s {
            fn validate(&self, section: &str, c: &mut $crate::config::Checker) {
                $(
                    $crate::params!(@check c, &format!("{section}.{}", stringify!($field)),
                        &self.$field, $ty, $check);
                )*
                $($also(self, section, c);)?
            }
        }

        impl $crate::config::Documented for $s {
            fn write_toml(section: &str, out: &mut String) {
                let d = Self::default();
                out.push_str(&format!("[{section}]\n"));
                $crate::config::write_doc_lines(out, &[$($sdoc),*]);
                out.push('\n');
                $(
                    $crate::config::write_doc_lines(out, &[$($doc),*]);
                    $crate::config::write_unit_range(out, $unit,
                        $crate::params!(@range $ty, $check));
                    out.push_str(&format!("{} = {}\n", stringify!($field),
                        $crate::config::ParamValue::to_toml(&d.$field)));
                )*
            }
        }
    };
    (@check $c:ident, $key:expr, $v:expr, $ty:ty, (range $lo:expr, $hi:expr)) => {
        $c.range($key, *$v, $lo, $hi)
    };
    (@check $c:ident, $key:expr, $v:expr, $ty:ty, (one_of $($w:literal),+)) => {
        $c.one_of($key, $v, &[$($w),+])
    };
    (@check $c:ident, $key:expr, $v:expr, $ty:ty, (one_of_list $list:expr)) => {
        $c.one_of($key, $v, $list)
    };
    (@check $c:ident, $key:expr, $v:expr, $ty:ty, (choice)) => {{
        // An enumeration: serde has already refused any other word.
        let _ = $v;
    }};
    (@check $c:ident, $key:expr, $v:expr, $ty:ty, (any)) => {{
        let _ = $v;
    }};
    (@range $ty:ty, (range $lo:expr, $hi:expr)) => {
        Some(format!("[{}, {}]", $lo, $hi))
    };
    (@range $ty:ty, (one_of $($w:literal),+)) => {
        Some($crate::config::choice_text(&[$($w),+]))
    };
    (@range $ty:ty, (one_of_list $list:expr)) => {
        Some($crate::config::choice_text($list))
    };
    (@range $ty:ty, (choice)) => {
        Some($crate::config::choice_text(<$ty as $crate::config::ParamValue>::choices()))
    };
    (@range $ty:ty, (any)) => {
        None::<String>
    };
}
