//! Live inputs and outputs: V4L2 cameras, a file standing in for a camera (paced at
//! its own rate, optionally looped), and virtual cameras (v4l2loopback).
//!
//! The hardware sits behind two thin traits, [`CaptureDevice`] and [`OutputDevice`]:
//! [`v4l2`] implements them with the `v4l` crate, [`fake`] implements them in memory for
//! the tests. Everything around them (format negotiation, pixel conversion, timing,
//! errors) is shared and tested without hardware.

pub mod convert;
pub mod fake;
mod paced;
#[cfg(feature = "v4l2")]
pub mod v4l2;
#[cfg(not(feature = "v4l2"))]
#[path = "no_v4l2.rs"]
pub mod v4l2;
mod vcam;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use image::RgbImage;
use serde::Serialize;

use crate::media::{FrameSource, MediaError, Rational, StreamInfo, Timing};

pub use paced::PacedSource;
pub use vcam::{VirtualCamera, VirtualFormat};

dtm_core::params! {
    /// Camera capture (`live --device /dev/videoN`): what to ask a V4L2 camera for; the
    /// driver decides and what it returns is used.
    pub struct CameraConfig {
        /// Requested width.
        width_px: u32 = 640; "pixels"; (range 16, 7680);
        /// Requested height.
        height_px: u32 = 480; "pixels"; (range 16, 4320);
        /// Requested frame rate.
        fps: f64 = 30.0; "frames/s"; (range 1.0, 240.0);
        /// Pixel format: "auto" (MJPEG for 640×480 and larger at 30 fps or more, else
        /// YUYV), "mjpeg" or "yuyv".
        format: String = "auto".into(); ""; (one_of "auto", "mjpeg", "yuyv");
        /// Driver buffers.
        buffers: u32 = 4; "buffers"; (range 2, 32);
        /// No frame for this long means the camera is gone (unplugged).
        timeout_ms: u32 = 2000; "milliseconds"; (range 100, 60000);
    }
}

/// The pixel formats this program reads from cameras.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum PixelFormat {
    /// Packed 4:2:2 `Y0 U Y1 V`.
    Yuyv,
    /// Motion JPEG: one JPEG image per buffer.
    Mjpeg,
}

impl PixelFormat {
    /// The V4L2 four-character code.
    pub fn fourcc(self) -> [u8; 4] {
        match self {
            PixelFormat::Yuyv => *b"YUYV",
            PixelFormat::Mjpeg => *b"MJPG",
        }
    }
    /// From a four-character code.
    pub fn from_fourcc(f: [u8; 4]) -> Option<Self> {
        match &f {
            b"YUYV" => Some(PixelFormat::Yuyv),
            b"MJPG" | b"JPEG" => Some(PixelFormat::Mjpeg),
            _ => None,
        }
    }
}

/// One frame size a device offers, with its frame rates.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SizeInfo {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Frame rates offered at this size (frames/s); empty when the driver does not say.
    pub fps: Vec<f64>,
}

/// One pixel format a device offers.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FormatInfo {
    /// Four-character code, e.g. `YUYV`.
    pub fourcc: String,
    /// The driver's description.
    pub description: String,
    /// The sizes offered (discrete sizes; a stepwise range is listed by its common sizes).
    pub sizes: Vec<SizeInfo>,
}

/// What `dtm-retarget devices` lists for one device.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DeviceInfo {
    /// `/dev/videoN`.
    pub path: PathBuf,
    /// The card's name.
    pub name: String,
    /// The driver.
    pub driver: String,
    /// Whether it captures video.
    pub capture: bool,
    /// Whether it takes video (a v4l2loopback device).
    pub output: bool,
    /// Capture formats.
    pub formats: Vec<FormatInfo>,
}

/// The mode a camera actually runs in (what the driver returned).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraMode {
    /// Pixel format.
    pub format: PixelFormat,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Bytes per row (YUYV), as the driver reports it.
    pub stride: u32,
    /// Frame rate.
    pub fps: f64,
}

