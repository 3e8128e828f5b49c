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
