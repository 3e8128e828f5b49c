//! The real hardware path: V4L2 capture devices and v4l2loopback outputs through the
//! `v4l` crate. Kept thin: everything it returns is handled by code tested without
//! hardware (see [`super::fake`]).
//!
//! This machine's CI cannot load kernel modules, so the manual check with a real camera
//! and a loopback device is listed in README ("Live: checking real hardware").

use std::io::{ErrorKind, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use v4l::buffer::Type;
use v4l::capability::Flags;
use v4l::frameinterval::FrameIntervalEnum;
use v4l::framesize::FrameSizeEnum;
use v4l::io::traits::CaptureStream;
use v4l::video::{Capture, Output};
use v4l::{Device, Format, FourCC};

use super::{
    negotiate, CameraConfig, CameraError, CameraMode, CaptureDevice, DeviceInfo, FormatInfo,
    OutputDevice, PixelFormat, SizeInfo,
};

/// Sizes listed for a stepwise (continuous) frame-size range.
const COMMON_SIZES: [(u32, u32); 6] = [
    (320, 240),
    (640, 480),
    (800, 600),
    (1280, 720),
    (1920, 1080),
    (3840, 2160),
];

fn open_device(path: &Path) -> Result<Device, CameraError> {
    if !path.exists() {
        return Err(CameraError::NoSuchDevice(path.to_path_buf()));
    }
    let dev = Device::with_path(path).map_err(|source| match source.kind() {
        ErrorKind::NotFound => CameraError::NoSuchDevice(path.to_path_buf()),
        _ => CameraError::Open {
            path: path.to_path_buf(),
            source,
        },
    })?;
    Ok(dev)
}

fn caps_of(path: &Path, dev: &Device) -> Result<v4l::Capabilities, CameraError> {
    dev.query_caps()
        .map_err(|_| CameraError::NotV4l2(path.to_path_buf()))
}

fn fourcc_str(f: FourCC) -> String {
    f.str().map(str::to_string).unwrap_or_else(|_| {
        f.repr
            .iter()
            .map(|&b| if b.is_ascii_graphic() { b as char } else { '?' })
            .collect()
    })
}

fn rates(dev: &Device, fourcc: FourCC, w: u32, h: u32) -> Vec<f64> {
    let mut v = Vec::new();
    for iv in Capture::enum_frameintervals(dev, fourcc, w, h).unwrap_or_default() {
        match iv.interval {
            FrameIntervalEnum::Discrete(f) if f.numerator > 0 => {
                v.push(f64::from(f.denominator) / f64::from(f.numerator));
            }
            FrameIntervalEnum::Stepwise(s) if s.min.numerator > 0 => {
                v.push(f64::from(s.min.denominator) / f64::from(s.min.numerator));
            }
            _ => {}
        }
    }
    v
}

fn capture_formats(dev: &Device) -> Vec<FormatInfo> {
    let mut out = Vec::new();
    for d in Capture::enum_formats(dev).unwrap_or_default() {
        let mut sizes = Vec::new();
        for fs in Capture::enum_framesizes(dev, d.fourcc).unwrap_or_default() {
            match fs.size {
                FrameSizeEnum::Discrete(s) => sizes.push((s.width, s.height)),
                FrameSizeEnum::Stepwise(s) => {
                    for (w, h) in COMMON_SIZES {
                        if (s.min_width..=s.max_width).contains(&w)
                            && (s.min_height..=s.max_height).contains(&h)
                        {
                            sizes.push((w, h));
                        }
                    }
                }
            }
        }
        out.push(FormatInfo {
            fourcc: fourcc_str(d.fourcc),
            description: d.description.clone(),
            sizes: sizes
                .into_iter()
                .map(|(width, height)| SizeInfo {
                    width,
                    height,
                    fps: rates(dev, d.fourcc, width, height),
                })
                .collect(),
        });
    }
    out
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Role {
    Capture,
    Output,
}

/// A device node must capture (a camera) or take video (a loopback device).
fn check_role(path: &Path, caps: Flags, role: Role) -> Result<(), CameraError> {
    match role {
        Role::Capture if !caps.contains(Flags::VIDEO_CAPTURE) => {
            Err(CameraError::NotCapture(path.to_path_buf()))
        }
        Role::Output if !caps.contains(Flags::VIDEO_OUTPUT) => {
            Err(CameraError::NotOutput(path.to_path_buf()))
        }
        _ => Ok(()),
    }
}

/// Lists the V4L2 devices (`/dev/video*`) with their capture formats, sizes and rates.
pub fn list_devices() -> Vec<DeviceInfo> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir("/dev")
        .map(|rd| {
            rd.filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("video"))
                })
                .collect()
        })
        .unwrap_or_default();
    paths.sort_by_key(|p| {
        let n = p.to_string_lossy();
        let digits: String = n.chars().filter(|c| c.is_ascii_digit()).collect();
        digits.parse::<u64>().unwrap_or(u64::MAX)
    });
    let mut out = Vec::new();
    for p in paths {
        let Ok(dev) = Device::with_path(&p) else {
            continue;
        };
        let Ok(caps) = dev.query_caps() else {
            continue;
        };
        let capture = caps.capabilities.contains(Flags::VIDEO_CAPTURE);
        let output = caps.capabilities.contains(Flags::VIDEO_OUTPUT);
        out.push(DeviceInfo {
            path: p.clone(),
            name: caps.card.clone(),
            driver: caps.driver.clone(),
            capture,
            output,
            formats: if capture {
                capture_formats(&dev)
            } else {
                Vec::new()
            },
        });
    }
    out
}