/// Errors of cameras and virtual cameras.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// The device node does not exist.
    #[error("{0}: no such device")]
    NoSuchDevice(PathBuf),
    /// The device cannot be opened.
    #[error("{path}: cannot open the device")]
    Open {
        /// The device.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a V4L2 device.
    #[error("{0}: not a V4L2 video device")]
    NotV4l2(PathBuf),
    /// This build has no V4L2 (the `v4l2` feature is off).
    #[error("{0}: this dtm-retarget was built without V4L2 (the `v4l2` feature); cameras and virtual cameras are unavailable")]
    NoV4l2(PathBuf),
    /// The device cannot capture video.
    #[error("{0}: not a video capture device (use a camera, not an output or metadata node)")]
    NotCapture(PathBuf),
    /// The device cannot take video (virtual camera).
    #[error("{0}: not a video output device (create one with v4l2loopback, see README)")]
    NotOutput(PathBuf),
    /// No format this program reads.
    #[error("{path}: no supported pixel format (this program reads MJPEG and YUYV; the device offers {offered})")]
    NoSupportedFormat {
        /// The device.
        path: PathBuf,
        /// What it offers.
        offered: String,
    },
    /// The driver refused a request.
    #[error("{path}: {what}")]
    Driver {
        /// The device.
        path: PathBuf,
        /// What was being done.
        what: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The camera stopped delivering frames (unplugged, or the driver failed).
    #[error("{path}: the camera stopped delivering frames (unplugged?)")]
    Gone {
        /// The device.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A captured buffer could not be converted.
    #[error("{path}: bad frame from the camera")]
    Frame {
        /// The device.
        path: PathBuf,
        /// The cause.
        #[source]
        source: convert::ConvertError,
    },
}

/// A capture device: the thin interface in front of the hardware.
pub trait CaptureDevice: Send {
    /// The device's path, for messages.
    fn path(&self) -> &Path;
    /// The negotiated mode.
    fn mode(&self) -> CameraMode;
    /// Waits for the next frame and copies its bytes (sliced to `bytesused`) into `buf`.
    fn next_buffer(&mut self, buf: &mut Vec<u8>) -> Result<(), CameraError>;
}

/// A virtual-camera (video output) device.
pub trait OutputDevice: Send {
    /// The device's path, for messages.
    fn path(&self) -> &Path;
    /// Writes one frame of the negotiated format.
    fn write_frame(&mut self, data: &[u8]) -> Result<(), CameraError>;
}

/// Chooses a pixel format and size among what a device offers: the size nearest to the
/// requested one; MJPEG for 640×480 and larger at 30 fps and more when `format` is
/// "auto" (it needs far less USB bandwidth), else YUYV; the other one when the
/// preferred one is missing.
pub fn negotiate(
    path: &Path,
    offered: &[FormatInfo],
    cfg: &CameraConfig,
) -> Result<(PixelFormat, u32, u32), CameraError> {
    let usable: Vec<(PixelFormat, &FormatInfo)> = offered
        .iter()
        .filter_map(|f| {
            let b = f.fourcc.as_bytes();
            let cc = [
                *b.first()?,
                *b.get(1)?,
                *b.get(2)?,
                *b.get(3).unwrap_or(&b' '),
            ];
            PixelFormat::from_fourcc(cc).map(|p| (p, f))
        })
        .collect();
    if usable.is_empty() {
        let offered = if offered.is_empty() {
            "nothing".to_string()
        } else {
            offered
                .iter()
                .map(|f| f.fourcc.trim().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        return Err(CameraError::NoSupportedFormat {
            path: path.to_path_buf(),
            offered,
        });
    }
    let big = cfg.width_px * cfg.height_px >= 640 * 480 && cfg.fps >= 29.0;
    let order: [PixelFormat; 2] = match cfg.format.as_str() {
        "mjpeg" => [PixelFormat::Mjpeg, PixelFormat::Yuyv],
        "yuyv" => [PixelFormat::Yuyv, PixelFormat::Mjpeg],
        _ if big => [PixelFormat::Mjpeg, PixelFormat::Yuyv],
        _ => [PixelFormat::Yuyv, PixelFormat::Mjpeg],
    };
    let want = (i64::from(cfg.width_px), i64::from(cfg.height_px));
    let dist =
        |s: &SizeInfo| (i64::from(s.width) - want.0).abs() + (i64::from(s.height) - want.1).abs();
    // A format that offers the requested rate at a near size wins over one that does not.
    let has_rate = |s: &SizeInfo| s.fps.is_empty() || s.fps.iter().any(|&f| f >= cfg.fps - 0.5);
    for pass in 0..2 {
        for fmt in order {
            let Some((_, info)) = usable.iter().find(|(p, _)| *p == fmt) else {
                continue;
            };
            let best = info
                .sizes
                .iter()
                .filter(|s| pass == 1 || has_rate(s))
                .min_by_key(|s| dist(s));
            match best {
                Some(s) if pass == 1 || dist(s) == 0 => return Ok((fmt, s.width, s.height)),
                None if info.sizes.is_empty() => {
                    return Ok((fmt, cfg.width_px, cfg.height_px));
                }
                _ => {}
            }
        }
    }
    let (fmt, _) = usable[0];
    Ok((fmt, cfg.width_px, cfg.height_px))
}

/// A camera as a frame source: converts each buffer to RGB and stamps it with the
/// time it was dequeued (microseconds since the first frame).
pub struct CameraSource {
    dev: Box<dyn CaptureDevice>,
    info: StreamInfo,
    mode: CameraMode,
    buf: Vec<u8>,
    start: Option<Instant>,
    index: u64,
    bad: u64,
    captured: Option<Instant>,
    waited: Duration,
}

/// Time base of camera timestamps: microseconds.
pub const CAMERA_TIME_BASE: Rational = Rational::new(1, 1_000_000);

impl CameraSource {
    /// Wraps an opened device.
    pub fn new(dev: Box<dyn CaptureDevice>) -> Self {
        let mode = dev.mode();
        let fps_milli = (mode.fps * 1000.0).round().max(1.0) as i32;
        Self {
            info: StreamInfo {
                width: mode.width,
                height: mode.height,
                time_base: CAMERA_TIME_BASE,
                frame_rate: Rational::new(fps_milli, 1000),
                frames: None,
            },
            dev,
            mode,
            buf: Vec::new(),
            start: None,
            index: 0,
            bad: 0,
            captured: None,
            waited: Duration::ZERO,
        }
    }

    /// The negotiated mode.
    pub fn mode(&self) -> CameraMode {
        self.mode
    }
}

impl FrameSource for CameraSource {
    fn info(&self) -> &StreamInfo {
        &self.info
    }

    fn next_frame(&mut self) -> Result<Option<(Timing, RgbImage)>, MediaError> {
        let period_us = (1e6 / self.mode.fps.max(1.0)).round() as i64;
        self.waited = Duration::ZERO;
        loop {
            let t0 = Instant::now();
            self.dev
                .next_buffer(&mut self.buf)
                .map_err(MediaError::Camera)?;
            let now = Instant::now();
            // Waiting for the camera is not processing.
            self.waited += now - t0;
            self.captured = Some(now);
            let start = *self.start.get_or_insert(now);
            let mut img = RgbImage::new(self.mode.width, self.mode.height);
            let r = match self.mode.format {
                PixelFormat::Yuyv => {
                    convert::yuyv_to_rgb_into(&self.buf, self.mode.stride as usize, &mut img)
                }
                PixelFormat::Mjpeg => {
                    convert::ensure_huffman_tables(&mut self.buf);
                    convert::mjpeg_to_rgb_into(&self.buf, &mut img)
                }
            };
            match r {
                Ok(()) => {
                    let t = Timing {
                        index: self.index,
                        pts: now.duration_since(start).as_micros() as i64,
                        duration: period_us,
                        time_base: CAMERA_TIME_BASE,
                    };
                    self.index += 1;
                    return Ok(Some((t, img)));
                }
                // A torn or empty MJPEG buffer happens on real cameras: skip and count it,
                // unless nothing but bad frames arrive.
                Err(e) => {
                    self.bad += 1;
                    if self.index == 0 && self.bad >= 30 {
                        return Err(MediaError::Camera(CameraError::Frame {
                            path: self.dev.path().to_path_buf(),
                            source: e,
                        }));
                    }
                }
            }
        }
    }

    fn skipped(&self) -> u64 {
        self.bad
    }

    fn captured_at(&self) -> Option<Instant> {
        self.captured
    }

    fn waited(&self) -> Duration {
        self.waited
    }
}

/// Whether `--device` names a V4L2 device (a character device, or a path under
/// `/dev/`) rather than a file standing in for one.
pub fn is_device_path(p: &str) -> bool {
    use std::os::unix::fs::FileTypeExt;
    if p.starts_with("/dev/") {
        return true;
    }
    std::fs::metadata(p).is_ok_and(|m| m.file_type().is_char_device())
}

/// Opens `--device`: a V4L2 camera, or a file standing in for one (`realtime`: paced at
/// the file's rate; `looped`: repeated).
pub fn open_live_source(
    device: &str,
    cam: &CameraConfig,
    input: &crate::media::InputConfig,
    realtime: bool,
    looped: bool,
) -> Result<Box<dyn FrameSource>, MediaError> {
    if is_device_path(device) {
        let dev = v4l2::V4l2Camera::open(Path::new(device), cam).map_err(MediaError::Camera)?;
        Ok(Box::new(CameraSource::new(Box::new(dev))))
    } else {
        Ok(Box::new(PacedSource::open(
            device, input, realtime, looped,
        )?))
    }
}

/// Sleeps until `due`, in short steps (so that a long wait stays responsive).
pub(crate) fn sleep_until(due: Instant) {
    loop {
        let now = Instant::now();
        if now >= due {
            return;
        }
        std::thread::sleep((due - now).min(Duration::from_millis(50)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fmt(cc: &str, sizes: &[(u32, u32, &[f64])]) -> FormatInfo {
        FormatInfo {
            fourcc: cc.into(),
            description: cc.into(),
            sizes: sizes
                .iter()
                .map(|&(width, height, fps)| SizeInfo {
                    width,
                    height,
                    fps: fps.to_vec(),
                })
                .collect(),
        }
    }

    #[test]
    fn prefers_mjpeg_for_vga_at_30_fps_and_yuyv_for_small() {
        let offered = vec![
            fmt("YUYV", &[(640, 480, &[30.0, 15.0]), (320, 240, &[30.0])]),
            fmt("MJPG", &[(640, 480, &[30.0]), (1280, 720, &[30.0])]),
        ];
        let p = Path::new("/dev/video0");
        let cfg = CameraConfig::default();
        assert_eq!(
            negotiate(p, &offered, &cfg).unwrap(),
            (PixelFormat::Mjpeg, 640, 480)
        );
        let small = CameraConfig {
            width_px: 320,
            height_px: 240,
            ..cfg.clone()
        };
        assert_eq!(
            negotiate(p, &offered, &small).unwrap(),
            (PixelFormat::Yuyv, 320, 240)
        );
        let forced = CameraConfig {
            format: "yuyv".into(),
            ..cfg.clone()
        };
        assert_eq!(
            negotiate(p, &offered, &forced).unwrap(),
            (PixelFormat::Yuyv, 640, 480)
        );
        // 1280×720 only in MJPEG, even when YUYV is asked for.
        let hd = CameraConfig {
            width_px: 1280,
            height_px: 720,
            format: "yuyv".into(),
            ..cfg
        };
        assert_eq!(
            negotiate(p, &offered, &hd).unwrap(),
            (PixelFormat::Mjpeg, 1280, 720)
        );
    }

    #[test]
    fn falls_back_to_what_exists_and_the_nearest_size() {
        let p = Path::new("/dev/video0");
        let only_yuyv = vec![fmt("YUYV", &[(800, 600, &[20.0]), (160, 120, &[30.0])])];
        assert_eq!(
            negotiate(p, &only_yuyv, &CameraConfig::default()).unwrap(),
            (PixelFormat::Yuyv, 800, 600)
        );
    }

    #[test]
    fn no_supported_format_names_what_is_offered() {
        let p = Path::new("/dev/video3");
        let offered = vec![fmt("NV12", &[(640, 480, &[30.0])]), fmt("RGB3", &[])];
        let e = negotiate(p, &offered, &CameraConfig::default()).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("/dev/video3") && msg.contains("NV12, RGB3"),
            "{msg}"
        );
        let e = negotiate(p, &[], &CameraConfig::default()).unwrap_err();
        assert!(e.to_string().contains("offers nothing"), "{e}");
    }
}
