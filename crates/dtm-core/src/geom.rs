//! Small 2-D geometry shared by the algorithm modules: points and affine maps.
//!
//! Image coordinates throughout: x to the right, y down, origin at the centre of the
//! top-left pixel.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// A point in image coordinates (pixels).
pub type Point = nalgebra::Point2<f64>;

/// Builds a [`Point`].
pub fn pt(x: f64, y: f64) -> Point {
    Point::new(x, y)
}

/// The parameter `t ∈ [0, 1]` of the point of the segment `ab` nearest to `q`
/// (`a + t (b − a)`; 0 when the segment has no length).
pub fn segment_param(a: &Point, b: &Point, q: &Point) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    if l2 > 0.0 {
        ((q - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// Distance from `q` to the segment `ab` (to `a` when the segment has no length).
///
/// ```
/// use dtm_core::geom::{pt, segment_distance};
/// assert_eq!(segment_distance(&pt(0.0, 0.0), &pt(4.0, 0.0), &pt(2.0, 3.0)), 3.0);
/// assert_eq!(segment_distance(&pt(0.0, 0.0), &pt(4.0, 0.0), &pt(7.0, 4.0)), 5.0);
/// ```
pub fn segment_distance(a: &Point, b: &Point, q: &Point) -> f64 {
    (a + (b - a) * segment_param(a, b, q) - q).norm()
}

/// Twice the signed area of the triangle `a b c` (positive when `a b c` turns
/// counter-clockwise in a y-up frame, i.e. clockwise on screen with y down).
pub fn cross(a: &Point, b: &Point, c: &Point) -> f64 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

/// `v.floor()` as an integer, without a call into libm (the build targets x86-64
/// without SSE4.1's rounding instruction); values far outside `i64` saturate, NaN
/// gives 0.
///
/// ```
/// use dtm_core::geom::floor_i64;
/// assert_eq!((floor_i64(2.7), floor_i64(-2.1), floor_i64(-3.0)), (2, -3, -3));
/// assert_eq!((floor_i64(-1e30), floor_i64(1e30)), (i64::MIN, i64::MAX));
/// ```
#[inline(always)]
pub fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    t.saturating_sub(i64::from((t as f64) > v))
}

/// `v.round() as i32` (halves away from zero, saturating, NaN gives 0), without a call
/// into libm (see [`floor_i64`]).
///
/// ```
/// use dtm_core::geom::round_i32;
/// assert_eq!((round_i32(2.5), round_i32(-2.5), round_i32(0.49999999999999994)), (3, -3, 0));
/// assert_eq!((round_i32(-1e30), round_i32(f64::NAN)), (i32::MIN, 0));
/// ```
#[inline(always)]
pub fn round_i32(v: f64) -> i32 {
    // The fraction left by truncation is exact (Sterbenz), so its halves are too.
    let t = v as i64;
    let f = v - t as f64;
    let r = t
        .saturating_add(i64::from(f >= 0.5))
        .saturating_sub(i64::from(f <= -0.5));
    r.clamp(i32::MIN.into(), i32::MAX.into()) as i32
}

/// Both coordinates of `p` are finite (no NaN, no ±∞).
pub fn finite(p: &Point) -> bool {
    p.x.is_finite() && p.y.is_finite()
}

/// Unsigned area of the triangle `a b c`.
pub fn triangle_area(a: &Point, b: &Point, c: &Point) -> f64 {
    0.5 * cross(a, b, c).abs()
}

/// A 2-D affine map `p ↦ A p + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Affine {
    /// The linear part.
    pub a: Matrix2<f64>,
    /// The translation.
    pub t: Vector2<f64>,
}

impl Default for Affine {
    fn default() -> Self {
        Self::identity()
    }
}

impl Affine {
    /// The identity map.
    pub fn identity() -> Self {
        Self {
            a: Matrix2::identity(),
            t: Vector2::zeros(),
        }
    }

    /// A pure translation.
    pub fn translation(dx: f64, dy: f64) -> Self {
        Self {
            a: Matrix2::identity(),
            t: Vector2::new(dx, dy),
        }
    }

    /// Applies the map to a point.
    pub fn apply(&self, p: &Point) -> Point {
        Point::from(self.a * p.coords + self.t)
    }

    /// `self ∘ other`: first `other`, then `self`.
    pub fn compose(&self, other: &Affine) -> Affine {
        Affine {
            a: self.a * other.a,
            t: self.a * other.t + self.t,
        }
    }

    /// The inverse map, or `None` when the linear part is singular.
    pub fn inverse(&self) -> Option<Affine> {
        let inv = self.a.try_inverse()?;
        Some(Affine {
            a: inv,
            t: -(inv * self.t),
        })
    }

    /// Determinant of the linear part (negative: the map flips orientation).
    pub fn det(&self) -> f64 {
        self.a.determinant()
    }

    /// The unique affine map taking triangle `src` onto triangle `dst`, or `None`
    /// when `src` is degenerate.
    pub fn from_triangles(src: &[Point; 3], dst: &[Point; 3]) -> Option<Affine> {
        let s = Matrix3::new(
            src[0].x, src[1].x, src[2].x, //
            src[0].y, src[1].y, src[2].y, //
            1.0, 1.0, 1.0,
        );
        let inv = s.try_inverse()?;
        let dx = Vector3::new(dst[0].x, dst[1].x, dst[2].x);
        let dy = Vector3::new(dst[0].y, dst[1].y, dst[2].y);
        let rx = inv.transpose() * dx;
        let ry = inv.transpose() * dy;
        Some(Affine {
            a: Matrix2::new(rx[0], rx[1], ry[0], ry[1]),
            t: Vector2::new(rx[2], ry[2]),
        })
    }

    /// Least-squares affine map taking `src[i]` to `dst[i]` (at least three points
    /// not on one line), or `None` when degenerate.
    pub fn fit(src: &[Point], dst: &[Point]) -> Option<Affine> {
        if src.len() != dst.len() {
            return None;
        }
        Self::fit_weighted(src.iter().zip(dst).map(|(s, d)| (*s, *d, 1.0)))
    }

    /// Weighted least-squares affine map taking each `(src, dst, weight)` pair's `src`
    /// to its `dst` (at least three points of positive weight not on one line), or
    /// `None` when degenerate.
    pub fn fit_weighted(pairs: impl IntoIterator<Item = (Point, Point, f64)>) -> Option<Affine> {
        let mut ata = Matrix3::<f64>::zeros();
        let mut atx = Vector3::<f64>::zeros();
        let mut aty = Vector3::<f64>::zeros();
        let mut count = 0usize;
        for (s, d, w) in pairs {
            if !(w > 0.0) {
                continue;
            }
            let v = Vector3::new(s.x, s.y, 1.0);
            ata += v * v.transpose() * w;
            atx += v * (d.x * w);
            aty += v * (d.y * w);
            count += 1;
        }
        if count < 3 {
            return None;
        }
        let inv = ata.try_inverse()?;
        let rx = inv * atx;
        let ry = inv * aty;
        let m = Affine {
            a: Matrix2::new(rx[0], rx[1], ry[0], ry[1]),
            t: Vector2::new(rx[2], ry[2]),
        };
        (m.a.iter().all(|v| v.is_finite()) && m.t.iter().all(|v| v.is_finite())).then_some(m)
    }

    /// Robust affine map taking `src[i]` to `dst[i]`: iteratively reweighted least
    /// squares with Cauchy weights `1 / (1 + (r/scale)²)` of each point's distance `r`
    /// from the fit, `rounds` refits after the first. `base[i]` is point `i`'s weight
    /// (0 = not used; an empty slice = all 1). `closeness` receives, per point, its base
    /// weight × its final Cauchy weight. An exact affine motion is found exactly (every
    /// closeness then equals the base weight).
    pub fn fit_robust(
        src: &[Point],
        dst: &[Point],
        base: &[f64],
        scale: f64,
        rounds: usize,
        closeness: &mut Vec<f64>,
    ) -> Option<Affine> {
        let n = src.len().min(dst.len());
        let b = |i: usize| base.get(i).copied().unwrap_or(1.0).max(0.0);
        closeness.clear();
        closeness.extend((0..n).map(b));
        let mut g = Self::fit_weighted((0..n).map(|i| (src[i], dst[i], closeness[i])))?;
        if !(scale > 0.0) {
            return Some(g);
        }
        for round in 0..=rounds {
            for (i, c) in closeness.iter_mut().enumerate() {
                let r = (dst[i] - g.apply(&src[i])).norm() / scale;
                *c = if r.is_finite() {
                    b(i) / (1.0 + r * r)
                } else {
                    0.0
                };
            }
            if round == rounds {
                break;
            }
            match Self::fit_weighted((0..n).map(|i| (src[i], dst[i], closeness[i]))) {
                Some(h) => g = h,
                None => break,
            }
        }
        Some(g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_map_is_exact_and_invertible() {
        let src = [pt(0.0, 0.0), pt(10.0, 0.0), pt(0.0, 5.0)];
        let dst = [pt(3.0, 4.0), pt(12.0, 7.0), pt(1.0, 9.0)];
        let m = Affine::from_triangles(&src, &dst).unwrap();
        for (s, d) in src.iter().zip(&dst) {
            assert!((m.apply(s) - d).norm() < 1e-9);
        }
        let back = m.inverse().unwrap();
        assert!((back.apply(&dst[1]) - src[1]).norm() < 1e-9);
        let fit = Affine::fit(&src, &dst).unwrap();
        assert!((fit.a - m.a).norm() < 1e-9 && (fit.t - m.t).norm() < 1e-9);
    }

    #[test]
    fn weighted_fit_ignores_zero_weights() {
        let m = Affine {
            a: Matrix2::new(1.1, 0.2, -0.1, 0.9),
            t: Vector2::new(4.0, -2.0),
        };
        let src = [
            pt(0.0, 0.0),
            pt(10.0, 0.0),
            pt(0.0, 5.0),
            pt(7.0, 7.0),
            pt(3.0, 1.0),
        ];
        let mut pairs: Vec<(Point, Point, f64)> =
            src.iter().map(|s| (*s, m.apply(s), 1.0)).collect();
        // An outlier that only a weight of zero keeps out.
        pairs.push((pt(5.0, 5.0), pt(50.0, 50.0), 0.0));
        let fit = Affine::fit_weighted(pairs.iter().copied()).unwrap();
        assert!((fit.a - m.a).norm() < 1e-9 && (fit.t - m.t).norm() < 1e-9);
        pairs.last_mut().unwrap().2 = 1.0;
        let off = Affine::fit_weighted(pairs.iter().copied()).unwrap();
        let q = pt(5.0, 5.0);
        assert!((off.apply(&q) - m.apply(&q)).norm() > 1.0);
        // Fewer than three weighted points, or collinear ones: no fit.
        assert!(Affine::fit_weighted(pairs.iter().take(2).copied()).is_none());
        let line = [pt(0.0, 0.0), pt(1.0, 1.0), pt(2.0, 2.0)];
        assert!(Affine::fit(&line, &line).is_none());
    }

    #[test]
    fn robust_fit_is_robust_to_a_limb() {
        // A body moved by an affine map, except four "arm" points that rotate on their own.
        let g = Affine {
            a: Matrix2::new(1.05, -0.08, 0.06, 0.97),
            t: Vector2::new(12.0, -3.0),
        };
        let mut p0 = Vec::new();
        for i in 0..40 {
            let a = i as f64 * std::f64::consts::TAU / 40.0;
            p0.push(pt(100.0 + 30.0 * a.cos(), 100.0 + 60.0 * a.sin()));
        }
        let mut now: Vec<_> = p0.iter().map(|p| g.apply(p)).collect();
        for (k, q) in now.iter_mut().enumerate().take(4) {
            *q += Vector2::new(0.0, -25.0 - 5.0 * k as f64);
        }
        let mut close = Vec::new();
        let fit = Affine::fit_robust(&p0, &now, &[], 4.0, 4, &mut close).unwrap();
        // Within a quarter pixel of the body's motion on every body point (the limb keeps
        // a small weight: ≈ 1/40 of a body point's).
        let worst = p0[4..]
            .iter()
            .map(|p| (fit.apply(p) - g.apply(p)).norm())
            .fold(0.0, f64::max);
        assert!(worst < 0.25, "{worst}");
        assert!(close[..4].iter().all(|&c| c < 0.05), "{close:?}");
        assert!(close[4..].iter().all(|&c| c > 0.99), "{close:?}");
        // A whole-body affine motion is found exactly, every vertex on it.
        let exact: Vec<_> = p0.iter().map(|p| g.apply(p)).collect();
        let fit = Affine::fit_robust(&p0, &exact, &[], 4.0, 4, &mut close).unwrap();
        assert!((fit.a - g.a).norm() < 1e-9 && (fit.t - g.t).norm() < 1e-9);
        assert!(close.iter().all(|&c| (c - 1.0).abs() < 1e-9));
    }

    #[test]
    fn degenerate_triangle_has_no_map() {
        let src = [pt(0.0, 0.0), pt(1.0, 1.0), pt(2.0, 2.0)];
        assert!(Affine::from_triangles(&src, &src).is_none());
    }

    proptest::proptest! {
        /// [`round_i32`] is `f64::round` cast to `i32`: near halves, in the pixels'
        /// range and far beyond it.
        #[test]
        fn rounding_without_libm_equals_round(
            k in -2_000_000i64..2_000_000, e in -3i32..3, wide in proptest::num::f64::ANY,
        ) {
            let half = k as f64 * 0.5;
            for v in [half, half + f64::from(e) * 1e-9, f64::from(e) * 0.25 + k as f64 / 256.0, wide] {
                proptest::prop_assert_eq!(round_i32(v), v.round() as i32, "{}", v);
            }
            let (next_up, next_down) = (f64::from_bits(half.to_bits().wrapping_add(1)), f64::from_bits(half.to_bits().wrapping_sub(1)));
            for v in [next_up, next_down] {
                proptest::prop_assert_eq!(round_i32(v), v.round() as i32, "{}", v);
            }
        }
    }
}
