//! The label image of the body's parts: limbs grown into the thin parts of the torso
//! they touch, and cut at their joints (`skeleton.rs`).
//!
//! The DTM's branches only begin where the silhouette pinches: an arm hanging close to
//! the body is a branch from the wrist down, the rest of it counted with the torso. A
//! pixel is *thin* when no disk of the opening radius (a fraction of the torso's
//! inscribed radius, the silhouette's largest distance from its outside) fits in the
//! silhouette around it: arms, legs and the neck are thin, the trunk is not. A limb
//! then takes the thin torso pixels connected to it.

use image::GrayImage;

use crate::geom::{pt, Point};

/// The opening radius that tells thin from thick, as a fraction of the silhouette's
/// largest inscribed radius.
const THIN_FRAC_OF_MAX_RADIUS: f64 = 0.5;
/// A limb grows by at most this fraction of the silhouette's height.
const GROW_FRAC_HEIGHT: f64 = 0.5;

/// Chamfer (3-4) distance of every pixel to the nearest pixel where `seed` is true, in
/// pixels (`f32::MAX` when there is none).
fn chamfer(w: usize, h: usize, seed: impl Fn(usize) -> bool) -> Vec<f32> {
    let big = f32::MAX / 2.0;
    let mut d: Vec<f32> = (0..w * h)
        .map(|i| if seed(i) { 0.0 } else { big })
        .collect();
    let pass = |d: &mut Vec<f32>, i: usize, j: Option<usize>, c: f32| {
        if let Some(j) = j {
            if d[j] + c < d[i] {
                d[i] = d[j] + c;
            }
        }
    };
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            pass(&mut d, i, (x > 0).then(|| i - 1), 3.0);
            pass(&mut d, i, (y > 0).then(|| i - w), 3.0);
            pass(&mut d, i, (x > 0 && y > 0).then(|| i - w - 1), 4.0);
            pass(&mut d, i, (x + 1 < w && y > 0).then(|| i - w + 1), 4.0);
        }
    }
    for y in (0..h).rev() {
        for x in (0..w).rev() {
            let i = y * w + x;
            pass(&mut d, i, (x + 1 < w).then(|| i + 1), 3.0);
            pass(&mut d, i, (y + 1 < h).then(|| i + w), 3.0);
            pass(&mut d, i, (x + 1 < w && y + 1 < h).then(|| i + w + 1), 4.0);
            pass(&mut d, i, (x > 0 && y + 1 < h).then(|| i + w - 1), 4.0);
        }
    }
    d.iter().map(|v| v / 3.0).collect()
}

/// The thin pixels of `mask`: inside it, and outside its opening by a disk of
/// [`THIN_FRAC_OF_MAX_RADIUS`] of its largest inscribed radius.
pub(crate) fn thin_pixels(mask: &GrayImage) -> Vec<bool> {
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let raw = mask.as_raw();
    let inside = chamfer(w, h, |i| raw[i] == 0);
    let r = inside.iter().copied().fold(0.0f32, f32::max) * THIN_FRAC_OF_MAX_RADIUS as f32;
    let from_core = chamfer(w, h, |i| raw[i] > 0 && inside[i] >= r);
    (0..w * h).map(|i| raw[i] > 0 && from_core[i] > r).collect()
}

/// Each limb of `parts` (labels of `labels`, in order) takes the thin torso pixels
/// (label 0) connected to it, by at most [`GROW_FRAC_HEIGHT`] of the silhouette's
/// height; the limbs grow in turn, one ring at a time.
pub(crate) fn grow_limbs_by_thinness(mask: &GrayImage, labels: &mut GrayImage, parts: &[u8]) {
    let (w, h) = (labels.width() as usize, labels.height() as usize);
    let thin = thin_pixels(mask);
    let rows: Vec<usize> = (0..h)
        .filter(|&y| (0..w).any(|x| mask.as_raw()[y * w + x] > 0))
        .collect();
    let height = match (rows.first(), rows.last()) {
        (Some(a), Some(b)) => (b - a + 1) as f64,
        _ => return,
    };
    let max_rings = (GROW_FRAC_HEIGHT * height).ceil() as usize;
    let lab = labels.as_mut();
    let mut fronts: Vec<Vec<usize>> = parts
        .iter()
        .map(|&p| (0..w * h).filter(|&i| lab[i] == p).collect())
        .collect();
    for _ in 0..max_rings {
        let mut grew = false;
        for (front, &p) in fronts.iter_mut().zip(parts) {
            let mut next = Vec::new();
            for &i in front.iter() {
                let (x, y) = (i % w, i / w);
                let nb = [
                    (x > 0).then(|| i - 1),
                    (x + 1 < w).then(|| i + 1),
                    (y > 0).then(|| i - w),
                    (y + 1 < h).then(|| i + w),
                ];
                for j in nb.into_iter().flatten() {
                    if lab[j] == 0 && thin[j] {
                        lab[j] = p;
                        next.push(j);
                    }
                }
            }
            grew |= !next.is_empty();
            *front = next;
        }
        if !grew {
            break;
        }
    }
}

/// Where limb `part` meets the torso: the centroid of its pixels next to a torso
/// pixel, or `None` when it touches none.
pub(crate) fn limb_base(labels: &GrayImage, part: u8) -> Option<Point> {
    let (w, h) = (labels.width(), labels.height());
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for (x, y, l) in labels.enumerate_pixels() {
        if l.0[0] != part {
            continue;
        }
        let touches = [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)]
            .iter()
            .any(|(dx, dy)| {
                let (nx, ny) = (i64::from(x) + dx, i64::from(y) + dy);
                nx >= 0
                    && ny >= 0
                    && nx < i64::from(w)
                    && ny < i64::from(h)
                    && labels.get_pixel(nx as u32, ny as u32).0[0] == 0
            });
        if touches {
            (sx, sy, n) = (sx + f64::from(x), sy + f64::from(y), n + 1.0);
        }
    }
    (n > 0.0).then(|| pt(sx / n, sy / n))
}

/// Cuts limb `proximal` across the axis `base → tip` at `at` of its length: the pixels
/// beyond become `distal`.
pub(crate) fn split_limb(
    labels: &mut GrayImage,
    (proximal, distal): (u8, u8),
    (base, tip): (Point, Point),
    at: f64,
) {
    let d = tip - base;
    let n = d.norm_squared();
    if !(n > 0.0) {
        return;
    }
    for (x, y, l) in labels.enumerate_pixels_mut() {
        if l.0[0] == proximal && (pt(f64::from(x), f64::from(y)) - base).dot(&d) / n >= at {
            l.0[0] = distal;
        }
    }
}
