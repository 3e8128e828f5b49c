//! The label image of the body's parts: limbs grown into the thin parts of the torso
//! they touch, and cut at their joints (`skeleton.rs`).
//!
//! The DTM's branches only begin where the silhouette pinches: an arm hanging close to
//! the body is a branch from the wrist down, the rest of it counted with the torso. A
//! pixel is *thin* when no disk of the opening radius (a fraction of the torso's
//! inscribed radius, the silhouette's largest distance from its outside) fits in the
//! silhouette around it: arms, legs and the neck are thin, the trunk is not. A limb
//! then takes the thin torso pixels connected to it. Where an arm hangs against the
//! chest, the top of its upper arm is part of one thick region with the chest and
//! stays the torso's; [`extend_limb`] carries the arm on up its axis to its shoulder.

use image::GrayImage;

use nalgebra::Vector2;

use crate::geom::{pt, segment_distance, Point};

/// The opening radius that tells thin from thick, as a fraction of the silhouette's
/// largest inscribed radius.
const THIN_FRAC_OF_MAX_RADIUS: f64 = 0.5;
/// A limb grows by at most this fraction of the silhouette's height.
const GROW_FRAC_HEIGHT: f64 = 0.5;
/// How much farther from the outside than the limb's radius [`extend_limb`]'s axis
/// may go: the outline's anti-aliased pixel and a pixel more.
const EXTEND_MARGIN_PX: f64 = 2.0;
/// [`extend_limb`] extends only a limb at least this many times as long as it is wide (an
/// arm or a leg, not a bump of the outline)...
const EXTEND_MIN_ELONGATION: f64 = 3.0;
/// ...by at most this fraction of its length (what hides of an arm above its armpit is
/// less than half of what shows).
const EXTEND_MAX_FRAC_LENGTH: f64 = 0.5;
/// An upper arm's own axis is fitted to its pixels beyond this fraction of the way
/// from its base to its elbow (nearer the base lies the shoulder's slanting seam)...
const SHOULDER_AXIS_FROM: f64 = 1.0 / 3.0;
/// ...and to its forearm's up to this many of the upper arm's lengths past the elbow
/// (a reference arm hangs straight or nearly).
const SHOULDER_AXIS_FOREARM: f64 = 0.5;
/// After its first estimate, an arm's axis is fitted to its pixels within this many of
/// its radii of it.
const SHOULDER_AXIS_BAND: f64 = 2.0;
/// Fewest pixels an arm's axis is fitted to.
const SHOULDER_AXIS_MIN_PX: usize = 8;

/// The box `[x0, y0, x1, y1]` (inclusive) of `mask`'s pixels grown by a pixel and
/// clipped to the picture, or `None` for an empty mask: every pixel outside it is at
/// least a pixel from the mask.
pub(crate) fn mask_window(mask: &GrayImage) -> Option<[usize; 4]> {
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let raw = mask.as_raw();
    let rows: Vec<usize> = (0..h)
        .filter(|&y| raw[y * w..(y + 1) * w].iter().any(|&v| v > 0))
        .collect();
    let (&y0, &y1) = (rows.first()?, rows.last()?);
    let (mut x0, mut x1) = (w, 0);
    for y in y0..=y1 {
        let row = &raw[y * w..(y + 1) * w];
        if let (Some(a), Some(b)) = (
            row.iter().position(|&v| v > 0),
            row.iter().rposition(|&v| v > 0),
        ) {
            (x0, x1) = (x0.min(a), x1.max(b));
        }
    }
    Some([
        x0.saturating_sub(1),
        y0.saturating_sub(1),
        (x1 + 1).min(w - 1),
        (y1 + 1).min(h - 1),
    ])
}