/// A V4L2 camera, opened and negotiated. Streaming starts at the first frame, in the
/// thread that reads it.
pub struct V4l2Camera {
    path: PathBuf,
    dev: Device,
    mode: CameraMode,
    buffers: u32,
    timeout: Duration,
    stream: Option<v4l::io::mmap::Stream<'static>>,
}

// SAFETY-free note: the mmap stream holds raw buffer mappings; it is created and used
// only by the thread that calls `next_buffer` (the source thread), never shared.
unsafe impl Send for V4l2Camera {}

impl V4l2Camera {
    /// Opens `path`, checks it is a capture device, negotiates a mode from `cfg` and
    /// keeps what the driver returns.
    pub fn open(path: &Path, cfg: &CameraConfig) -> Result<Self, CameraError> {
        let dev = open_device(path)?;
        let caps = caps_of(path, &dev)?;
        check_role(path, caps.capabilities, Role::Capture)?;
        let offered = capture_formats(&dev);
        let (fmt, w, h) = negotiate(path, &offered, cfg)?;
        let got = Capture::set_format(&dev, &Format::new(w, h, FourCC::new(&fmt.fourcc())))
            .map_err(|source| CameraError::Driver {
                path: path.to_path_buf(),
                what: format!(
                    "cannot set the format {}×{} {}",
                    w,
                    h,
                    String::from_utf8_lossy(&fmt.fourcc())
                ),
                source,
            })?;
        // The driver decides: use what it returned.
        let format = PixelFormat::from_fourcc(got.fourcc.repr).ok_or_else(|| {
            CameraError::NoSupportedFormat {
                path: path.to_path_buf(),
                offered: fourcc_str(got.fourcc),
            }
        })?;
        let fps = match Capture::set_params(
            &dev,
            &v4l::video::capture::Parameters::with_fps(cfg.fps.round().max(1.0) as u32),
        ) {
            Ok(p) if p.interval.numerator > 0 => {
                f64::from(p.interval.denominator) / f64::from(p.interval.numerator)
            }
            _ => cfg.fps,
        };
        let stride = if got.stride > 0 {
            got.stride
        } else {
            got.width * 2
        };
        Ok(Self {
            path: path.to_path_buf(),
            dev,
            mode: CameraMode {
                format,
                width: got.width,
                height: got.height,
                stride,
                fps,
            },
            buffers: cfg.buffers,
            timeout: Duration::from_millis(u64::from(cfg.timeout_ms)),
            stream: None,
        })
    }
}

impl CaptureDevice for V4l2Camera {
    fn path(&self) -> &Path {
        &self.path
    }

    fn mode(&self) -> CameraMode {
        self.mode
    }

