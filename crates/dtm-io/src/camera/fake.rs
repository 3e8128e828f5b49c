//! In-memory devices behind the same traits as the real ones, for tests and demos
//! without hardware: a camera that encodes generated frames as YUYV or MJPEG (with
//! padded rows and oversized buffers, as real drivers give), can be unplugged after a
//! number of frames, and a virtual camera that collects what it is sent.

use std::io;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use image::RgbImage;

use super::convert::rgb_to_yuyv_into;
use super::{
    negotiate, sleep_until, CameraConfig, CameraError, CameraMode, CaptureDevice, FormatInfo,
    OutputDevice, PixelFormat,
};

/// Generates the picture of frame `i`.
pub type FrameFn = Box<dyn FnMut(u64) -> RgbImage + Send>;

/// A camera made of a frame generator.
pub struct FakeCamera {
    path: PathBuf,
    mode: CameraMode,
    gen: FrameFn,
    n: u64,
    unplug_after: Option<u64>,
    pace: Option<(Instant, Duration)>,
    packed: Vec<u8>,
}

impl FakeCamera {
    /// A camera offering `offered`, negotiated with `cfg` like a real one.
    pub fn open(
        path: &str,
        offered: &[FormatInfo],
        cfg: &CameraConfig,
        gen: FrameFn,
    ) -> Result<Self, CameraError> {
        let path = PathBuf::from(path);
        let (format, width, height) = negotiate(&path, offered, cfg)?;
        Ok(Self {
            path,
            mode: CameraMode {
                format,
                width,
                height,
                // Rows padded to a multiple of 64 bytes, as some drivers do.
                stride: (width * 2).div_ceil(64) * 64,
                fps: cfg.fps,
            },
            gen,
            n: 0,
            unplug_after: None,
            pace: None,
            packed: Vec::new(),
        })
    }

    /// The camera disappears after `frames` frames (`ENODEV`, like an unplugged USB camera).
    pub fn unplug_after(mut self, frames: u64) -> Self {
        self.unplug_after = Some(frames);
        self
    }

    /// Delivers frames at the negotiated rate instead of as fast as asked.
    pub fn paced(mut self) -> Self {
        self.pace = Some((
            Instant::now(),
            Duration::from_secs_f64(1.0 / self.mode.fps.max(1.0)),
        ));
        self
    }
}

impl CaptureDevice for FakeCamera {
    fn path(&self) -> &Path {
        &self.path
    }

    fn mode(&self) -> CameraMode {
        self.mode
    }

    fn next_buffer(&mut self, buf: &mut Vec<u8>) -> Result<(), CameraError> {
        if self.unplug_after.is_some_and(|n| self.n >= n) {
            return Err(CameraError::Gone {
                path: self.path.clone(),
                source: io::Error::from_raw_os_error(19), // ENODEV
            });
        }
        if let Some((start, period)) = self.pace {
            sleep_until(start + period * (self.n as u32));
        }
        let img = (self.gen)(self.n);
        self.n += 1;
        buf.clear();
        match self.mode.format {
            PixelFormat::Yuyv => {
                rgb_to_yuyv_into(&img, &mut self.packed);
                let row = self.mode.width as usize * 2;
                let stride = self.mode.stride as usize;
                for y in 0..self.mode.height as usize {
                    buf.extend_from_slice(&self.packed[y * row..(y + 1) * row]);
                    buf.resize(buf.len() + stride - row, 0);
                }
            }
            PixelFormat::Mjpeg => {
                image::codecs::jpeg::JpegEncoder::new_with_quality(&mut *buf, 90)
                    .encode_image(&img)
                    .map_err(|e| CameraError::Gone {
                        path: self.path.clone(),
                        source: io::Error::other(e),
                    })?;
            }
        }
        Ok(())
    }
}

/// Frames a [`FakeOutput`] received.
pub type Received = Arc<Mutex<Vec<Vec<u8>>>>;

/// A virtual camera that keeps every frame it is sent.
pub struct FakeOutput {
    path: PathBuf,
    frames: Received,
    fail_after: Option<usize>,
}

impl FakeOutput {
    /// A new output and the handle to what it receives.
    pub fn new(path: &str) -> (Self, Received) {
        let frames = Received::default();
        (
            Self {
                path: PathBuf::from(path),
                frames: frames.clone(),
                fail_after: None,
            },
            frames,
        )
    }

    /// Writes fail after `n` frames (the device was removed).
    pub fn fail_after(mut self, n: usize) -> Self {
        self.fail_after = Some(n);
        self
    }
}

impl OutputDevice for FakeOutput {
    fn path(&self) -> &Path {
        &self.path
    }

    fn write_frame(&mut self, data: &[u8]) -> Result<(), CameraError> {
        let mut g = self.frames.lock().unwrap_or_else(|p| p.into_inner());
        if self.fail_after.is_some_and(|n| g.len() >= n) {
            return Err(CameraError::Gone {
                path: self.path.clone(),
                source: io::Error::from_raw_os_error(19),
            });
        }
        g.push(data.to_vec());
        Ok(())
    }
}

/// The formats a typical UVC webcam offers: YUYV up to 640×480 at 30 fps (and 1280×720
/// at 10), MJPEG up to 1280×720 at 30.
pub fn typical_webcam() -> Vec<FormatInfo> {
    use super::SizeInfo;
    let s = |width, height, fps: &[f64]| SizeInfo {
        width,
        height,
        fps: fps.to_vec(),
    };
    vec![
        FormatInfo {
            fourcc: "YUYV".into(),
            description: "YUYV 4:2:2".into(),
            sizes: vec![
                s(640, 480, &[30.0, 15.0]),
                s(320, 240, &[30.0]),
                s(1280, 720, &[10.0]),
            ],
        },
        FormatInfo {
            fourcc: "MJPG".into(),
            description: "Motion-JPEG".into(),
            sizes: vec![s(640, 480, &[30.0]), s(1280, 720, &[30.0])],
        },
    ]
}