/// Chamfer (3-4) distance of every pixel of the box `win` (`[x0, y0, x1, y1]`,
/// inclusive) to the nearest pixel of the box where `seed` is true, in pixels
/// (`f32::MAX` when there is none); `outside` elsewhere. Unobstructed, the distance
/// between two pixels of a box is that of a path inside it: within the box this is
/// the whole picture's distance when every seed that matters lies in it.
fn chamfer_in(
    (w, h): (usize, usize),
    [x0, y0, x1, y1]: [usize; 4],
    seed: impl Fn(usize) -> bool,
    outside: f32,
) -> Vec<f32> {
    let big = f32::MAX / 2.0;
    let mut d = vec![outside * 3.0; w * h];
    for y in y0..=y1 {
        for x in x0..=x1 {
            let i = y * w + x;
            d[i] = if seed(i) { 0.0 } else { big };
        }
    }
    let pass = |d: &mut Vec<f32>, i: usize, j: Option<usize>, c: f32| {
        if let Some(j) = j {
            if d[j] + c < d[i] {
                d[i] = d[j] + c;
            }
        }
    };
    for y in y0..=y1 {
        for x in x0..=x1 {
            let i = y * w + x;
            pass(&mut d, i, (x > x0).then(|| i - 1), 3.0);
            pass(&mut d, i, (y > y0).then(|| i - w), 3.0);
            pass(&mut d, i, (x > x0 && y > y0).then(|| i - w - 1), 4.0);
            pass(&mut d, i, (x < x1 && y > y0).then(|| i - w + 1), 4.0);
        }
    }
    for y in (y0..=y1).rev() {
        for x in (x0..=x1).rev() {
            let i = y * w + x;
            pass(&mut d, i, (x < x1).then(|| i + 1), 3.0);
            pass(&mut d, i, (y < y1).then(|| i + w), 3.0);
            pass(&mut d, i, (x < x1 && y < y1).then(|| i + w + 1), 4.0);
            pass(&mut d, i, (x > x0 && y < y1).then(|| i + w - 1), 4.0);
        }
    }
    d.iter().map(|v| v / 3.0).collect()
}

/// Every pixel's chamfer distance to the outside of `mask`, pixels (0 outside).
pub(crate) fn inside_distance(mask: &GrayImage) -> Vec<f32> {
    let raw = mask.as_raw();
    let size = (mask.width() as usize, mask.height() as usize);
    // Outside the mask's window every pixel is outside: 0. Inside it, the ring of
    // outside pixels around the mask is as near as any outside pixel beyond.
    match mask_window(mask) {
        Some(win) => chamfer_in(size, win, |i| raw[i] == 0, 0.0),
        None => vec![0.0; size.0 * size.1],
    }
}

/// The thin pixels of `mask` (`inside` its [`inside_distance`]): inside it, and outside
/// its opening by a disk of [`THIN_FRAC_OF_MAX_RADIUS`] of its largest inscribed radius.
pub(crate) fn thin_pixels(mask: &GrayImage, inside: &[f32]) -> Vec<bool> {
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let raw = mask.as_raw();
    let r = inside.iter().copied().fold(0.0f32, f32::max) * THIN_FRAC_OF_MAX_RADIUS as f32;
    let Some(win) = mask_window(mask) else {
        return vec![false; w * h];
    };
    // Only the mask's pixels are asked, and every core pixel is one of them.
    let from_core = chamfer_in((w, h), win, |i| raw[i] > 0 && inside[i] >= r, f32::MAX);
    (0..w * h).map(|i| raw[i] > 0 && from_core[i] > r).collect()
}

