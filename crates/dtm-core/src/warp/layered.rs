//! Rigid body parts rendered in layers (`retarget.motion = "rigid_parts"`): each part
//! of the still (a label image) moves by its own rotation about a joint and a
//! translation; an output pixel takes the front-most part whose inverse motion lands
//! on that part's own pixels of the still. Where a bent joint opens a wedge that no
//! part covers, a part near the joint lends its neighbour's pixels there.

use std::sync::Arc;

use image::{GrayImage, RgbaImage};
use nalgebra::Vector2;

use super::sample::Src;
use crate::geom::{finite, floor_i64, pt, round_i32, Point};

/// The label of still pixels that belong to no part.
pub const NO_PART: u8 = u8::MAX;

/// A rigid motion: a rotation by `angle_rad` about `pivot_still`, which goes to
/// `pivot_now`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PartMotion {
    /// Rotation, radians (positive: clockwise on screen, x right and y down).
    pub angle_rad: f64,
    /// The joint in the still, pixels.
    pub pivot_still: Point,
    /// Where the joint is now, pixels.
    pub pivot_now: Point,
}

impl PartMotion {
    /// The identity about `p`.
    pub fn identity(p: Point) -> Self {
        Self {
            angle_rad: 0.0,
            pivot_still: p,
            pivot_now: p,
        }
    }

    /// The image of the still position `p` (a motion without rotation is the exact
    /// shift, so that the identity keeps every position bit for bit).
    pub fn apply(&self, p: &Point) -> Point {
        if self.angle_rad == 0.0 {
            return p + (self.pivot_now - self.pivot_still);
        }
        let (s, c) = self.angle_rad.sin_cos();
        let d = p - self.pivot_still;
        self.pivot_now + Vector2::new(c * d.x - s * d.y, s * d.x + c * d.y)
    }

    /// The still position whose image is `q`.
    pub fn invert(&self, q: &Point) -> Point {
        if self.angle_rad == 0.0 {
            return q + (self.pivot_still - self.pivot_now);
        }
        let (s, c) = self.angle_rad.sin_cos();
        let d = q - self.pivot_now;
        self.pivot_still + Vector2::new(c * d.x + s * d.y, -s * d.x + c * d.y)
    }
}

/// One part of the still's subject.
#[derive(Clone, Debug, PartialEq)]
pub struct PartSpec {
    /// The part it hangs from (`None`: the torso, the root).
    pub parent: Option<usize>,
    /// The joint with its parent (the torso: its pivot), pixels of the still.
    pub joint_still: Point,
    /// How far from the joint a wedge opened by bending is filled, pixels.
    pub joint_radius_px: f64,
    /// The part's pixels' bounding box in the still `[x0, y0, x1, y1]`, inclusive.
    pub bbox: [u32; 4],
}

/// The still's subject cut into parts: built once per reference pose.
#[derive(Clone, Debug, PartialEq)]
pub struct PartLayout {
    /// The still's size; each pixel is the index of its part, or [`NO_PART`].
    pub labels: GrayImage,
    /// The parts, parents before children.
    pub parts: Vec<PartSpec>,
    /// Drawing order, front-most first.
    pub order: Vec<usize>,
}

/// The subject's parts now: the layout and one motion per part.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidParts {
    /// The still's parts.
    pub layout: Arc<PartLayout>,
    /// One motion per part of `layout`.
    pub motions: Vec<PartMotion>,
}

impl RigidParts {
    /// Moves every part by `d` (pixels).
    pub fn shift(&mut self, d: Vector2<f64>) {
        for m in &mut self.motions {
            m.pivot_now += d;
        }
    }

    /// The label of the still at `p` (nearest pixel). Beyond the still's edge, the
    /// edge's: a part cut by the edge goes on beyond it (its edge pixels stretched, as
    /// the sampler clamps); [`NO_PART`] for a non-finite `p`.
    fn label_at(&self, p: &Point) -> u8 {
        let l = &self.layout.labels;
        if !finite(p) {
            return NO_PART;
        }
        // Nearest pixel, clamped (no call into libm's `round` or `floor`).
        let (w, h) = (l.width() as i64, l.height() as i64);
        let x = floor_i64(p.x + 0.5).clamp(0, (w - 1).max(0));
        let y = floor_i64(p.y + 0.5).clamp(0, (h - 1).max(0));
        l.as_raw()
            .get((y * w + x) as usize)
            .copied()
            .unwrap_or(NO_PART)
    }

