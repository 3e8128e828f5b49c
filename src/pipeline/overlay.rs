//! Diagnostic overlays drawn on the input frame.

use image::{Rgb, RgbImage};

use super::Frame;

fn put(img: &mut RgbImage, x: i32, y: i32, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

/// The input with the silhouette's outline (and, when present, the DTM) drawn on it.
pub fn draw_overlay(f: &Frame) -> RgbImage {
    let mut img = (*f.image).clone();
    if let Some(s) = &f.silhouette {
        let c = Rgb([0, 255, 0]);
        for p in &s.contour {
            for (dx, dy) in [(0, 0), (1, 0), (0, 1)] {
                put(&mut img, p[0] + dx, p[1] + dy, c);
            }
        }
    }
    img
}
