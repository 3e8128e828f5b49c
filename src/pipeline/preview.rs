//! The preview window (minifb, X11): drawn from the main thread with the newest frame
//! of the [`PreviewSlot`], so that it never holds up the pipeline.
//!
//! Keys: `V` or `Tab` switches between the result and performer | DTM | result;
//! `B` re-learns the background; `R` re-captures the reference pose; `Q` or `Esc`
//! quits (closing the window too).

use std::sync::Arc;
#[cfg(feature = "window")]
use std::time::Instant;

use super::live::{Controls, PreviewSlot, View};
use super::{draw_overlay, Frame};

/// Errors of the window.
#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    /// No window could be opened.
    #[error("cannot open the preview window (is DISPLAY set to a running X server?): {0}")]
    Open(String),
    /// This build has no window.
    #[error("this build has no preview window (it was built without the `window` feature)")]
    NotBuilt,
}

/// What the heads-up line shows.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Hud {
    /// Frames per second reaching the window.
    pub fps: f64,
    /// Capture-to-screen latency of the frame shown, ms.
    pub latency_ms: f64,
    /// Frames the window skipped because a newer one had arrived.
    pub skipped: u64,
}

/// Renders `f` in `view` into `buf` (0RGB pixels) and returns its width and height.
pub fn compose(f: &Frame, view: View, hud: Option<&Hud>, buf: &mut Vec<u32>) -> (usize, usize) {
    let result = f.output.as_deref();
    let (w, h) = match (view, result) {
        (View::Result, Some(r)) => {
            let (w, h) = (r.width() as usize, r.height() as usize);
            buf.clear();
            buf.extend(r.pixels().map(|p| rgb_u32(p.0[0], p.0[1], p.0[2])));
            (w, h)
        }
        _ => {
            // Performer | DTM overlay | result, each at the result's height.
            let h = result.map_or(f.image.height(), |r| r.height()).max(1) as usize;
            let overlay = draw_overlay(f);
            let pw = scaled_width(f.image.width(), f.image.height(), h);
            let rw = result.map_or(0, |r| r.width() as usize);
            let w = pw * 2 + rw;
            buf.clear();
            buf.resize(w * h, 0);
            blit_image(&f.image, buf, w, 0, pw, h);
            blit_image(&overlay, buf, w, pw, pw, h);
            if let Some(r) = result {
                blit_image(r, buf, w, 2 * pw, rw, h);
            }
            (w, h)
        }
    };
    if let Some(hud) = hud {
        let text = format!(
            "{:.1} FPS  {:.0} MS  SKIP {}",
            hud.fps, hud.latency_ms, hud.skipped
        );
        let scale = (h / 240).clamp(1, 4);
        draw_text(buf, w, h, 4, 4, &text, scale);
    }
    (w, h)
}

fn rgb_u32(r: u8, g: u8, b: u8) -> u32 {
    (u32::from(r) << 16) | (u32::from(g) << 8) | u32::from(b)
}

fn scaled_width(sw: u32, sh: u32, h: usize) -> usize {
    ((sw as usize * h) / (sh.max(1) as usize)).max(1)
}

/// Nearest-neighbour copy of `img` (RGB or RGBA) into the `dw × dh` box at column `x0`.
fn blit_image<P: image::Pixel<Subpixel = u8>>(
    img: &image::ImageBuffer<P, Vec<u8>>,
    buf: &mut [u32],
    stride: usize,
    x0: usize,
    dw: usize,
    dh: usize,
) {
    let (w, h) = img.dimensions();
    blit(
        img.as_raw(),
        P::CHANNEL_COUNT as usize,
        (w as usize, h as usize),
        buf,
        stride,
        x0,
        (dw, dh),
    );
}

/// `raw`: `sw × sh` pixels of `ch` bytes (RGB first).
fn blit(
    raw: &[u8],
    ch: usize,
    (sw, sh): (usize, usize),
    buf: &mut [u32],
    stride: usize,
    x0: usize,
    (dw, dh): (usize, usize),
) {
    if sw == 0 || sh == 0 {
        return;
    }
    for y in 0..dh {
        let sy = (y * sh / dh).min(sh - 1);
        let row = &mut buf[y * stride + x0..y * stride + x0 + dw];
        for (x, px) in row.iter_mut().enumerate() {
            let o = (sy * sw + (x * sw / dw).min(sw - 1)) * ch;
            *px = rgb_u32(raw[o], raw[o + 1], raw[o + 2]);
        }
    }
}