    /// Whether `p` lies a pixel or more inside the still (where [`Self::label_at`]
    /// clamps nothing).
    #[inline(always)]
    fn inside(&self, p: &Point) -> bool {
        let (w, h) = self.layout.labels.dimensions();
        p.x >= 1.0 && p.y >= 1.0 && p.x <= f64::from(w) - 2.0 && p.y <= f64::from(h) - 2.0
    }

    /// [`Self::label_at`] of a point on a segment whose ends are [`Self::inside`] the
    /// still (the nearest pixel by truncation, its coordinates being positive).
    #[inline(always)]
    fn label_inside(&self, p: &Point) -> u8 {
        let l = &self.layout.labels;
        let (x, y) = ((p.x + 0.5) as usize, (p.y + 0.5) as usize);
        l.as_raw()[y * l.width() as usize + x]
    }

    /// Which part draws the output pixel `q`, and where in the still: the front-most
    /// part whose inverse motion lands on its own pixels of the still; failing that,
    /// [`RigidParts::lent_source`]. `inv[k]` is the inverse of the `k`-th part drawn.
    #[cfg(test)]
    fn source_of(&self, q: &Point, inv: &[Inverse], joints: &[(Point, f64)]) -> Option<Point> {
        let lay = &self.layout;
        for (&p, m) in lay.order.iter().zip(inv).filter(|(_, m)| m.reaches(q)) {
            let s = m.apply(q);
            if usize::from(self.label_at(&s)) == p {
                return Some(s);
            }
        }
        self.lent_source(q, inv, joints)
    }

    /// Where in the still the output pixel `q`, which no part draws with its own
    /// pixels, is lent from: the front-most part that lands, within its joint radius of
    /// a joint it shares, on the pixels of the part across that joint.
    fn lent_source(&self, q: &Point, inv: &[Inverse], joints: &[(Point, f64)]) -> Option<Point> {
        let lay = &self.layout;
        // A wedge is filled only near a joint (where it is now).
        if !joints.iter().any(|(j, r)| (q - j).norm_squared() <= r * r) {
            return None;
        }
        for (&p, m) in lay.order.iter().zip(inv).filter(|(_, m)| m.reaches(q)) {
            let s = m.apply(q);
            let l = self.label_at(&s);
            if l == NO_PART {
                continue;
            }
            let l = usize::from(l);
            // The joint between p and its neighbour l (p's own, or l's when l hangs
            // from p).
            let joint = match (lay.parts[p].parent, lay.parts.get(l).and_then(|x| x.parent)) {
                (Some(par), _) if par == l => &lay.parts[p],
                (_, Some(par)) if par == p => &lay.parts[l],
                _ => continue,
            };
            if (s - joint.joint_still).norm() <= joint.joint_radius_px {
                return Some(s);
            }
        }
        None
    }
}

/// A part's inverse motion, its rotation evaluated once, and the output box outside
/// which it draws nothing.
#[derive(Clone, Copy, Debug)]
struct Inverse {
    cos: f64,
    sin: f64,
    from: Point,
    to: Point,
    /// `[x0, y0, x1, y1]`: the part's moved still box, grown by its joint radius (the
    /// wedge it may fill) and a pixel.
    reach: [f64; 4],
}

impl Inverse {
    fn of(m: &PartMotion, spec: &PartSpec) -> Self {
        let (sin, cos) = m.angle_rad.sin_cos();
        let [x0, y0, x1, y1] = spec.bbox.map(f64::from);
        let (mut lo, mut hi) = (
            pt(f64::INFINITY, f64::INFINITY),
            pt(f64::NEG_INFINITY, f64::NEG_INFINITY),
        );
        for c in [pt(x0, y0), pt(x1, y0), pt(x0, y1), pt(x1, y1)] {
            let q = m.apply(&c);
            lo = pt(lo.x.min(q.x), lo.y.min(q.y));
            hi = pt(hi.x.max(q.x), hi.y.max(q.y));
        }
        let r = spec.joint_radius_px.max(0.0) + 1.5;
        Self {
            cos,
            sin,
            from: m.pivot_now,
            to: m.pivot_still,
            reach: [lo.x - r, lo.y - r, hi.x + r, hi.y + r],
        }
    }

