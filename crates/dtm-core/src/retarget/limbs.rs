//! The lower limbs about their hips (beyond the paper; docs/RETARGET.md).
//!
//! A *branch* is a chain of triangles hanging off the body: a connected set of DTM
//! triangles with at most two neighbours each (the stick figure's sleeves and ears),
//! joined to the rest of the DTM (the triangles with three neighbours, and the
//! branches between them) through exactly one edge, its *chord*. Legs, arms and the
//! head are branches; a *lower* branch is one whose chord lies below the root node in
//! the performer's reference frame (the legs of a person standing upright).
//!
//! Each vertex of a lower branch (its chord's two vertices excepted) is placed by the
//! rotation and scale of its vector to the chord's midpoint — the hip — as in 4.1's
//! node vectors, but about the hip instead of the root. The least-squares transfer
//! carries a leg's motion down from the root through the pelvis triangles, whose shear
//! is the performer's (a wider or narrower pelvis on the subject puts the legs a pixel
//! or two too far out); here the hip's own motion is the whole body's at the subject's
//! hip plus `k` × the performer's hip's deviation from it, and the leg turns about it.
//! "The body" here is a robust affine fit `A` of the motion of the vertices outside all
//! branches (the torso: the legs and arms moving on their own do not pull it); the legs'
//! rotations are taken relative to `A` and `A` is applied again on the subject, so that
//! a whole-body affine motion is still reproduced exactly.

use nalgebra::{Matrix2, Vector2};

use crate::dtm::Branch;
use crate::geom::{pt, Point};

/// A vertex closer than this to its hip (px) keeps its least-squares position: its
/// vector's angle is not defined well enough.
const MIN_ARM_PX: f64 = 1.0;

/// The whole body's motion, as the transfer sees it: the performer's affine motion
/// `p ↦ A p + t` and, for the subject, `s ↦ s + tw + (A − I)(s − cs)`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BodyMotion {
    pub a: Matrix2<f64>,
    pub t: Vector2<f64>,
    pub tw: Vector2<f64>,
    pub cs: Point,
}

impl BodyMotion {
    fn performer(&self, p: &Point) -> Point {
        Point::from(self.a * p.coords + self.t)
    }

    fn subject(&self, s: &Point) -> Point {
        s + self.tw + (self.a - Matrix2::identity()) * (s - self.cs)
    }
}

fn mid(a: &Point, b: &Point) -> Point {
    pt(0.5 * (a.x + b.x), 0.5 * (a.y + b.y))
}