/// 3×5 glyphs, one row per byte (bit 2 = left).
fn glyph(c: char) -> [u8; 5] {
    match c.to_ascii_uppercase() {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        'A' => [2, 5, 7, 5, 5],
        'B' => [6, 5, 6, 5, 6],
        'C' => [3, 4, 4, 4, 3],
        'D' => [6, 5, 5, 5, 6],
        'E' => [7, 4, 6, 4, 7],
        'F' => [7, 4, 6, 4, 4],
        'G' => [3, 4, 5, 5, 3],
        'H' => [5, 5, 7, 5, 5],
        'I' => [7, 2, 2, 2, 7],
        'J' => [1, 1, 1, 5, 2],
        'K' => [5, 5, 6, 5, 5],
        'L' => [4, 4, 4, 4, 7],
        'M' => [5, 7, 7, 5, 5],
        'N' => [6, 5, 5, 5, 5],
        'O' => [2, 5, 5, 5, 2],
        'P' => [6, 5, 6, 4, 4],
        'Q' => [2, 5, 5, 6, 3],
        'R' => [6, 5, 6, 5, 5],
        'S' => [3, 4, 2, 1, 6],
        'T' => [7, 2, 2, 2, 2],
        'U' => [5, 5, 5, 5, 7],
        'V' => [5, 5, 5, 5, 2],
        'W' => [5, 5, 7, 7, 5],
        'X' => [5, 5, 2, 5, 5],
        'Y' => [5, 5, 2, 2, 2],
        'Z' => [7, 1, 2, 4, 7],
        '.' => [0, 0, 0, 0, 2],
        ':' => [0, 2, 0, 2, 0],
        '-' => [0, 0, 7, 0, 0],
        '/' => [1, 1, 2, 4, 4],
        '|' => [2, 2, 2, 2, 2],
        _ => [0; 5],
    }
}

/// Draws `text` in white on a dark box at (`x`, `y`), `scale` pixels per font pixel.
pub fn draw_text(
    buf: &mut [u32],
    w: usize,
    h: usize,
    x: usize,
    y: usize,
    text: &str,
    scale: usize,
) {
    let cw = 4 * scale;
    let box_w = (text.chars().count() * cw + 2 * scale).min(w.saturating_sub(x));
    let box_h = (7 * scale).min(h.saturating_sub(y));
    for yy in y..y + box_h {
        for px in &mut buf[yy * w + x..yy * w + x + box_w] {
            *px = (*px >> 2) & 0x3f3f3f;
        }
    }
    for (i, c) in text.chars().enumerate() {
        let g = glyph(c);
        let gx = x + scale + i * cw;
        for (row, bits) in g.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) == 0 {
                    continue;
                }
                for dy in 0..scale {
                    for dx in 0..scale {
                        let (px, py) = (gx + col * scale + dx, y + scale + row * scale + dy);
                        if px < w && py < h {
                            buf[py * w + px] = 0xffffff;
                        }
                    }
                }
            }
        }
    }
}

/// What the user asked for in the window.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PreviewEvent {
    /// Keep running.
    Continue,
    /// Quit (key or window closed).
    Quit,
}

#[cfg(feature = "window")]
pub use window::Preview;

#[cfg(feature = "window")]
mod window {
    use super::*;

    /// The window, on the main thread.
    pub struct Preview {
        window: minifb::Window,
        slot: Arc<PreviewSlot>,
        controls: Arc<Controls>,
        buf: Vec<u32>,
        size: (usize, usize),
        last: Option<Frame>,
        hud: Hud,
        last_tick: Instant,
        last_received: u64,
        shown: u64,
    }

    impl Preview {
        /// Opens a window of `width × height` (it can be resized; the picture keeps its
        /// aspect ratio).
        pub fn open(
            title: &str,
            width: u32,
            height: u32,
            slot: Arc<PreviewSlot>,
            controls: Arc<Controls>,
        ) -> Result<Self, PreviewError> {
            let opts = minifb::WindowOptions {
                resize: true,
                scale_mode: minifb::ScaleMode::AspectRatioStretch,
                ..minifb::WindowOptions::default()
            };
            let mut window = minifb::Window::new(title, width as usize, height as usize, opts)
                .map_err(|e| PreviewError::Open(e.to_string()))?;
            // The pipeline paces the window, not minifb.
            window.set_target_fps(0);
            let (w, h) = (width as usize, height as usize);
            let mut buf = vec![0x202020u32; w * h];
            draw_text(
                &mut buf,
                w,
                h,
                4,
                4,
                "WAITING FOR FRAMES",
                (h / 240).clamp(1, 4),
            );
            let _ = window.update_with_buffer(&buf, w, h);
            Ok(Self {
                window,
                slot,
                controls,
                buf,
                size: (w, h),
                last: None,
                hud: Hud::default(),
                last_tick: Instant::now(),
                last_received: 0,
                shown: 0,
            })
        }

        /// Frames drawn so far.
        pub fn shown(&self) -> u64 {
            self.shown
        }

