//! Closed pixel contours as arc-length parameterised polylines, with outward normals.

use nalgebra::Vector2;

use crate::contour::Contour;
use crate::geom::{pt, segment_param, Point};

/// A closed contour through the boundary pixels' centres, parameterised by arc length
/// `s ∈ [0, total)` from its first pixel (any real `s` is taken modulo `total`).
#[derive(Clone, Debug)]
pub(crate) struct Curve {
    /// The pixel centres, in contour order (clockwise on screen).
    pub pts: Vec<Point>,
    /// `cum[i]` = arc length at `pts[i]`; `cum[n]` = `total`.
    pub cum: Vec<f64>,
    /// Perimeter, pixels.
    pub total: f64,
    /// Outward unit normal at each pixel (as [`crate::dtm`]'s boundary offset).
    pub normals: Vec<Vector2<f64>>,
    /// Area centroid of the polygon.
    pub centroid: Point,
    /// Bounding-box height, pixels (inclusive: `max y − min y + 1`).
    pub height: f64,
    /// Area of the polygon through the pixel centres, pixels².
    pub area: f64,
}

impl Curve {
    /// `None` for fewer than 3 pixels, non-positive perimeter, or a contour whose
    /// bounding box is thinner than 2 px in either direction.
    pub fn new(contour: &Contour) -> Option<Self> {
        let n = contour.len();
        if n < 3 {
            return None;
        }
        let pts: Vec<Point> = contour
            .iter()
            .map(|c| pt(c[0] as f64, c[1] as f64))
            .collect();
        let mut cum = Vec::with_capacity(n + 1);
        let mut s = 0.0;
        cum.push(0.0);
        for i in 0..n {
            s += (pts[(i + 1) % n] - pts[i]).norm();
            cum.push(s);
        }
        if !(s > 0.0) || !s.is_finite() {
            return None;
        }
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for p in &pts {
            x0 = x0.min(p.x);
            x1 = x1.max(p.x);
            y0 = y0.min(p.y);
            y1 = y1.max(p.y);
        }
        let (width, height) = (x1 - x0 + 1.0, y1 - y0 + 1.0);
        if width < 2.0 || height < 2.0 {
            return None;
        }
        let mut normals = Vec::with_capacity(n);
        for i in 0..n {
            let d = |k: usize| pts[(i + k) % n] - pts[(i + n - k % n) % n];
            let mut t = d(2);
            if t.norm_squared() == 0.0 {
                t = d(1);
            }
            let len = t.norm();
            // Clockwise on screen (y down): the outside is on the left of the travel.
            normals.push(if len > 0.0 {
                Vector2::new(t.y / len, -t.x / len)
            } else {
                Vector2::zeros()
            });
        }
        let (ox, oy) = (pts[0].x, pts[0].y);
        let (mut a2, mut cx, mut cy, mut mx, mut my) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let (px, py) = (pts[i].x - ox, pts[i].y - oy);
            let j = (i + 1) % n;
            let (qx, qy) = (pts[j].x - ox, pts[j].y - oy);
            let c = px * qy - qx * py;
            a2 += c;
            cx += (px + qx) * c;
            cy += (py + qy) * c;
            mx += px;
            my += py;
        }
        let centroid = if a2.abs() > 1e-9 {
            pt(ox + cx / (3.0 * a2), oy + cy / (3.0 * a2))
        } else {
            pt(ox + mx / n as f64, oy + my / n as f64)
        };
        Some(Self {
            pts,
            cum,
            total: s,
            normals,
            centroid,
            height,
            area: 0.5 * a2.abs(),
        })
    }

    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.pts.len()
    }

    /// `s` modulo the perimeter, in `[0, total)`.
    pub fn wrap(&self, s: f64) -> f64 {
        let w = s.rem_euclid(self.total);
        if w >= self.total || !w.is_finite() {
            0.0
        } else {
            w
        }
    }

    /// Segment index `i` (from `pts[i]` to `pts[i + 1]`) and the fraction along it.
    fn locate(&self, s: f64) -> (usize, f64) {
        let s = self.wrap(s);
        let n = self.len();
        let i = self
            .cum
            .partition_point(|&c| c <= s)
            .saturating_sub(1)
            .min(n - 1);
        let len = self.cum[i + 1] - self.cum[i];
        let f = if len > 0.0 {
            ((s - self.cum[i]) / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (i, f)
    }

    /// The point at arc length `s` (on the polyline through the pixel centres).
    pub fn at(&self, s: f64) -> Point {
        let (i, f) = self.locate(s);
        let (a, b) = (self.pts[i], self.pts[(i + 1) % self.len()]);
        a + (b - a) * f
    }

    /// The outward unit normal at arc length `s` (interpolated between pixels).
    pub fn normal_at(&self, s: f64) -> Vector2<f64> {
        let (i, f) = self.locate(s);
        let v = self.normals[i] * (1.0 - f) + self.normals[(i + 1) % self.len()] * f;
        let l = v.norm();
        if l > 1e-12 {
            v / l
        } else {
            self.normals[i]
        }
    }

    /// The point at arc length `s`, moved `offset` pixels outwards.
    pub fn point(&self, s: f64, offset: f64) -> Point {
        if offset == 0.0 {
            return self.at(s);
        }
        self.at(s) + self.normal_at(s) * offset
    }

    /// The unit tangent at `s`, from the chord between `s − h` and `s + h`.
    pub fn tangent(&self, s: f64, h: f64) -> Vector2<f64> {
        let d = self.at(s + h) - self.at(s - h);
        let l = d.norm();
        if l > 1e-12 {
            d / l
        } else {
            Vector2::new(1.0, 0.0)
        }
    }

    /// Arc length and distance of the point of the polyline nearest to `p`.
    pub fn nearest(&self, p: &Point) -> (f64, f64) {
        let n = self.len();
        let mut best = (0.0, f64::INFINITY);
        for i in 0..n {
            let (a, b) = (self.pts[i], self.pts[(i + 1) % n]);
            let t = segment_param(&a, &b, p);
            let d = (a + (b - a) * t - p).norm();
            if d < best.1 {
                best = (self.cum[i] + t * (self.cum[i + 1] - self.cum[i]), d);
            }
        }
        (self.wrap(best.0), best.1)
    }

    /// The arc length in `[lo, hi]` (unwrapped, `lo ≤ hi`) whose offset point is nearest
    /// to `p`, sampled every ~0.25 px (at least 64 samples). Returns an unwrapped arc.
    pub fn nearest_in(&self, p: &Point, lo: f64, hi: f64, offset: f64) -> f64 {
        if !(hi > lo) {
            return lo;
        }
        let span = (hi - lo).min(self.total);
        let steps = ((span / 0.25).ceil() as usize).clamp(64, 1 << 16);
        let mut best = (lo, f64::INFINITY);
        for k in 0..=steps {
            let s = lo + span * k as f64 / steps as f64;
            let d = (self.point(s, offset) - p).norm_squared();
            if d < best.1 {
                best = (s, d);
            }
        }
        best.0
    }

    /// Index of the pixel nearest to `p`.
    pub fn nearest_pixel(&self, p: &Point) -> usize {
        let mut best = (f64::INFINITY, 0);
        for (i, q) in self.pts.iter().enumerate() {
            let d = (q - p).norm_squared();
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }
}
