//! Shared input decoding for the fuzz targets: arbitrary bytes → masks and mask
//! sequences. Two encodings, chosen per frame by a mode byte, so that the fuzzer
//! reaches both noise-like masks and person-like blobs that move a little from frame
//! to frame (which is what makes the tracker reach `tracking`).

use image::{GrayImage, Luma};

/// Reads bytes from the front; yields zeros once the input is exhausted.
pub struct Bytes<'a> {
    data: &'a [u8],
}

impl<'a> Bytes<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        Self { data }
    }

    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    pub fn u8(&mut self) -> u8 {
        match self.data.split_first() {
            Some((&b, rest)) => {
                self.data = rest;
                b
            }
            None => 0,
        }
    }

    pub fn take(&mut self, n: usize) -> &'a [u8] {
        let n = n.min(self.data.len());
        let (a, b) = self.data.split_at(n);
        self.data = b;
        a
    }
}

/// A frame size from two bytes: 1..=`max` on each side.
pub fn size(b: &mut Bytes<'_>, max: u32) -> (u32, u32) {
    let w = 1 + u32::from(b.u8()) % max;
    let h = 1 + u32::from(b.u8()) % max;
    (w, h)
}

/// One mask of `w × h`:
/// - mode 0: raw bits (row-major, LSB first; missing bytes are 0);
/// - mode 1: up to 8 shapes (rectangles or ellipses, drawn or erased) in frame-relative
///   coordinates;
/// - mode 2: the previous mask shifted by a small offset, plus one shape (motion);
/// - mode 3: the previous mask unchanged.
pub fn mask(b: &mut Bytes<'_>, w: u32, h: u32, prev: Option<&GrayImage>) -> GrayImage {
    let mode = b.u8() % 4;
    match (mode, prev) {
        (0, _) => {
            let n = (w as usize * h as usize).div_ceil(8);
            let bits = b.take(n);
            GrayImage::from_fn(w, h, |x, y| {
                let i = y as usize * w as usize + x as usize;
                let on = bits.get(i / 8).is_some_and(|&v| v >> (i % 8) & 1 == 1);
                Luma([if on { 255 } else { 0 }])
            })
        }
        (2, Some(p)) => {
            let dx = i64::from(b.u8() % 9) - 4;
            let dy = i64::from(b.u8() % 9) - 4;
            let mut m = GrayImage::from_fn(w, h, |x, y| {
                let sx = i64::from(x) - dx;
                let sy = i64::from(y) - dy;
                if sx >= 0 && sy >= 0 && (sx as u32) < p.width() && (sy as u32) < p.height() {
                    *p.get_pixel(sx as u32, sy as u32)
                } else {
                    Luma([0])
                }
            });
            shape(b, &mut m);
            m
        }
        (3, Some(p)) if p.dimensions() == (w, h) => p.clone(),
        _ => {
            let mut m = GrayImage::new(w, h);
            let n = 1 + b.u8() % 8;
            for _ in 0..n {
                shape(b, &mut m);
            }
            m
        }
    }
}

/// Draws one rectangle or ellipse (or erases it) from 5 bytes.
pub fn shape(b: &mut Bytes<'_>, m: &mut GrayImage) {
    let (w, h) = (m.width() as f64, m.height() as f64);
    let kind = b.u8();
    let cx = f64::from(b.u8()) / 255.0 * w;
    let cy = f64::from(b.u8()) / 255.0 * h;
    let rx = f64::from(b.u8()) / 255.0 * w * 0.6;
    let ry = f64::from(b.u8()) / 255.0 * h * 0.6;
    let value = if kind & 2 == 0 { 255 } else { 0 };
    let x0 = (cx - rx).floor().max(0.0) as u32;
    let x1 = ((cx + rx).ceil() as u32).min(m.width());
    let y0 = (cy - ry).floor().max(0.0) as u32;
    let y1 = ((cy + ry).ceil() as u32).min(m.height());
    for y in y0..y1 {
        for x in x0..x1 {
            let inside = if kind & 1 == 0 {
                true
            } else {
                let u = (x as f64 + 0.5 - cx) / rx.max(0.5);
                let v = (y as f64 + 0.5 - cy) / ry.max(0.5);
                u * u + v * v <= 1.0
            };
            if inside {
                m.put_pixel(x, y, Luma([value]));
            }
        }
    }
}
