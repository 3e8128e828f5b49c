//! A virtual camera: the animated subject written to a v4l2loopback device as YUYV or
//! YU12, so that video-call applications can pick it as a webcam.

use std::path::Path;

use image::{RgbImage, RgbaImage};
use serde::{Deserialize, Serialize};

use super::convert::{rgb_to_yu12_into, rgb_to_yuyv_into, rgba_to_rgb_into};
use super::v4l2::V4l2Output;
use super::{CameraError, OutputDevice};

/// The pixel format sent to a virtual camera.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VirtualFormat {
    /// Packed 4:2:2 (what most applications read best).
    Yuyv,
    /// Planar 4:2:0 (I420).
    Yu12,
}

dtm_core::param_choices!(VirtualFormat { Yuyv => "yuyv", Yu12 => "yu12" });

impl VirtualFormat {
    /// The V4L2 four-character code.
    pub fn fourcc(self) -> [u8; 4] {
        match self {
            VirtualFormat::Yuyv => *b"YUYV",
            VirtualFormat::Yu12 => *b"YU12",
        }
    }
}

/// Converts frames and writes them to an [`OutputDevice`].
pub struct VirtualCamera {
    dev: Box<dyn OutputDevice>,
    format: VirtualFormat,
    width: u32,
    height: u32,
    rgb: RgbImage,
    scaled: RgbImage,
    packed: Vec<u8>,
}

impl VirtualCamera {
    /// Opens a v4l2loopback device for frames of `width × height` (padded to even sizes).
    pub fn open(
        path: &Path,
        format: VirtualFormat,
        width: u32,
        height: u32,
    ) -> Result<Self, CameraError> {
        let (w, h) = (width + width % 2, height + height % 2);
        let (dev, gw, gh) = V4l2Output::open(path, format.fourcc(), w, h)?;
        Ok(Self::new(Box::new(dev), format, gw, gh))
    }

    /// Wraps any output device that takes `width × height` frames of `format`.
    pub fn new(dev: Box<dyn OutputDevice>, format: VirtualFormat, width: u32, height: u32) -> Self {
        Self {
            dev,
            format,
            width,
            height,
            rgb: RgbImage::new(0, 0),
            scaled: RgbImage::new(0, 0),
            packed: Vec::new(),
        }
    }

    /// Converts and writes one frame (alpha dropped; odd sizes padded; another size than
    /// the device's is scaled).
    pub fn send(&mut self, img: &RgbaImage) -> Result<(), CameraError> {
        rgba_to_rgb_into(img, true, &mut self.rgb);
        let frame = if self.rgb.dimensions() == (self.width, self.height) {
            &self.rgb
        } else {
            self.scaled = image::imageops::resize(
                &self.rgb,
                self.width,
                self.height,
                image::imageops::FilterType::Nearest,
            );
            &self.scaled
        };
        match self.format {
            VirtualFormat::Yuyv => rgb_to_yuyv_into(frame, &mut self.packed),
            VirtualFormat::Yu12 => rgb_to_yu12_into(frame, &mut self.packed),
        }
        self.dev.write_frame(&self.packed)
    }
}

#[cfg(test)]
mod tests {
    use super::super::convert::yuyv_to_rgb;
    use super::super::fake::FakeOutput;
    use super::*;

    #[test]
    fn frames_arrive_converted_and_padded_to_even_sizes() {
        let (dev, got) = FakeOutput::new("/dev/video9");
        let mut cam = VirtualCamera::new(Box::new(dev), VirtualFormat::Yuyv, 6, 4);
        let img = RgbaImage::from_pixel(5, 3, image::Rgba([10, 200, 90, 255]));
        cam.send(&img).unwrap();
        cam.send(&img).unwrap();
        let frames = got.lock().unwrap();
        assert_eq!(frames.len(), 2);
        assert_eq!(frames[0].len(), 6 * 4 * 2);
        let back = yuyv_to_rgb(&frames[0], 6, 4, 12).unwrap();
        let p = back.get_pixel(5, 3).0; // a padded pixel repeats the edge
        assert!((p[1] as i32 - 200).abs() <= 2, "{p:?}");
    }

    #[test]
    fn yu12_frames_have_the_planar_size() {
        let (dev, got) = FakeOutput::new("/dev/video9");
        let mut cam = VirtualCamera::new(Box::new(dev), VirtualFormat::Yu12, 8, 6);
        cam.send(&RgbaImage::new(8, 6)).unwrap();
        assert_eq!(got.lock().unwrap()[0].len(), 8 * 6 * 3 / 2);
    }

    #[test]
    fn a_removed_device_is_an_error() {
        let (dev, _) = FakeOutput::new("/dev/video9");
        let mut cam = VirtualCamera::new(Box::new(dev.fail_after(1)), VirtualFormat::Yuyv, 4, 4);
        let img = RgbaImage::new(4, 4);
        cam.send(&img).unwrap();
        let e = cam.send(&img).unwrap_err();
        assert!(e.to_string().contains("/dev/video9"), "{e}");
    }
}
