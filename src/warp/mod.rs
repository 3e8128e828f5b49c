//! Backward radial-basis-function texture mapping (paper 4.2).
//! Plain library: no threads, no I/O.

use serde::{Deserialize, Serialize};

use crate::config::{Checker, Validate};

/// Parameters of the warp (`[warp]` in `config/default.toml`).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct WarpConfig {}

impl Validate for WarpConfig {
    fn validate(&self, _section: &str, _c: &mut Checker) {}
}
