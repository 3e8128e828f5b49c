//! [`Contour`]: a silhouette's outer boundary as an ordered ring of pixels, and the
//! measures taken of it (area, centroid, moments, nearest point, outward offset).

use std::ops::Deref;

use crate::geom::{pt, Point};

/// The outer boundary of one region: the region's own boundary pixels as `[x, y]`,
/// 8-connected, ordered, closed (the last is a neighbour of the first, the first is
/// not repeated), starting at the topmost, then leftmost pixel, clockwise on screen
/// (x right, y down). [`crate::segment::Silhouette::contour`] holds one.
///
/// It reads as a slice of its pixels (`contour[i]`, `contour.len()`, `iter()`);
/// indices past the end wrap with [`Contour::at`].
///
/// ```
/// use dtm_core::contour::Contour;
/// let square = Contour::from(vec![[0, 0], [2, 0], [2, 2], [0, 2]]);
/// assert_eq!(square.at(-1), [0, 2]);
/// assert_eq!(square.centroid(), dtm_core::geom::pt(1.0, 1.0));
/// ```
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Contour {
    points: Vec<[i32; 2]>,
}

impl Contour {
    /// An empty contour.
    pub fn new() -> Self {
        Self::default()
    }

    /// The pixels, in contour order.
    pub fn points(&self) -> &[[i32; 2]] {
        &self.points
    }

    /// The pixel `k` positions from the first, wrapping in both directions.
    /// Panics on an empty contour.
    pub fn at(&self, k: isize) -> [i32; 2] {
        self.points[k.rem_euclid(self.points.len() as isize) as usize]
    }

    /// Makes `self` a copy of `other`, reusing its allocation.
    pub fn copy_from(&mut self, other: &Contour) {
        self.points.clear();
        self.points.extend_from_slice(&other.points);
    }

    pub(crate) fn clear(&mut self) {
        self.points.clear();
    }

    pub(crate) fn push(&mut self, p: [i32; 2]) {
        self.points.push(p);
    }

    /// Area enclosed, as a pixel count estimate: the area of the polygon through the
    /// pixel centres plus half a pixel along the boundary (Pick), so that thin shapes
    /// (one-pixel lines) still have a size. 0 for an empty contour.
    pub fn area(&self) -> f64 {
        let n = self.len();
        if n == 0 {
            return 0.0;
        }
        let mut a2 = 0.0;
        for i in 0..n {
            let p = self[i];
            let q = self[(i + 1) % n];
            a2 += p[0] as f64 * q[1] as f64 - q[0] as f64 * p[1] as f64;
        }
        0.5 * a2.abs() + 0.5 * n as f64 + 1.0
    }

    /// Centroid of the polygon (area centroid; the mean of the points when the
    /// polygon has no area).
    pub fn centroid(&self) -> Point {
        if let Some(m) = Moments::of(self) {
            return m.centre;
        }
        let n = self.len().max(1) as f64;
        let (sx, sy) = self
            .iter()
            .fold((0.0, 0.0), |a, q| (a.0 + q[0] as f64, a.1 + q[1] as f64));
        pt(sx / n, sy / n)
    }

    /// The index of the pixel nearest to `p` (0 for an empty contour).
    pub fn nearest(&self, p: &Point) -> usize {
        let mut best = (f64::INFINITY, 0);
        for (i, c) in self.iter().enumerate() {
            let d = (c[0] as f64 - p.x).powi(2) + (c[1] as f64 - p.y).powi(2);
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }

    /// The pixel `i` moved `offset` pixels outwards along the contour's normal (the
    /// boundary pixel's centre lies half a pixel inside the silhouette's edge).
    pub fn boundary_point(&self, i: usize, offset: f64) -> Point {
        let n = self.len();
        let p = pt(self[i][0] as f64, self[i][1] as f64);
        if n < 3 || offset == 0.0 {
            return p;
        }
        let d = |k: usize| {
            let a = self[(i + n - k % n) % n];
            let b = self[(i + k) % n];
            pt((b[0] - a[0]) as f64, (b[1] - a[1]) as f64)
        };
        let mut t = d(2);
        if t.x == 0.0 && t.y == 0.0 {
            t = d(1);
        }
        let len = (t.x * t.x + t.y * t.y).sqrt();
        if len == 0.0 {
            return p;
        }
        // Clockwise on screen (y down): the outside is on the left of the direction
        // of travel.
        pt(p.x + offset * t.y / len, p.y - offset * t.x / len)
    }
}

impl Deref for Contour {
    type Target = [[i32; 2]];