        /// Handles keys and shows the newest frame; call it often from the main thread.
        pub fn tick(&mut self) -> PreviewEvent {
            if !self.window.is_open() {
                return PreviewEvent::Quit;
            }
            use minifb::{Key, KeyRepeat};
            let mut redraw = false;
            for k in self.window.get_keys_pressed(KeyRepeat::No) {
                match k {
                    Key::Q | Key::Escape => return PreviewEvent::Quit,
                    Key::V | Key::Tab => {
                        self.slot.toggle_view();
                        redraw = true;
                    }
                    Key::B => self.controls.relearn_background(),
                    Key::R => self.controls.recapture_reference(),
                    _ => {}
                }
            }
            let now = Instant::now();
            let dt = now.duration_since(self.last_tick).as_secs_f64();
            if dt >= 0.5 {
                let received = self.slot.received();
                let fps = (received - self.last_received) as f64 / dt;
                self.hud.fps = if self.hud.fps == 0.0 {
                    fps
                } else {
                    0.5 * self.hud.fps + 0.5 * fps
                };
                self.last_received = received;
                self.last_tick = now;
            }
            if let Some(f) = self.slot.take() {
                self.hud.latency_ms = f.entered.elapsed().as_secs_f64() * 1e3;
                self.hud.skipped = self.slot.received().saturating_sub(self.shown + 1);
                self.last = Some(f);
                redraw = true;
            }
            match (&self.last, redraw) {
                (Some(f), true) => {
                    self.size = compose(f, self.slot.view(), Some(&self.hud), &mut self.buf);
                    self.shown += 1;
                    let (w, h) = self.size;
                    let _ = self.window.update_with_buffer(&self.buf, w, h);
                }
                _ => self.window.update(),
            }
            PreviewEvent::Continue
        }
    }
}

/// Without the `window` feature there is no window: opening one is an error.
#[cfg(not(feature = "window"))]
pub struct Preview;

#[cfg(not(feature = "window"))]
impl Preview {
    /// Always [`PreviewError::NotBuilt`].
    pub fn open(
        _title: &str,
        _width: u32,
        _height: u32,
        _slot: Arc<PreviewSlot>,
        _controls: Arc<Controls>,
    ) -> Result<Self, PreviewError> {
        Err(PreviewError::NotBuilt)
    }

    /// Frames shown: none.
    pub fn shown(&self) -> u64 {
        0
    }

    /// Nothing to show: quit.
    pub fn tick(&mut self) -> PreviewEvent {
        PreviewEvent::Quit
    }
}

#[cfg(test)]
mod tests {
    use std::time::Instant;

    use super::*;
    use crate::media::{Rational, Timing};
    use image::{RgbImage, RgbaImage};

    fn frame() -> Frame {
        Frame {
            timing: Timing {
                index: 0,
                pts: 0,
                duration: 1,
                time_base: Rational::new(1, 30),
            },
            entered: Instant::now(),
            image: Arc::new(RgbImage::from_pixel(64, 48, image::Rgb([200, 10, 10]))),
            foreground: None,
            silhouette: None,
            miss: None,
            dtm: None,
            subject_pose: None,
            output: Some(Arc::new(RgbaImage::from_pixel(
                30,
                40,
                image::Rgba([10, 200, 10, 255]),
            ))),
        }
    }

    #[test]
    fn the_result_view_shows_the_result() {
        let mut buf = Vec::new();
        let (w, h) = compose(&frame(), View::Result, None, &mut buf);
        assert_eq!((w, h), (30, 40));
        assert!(buf.iter().all(|&p| p == rgb_u32(10, 200, 10)));
    }

    #[test]
    fn the_side_by_side_view_has_three_panels_at_the_result_height() {
        let mut buf = Vec::new();
        let (w, h) = compose(&frame(), View::SideBySide, None, &mut buf);
        // Performer 64×48 scaled to height 40 → 53 px wide, twice, then the result.
        assert_eq!((w, h), (53 * 2 + 30, 40));
        assert_eq!(buf[10 * w + 5], rgb_u32(200, 10, 10));
        assert_eq!(buf[10 * w + 53 + 5], rgb_u32(200, 10, 10));
        assert_eq!(buf[10 * w + 110], rgb_u32(10, 200, 10));
    }

    #[test]
    fn the_hud_draws_white_text() {
        let mut buf = Vec::new();
        let hud = Hud {
            fps: 29.9,
            latency_ms: 21.0,
            skipped: 0,
        };
        let (w, h) = compose(&frame(), View::SideBySide, Some(&hud), &mut buf);
        let white = buf[..w * 8].iter().filter(|&&p| p == 0xffffff).count();
        assert!(white > 20, "{white} white pixels");
        assert_eq!(buf.len(), w * h);
    }
}
