//! Image sequences in (any PNG/JPEG by pattern) and PNG sequences out.

use std::path::Path;

use image::RgbImage;

use super::{FrameSource, FrameWriter, MediaError, Pattern, Picture, Rational, StreamInfo, Timing};

/// Reads `pattern` with 0-based frame numbers until the first missing file.
pub struct ImageSequenceSource {
    pattern: Pattern,
    info: StreamInfo,
    next: u64,
    first: Option<RgbImage>,
}

fn read_rgb(path: &Path) -> Result<RgbImage, MediaError> {
    let img = image::open(path).map_err(|source| MediaError::Image {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(img.into_rgb8())
}

impl ImageSequenceSource {
    /// Opens the sequence; the first frame (number 0) must exist.
    pub fn open(pattern: &str, fps: f64) -> Result<Self, MediaError> {
        let pattern = Pattern::parse(pattern)?;
        let p0 = pattern.path(0);
        if !p0.exists() {
            return Err(MediaError::NotFound(p0));
        }
        let first = read_rgb(&p0)?;
        let mut frames = 1;
        while pattern.path(frames).exists() {
            frames += 1;
        }
        let rate: ffmpeg_next::Rational = fps.into();
        let frame_rate = Rational::new(rate.numerator(), rate.denominator());
        let info = StreamInfo {
            width: first.width(),
            height: first.height(),
            time_base: Rational::new(frame_rate.den, frame_rate.num),
            frame_rate,
            frames: Some(frames),
        };
        Ok(Self {
            pattern,
            info,
            next: 0,
            first: Some(first),
        })
    }
}

impl FrameSource for ImageSequenceSource {
    fn info(&self) -> &StreamInfo {
        &self.info
    }

    fn next_frame(&mut self) -> Result<Option<(Timing, RgbImage)>, MediaError> {
        let index = self.next;
        let img = match self.first.take() {
            Some(img) => img,
            None => {
                let path = self.pattern.path(index);
                if !path.exists() {
                    return Ok(None);
                }
                let img = read_rgb(&path)?;
                if img.dimensions() != (self.info.width, self.info.height) {
                    return Err(MediaError::SizeChange {
                        path,
                        got: img.dimensions(),
                        want: (self.info.width, self.info.height),
                    });
                }
                img
            }
        };
        self.next += 1;
        let timing = Timing {
            index,
            pts: index as i64,
            duration: 1,
            time_base: self.info.time_base,
        };
        Ok(Some((timing, img)))
    }
}

/// Writes each frame to `pattern` as PNG, named by the frame's 0-based input index.
pub struct PngSequenceWriter {
    pattern: Pattern,
    /// An opaque RGBA picture's colour, reused from frame to frame.
    rgb: image::RgbImage,
}

impl PngSequenceWriter {
    /// Checks the pattern and creates the directory.
    pub fn create(pattern: &str) -> Result<Self, MediaError> {
        let pattern = Pattern::parse(pattern)?;
        let probe = pattern.path(0);
        if let Some(dir) = probe.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| MediaError::Create {
                path: dir.to_path_buf(),
                source,
            })?;
            // Check that the directory is writable now, not after the first frame.
            let test = dir.join(".dtm-retarget-write-test");
            std::fs::write(&test, b"").map_err(|source| MediaError::Create {
                path: dir.to_path_buf(),
                source,
            })?;
            let _ = std::fs::remove_file(test);
        }
        Ok(Self {
            pattern,
            rgb: image::RgbImage::new(0, 0),
        })
    }
}

impl FrameWriter for PngSequenceWriter {
    fn write(&mut self, timing: &Timing, picture: Picture<'_>) -> Result<(), MediaError> {
        let path = self.pattern.path(timing.index);
        // Each picture is written beside its name and renamed: no half-written PNG.
        let mut staged = super::StagedPath::new(&path);
        let tmp = staged.temp();
        let r = match picture {
            Picture::Rgb(i) => i.save_with_format(tmp, image::ImageFormat::Png),
            Picture::Rgba(i) => i.save_with_format(tmp, image::ImageFormat::Png),
            Picture::Opaque(i) => {
                if self.rgb.dimensions() != i.dimensions() {
                    self.rgb = image::RgbImage::new(i.width(), i.height());
                }
                for (d, s) in self.rgb.pixels_mut().zip(i.pixels()) {
                    d.0 = [s.0[0], s.0[1], s.0[2]];
                }
                self.rgb.save_with_format(tmp, image::ImageFormat::Png)
            }
            Picture::Gray(i) => i.save_with_format(tmp, image::ImageFormat::Png),
        };
        r.map_err(|source| MediaError::WriteImage {
            path: path.clone(),
            source,
        })?;
        staged
            .commit()
            .map_err(|source| MediaError::Create { path, source })
    }

    fn finish(&mut self) -> Result<(), MediaError> {
        Ok(())
    }
}
