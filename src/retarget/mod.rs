//! Correspondence with the subject and motion retargeting (paper 4.1).
//! Plain library: no threads, no I/O.

use serde::{Deserialize, Serialize};

use crate::config::{Checker, Validate};

/// Parameters of retargeting (`[retarget]` in `config/default.toml`).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RetargetConfig {}

impl Validate for RetargetConfig {
    fn validate(&self, _section: &str, _c: &mut Checker) {}
}