    fn reaches(&self, q: &Point) -> bool {
        let [x0, y0, x1, y1] = self.reach;
        q.x >= x0 && q.x <= x1 && q.y >= y0 && q.y <= y1
    }

    /// The output pixels of row `y`, within `[x0, x1]`, that this part may draw with
    /// the still's pixels of `bbox` (`[x0, y0, x1, y1]`, inclusive; a side on the
    /// still's `w × h` edge goes on beyond it, as [`RigidParts::label_at`] clamps):
    /// those it reaches whose inverse lands within half a pixel of the box, widened
    /// by a pixel each way against rounding. `None`: no pixel of the row.
    fn span(
        &self,
        bbox: [u32; 4],
        (w, h): (u32, u32),
        y: u32,
        [x0, x1]: [u32; 2],
    ) -> Option<[u32; 2]> {
        let q = f64::from(y);
        let [rx0, ry0, rx1, ry1] = self.reach;
        if !(q >= ry0 && q <= ry1) {
            return None;
        }
        let side = |v: u32, edge: u32, out: f64| if v == edge { out } else { f64::from(v) };
        let (lo_x, hi_x) = (
            side(bbox[0], 0, f64::NEG_INFINITY),
            side(bbox[2], w - 1, f64::INFINITY),
        );
        let (lo_y, hi_y) = (
            side(bbox[1], 0, f64::NEG_INFINITY),
            side(bbox[3], h - 1, f64::INFINITY),
        );
        // Along the row the inverse is s(x) = a + b x, each coordinate.
        let (cos, sin) = if self.sin == 0.0 && self.cos == 1.0 {
            (1.0, 0.0)
        } else {
            (self.cos, self.sin)
        };
        let dy = q - self.from.y;
        let ax = self.to.x - cos * self.from.x + sin * dy;
        let ay = self.to.y + sin * self.from.x + cos * dy;
        let mut lo = rx0.max(f64::from(x0));
        let mut hi = rx1.min(f64::from(x1));
        for (a, b, l, u) in [(ax, cos, lo_x, hi_x), (ay, -sin, lo_y, hi_y)] {
            let (l, u) = (l - 0.5, u + 0.5);
            if !(a.is_finite() && b.is_finite()) {
                return None;
            }
            if b.abs() < 1e-12 {
                if !(a >= l - 1e-6 && a <= u + 1e-6) {
                    return None;
                }
                continue;
            }
            let (t0, t1) = ((l - a) / b, (u - a) / b);
            lo = lo.max(t0.min(t1) - 1.0);
            hi = hi.min(t0.max(t1) + 1.0);
        }
        let (lo, hi) = (lo.ceil(), hi.floor());
        (lo <= hi && hi >= 0.0).then(|| [lo.max(0.0) as u32, hi as u32])
    }

    /// Same as [`PartMotion::invert`].
    fn apply(&self, q: &Point) -> Point {
        if self.sin == 0.0 && self.cos == 1.0 {
            return q + (self.to - self.from);
        }
        let d = q - self.from;
        self.to
            + Vector2::new(
                self.cos * d.x + self.sin * d.y,
                -self.sin * d.x + self.cos * d.y,
            )
    }
}

/// The output pixels any part reaches (the union of the parts' reach boxes, clipped to
/// `w × h`), or `None`.
fn reach(inv: &[Inverse], w: u32, h: u32) -> Option<[u32; 4]> {
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for r in inv.iter().map(|m| m.reach) {
        b = [
            b[0].min(r[0]),
            b[1].min(r[1]),
            b[2].max(r[2]),
            b[3].max(r[3]),
        ];
    }
    let (wf, hf) = (f64::from(w), f64::from(h));
    if !b.iter().all(|v| v.is_finite()) || b[2] < 0.0 || b[3] < 0.0 || b[0] >= wf || b[1] >= hf {
        return None;
    }
    let clip = |v: f64, max: u32| (v.max(0.0) as u32).min(max.saturating_sub(1));
    Some([
        clip(b[0].floor(), w),
        clip(b[1].floor(), h),
        clip(b[2].ceil(), w),
        clip(b[3].ceil(), h),
    ])
}