/// Moves the vertices of `branch` in `now` (blended by `weight`) about its hip; `p0` /
/// `pnow` are the performer's reference / current positions, `s0` the still's, `k`
/// the size ratio.
#[allow(clippy::too_many_arguments)]
pub(crate) fn place_about_hip(
    branch: &Branch,
    p0: &[Point],
    pnow: &[Point],
    s0: &[Point],
    body: &BodyMotion,
    k: f64,
    weight: f64,
    now: &mut [Point],
) {
    let Some(ainv) = body.a.try_inverse() else {
        return;
    };
    let [ca, cb] = branch.chord;
    let mp0 = mid(&p0[ca], &p0[cb]);
    let mp1 = mid(&pnow[ca], &pnow[cb]);
    let ms0 = mid(&s0[ca], &s0[cb]);
    let ms1 = body.subject(&ms0) + (mp1 - body.performer(&mp0)) * k;
    for &v in &branch.verts {
        let a = p0[v] - mp0;
        let b = ainv * (pnow[v] - mp1);
        let (na, nb) = (a.norm(), b.norm());
        if !(na >= MIN_ARM_PX && nb > 0.0) {
            continue;
        }
        let theta = (a.x * b.y - a.y * b.x).atan2(a.dot(&b));
        let (sn, cs) = theta.sin_cos();
        let d = (s0[v] - ms0) * (nb / na);
        let q = ms1 + body.a * Vector2::new(cs * d.x - sn * d.y, sn * d.x + cs * d.y);
        if q.x.is_finite() && q.y.is_finite() {
            now[v] += (q - now[v]) * weight;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dtm::{branches_into, BranchScratch};

    /// A strip of `n` quads (two triangles each) along x, hanging off a fan of three
    /// triangles around vertex 0 (the "body").
    fn body_with_leg(n: usize) -> (Vec<Point>, Vec<[usize; 3]>) {
        // Body: a hexagon-ish fan: centre 0, ring 1..=5 (1 and 2 are the chord).
        let mut pts = vec![
            pt(0.0, 0.0),
            pt(2.0, -1.0),
            pt(2.0, 1.0),
            pt(-1.0, 2.0),
            pt(-2.0, 0.0),
            pt(-1.0, -2.0),
        ];
        let mut tris = vec![[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5], [0, 5, 1]];
        let (mut top, mut bot) = (1, 2);
        for i in 0..n {
            let x = 3.0 + i as f64;
            pts.push(pt(x, -1.0));
            pts.push(pt(x, 1.0));
            let (t2, b2) = (pts.len() - 2, pts.len() - 1);
            tris.push([top, t2, bot]);
            tris.push([t2, b2, bot]);
            top = t2;
            bot = b2;
        }
        (pts, tris)
    }

    #[test]
    fn finds_the_leg_and_its_chord() {
        let (pts, tris) = body_with_leg(3);
        let mut out = Vec::new();
        branches_into(&tris, &mut BranchScratch::default(), &mut out);
        assert_eq!(out.len(), 1, "{out:?}");
        let mut chord = out[0].chord;
        chord.sort_unstable();
        assert_eq!(chord, [1, 2]);
        assert_eq!(out[0].verts, (6..pts.len()).collect::<Vec<_>>());
    }

    #[test]
    fn short_bumps_are_not_branches() {
        let (_, tris) = body_with_leg(1);
        let mut out = Vec::new();
        branches_into(&tris, &mut BranchScratch::default(), &mut out);
        assert!(out.is_empty(), "{out:?}");
    }

    #[test]
    fn a_whole_body_affine_motion_is_kept_exactly() {
        let (p0, tris) = body_with_leg(4);
        let mut out = Vec::new();
        branches_into(&tris, &mut BranchScratch::default(), &mut out);
        let a = Matrix2::new(1.1, 0.2, -0.1, 0.9);
        let t = Vector2::new(3.0, -2.0);
        let pnow: Vec<Point> = p0.iter().map(|p| Point::from(a * p.coords + t)).collect();
        // The subject: the performer scaled by 2 and moved; k = 2.
        let k = 2.0;
        let s0: Vec<Point> = p0
            .iter()
            .map(|p| pt(10.0 + 2.0 * p.x, 5.0 + 2.0 * p.y))
            .collect();
        let cs = s0[0];
        let tw = ((a * p0[0].coords + t) - p0[0].coords) * k;
        let body = BodyMotion { a, t, tw, cs };
        let exact: Vec<Point> = s0.iter().map(|s| body.subject(s)).collect();
        let mut now = exact.clone();
        place_about_hip(&out[0], &p0, &pnow, &s0, &body, k, 1.0, &mut now);
        for (q, e) in now.iter().zip(&exact) {
            assert!((q - e).norm() < 1e-9, "{q} vs {e}");
        }
    }

    #[test]
    fn a_leg_turning_about_its_hip_turns_about_the_subjects_hip() {
        let (p0, tris) = body_with_leg(5);
        let mut out = Vec::new();
        branches_into(&tris, &mut BranchScratch::default(), &mut out);
        let hip = mid(&p0[1], &p0[2]);
        let r = nalgebra::Rotation2::new(0.4);
        let mut pnow = p0.clone();
        for &v in &out[0].verts {
            pnow[v] = hip + r * (p0[v] - hip);
        }
        // The subject's leg is twice as long and 1.5× as wide, elsewhere; k = 1.
        let s0: Vec<Point> = p0
            .iter()
            .map(|p| {
                if p.x > 2.0 {
                    pt(40.0 + 2.0 + (p.x - 2.0) * 2.0, 20.0 + 1.5 * p.y)
                } else {
                    pt(40.0 + p.x, 20.0 + 1.5 * p.y)
                }
            })
            .collect();
        let body = BodyMotion {
            a: Matrix2::identity(),
            t: Vector2::zeros(),
            tw: Vector2::zeros(),
            cs: s0[0],
        };
        let mut now = s0.clone();
        place_about_hip(&out[0], &p0, &pnow, &s0, &body, 1.0, 1.0, &mut now);
        let ship = mid(&s0[1], &s0[2]);
        for &v in &out[0].verts {
            let want = ship + r * (s0[v] - ship);
            assert!((now[v] - want).norm() < 1e-9, "{v}: {} vs {want}", now[v]);
        }
        // Half the weight: half way.
        let mut half = s0.clone();
        place_about_hip(&out[0], &p0, &pnow, &s0, &body, 1.0, 0.5, &mut half);
        for &v in &out[0].verts {
            let want = s0[v] + (now[v] - s0[v]) * 0.5;
            assert!((half[v] - want).norm() < 1e-9);
        }
    }
}