    fn next_buffer(&mut self, buf: &mut Vec<u8>) -> Result<(), CameraError> {
        if self.stream.is_none() {
            let mut s =
                v4l::io::mmap::Stream::with_buffers(&self.dev, Type::VideoCapture, self.buffers)
                    .map_err(|source| CameraError::Driver {
                        path: self.path.clone(),
                        what: "cannot start streaming".into(),
                        source,
                    })?;
            s.set_timeout(self.timeout);
            self.stream = Some(s);
        }
        let stream = self.stream.as_mut().expect("just started");
        let (data, meta) = stream.next().map_err(|source| CameraError::Gone {
            path: self.path.clone(),
            source,
        })?;
        // The buffer is the whole mapping: only `bytesused` bytes are the frame.
        let used = (meta.bytesused as usize).min(data.len());
        buf.clear();
        buf.extend_from_slice(&data[..used]);
        Ok(())
    }
}

/// A v4l2loopback device fed with frames (`--virtual-camera`).
pub struct V4l2Output {
    path: PathBuf,
    dev: Device,
}

impl V4l2Output {
    /// Opens `path` as a video output and sets `fourcc` at `width × height`; returns the
    /// device and the size the driver accepted.
    pub fn open(
        path: &Path,
        fourcc: [u8; 4],
        width: u32,
        height: u32,
    ) -> Result<(Self, u32, u32), CameraError> {
        let dev = open_device(path)?;
        let caps = caps_of(path, &dev)?;
        check_role(path, caps.capabilities, Role::Output)?;
        let got = Output::set_format(&dev, &Format::new(width, height, FourCC::new(&fourcc)))
            .map_err(|source| CameraError::Driver {
                path: path.to_path_buf(),
                what: format!(
                    "cannot set the output format {width}×{height} {}",
                    String::from_utf8_lossy(&fourcc)
                ),
                source,
            })?;
        Ok((
            Self {
                path: path.to_path_buf(),
                dev,
            },
            got.width,
            got.height,
        ))
    }
}

impl OutputDevice for V4l2Output {
    fn path(&self) -> &Path {
        &self.path
    }

    fn write_frame(&mut self, data: &[u8]) -> Result<(), CameraError> {
        // v4l2loopback takes whole frames through write(2), as FFmpeg's v4l2 output does.
        self.dev
            .write_all(data)
            .map_err(|source| CameraError::Gone {
                path: self.path.clone(),
                source,
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_device_is_named() {
        let e = V4l2Camera::open(Path::new("/dev/video-none-99"), &CameraConfig::default())
            .err()
            .expect("no such device");
        assert!(matches!(e, CameraError::NoSuchDevice(_)), "{e}");
        assert_eq!(e.to_string(), "/dev/video-none-99: no such device");
    }

    #[test]
    fn a_file_that_is_not_a_v4l2_device_is_refused() {
        // /dev/null opens but answers no V4L2 ioctl.
        let e = V4l2Camera::open(Path::new("/dev/null"), &CameraConfig::default())
            .err()
            .expect("not V4L2");
        assert!(matches!(e, CameraError::NotV4l2(_)), "{e}");
        let e = V4l2Output::open(Path::new("/dev/null"), *b"YUYV", 64, 64)
            .err()
            .expect("not V4L2");
        assert!(matches!(e, CameraError::NotV4l2(_)), "{e}");
    }

    #[test]
    fn a_node_without_the_right_capability_is_refused() {
        let p = Path::new("/dev/video1");
        // A UVC camera's metadata node: streaming, but no video capture.
        let meta = Flags::META_CAPTURE | Flags::STREAMING;
        let e = check_role(p, meta, Role::Capture).unwrap_err();
        assert_eq!(
            e.to_string(),
            "/dev/video1: not a video capture device (use a camera, not an output or metadata node)"
        );
        let cam = Flags::VIDEO_CAPTURE | Flags::STREAMING;
        assert!(check_role(p, cam, Role::Capture).is_ok());
        let e = check_role(p, cam, Role::Output).unwrap_err();
        assert!(e.to_string().contains("not a video output device"), "{e}");
        assert!(check_role(p, Flags::VIDEO_OUTPUT, Role::Output).is_ok());
    }

    #[test]
    fn listing_devices_never_fails() {
        // No camera on CI machines: the list is empty there, and must not panic.
        let _ = list_devices();
    }
}