/// Renders `parts` of `still` (RGBA, alpha = the subject's matte) into `out` (the
/// still's size): transparent where no part lands.
pub fn render_parts(still: &RgbaImage, parts: &RigidParts, out: &mut RgbaImage) {
    let (w, h) = still.dimensions();
    if out.dimensions() != (w, h) {
        *out = RgbaImage::new(w, h);
    }
    out.as_mut().fill(0);
    render_parts_in(still, parts, &mut PartsScratch::default(), out);
}

/// What [`render_parts_in`] works in, kept from frame to frame: the parts' inverse
/// motions and joints, and a row's flags.
#[derive(Clone, Debug, Default)]
pub struct PartsScratch {
    inv: Vec<Inverse>,
    joints: Vec<(Point, f64)>,
    drawn: Vec<bool>,
    near: Vec<bool>,
}

/// [`render_parts`] within the pixels the parts can reach only: writes those (each
/// transparent where no part lands) and leaves the rest of `out` as it is. Returns the
/// box written, `[x0, y0, x1, y1]` inclusive, or `None` (nothing written). `out` must
/// have the still's size (else nothing is written). `scratch` is reused from frame to
/// frame.
pub fn render_parts_in(
    still: &RgbaImage,
    parts: &RigidParts,
    scratch: &mut PartsScratch,
    out: &mut RgbaImage,
) -> Option<[u32; 4]> {
    let (w, h) = still.dimensions();
    let n = parts.layout.parts.len();
    if out.dimensions() != (w, h)
        || parts.layout.labels.dimensions() != (w, h)
        || parts.motions.len() != n
        || parts.layout.order.iter().any(|&p| p >= n)
    {
        return None;
    }
    let PartsScratch {
        inv,
        joints,
        drawn,
        near,
    } = scratch;
    inv.clear();
    inv.extend(
        (parts.layout.order.iter())
            .map(|&p| Inverse::of(&parts.motions[p], &parts.layout.parts[p])),
    );
    let (Some(src), Some([x0, y0, x1, y1])) = (Src::new(still.as_raw(), w, h), reach(inv, w, h))
    else {
        return None;
    };
    joints.clear();
    joints.extend(
        (parts.layout.parts.iter().zip(&parts.motions))
            .filter(|(spec, _)| spec.parent.is_some())
            .map(|(spec, m)| (m.apply(&spec.joint_still), spec.joint_radius_px + 0.5)),
    );
    let sample = |s: Point| {
        let (u, v) = (round_i32(s.x * 256.0), round_i32(s.y * 256.0));
        src.sample_clamped(u, v).to_ne_bytes()
    };
    drawn.resize((x1 - x0 + 1) as usize, false);
    near.resize(drawn.len(), false);
    let stride = w as usize * 4;
    for (y, row) in (y0..=y1).zip(out.as_mut().chunks_exact_mut(stride).skip(y0 as usize)) {
        // Transparent where nothing lands; the parts then draw over it.
        let row = &mut row[x0 as usize * 4..(x1 as usize + 1) * 4];
        row.fill(0);
        drawn.fill(false);
        mark_near_joints(joints, y, x0, near);
        // Front to back, each part over the pixels its own still pixels may cover.
        for (&p, m) in parts.layout.order.iter().zip(inv.iter()) {
            let bbox = parts.layout.parts[p].bbox;
            let Some([a, b]) = m.span(bbox, (w, h), y, [x0, x1]) else {
                continue;
            };
            let at = |x: usize| m.apply(&pt(f64::from(x0) + x as f64, f64::from(y)));
            let (a, b) = ((a - x0) as usize, (b - x0) as usize);
            // A span whose ends land a pixel inside the still needs no clamping.
            let inside = parts.inside(&at(a)) && parts.inside(&at(b));
            for (i, d) in drawn[a..=b].iter_mut().enumerate().filter(|(_, d)| !**d) {
                let x = a + i;
                let s = at(x);
                let l = if inside {
                    parts.label_inside(&s)
                } else {
                    parts.label_at(&s)
                };
                if usize::from(l) == p {
                    *d = true;
                    row[x * 4..x * 4 + 4].copy_from_slice(&sample(s));
                }
            }
        }
        let wedge = near.iter().zip(drawn.iter()).enumerate();
        for (x, _) in wedge.filter(|(_, (&n, &d))| n && !d) {
            let q = pt(f64::from(x0) + x as f64, f64::from(y));
            if let Some(s) = parts.lent_source(&q, inv, joints) {
                row[x * 4..x * 4 + 4].copy_from_slice(&sample(s));
            }
        }
    }
    Some([x0, y0, x1, y1])
}