    fn deref(&self) -> &[[i32; 2]] {
        &self.points
    }
}

impl From<Vec<[i32; 2]>> for Contour {
    fn from(points: Vec<[i32; 2]>) -> Self {
        Self { points }
    }
}

impl<'a> IntoIterator for &'a Contour {
    type Item = &'a [i32; 2];
    type IntoIter = std::slice::Iter<'a, [i32; 2]>;

    fn into_iter(self) -> Self::IntoIter {
        self.points.iter()
    }
}

/// Area, centroid and central second moments of the polygon through a contour's
/// pixel centres (Green's theorem), for comparing a silhouette with the reference one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Moments {
    pub area: f64,
    pub centre: Point,
    /// Central moments ∫(x−cx)², ∫(x−cx)(y−cy), ∫(y−cy)².
    pub mu20: f64,
    pub mu11: f64,
    pub mu02: f64,
}

impl Moments {
    /// `None` for fewer than three points or a polygon without area.
    pub(crate) fn of(contour: &[[i32; 2]]) -> Option<Self> {
        let n = contour.len();
        if n < 3 {
            return None;
        }
        let (ox, oy) = (contour[0][0] as f64, contour[0][1] as f64);
        let (mut a2, mut cx, mut cy) = (0.0, 0.0, 0.0);
        let (mut m20, mut m11, mut m02) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let j = if i + 1 == n { 0 } else { i + 1 };
            let (px, py) = (contour[i][0] as f64 - ox, contour[i][1] as f64 - oy);
            let (qx, qy) = (contour[j][0] as f64 - ox, contour[j][1] as f64 - oy);
            let c = px * qy - qx * py;
            a2 += c;
            cx += (px + qx) * c;
            cy += (py + qy) * c;
            m20 += (px * px + px * qx + qx * qx) * c;
            m02 += (py * py + py * qy + qy * qy) * c;
            m11 += (px * qy + 2.0 * px * py + 2.0 * qx * qy + qx * py) * c;
        }
        if !(a2.abs() > 1e-9) {
            return None;
        }
        let a = 0.5 * a2;
        let (gx, gy) = (cx / (3.0 * a2), cy / (3.0 * a2));
        // Raw moments about the origin point (signed like `a`), then central ones.
        let (m20, m11, m02) = (m20 / 12.0, m11 / 24.0, m02 / 12.0);
        let s = a.signum();
        let m = Self {
            area: a.abs(),
            centre: pt(ox + gx, oy + gy),
            mu20: s * (m20 - a * gx * gx),
            mu11: s * (m11 - a * gx * gy),
            mu02: s * (m02 - a * gy * gy),
        };
        [m.area, m.centre.x, m.centre.y, m.mu20, m.mu11, m.mu02]
            .iter()
            .all(|v| v.is_finite())
            .then_some(m)
    }

    /// Orientation of the main axis, radians in (−π/2, π/2]; `None` when the shape is
    /// nearly isotropic (axis ratio of the second moments below 1.2), where it is noise.
    pub(crate) fn orientation(&self) -> Option<f64> {
        let tr = self.mu20 + self.mu02;
        let det = self.mu20 * self.mu02 - self.mu11 * self.mu11;
        let disc = (0.25 * tr * tr - det).max(0.0).sqrt();
        let (l1, l2) = (0.5 * tr + disc, 0.5 * tr - disc);
        (l2 > 0.0 && l1 > 1.2 * l2).then(|| 0.5 * (2.0 * self.mu11).atan2(self.mu20 - self.mu02))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The boundary pixels of the filled rectangle `[x0, x1] × [y0, y1]`, clockwise
    /// on screen from the top-left.
    fn rect(x0: i32, y0: i32, x1: i32, y1: i32) -> Contour {
        let mut v = Vec::new();
        v.extend((x0..x1).map(|x| [x, y0]));
        v.extend((y0..y1).map(|y| [x1, y]));
        v.extend((x0 + 1..=x1).rev().map(|x| [x, y1]));
        v.extend((y0 + 1..=y1).rev().map(|y| [x0, y]));
        Contour::from(v)
    }

    /// An 8×4 rectangle of pixel centres (0..=8, 0..=4): area 32, centre (4, 2),
    /// μ20 = w³h/12 = 170.67, μ02 = wh³/12 = 42.67, μ11 = 0; main axis
    /// along x. Translated, the moments move with it; turned by 90°, the axis turns.
    #[test]
    fn moments_of_a_rectangle() {
        let m = Moments::of(&rect(0, 0, 8, 4)).expect("moments");
        assert!((m.area - 32.0).abs() < 1e-9);
        assert!((m.centre - pt(4.0, 2.0)).norm() < 1e-9);
        assert!((m.mu20 - 8f64.powi(3) * 4.0 / 12.0).abs() < 1e-9, "{m:?}");
        assert!((m.mu02 - 8.0 * 4f64.powi(3) / 12.0).abs() < 1e-9, "{m:?}");
        assert!(m.mu11.abs() < 1e-9);
        assert!(m.orientation().expect("elongated").abs() < 1e-9);
        let t = Moments::of(&rect(5, -3, 13, 1)).expect("moments");
        assert!((t.centre - pt(9.0, -1.0)).norm() < 1e-9);
        assert!((t.mu20 - m.mu20).abs() < 1e-9 && (t.mu02 - m.mu02).abs() < 1e-9);
        let r = Moments::of(&rect(0, 0, 4, 8)).expect("moments");
        let o = r.orientation().expect("elongated");
        assert!((o.abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-9, "{o}");
        // A square has no main axis.
        let q = Moments::of(&rect(0, 0, 6, 6)).expect("moments");
        assert_eq!(q.orientation(), None);
        assert_eq!(Moments::of(&[[0, 0], [1, 1]]), None);
    }

    #[test]
    fn a_rectangle_has_its_pixel_count_as_area_and_its_centre_as_centroid() {
        let c = rect(2, 3, 9, 7);
        assert_eq!(c.area(), 8.0 * 5.0);
        assert_eq!(c.centroid(), pt(5.5, 5.0));
    }

    #[test]
    fn at_wraps_both_ways_and_nearest_finds_the_pixel() {
        let c = rect(0, 0, 4, 4);
        assert_eq!(c.at(c.len() as isize), c[0]);
        assert_eq!(c.at(-1), c[c.len() - 1]);
        assert_eq!(c[c.nearest(&pt(4.2, 2.1))], [4, 2]);
    }

    #[test]
    fn boundary_points_move_outwards() {
        let c = rect(0, 0, 6, 6);
        let top = c.iter().position(|p| *p == [3, 0]).unwrap();
        let right = c.iter().position(|p| *p == [6, 3]).unwrap();
        assert_eq!(c.boundary_point(top, 0.5), pt(3.0, -0.5));
        assert_eq!(c.boundary_point(right, 0.5), pt(6.5, 3.0));
    }

    #[test]
    fn copy_from_makes_an_equal_contour() {
        let a = rect(1, 1, 5, 3);
        let mut b = Contour::from(vec![[9, 9]]);
        b.copy_from(&a);
        assert_eq!(a, b);
    }
}