/// Each limb of `parts` (labels of `labels`, in order) takes the thin torso pixels
/// (label 0) connected to it, by at most [`GROW_FRAC_HEIGHT`] of the silhouette's
/// height; the limbs grow in turn, one ring at a time.
pub(crate) fn grow_limbs_by_thinness(
    (mask, inside): (&GrayImage, &[f32]),
    labels: &mut GrayImage,
    parts: &[u8],
) {
    let (w, h) = (labels.width() as usize, labels.height() as usize);
    let thin = thin_pixels(mask, inside);
    let rows: Vec<usize> = (0..h)
        .filter(|&y| (0..w).any(|x| mask.as_raw()[y * w + x] > 0))
        .collect();
    let height = match (rows.first(), rows.last()) {
        (Some(a), Some(b)) => (b - a + 1) as f64,
        _ => return,
    };
    let max_rings = (GROW_FRAC_HEIGHT * height).ceil() as usize;
    let lab = labels.as_mut();
    // Each part's pixels, in order, found in one pass (parts listed once each).
    let mut fronts: Vec<Vec<usize>> = vec![Vec::new(); parts.len()];
    let mut slot = [usize::MAX; 256];
    for (k, &p) in parts.iter().enumerate().rev() {
        slot[usize::from(p)] = k;
    }
    for (i, &l) in lab.iter().enumerate() {
        if let Some(f) = fronts.get_mut(slot[usize::from(l)]) {
            f.push(i);
        }
    }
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
/// pixel, or `None` when it touches none. Only the box `win` (`[x0, y0, x1, y1]`,
/// inclusive; e.g. [`mask_window`]) is searched.
pub(crate) fn limb_base(
    labels: &GrayImage,
    part: u8,
    [x0, y0, x1, y1]: [usize; 4],
) -> Option<Point> {
    let (w, h) = (labels.width() as usize, labels.height() as usize);
    let raw = labels.as_raw();
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for y in y0..=y1.min(h.saturating_sub(1)) {
        for x in x0..=x1.min(w.saturating_sub(1)) {
            let i = y * w + x;
            if raw[i] != part {
                continue;
            }
            let touches = (x > 0 && raw[i - 1] == 0)
                || (x + 1 < w && raw[i + 1] == 0)
                || (y > 0 && raw[i - w] == 0)
                || (y + 1 < h && raw[i + w] == 0);
            if touches {
                (sx, sy, n) = (sx + x as f64, sy + y as f64, n + 1.0);
            }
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

/// Extends limb `part` (label of `labels`, not yet cut at its joint) back from its
/// seam `base` along its axis `base → tip` into the torso, for as long as the axis
/// stays as near the outside as on the limb itself: within [`EXTEND_MARGIN_PX`] of the
/// limb's radius, the median distance (`dist`, from [`inside_distance`]) along its
/// first half. An arm labelled from below its armpit goes on up to its shoulder; one
/// labelled from its shoulder, or whose seam is inside the chest, stops at once. The
/// torso pixels within the radius of the axis there become the limb's. Returns the new
/// base, a radius inside the extension's end (the joint's centre), or `None` when the
/// limb has no length or its axis leaves the picture.
pub(crate) fn extend_limb(
    dist: &[f32],
    labels: &mut GrayImage,
    part: u8,
    (base, tip): (Point, Point),
) -> Option<Point> {
    let len = (tip - base).norm();
    if !(len > 0.0) {
        return None;
    }
    let u = (tip - base) / len;
    let (w, h) = (i64::from(labels.width()), i64::from(labels.height()));
    let at = |p: Point| {
        let (x, y) = (p.x.round() as i64, p.y.round() as i64);
        (x >= 0 && y >= 0 && x < w && y < h).then(|| f64::from(dist[(y * w + x) as usize]))
    };
    let mut along: Vec<f64> = (1..=10)
        .filter_map(|i| at(base + u * (len * 0.05 * f64::from(i))))
        .collect();
    along.sort_by(f64::total_cmp);
    let radius = *along.get(along.len() / 2)?;
    let width = 2.0 * radius;
    if len < EXTEND_MIN_ELONGATION * width {
        return Some(base);
    }
    let mut back = 0.0;
    while back < EXTEND_MAX_FRAC_LENGTH * len {
        match at(base - u * (back + 0.5)) {
            Some(d) if d > 0.0 && d <= radius + EXTEND_MARGIN_PX => back += 0.5,
            _ => break,
        }
    }
    if back == 0.0 {
        return Some(base);
    }
    claim_strip(labels, part, (base, u), back, width);
    Some(base - u * (back - radius).max(0.0))
}

/// The shoulder joint of an arm and the arm's radius: the arm's own axis
/// ([`arm_axis`]: upper arm `part` from `base` to its elbow `joint`, forearm `distal`;
/// their labels lie within the window `win` of `labels`, [`mask_window`]) followed back
/// from the pixels' centroid to where it leaves `mask`, then the arm's radius back
/// inside — the centre of a rounded arm's end. `None` with too few pixels, or where the
/// axis leaves the picture or runs on beyond twice the upper arm's length.
pub(crate) fn shoulder_top(
    (mask, win): (&GrayImage, [usize; 4]),
    labels: &GrayImage,
    (part, distal): (u8, u8),
    (base, joint): (Point, Point),
) -> Option<(Point, f64)> {
    let (c, u, radius) = arm_axis(labels, win, (part, distal), (base, joint))?;
    let (w, h) = (i64::from(mask.width()), i64::from(mask.height()));
    let reach = 2.0 * (joint - base).norm();
    let mut back = 0.0;
    while back <= reach {
        let q = c - u * back;
        let (x, y) = (q.x.round() as i64, q.y.round() as i64);
        if x < 0 || y < 0 || x >= w || y >= h {
            return None;
        }
        if mask.get_pixel(x as u32, y as u32).0[0] == 0 {
            return Some((c - u * (back - radius).max(0.0), radius));
        }
        back += 0.5;
    }
    None
}

/// An arm's own axis: the centroid and principal direction (pointing from the
/// shoulder to the elbow) of its pixels (upper arm `part`, forearm `distal`) from
/// [`SHOULDER_AXIS_FROM`] of the way from `base` to the elbow `joint` to
/// [`SHOULDER_AXIS_FOREARM`] past it, with its radius (twice their mean distance from
/// the axis); within the window `[x0, y0, x1, y1]` of `labels`. The pixels are taken
/// across the direction `base → joint` first, then across the axis found and within
/// [`SHOULDER_AXIS_BAND`] of its radii of it, twice: a seam's centre off the arm's
/// axis cuts the band aslant, and the chest's wedge beside the arm is no part of it.
fn arm_axis(
    labels: &GrayImage,
    win: [usize; 4],
    parts: (u8, u8),
    (base, joint): (Point, Point),
) -> Option<(Point, Vector2<f64>, f64)> {
    let len = (joint - base).norm();
    if !(len > 1.0) {
        return None;
    }
    let span = (
        -(1.0 - SHOULDER_AXIS_FROM) * len,
        SHOULDER_AXIS_FOREARM * len,
    );
    let arm = labelled(labels, win, parts);
    let mut axis = (joint, (joint - base) / len, f64::INFINITY);
    let mut px = Vec::with_capacity(arm.len());
    for _ in 0..3 {
        let (c, u, r) = axis;
        let reach = SHOULDER_AXIS_BAND * r;
        px.clear();
        px.extend(arm.iter().filter(|p| {
            (span.0..=span.1).contains(&(*p - joint).dot(&u)) && (*p - c).perp(&u).abs() <= reach
        }));
        axis = principal_axis(&px, u)?;
    }
    Some(axis)
}

/// The pixels of `labels` within the window `[x0, y0, x1, y1]` labelled either of
/// `parts`, row by row.
fn labelled(labels: &GrayImage, [x0, y0, x1, y1]: [usize; 4], (a, b): (u8, u8)) -> Vec<Point> {
    let w = labels.width() as usize;
    let raw = labels.as_raw();
    let mut px = Vec::new();
    for y in y0..=y1 {
        for x in x0..=x1 {
            if raw[y * w + x] == a || raw[y * w + x] == b {
                px.push(pt(x as f64, y as f64));
            }
        }
    }
    px
}

/// The centroid, principal direction (the sign of `along`) and half-width (twice the
/// mean distance from the axis: across a band of half-width r they average r / 2) of
/// `px`; `None` with fewer than [`SHOULDER_AXIS_MIN_PX`].
fn principal_axis(px: &[Point], along: Vector2<f64>) -> Option<(Point, Vector2<f64>, f64)> {
    if px.len() < SHOULDER_AXIS_MIN_PX {
        return None;
    }
    let count = px.len() as f64;
    let c = Point::from(px.iter().map(|p| p.coords).sum::<Vector2<f64>>() / count);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for v in px.iter().map(|p| p - c) {
        (sxx, sxy, syy) = (sxx + v.x * v.x, sxy + v.x * v.y, syy + v.y * v.y);
    }
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let mut u = Vector2::new(theta.cos(), theta.sin());
    if u.dot(&along) < 0.0 {
        u = -u;
    }
    let side = px.iter().map(|p| (p - c).perp(&u).abs()).sum::<f64>() / count;
    Some((c, u, 2.0 * side))
}

/// The pixels of `part` (all within the window `[x0, y0, x1, y1]`) farther than
/// `reach` from the segment `a → b` become the torso's (label 0).
pub(crate) fn trim_to_capsule(
    labels: &mut GrayImage,
    [x0, y0, x1, y1]: [usize; 4],
    part: u8,
    (a, b): (Point, Point),
    reach: f64,
) {
    let w = labels.width() as usize;
    let raw: &mut [u8] = labels;
    for y in y0..=y1 {
        for x in x0..=x1 {
            let l = &mut raw[y * w + x];
            if *l == part && segment_distance(&a, &b, &pt(x as f64, y as f64)) > reach {
                *l = 0;
            }
        }
    }
}

/// The torso pixels (label 0) within `width / 2` of the axis from `base` back along
/// `-u` by `back` pixels become `part`'s.
fn claim_strip(
    labels: &mut GrayImage,
    part: u8,
    (base, u): (Point, Vector2<f64>),
    back: f64,
    width: f64,
) {
    let (w, h) = (i64::from(labels.width()), i64::from(labels.height()));
    // The strip's box: its axis's, grown by its width.
    let end = base - u * back;
    let x0 = ((base.x.min(end.x) - width).floor() as i64).clamp(0, w - 1);
    let x1 = ((base.x.max(end.x) + width).ceil() as i64).clamp(0, w - 1);
    let y0 = ((base.y.min(end.y) - width).floor() as i64).clamp(0, h - 1);
    let y1 = ((base.y.max(end.y) + width).ceil() as i64).clamp(0, h - 1);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let d = pt(x as f64, y as f64) - base;
            let (t, side) = (d.dot(&u), d.x * u.y - d.y * u.x);
            let px = labels.get_pixel_mut(x as u32, y as u32);
            if (-back..=0.0).contains(&t) && side.abs() <= width * 0.5 && px.0[0] == 0 {
                px.0[0] = part;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The plain reference of [`chamfer_in`]: the chamfer (3-4) distance of every pixel
    /// of the whole picture to the nearest pixel where `seed` is true.
    fn chamfer_full(w: usize, h: usize, seed: impl Fn(usize) -> bool) -> Vec<f32> {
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

    /// Up to five random disks and boxes in a 48×36 picture, some cut by its edges.
    fn blobs() -> impl Strategy<Value = GrayImage> {
        proptest::collection::vec((0u32..48, 0u32..36, 1u32..14, any::<bool>()), 0..5).prop_map(
            |shapes| {
                GrayImage::from_fn(48, 36, |x, y| {
                    let inside = shapes.iter().any(|&(cx, cy, r, disk)| {
                        let (dx, dy) = (x.abs_diff(cx), y.abs_diff(cy));
                        if disk {
                            dx * dx + dy * dy <= r * r
                        } else {
                            dx <= r && dy <= r / 2
                        }
                    });
                    image::Luma([255 * u8::from(inside)])
                })
            },
        )
    }

    proptest! {
        /// The distances and the thin pixels found in the mask's window are the
        /// whole picture's.
        #[test]
        fn the_masks_window_gives_the_whole_pictures_distances(mask in blobs()) {
            let (w, h) = (48, 36);
            let raw = mask.as_raw();
            let inside = inside_distance(&mask);
            prop_assert_eq!(&inside, &chamfer_full(w, h, |i| raw[i] == 0));
            let r = inside.iter().copied().fold(0.0f32, f32::max) * THIN_FRAC_OF_MAX_RADIUS as f32;
            let core = chamfer_full(w, h, |i| raw[i] > 0 && inside[i] >= r);
            let thin: Vec<bool> = (0..w * h).map(|i| raw[i] > 0 && core[i] > r).collect();
            prop_assert_eq!(thin_pixels(&mask, &inside), thin);
        }
    }

    /// A torso (x 40..80, y 20..100) with an arm (x 30..40, y 20..90) against its
    /// side, one region; the arm labelled (part 1) from `from_y` down.
    fn body_with_arm(from_y: u32) -> (GrayImage, GrayImage) {
        let mut mask = GrayImage::new(120, 120);
        let mut labels = GrayImage::from_pixel(120, 120, image::Luma([NO_LABEL]));
        for y in 20..100 {
            for x in 30..80 {
                let arm = x < 40 && y < 90;
                if x >= 40 || arm {
                    mask.put_pixel(x, y, image::Luma([255]));
                    let part = if arm && y >= from_y { 1 } else { 0 };
                    labels.put_pixel(x, y, image::Luma([part]));
                }
            }
        }
        (mask, labels)
    }

    const NO_LABEL: u8 = 255;

    fn arm_rows(labels: &GrayImage) -> Option<(u32, u32)> {
        let rows: Vec<u32> = (0..labels.height())
            .filter(|&y| (0..labels.width()).any(|x| labels.get_pixel(x, y).0[0] == 1))
            .collect();
        Some((*rows.first()?, *rows.last()?))
    }

    /// An arm labelled only from below its armpit goes on up its axis to the top of its
    /// shoulder and turns a radius below it; the torso beside it stays the torso's.
    #[test]
    fn an_arm_labelled_below_its_armpit_extends_to_its_shoulder() {
        let (mask, mut labels) = body_with_arm(40);
        let dist = inside_distance(&mask);
        let base = extend_limb(&dist, &mut labels, 1, (pt(34.5, 40.0), pt(34.5, 89.0)));
        let base = base.expect("an arm");
        assert_eq!(arm_rows(&labels), Some((20, 89)));
        assert!((base.x - 34.5).abs() < 1e-9);
        assert!((24.0..=26.0).contains(&base.y), "base {base:?}");
        assert!((20..90).all(|y| (30..40).all(|x| labels.get_pixel(x, y).0[0] == 1)));
        // The strip is the distance to the outside pixels' centres wide, half a pixel
        // more on each side than the arm: it takes the torso's first column beside
        // the arm, no more.
        assert!((41..80).all(|x| (20..100).all(|y| labels.get_pixel(x, y).0[0] == 0)));
    }

    /// An arm labelled from its shoulder, and a limb shorter than three widths (a bump
    /// of the outline), keep their labels and bases.
    #[test]
    fn an_arm_labelled_from_its_shoulder_or_a_bump_stays() {
        let (mask, mut labels) = body_with_arm(20);
        let dist = inside_distance(&mask);
        let before = labels.clone();
        let base = extend_limb(&dist, &mut labels, 1, (pt(34.5, 20.0), pt(34.5, 89.0)));
        assert_eq!(base, Some(pt(34.5, 20.0)));
        // At most the torso's pixel beside the arm's top row (the strip's half-pixel
        // margin) changes.
        let changed = labels
            .iter()
            .zip(before.iter())
            .filter(|(a, b)| a != b)
            .count();
        assert!(changed <= 1, "{changed} pixels changed");
        let (mask, mut labels) = body_with_arm(50);
        let before = labels.clone();
        let dist = inside_distance(&mask);
        let base = extend_limb(&dist, &mut labels, 1, (pt(34.5, 50.0), pt(34.5, 70.0)));
        assert_eq!(base, Some(pt(34.5, 50.0)));
        assert!(labels == before, "the labels changed");
    }

    /// A torso and an arm hanging `tilt_deg` out from it, drawn as rounded capsules of
    /// `radius` from the shoulder joint `sh` (elbow, then hand, `len` apart): the mask,
    /// and labels as the DTM's branches give them — the upper arm (1) taking a wedge
    /// of the chest up to a seam slanting from the armpit to the neck, the forearm (2)
    /// beyond the elbow.
    fn hanging_arm(
        tilt_deg: f64,
        radius: f64,
        len: f64,
        mirror: bool,
    ) -> (GrayImage, GrayImage, [Point; 3]) {
        let (w, h) = (200u32, 200u32);
        let side = if mirror { -1.0 } else { 1.0 };
        let sh = pt(100.0, 50.0);
        let dir = Vector2::new(
            side * tilt_deg.to_radians().sin(),
            tilt_deg.to_radians().cos(),
        );
        let (el, hand) = (sh + dir * len, sh + dir * (2.0 * len));
        let near = |p: Point, a: Point, b: Point, r: f64| segment_distance(&a, &b, &p) <= r;
        // The torso: from the neck (40 px inside the shoulder) to the shoulder, down.
        let torso = |p: Point| {
            let inside = side * (sh.x - p.x);
            (0.0..=40.0).contains(&inside) && p.y >= sh.y && p.y <= sh.y + 100.0
        };
        let mut mask = GrayImage::new(w, h);
        let mut labels = GrayImage::from_pixel(w, h, image::Luma([NO_LABEL]));
        for (x, y, m) in mask.enumerate_pixels_mut() {
            let p = pt(f64::from(x), f64::from(y));
            let (upper, fore) = (near(p, sh, el, radius), near(p, el, hand, radius));
            if !(upper || fore || torso(p)) {
                continue;
            }
            m.0[0] = 255;
            // The seam: from the armpit (a radius inside the elbow's side of the
            // shoulder, two radii down) up to the neck.
            let (armpit, neck) = (
                sh + Vector2::new(-side * radius, 2.0 * radius),
                pt(sh.x - side * 40.0, sh.y),
            );
            let e = armpit - neck;
            let beyond_seam = side * ((p - neck).x * e.y - (p - neck).y * e.x) < 0.0;
            let t = (p - sh).dot(&dir) / len;
            let label = if (upper || fore) && t >= 1.0 {
                2
            } else if upper || (torso(p) && beyond_seam && p.y <= armpit.y) {
                1
            } else {
                0
            };
            labels.put_pixel(x, y, image::Luma([label]));
        }
        (mask, labels, [sh, el, hand])
    }

    proptest! {
        /// Whatever the arm's tilt, thickness and length, and its side, the shoulder
        /// found lies within 0.4 of the arm's radius of the capsule's joint, nearer than
        /// the seam's centre, and the radius is the arm's own, though the upper arm's
        /// label takes a wedge of the chest.
        #[test]
        fn the_shoulder_top_is_the_rounded_arms_joint(
            tilt_deg in 5.0f64..40.0,
            radius in 4.0f64..9.0,
            len in 28.0f64..45.0,
            mirror in any::<bool>(),
        ) {
            let (mask, labels, [sh, el, _]) = hanging_arm(tilt_deg, radius, len, mirror);
            let seam_centre = limb_base(&labels, 1, mask_window(&mask).unwrap()).unwrap();
            let win = mask_window(&mask).unwrap();
            let (top, r) = shoulder_top((&mask, win), &labels, (1, 2), (seam_centre, el))
                .expect("a shoulder");
            let off = (top - sh).norm();
            prop_assert!(off <= 0.4 * radius, "top {top:?}, joint {sh:?}");
            prop_assert!(off < (seam_centre - sh).norm(), "the seam's centre {seam_centre:?}");
            prop_assert!((r - radius).abs() <= 1.0, "radius {r}, drawn {radius}");
        }

        /// Trimming keeps the part's pixels within its reach of the segment, gives the
        /// rest to the torso and leaves every other label as it was.
        #[test]
        fn trimming_keeps_the_capsule_and_gives_the_rest_to_the_torso(
            tilt_deg in 5.0f64..40.0,
            reach in 3.0f64..12.0,
        ) {
            let (_, before, [sh, el, _]) = hanging_arm(tilt_deg, 6.0, 35.0, false);
            let mut after = before.clone();
            let whole = [0, 0, after.width() as usize - 1, after.height() as usize - 1];
            trim_to_capsule(&mut after, whole, 1, (sh, el), reach);
            for (x, y, b) in before.enumerate_pixels() {
                let (b, a) = (b.0[0], after.get_pixel(x, y).0[0]);
                let p = pt(f64::from(x), f64::from(y));
                let within = segment_distance(&sh, &el, &p) <= reach;
                let want = if b == 1 && !within { 0 } else { b };
                prop_assert_eq!(a, want, "at ({}, {})", x, y);
            }
        }
    }
}
