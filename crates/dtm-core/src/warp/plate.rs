//! A clean plate: the still with its subject removed, for the places a limb leaves.
//!
//! Pull–push fill (Gortler et al. 1996): the background pixels (alpha 0) are known with
//! weight 1, subject pixels unknown (weight 1 − alpha/255); an image pyramid of
//! weighted means is pulled up to one pixel and pushed back down, each unknown pixel
//! taking the coarser level's smooth estimate. Runs once per subject, not per frame.

use image::{RgbImage, RgbaImage};

/// One pyramid level: premultiplied colour sums and weights (weights clamped to 1).
struct Level {
    w: usize,
    h: usize,
    c: Vec<[f32; 3]>,
    a: Vec<f32>,
}

/// The still with every subject pixel (alpha > 0) replaced by a smooth fill from the
/// surrounding background; background pixels are kept exactly. A still with no
/// background pixel at all is returned grey (128).
///
/// ```
/// use image::{Rgba, RgbaImage};
/// use dtm_core::warp::clean_plate;
/// // Background blue, subject (alpha 255) a red square in the middle.
/// let still = RgbaImage::from_fn(32, 32, |x, y| {
///     if (12..20).contains(&x) && (12..20).contains(&y) {
///         Rgba([255, 0, 0, 255])
///     } else {
///         Rgba([0, 0, 255, 0])
///     }
/// });
/// let plate = clean_plate(&still);
/// assert_eq!(plate.get_pixel(16, 16).0, [0, 0, 255]); // the subject is gone
/// assert_eq!(plate.get_pixel(0, 0).0, [0, 0, 255]); // the background is kept
/// ```
pub fn clean_plate(still: &RgbaImage) -> RgbImage {
    let (w, h) = (still.width() as usize, still.height() as usize);
    let mut out = RgbImage::new(still.width(), still.height());
    if w == 0 || h == 0 {
        return out;
    }
    let mut levels = vec![Level {
        w,
        h,
        c: still
            .pixels()
            .map(|p| {
                let k = 1.0 - p.0[3] as f32 / 255.0;
                [p.0[0] as f32 * k, p.0[1] as f32 * k, p.0[2] as f32 * k]
            })
            .collect(),
        a: still
            .pixels()
            .map(|p| 1.0 - p.0[3] as f32 / 255.0)
            .collect(),
    }];
    // Pull: 2×2 sums, weights clamped to 1 (colours scaled with them).
    while levels.last().is_some_and(|l| l.w > 1 || l.h > 1) {
        let f = levels.last().expect("non-empty");
        let (nw, nh) = (f.w.div_ceil(2), f.h.div_ceil(2));
        let mut c = vec![[0.0f32; 3]; nw * nh];
        let mut a = vec![0.0f32; nw * nh];
        for y in 0..f.h {
            for x in 0..f.w {
                let (i, j) = (y * f.w + x, (y / 2) * nw + x / 2);
                for (cj, ci) in c[j].iter_mut().zip(&f.c[i]) {
                    *cj += ci;
                }
                a[j] += f.a[i];
            }
        }
        for (cj, aj) in c.iter_mut().zip(a.iter_mut()) {
            if *aj > 1.0 {
                let s = 1.0 / *aj;
                for v in cj.iter_mut() {
                    *v *= s;
                }
                *aj = 1.0;
            }
        }
        levels.push(Level { w: nw, h: nh, c, a });
    }
    // Push: each level's missing weight filled from the (already complete) coarser
    // one, sampled bilinearly (nearest sampling leaves visible blocks).
    let top = levels.len() - 1;
    if levels[top].a[0] > 0.0 {
        let s = 1.0 / levels[top].a[0];
        levels[top].c[0] = levels[top].c[0].map(|v| v * s);
        levels[top].a[0] = 1.0;
    }
    for l in (0..top).rev() {
        let (lo, hi) = levels.split_at_mut(l + 1);
        let (f, g) = (&mut lo[l], &hi[0]);
        let at = |x: isize, y: isize| {
            let x = x.clamp(0, g.w as isize - 1) as usize;
            let y = y.clamp(0, g.h as isize - 1) as usize;
            g.c[y * g.w + x]
        };
        for y in 0..f.h {
            let gy = (y as f32 + 0.5) / 2.0 - 0.5;
            let (y0, ty) = (gy.floor(), gy - gy.floor());
            for x in 0..f.w {
                let i = y * f.w + x;
                let miss = 1.0 - f.a[i];
                if miss <= 0.0 {
                    continue;
                }
                let gx = (x as f32 + 0.5) / 2.0 - 0.5;
                let (x0, tx) = (gx.floor(), gx - gx.floor());
                let (x0, y0) = (x0 as isize, y0 as isize);
                let (p, q, r, t) = (
                    at(x0, y0),
                    at(x0 + 1, y0),
                    at(x0, y0 + 1),
                    at(x0 + 1, y0 + 1),
                );
                for k in 0..3 {
                    let top_row = p[k] + (q[k] - p[k]) * tx;
                    let bottom = r[k] + (t[k] - r[k]) * tx;
                    f.c[i][k] += miss * (top_row + (bottom - top_row) * ty);
                }
                f.a[i] = 1.0;
            }
        }
    }
    let empty = levels[top].a[0] <= 0.0;
    for (p, (c, &a)) in out.pixels_mut().zip(levels[0].c.iter().zip(&levels[0].a)) {
        p.0 = if empty || a <= 0.0 {
            [128; 3]
        } else {
            [0, 1, 2].map(|k| (c[k] / a).round().clamp(0.0, 255.0) as u8)
        };
    }
    // Background pixels exactly as they were.
    for (p, s) in out.pixels_mut().zip(still.pixels()) {
        if s.0[3] == 0 {
            p.0 = [s.0[0], s.0[1], s.0[2]];
        }
    }
    out
}

/// `img` scaled by the smallest factor that makes it cover `width × height` (aspect
/// kept, triangle filter) and centre-cropped to that size. An empty `img` gives a
/// black picture.
pub fn cover(img: &RgbImage, width: u32, height: u32) -> RgbImage {
    let (iw, ih) = img.dimensions();
    if iw == 0 || ih == 0 || width == 0 || height == 0 {
        return RgbImage::new(width, height);
    }
    let k = (width as f64 / iw as f64).max(height as f64 / ih as f64);
    let nw = ((iw as f64 * k).round() as u32).max(width);
    let nh = ((ih as f64 * k).round() as u32).max(height);
    let (x0, y0) = ((nw - width) / 2, (nh - height) / 2);
    if (nw, nh) == (iw, ih) {
        return image::imageops::crop_imm(img, x0, y0, width, height).to_image();
    }
    let big = image::imageops::resize(img, nw, nh, image::imageops::FilterType::Triangle);
    image::imageops::crop_imm(&big, x0, y0, width, height).to_image()
}
