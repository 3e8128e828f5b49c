//! # dtm-retarget
//!
//! Image-based motion retargeting with the Delaunay Triangles Model (Lee & Jung): a
//! performer filmed by a static camera drives a still photograph of a subject.
//!
//! Layout (see `docs/ARCHITECTURE.md`):
//! - [`runtime`]: a generic streaming runtime — stages on threads, bounded links,
//!   metrics, shutdown. Knows nothing of video.
//! - [`media`]: sources (video files, image sequences) and sinks (encoders, PNG
//!   sequences) over FFmpeg.
//! - [`camera`]: V4L2 cameras, a file standing in for one, virtual cameras, behind
//!   thin device traits with in-memory fakes.
//! - [`segment`], [`dtm`], [`retarget`], [`warp`]: the paper's algorithm, one plain
//!   library per step — no threads, channels or I/O inside.
//! - [`scene`]: a synthetic scene renderer with ground truth, for the demo and tests.
//! - [`pipeline`]: assembles concrete stages from a pipeline description.
//! - [`config`]: layered, validated configuration.

pub mod config;
pub mod pipeline;

// The libraries under `crates/`, under the paths the application has always used: the
// algorithms, the ground-truth renderer, the streaming runtime, media and camera I/O.
pub use dtm_core::{contour, dtm, geom, retarget, segment, warp};
pub use dtm_io::{camera, media};
pub use dtm_runtime as runtime;
pub use dtm_scene as scene;