/// Marks in `near` (row `y`'s pixels from `x0` on) those within a pixel of a joint's
/// disk `(centre, radius)`: the only ones [`RigidParts::lent_source`] may fill.
fn mark_near_joints(joints: &[(Point, f64)], y: u32, x0: u32, near: &mut [bool]) {
    near.fill(false);
    let y = f64::from(y);
    for (j, r) in joints {
        let h2 = r * r - (y - j.y).powi(2);
        if !(h2 >= 0.0) {
            continue;
        }
        let h = h2.sqrt() + 1.0;
        let (a, b) = (
            (j.x - h).ceil() - f64::from(x0),
            (j.x + h).floor() - f64::from(x0),
        );
        if !(b >= 0.0 && a < near.len() as f64) {
            continue;
        }
        let (a, b) = (a.max(0.0) as usize, (b as usize).min(near.len() - 1));
        near[a..=b].fill(true);
    }
}

/// [`render_parts_in`] pixel by pixel, each asking every part in turn (the plain
/// reference of its per-row spans).
#[cfg(test)]
fn render_parts_per_pixel(still: &RgbaImage, parts: &RigidParts, out: &mut RgbaImage) {
    let (w, h) = still.dimensions();
    let inv: Vec<Inverse> = (parts.layout.order.iter())
        .map(|&p| Inverse::of(&parts.motions[p], &parts.layout.parts[p]))
        .collect();
    let joints: Vec<(Point, f64)> = (parts.layout.parts.iter().zip(&parts.motions))
        .filter(|(spec, _)| spec.parent.is_some())
        .map(|(spec, m)| (m.apply(&spec.joint_still), spec.joint_radius_px + 0.5))
        .collect();
    let src = Src::new(still.as_raw(), w, h).unwrap();
    for (x, y, px) in out.enumerate_pixels_mut() {
        px.0 = match parts.source_of(&pt(f64::from(x), f64::from(y)), &inv, &joints) {
            Some(s) => {
                let (u, v) = ((s.x * 256.0).round() as i32, (s.y * 256.0).round() as i32);
                src.sample_clamped(u, v).to_ne_bytes()
            }
            None => [0; 4],
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{Luma, Rgba};
    use proptest::prelude::*;

    /// A 40×30 still: a textured subject in x ∈ [10, 30), cut into a left part 0
    /// (x < 20) and a right part 1 hanging from it at (20, 15).
    fn fixture() -> (RgbaImage, Arc<PartLayout>) {
        let still = RgbaImage::from_fn(40, 30, |x, y| {
            let inside = (10..30).contains(&x) && (5..25).contains(&y);
            let a = if inside { 255 } else { 0 };
            Rgba([(x * 7) as u8, (y * 9) as u8, ((x + y) * 3) as u8, a])
        });
        let labels = GrayImage::from_fn(40, 30, |x, y| {
            let inside = (10..30).contains(&x) && (5..25).contains(&y);
            Luma([match (inside, x < 20) {
                (false, _) => NO_PART,
                (true, true) => 0,
                (true, false) => 1,
            }])
        });
        let parts = vec![
            PartSpec {
                parent: None,
                joint_still: pt(15.0, 15.0),
                joint_radius_px: 0.0,
                bbox: [10, 5, 19, 24],
            },
            PartSpec {
                parent: Some(0),
                joint_still: pt(20.0, 15.0),
                joint_radius_px: 6.0,
                bbox: [20, 5, 29, 24],
            },
        ];
        let layout = PartLayout {
            labels,
            parts,
            order: vec![1, 0],
        };
        (still, Arc::new(layout))
    }

    #[test]
    fn identity_motions_reproduce_the_still_inside_the_parts() {
        let (still, layout) = fixture();
        let motions = layout
            .parts
            .iter()
            .map(|p| PartMotion::identity(p.joint_still))
            .collect();
        let parts = RigidParts { layout, motions };
        let mut out = RgbaImage::new(1, 1);
        render_parts(&still, &parts, &mut out);
        for (x, y, p) in out.enumerate_pixels() {
            let s = still.get_pixel(x, y);
            if s.0[3] == 255 {
                assert_eq!(p, s, "({x}, {y})");
            } else {
                assert_eq!(p.0[3], 0, "({x}, {y}) is outside the subject");
            }
        }
    }

    #[test]
    fn a_shifted_subject_is_the_still_shifted() {
        let (still, layout) = fixture();
        let mut parts = RigidParts {
            motions: layout
                .parts
                .iter()
                .map(|p| PartMotion::identity(p.joint_still))
                .collect(),
            layout,
        };
        parts.shift(Vector2::new(3.0, -2.0));
        let mut out = RgbaImage::new(40, 30);
        render_parts(&still, &parts, &mut out);
        for y in 5..25u32 {
            for x in 10..30u32 {
                assert_eq!(out.get_pixel(x + 3, y - 2), still.get_pixel(x, y));
            }
        }
        assert_eq!(out.get_pixel(11, 10).0[3], 0, "the old place is empty");
    }

    #[test]
    fn a_bent_joint_leaves_no_hole_at_the_joint() {
        let (still, layout) = fixture();
        let torso = PartMotion::identity(layout.parts[0].joint_still);
        let j = layout.parts[1].joint_still;
        // The right part turns by 40° about its joint (clockwise on screen).
        let bent = PartMotion {
            angle_rad: 40f64.to_radians(),
            pivot_still: j,
            pivot_now: torso.apply(&j),
        };
        let parts = RigidParts {
            layout,
            motions: vec![torso, bent],
        };
        let mut out = RgbaImage::new(40, 30);
        render_parts(&still, &parts, &mut out);
        // In the wedge the bend opens above the joint, right of the cut, neither part
        // lands on its own pixels; the part beside the joint fills it.
        for (x, y) in [(21, 13), (22, 12), (21, 11)] {
            assert_eq!(out.get_pixel(x, y).0[3], 255, "({x}, {y})");
        }
        // Far from the joint, the part has moved: its old top-right corner is empty.
        assert_eq!(out.get_pixel(29, 5).0[3], 0);
    }

    /// The stage's fast path — a copy of the empty output, then the parts drawn,
    /// sharpened and composited in their box only — against the plain one over the
    /// whole picture, pixel for pixel, for bent and shifted parts and both backdrops.
    #[test]
    fn drawing_in_the_parts_box_equals_drawing_the_whole_picture() {
        use crate::warp::{
            composite, composite_in, empty_output, sharpen_matte, sharpen_matte_in, Backdrop,
        };
        let (still, layout) = fixture();
        let torso = PartMotion::identity(layout.parts[0].joint_still);
        let j = layout.parts[1].joint_still;
        let bent = PartMotion {
            angle_rad: -0.6,
            pivot_still: j,
            pivot_now: torso.apply(&j),
        };
        let mut parts = RigidParts {
            layout,
            motions: vec![torso, bent],
        };
        // The scratch holds another frame's state first (kept from frame to frame).
        let mut scratch = PartsScratch::default();
        render_parts_in(&still, &parts, &mut scratch, &mut RgbaImage::new(40, 30));
        parts.shift(Vector2::new(4.0, 3.0));
        let plate = image::RgbImage::from_fn(40, 30, |x, y| image::Rgb([x as u8, y as u8, 77]));
        for bd in [Backdrop::Image(&plate), Backdrop::Color([9, 99, 199])] {
            let mut plain = RgbaImage::new(40, 30);
            render_parts(&still, &parts, &mut plain);
            sharpen_matte(&mut plain);
            composite(&mut plain, bd);
            let mut fast = empty_output(bd, 40, 30);
            let rect = render_parts_in(&still, &parts, &mut scratch, &mut fast).expect("a box");
            assert!(rect != [0, 0, 39, 29], "the box is not the whole picture");
            sharpen_matte_in(&mut fast, rect);
            composite_in(&mut fast, bd, rect);
            assert_eq!(fast, plain);
        }
    }

    #[test]
    fn mismatched_inputs_give_an_empty_picture() {
        let (still, layout) = fixture();
        let parts = RigidParts {
            layout,
            motions: vec![],
        };
        let mut out = RgbaImage::new(40, 30);
        render_parts(&still, &parts, &mut out);
        assert!(out.pixels().all(|p| p.0[3] == 0));
    }

    /// The plain reference of [`render_parts`]: every pixel, every part, no reach boxes
    /// and no joint pre-check, [`PartMotion::invert`] per part and pixel.
    fn render_plain(still: &RgbaImage, parts: &RigidParts) -> RgbaImage {
        let (w, h) = still.dimensions();
        let lay = &parts.layout;
        let src = Src::new(still.as_raw(), w, h).unwrap();
        RgbaImage::from_fn(w, h, |x, y| {
            let q = pt(f64::from(x), f64::from(y));
            let own = lay.order.iter().find_map(|&p| {
                let s = parts.motions[p].invert(&q);
                (usize::from(parts.label_at(&s)) == p).then_some(s)
            });
            let lent = || {
                lay.order.iter().find_map(|&p| {
                    let s = parts.motions[p].invert(&q);
                    let l = usize::from(parts.label_at(&s));
                    let spec = match (lay.parts[p].parent, lay.parts.get(l).and_then(|x| x.parent))
                    {
                        (Some(par), _) if par == l => &lay.parts[p],
                        (_, Some(par)) if par == p => &lay.parts[l],
                        _ => return None,
                    };
                    ((s - spec.joint_still).norm() <= spec.joint_radius_px).then_some(s)
                })
            };
            match own.or_else(lent) {
                Some(s) => {
                    let (u, v) = ((s.x * 256.0).round() as i32, (s.y * 256.0).round() as i32);
                    image::Rgba(src.sample_clamped(u, v).to_ne_bytes())
                }
                None => image::Rgba([0, 0, 0, 0]),
            }
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

        /// The optimised renderer (reach boxes, the joint pre-check, rotations evaluated
        /// once) draws exactly what the plain reference draws.
        #[test]
        fn render_parts_equals_the_plain_reference(
            a0 in -0.8f64..0.8, a1 in -2.0f64..2.0,
            tx in -8.0f64..8.0, ty in -8.0f64..8.0,
        ) {
            let (still, layout) = fixture();
            let torso = PartMotion {
                angle_rad: a0,
                pivot_still: layout.parts[0].joint_still,
                pivot_now: layout.parts[0].joint_still + Vector2::new(tx, ty),
            };
            let j = layout.parts[1].joint_still;
            let limb = PartMotion { angle_rad: a1, pivot_still: j, pivot_now: torso.apply(&j) };
            let parts = RigidParts { layout, motions: vec![torso, limb] };
            let mut out = RgbaImage::new(40, 30);
            render_parts(&still, &parts, &mut out);
            let plain = render_plain(&still, &parts);
            for (x, y, p) in out.enumerate_pixels() {
                prop_assert_eq!(p, plain.get_pixel(x, y), "({}, {})", x, y);
            }
        }
    }

    /// [`fixture`]'s subject cut by the still's left and bottom edges: x ∈ [0, 30),
    /// y ∈ [5, 30), the left part x < 20.
    fn fixture_cut() -> (RgbaImage, Arc<PartLayout>) {
        let (_, mut layout) = fixture();
        let inside = |x: u32, y: u32| x < 30 && y >= 5;
        let still = RgbaImage::from_fn(40, 30, |x, y| {
            let a = if inside(x, y) { 255 } else { 0 };
            Rgba([(x * 7) as u8, (y * 9) as u8, ((x + y) * 3) as u8, a])
        });
        let lay = Arc::make_mut(&mut layout);
        lay.labels = GrayImage::from_fn(40, 30, |x, y| {
            Luma([match (inside(x, y), x < 20) {
                (false, _) => NO_PART,
                (true, true) => 0,
                (true, false) => 1,
            }])
        });
        lay.parts[0].bbox = [0, 5, 19, 29];
        lay.parts[1].bbox = [20, 5, 29, 29];
        (still, layout)
    }

    /// Both parts of `layout` moved: the torso by `a0` and `(tx, ty)`, the limb by `a1`
    /// about its joint.
    fn moved(layout: Arc<PartLayout>, a0: f64, a1: f64, (tx, ty): (f64, f64)) -> RigidParts {
        let torso = PartMotion {
            angle_rad: a0,
            pivot_still: layout.parts[0].joint_still,
            pivot_now: layout.parts[0].joint_still + Vector2::new(tx, ty),
        };
        let j = layout.parts[1].joint_still;
        let limb = PartMotion {
            angle_rad: a1,
            pivot_still: j,
            pivot_now: torso.apply(&j),
        };
        RigidParts {
            layout,
            motions: vec![torso, limb],
        }
    }

    /// The per-row spans draw what asking every part at every pixel draws, over the
    /// whole picture (garbage outside the reach box is overwritten by both).
    fn assert_spans_match(still: &RgbaImage, parts: &RigidParts) -> Result<(), TestCaseError> {
        let (mut fast, mut plain) = (RgbaImage::new(40, 30), RgbaImage::new(40, 30));
        render_parts(still, parts, &mut fast);
        render_parts_per_pixel(still, parts, &mut plain);
        for (x, y, p) in fast.enumerate_pixels() {
            prop_assert_eq!(p, plain.get_pixel(x, y), "({}, {})", x, y);
        }
        Ok(())
    }

    #[test]
    fn spans_hold_at_right_angles_where_a_row_keeps_one_still_column() {
        for (still, layout) in [fixture(), fixture_cut()] {
            for a in [0.5, 1.0, -0.5, -1.0, 2.0].map(|k: f64| k * std::f64::consts::PI) {
                let parts = moved(layout.clone(), a, -a, (0.3, -1.7));
                assert_spans_match(&still, &parts).unwrap();
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

        #[test]
        fn drawing_by_row_spans_equals_asking_every_part_at_every_pixel(
            cut in any::<bool>(),
            a0 in -3.2f64..3.2, a1 in -3.2f64..3.2,
            tx in -12.0f64..12.0, ty in -12.0f64..12.0,
        ) {
            let (still, layout) = if cut { fixture_cut() } else { fixture() };
            assert_spans_match(&still, &moved(layout, a0, a1, (tx, ty)))?;
        }
    }

    proptest! {
        #[test]
        fn invert_undoes_apply(
            a in -7.0f64..7.0,
            px in -500.0f64..500.0, py in -500.0f64..500.0,
            sx in -100.0f64..100.0, sy in -100.0f64..100.0,
            nx in -100.0f64..100.0, ny in -100.0f64..100.0,
        ) {
            let m = PartMotion { angle_rad: a, pivot_still: pt(sx, sy), pivot_now: pt(nx, ny) };
            let p = pt(px, py);
            let back = m.invert(&m.apply(&p));
            prop_assert!((back - p).norm() < 1e-9);
            // Rigid: distances are kept.
            let q = pt(py, px);
            let d0 = (p - q).norm();
            let d1 = (m.apply(&p) - m.apply(&q)).norm();
            prop_assert!((d0 - d1).abs() < 1e-9 * (1.0 + d0));
            prop_assert!((m.apply(&m.pivot_still) - m.pivot_now).norm() < 1e-9);
        }
    }
}
