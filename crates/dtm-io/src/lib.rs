//! Media I/O of dtm-retarget: frame sources and writers over FFmpeg (video files) and
//! PNG sequences, staged outputs that never overwrite an input, and live cameras (V4L2
//! capture, v4l2loopback output, in-memory fakes for tests).

pub mod camera;
pub mod media;
