//! The Delaunay Triangles Model (paper 2.2, 2.3, 3 and the graph of 4.1).
//! Plain library: no threads, no I/O.

use serde::{Deserialize, Serialize};

use crate::config::{Checker, Validate};

/// Parameters of the DTM stage (`[dtm]` in `config/default.toml`).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct DtmConfig {}

impl Validate for DtmConfig {
    fn validate(&self, _section: &str, _c: &mut Checker) {}
}
