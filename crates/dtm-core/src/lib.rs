//! The algorithms of dtm-retarget (Lee & Jung, "Delaunay Triangles Model for
//! Image-Based Motion Retargeting"): geometry, segmentation (the background model),
//! the DTM and its tracking, retargeting onto the subject, and the texture mapping.
//!
//! Plain library code: no threads, no channels, no I/O, no FFmpeg, V4L2 or X11. The
//! application (`dtm-retarget`) wires these into a streaming pipeline.

pub mod config;
pub mod contour;
pub mod dtm;
pub mod geom;
pub mod retarget;
pub mod segment;
pub mod warp;
