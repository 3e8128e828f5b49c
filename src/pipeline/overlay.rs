//! Diagnostic overlays drawn on the input frame: the silhouette's outline, the DTM's
//! triangles, its vertices (measured green, predicted orange), the stick figure and its
//! root.

use image::{Rgb, RgbImage};

use super::Frame;
use crate::geom::Point;

fn put(img: &mut RgbImage, x: i32, y: i32, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

/// Draws a line segment (DDA), clipped to the image.
pub fn line(img: &mut RgbImage, a: Point, b: Point, c: Rgb<u8>) {
    let n = (b.x - a.x)
        .abs()
        .max((b.y - a.y).abs())
        .ceil()
        .clamp(1.0, 20_000.0) as i32;
    for i in 0..=n {
        let t = f64::from(i) / f64::from(n);
        put(
            img,
            (a.x + (b.x - a.x) * t).round() as i32,
            (a.y + (b.y - a.y) * t).round() as i32,
            c,
        );
    }
}

/// Draws a filled disc.
pub fn disc(img: &mut RgbImage, p: Point, r: i32, c: Rgb<u8>) {
    let (cx, cy) = (p.x.round() as i32, p.y.round() as i32);
    for dy in -r..=r {
        for dx in -r..=r {
            if dx * dx + dy * dy <= r * r {
                put(img, cx + dx, cy + dy, c);
            }
        }
    }
}

/// The input with the silhouette (and the DTM, when present) drawn on it.
pub fn draw_overlay(f: &Frame) -> RgbImage {
    let mut img = (*f.image).clone();
    draw_overlay_into(f, &mut img);
    img
}

/// Draws the overlay onto `img` (the frame's own image or a copy of it).
pub fn draw_overlay_into(f: &Frame, img: &mut RgbImage) {
    if let Some(s) = &f.silhouette {
        let c = Rgb([0, 255, 0]);
        for p in &s.contour {
            put(img, p[0], p[1], c);
        }
    }
    // While lost, the held DTM is not drawn: it would stand where nobody is.
    let Some(d) = f
        .dtm
        .as_ref()
        .filter(|d| d.state != crate::dtm::TrackState::Lost)
    else {
        return;
    };
    for t in &d.triangles {
        if let Some([a, b, c]) = d.triangle_points(t) {
            let col = Rgb([255, 255, 0]);
            line(img, a, b, col);
            line(img, b, c, col);
            line(img, c, a, col);
        }
    }
    for &(i, j) in &d.graph.edges {
        if let (Some(a), Some(b)) = (d.graph.nodes.get(i), d.graph.nodes.get(j)) {
            line(img, *a, *b, Rgb([0, 200, 255]));
        }
    }
    for n in &d.graph.nodes {
        disc(img, *n, 1, Rgb([0, 200, 255]));
    }
    if let Some(r) = d.graph.root.and_then(|r| d.graph.nodes.get(r)) {
        disc(img, *r, 4, Rgb([255, 0, 255]));
    }
    for v in &d.vertices {
        let c = if v.measured {
            Rgb([0, 255, 0])
        } else {
            Rgb([255, 140, 0])
        };
        disc(img, v.pos, 2, c);
    }
}

/// Performer | DTM overlay | result, each at the performer's height (the result scaled
/// to it), with an even total width.
pub fn side_by_side(f: &Frame) -> Option<RgbImage> {
    let out = f.output.as_deref()?;
    let h = f.image.height().max(2) & !1;
    let scale = |img: &RgbImage| -> RgbImage {
        if img.height() == h {
            return img.clone();
        }
        let w = ((u64::from(img.width()) * u64::from(h)) / u64::from(img.height().max(1))).max(1)
            as u32;
        image::imageops::resize(img, w, h, image::imageops::FilterType::Triangle)
    };
    let performer = scale(&f.image);
    let overlay = scale(&draw_overlay(f));
    let result = RgbImage::from_fn(out.width(), out.height(), |x, y| {
        let p = out.get_pixel(x, y).0;
        Rgb([p[0], p[1], p[2]])
    });
    let result = if result.height() == h {
        result
    } else {
        scale(&result)
    };
    let total = performer.width() + overlay.width() + result.width();
    let mut canvas = RgbImage::new((total + 1) & !1, h);
    let mut x = 0;
    for part in [&performer, &overlay, &result] {
        image::imageops::replace(&mut canvas, part, i64::from(x), 0);
        x += part.width();
    }
    Some(canvas)
}
