//! A generic streaming runtime: stages on their own threads joined by bounded links,
//! per-stage metrics, end of stream, first-error shutdown. Knows nothing of video.

use serde::{Deserialize, Serialize};

use crate::config::{Checker, Validate};

/// What a link does when it is full.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LinkPolicy {
    /// Backpressure: the sender waits; no item is ever lost.
    #[default]
    Block,
    /// The oldest queued item is discarded (and counted) to make room.
    DropOldest,
}

/// Default link parameters (`[links]`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct LinksConfig {
    /// Capacity of each link, in frames.
    pub capacity_frames: usize,
    /// Policy when a link is full.
    pub policy: LinkPolicy,
}

impl Default for LinksConfig {
    fn default() -> Self {
        Self { capacity_frames: 4, policy: LinkPolicy::Block }
    }
}

impl Validate for LinksConfig {
    fn validate(&self, section: &str, c: &mut Checker) {
        c.range(&format!("{section}.capacity_frames"), self.capacity_frames, 1, 1024);
    }
}
