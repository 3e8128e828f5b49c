//! Built without the `v4l2` feature: the same interface as [`super::v4l2`], and every
//! device refused with [`CameraError::NoV4l2`] (files standing in for cameras, and the
//! in-memory devices, work as ever).

use std::path::{Path, PathBuf};

use super::{CameraConfig, CameraError, CameraMode, CaptureDevice, DeviceInfo, OutputDevice};

/// No devices are listed without V4L2.
pub fn list_devices() -> Vec<DeviceInfo> {
    Vec::new()
}

/// A V4L2 camera; never opened in this build.
#[derive(Debug)]
pub struct V4l2Camera {
    path: PathBuf,
    mode: CameraMode,
}

impl V4l2Camera {
    /// Refuses `path`: this build has no V4L2.
    pub fn open(path: &Path, _cfg: &CameraConfig) -> Result<Self, CameraError> {
        Err(CameraError::NoV4l2(path.to_path_buf()))
    }
}

impl CaptureDevice for V4l2Camera {
    fn path(&self) -> &Path {
        &self.path
    }
    fn mode(&self) -> CameraMode {
        self.mode
    }
    fn next_buffer(&mut self, _buf: &mut Vec<u8>) -> Result<(), CameraError> {
        Err(CameraError::NoV4l2(self.path.clone()))
    }
}

/// A V4L2 output; never opened in this build.
#[derive(Debug)]
pub struct V4l2Output {
    path: PathBuf,
}

impl V4l2Output {
    /// Refuses `path`: this build has no V4L2.
    pub fn open(
        path: &Path,
        _fourcc: [u8; 4],
        _width: u32,
        _height: u32,
    ) -> Result<(Self, u32, u32), CameraError> {
        Err(CameraError::NoV4l2(path.to_path_buf()))
    }
}

impl OutputDevice for V4l2Output {
    fn path(&self) -> &Path {
        &self.path
    }
    fn write_frame(&mut self, _data: &[u8]) -> Result<(), CameraError> {
        Err(CameraError::NoV4l2(self.path.clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_device_is_refused_with_the_reason() {
        let p = Path::new("/dev/video0");
        let e = V4l2Camera::open(p, &CameraConfig::default()).unwrap_err();
        assert!(e.to_string().contains("without V4L2"), "{e}");
        assert!(V4l2Output::open(p, *b"YUYV", 640, 480).is_err());
        assert!(list_devices().is_empty());
    }
}
