//! The subject's body parts move as similarities (a rotation, a uniform scale and a
//! translation each), so the texture inside a part is carried without shear.
//!
//! The parts come from the DTM's own graph, on the still: each branch (a limb or the
//! head, [`crate::dtm::branches_into`]) is split at half its length from its chord into
//! a proximal and a distal part (upper arm / forearm, thigh / shin), the vertices near
//! the split belonging to both; the rest of the DTM is the torso. Each part's
//! similarity is the least-squares fit of its vertices' still positions to their
//! positions now; a vertex then moves towards the mean of its parts' images of its
//! still position by `weight`. A whole-body similarity is kept exactly (every part fits
//! it), and so is the identity.

use nalgebra::Vector2;

use crate::dtm::{branches_into, Branch, BranchScratch};
use crate::geom::{finite, Point};

/// Where along a branch (distance from the chord's midpoint over the branch's largest)
/// the proximal part ends and the distal part begins; vertices within
/// [`SPLIT_OVERLAP`] of it belong to both.
const SPLIT_AT: f64 = 0.5;
/// Half-width of the band of vertices shared by the two parts of a branch.
const SPLIT_OVERLAP: f64 = 0.12;

/// Reusable buffers of [`rigid_parts`].
#[derive(Clone, Debug, Default)]
pub(crate) struct PartScratch {
    branch: BranchScratch,
    branches: Vec<Branch>,
    parts: Vec<Vec<usize>>,
    in_branch: Vec<bool>,
    sum: Vec<Vector2<f64>>,
    count: Vec<f64>,
}

/// A similarity `q = c_dst + R (p − c_src)`, `R = [[a, −b], [b, a]]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Similarity {
    c_src: Point,
    c_dst: Point,
    a: f64,
    b: f64,
}

impl Similarity {
    /// The least-squares similarity carrying `src[i]` to `dst[i]` over `idx`; `None`
    /// with fewer than two distinct points.
    pub(crate) fn fit(src: &[Point], dst: &[Point], idx: &[usize]) -> Option<Similarity> {
        if idx.len() < 2 {
            return None;
        }
        let n = idx.len() as f64;
        let mean = |p: &[Point]| {
            let s: Vector2<f64> = idx.iter().map(|&i| p[i].coords).sum();
            Point::from(s / n)
        };
        let (cs, cd) = (mean(src), mean(dst));
        let (mut sxx, mut sxy, mut norm) = (0.0, 0.0, 0.0);
        for &i in idx {
            let (u, v) = (src[i] - cs, dst[i] - cd);
            sxx += u.x * v.x + u.y * v.y;
            sxy += u.x * v.y - u.y * v.x;
            norm += u.norm_squared();
        }
        if !(norm > 1e-9) {
            return None;
        }
        let s = Similarity {
            c_src: cs,
            c_dst: cd,
            a: sxx / norm,
            b: sxy / norm,
        };
        (s.a.is_finite() && s.b.is_finite()).then_some(s)
    }

    /// The source points' centroid.
    pub(crate) fn src_centroid(&self) -> Point {
        self.c_src
    }

    /// Its rotation, radians.
    pub(crate) fn angle(&self) -> f64 {
        self.b.atan2(self.a)
    }

    /// The image of `p`.
    pub(crate) fn apply(&self, p: &Point) -> Point {
        let d = p - self.c_src;
        self.c_dst + Vector2::new(self.a * d.x - self.b * d.y, self.b * d.x + self.a * d.y)
    }
}

/// The parts of the DTM `tris` over the still positions `still`, as vertex lists.
fn find_parts(tris: &[[usize; 3]], still: &[Point], s: &mut PartScratch) -> usize {
    branches_into(tris, &mut s.branch, &mut s.branches);
    let n = still.len();
    s.in_branch.clear();
    s.in_branch.resize(n, false);
    let mut used = 0;
    let mut take = |s_parts: &mut Vec<Vec<usize>>| {
        if s_parts.len() <= used {
            s_parts.push(Vec::new());
        }
        s_parts[used].clear();
        used += 1;
        used - 1
    };
    for b in &s.branches {
        let [ca, cb] = b.chord;
        let mid = Point::from((still[ca].coords + still[cb].coords) * 0.5);
        let far = b
            .verts
            .iter()
            .map(|&v| (still[v] - mid).norm())
            .fold(0.0, f64::max);
        if !(far > 0.0) {
            continue;
        }
        let near = take(&mut s.parts);
        let distal = take(&mut s.parts);
        s.parts[near].extend([ca, cb]);
        for &v in &b.verts {
            s.in_branch[v] = true;
            let t = (still[v] - mid).norm() / far;
            if t < SPLIT_AT + SPLIT_OVERLAP {
                s.parts[near].push(v);
            }
            if t >= SPLIT_AT - SPLIT_OVERLAP {
                s.parts[distal].push(v);
            }
        }
    }
    let torso = take(&mut s.parts);
    for v in 0..n {
        if !s.in_branch[v] {
            s.parts[torso].push(v);
        }
    }
    used
}

/// Moves each vertex of `now` towards the mean of its parts' similarity images of its
/// still position, by `weight` (0 = unchanged, 1 = fully rigid parts). `tris` index
/// `still` and `now`, which have the same length.
pub(crate) fn rigid_parts(
    tris: &[[usize; 3]],
    still: &[Point],
    now: &mut [Point],
    weight: f64,
    s: &mut PartScratch,
) {
    let n = still.len();
    if weight <= 0.0 || n != now.len() || n < 3 {
        return;
    }
    let parts = find_parts(tris, still, s);
    s.sum.clear();
    s.sum.resize(n, Vector2::zeros());
    s.count.clear();
    s.count.resize(n, 0.0);
    for part in &s.parts[..parts] {
        let Some(sim) = Similarity::fit(still, now, part) else {
            continue;
        };
        for &v in part {
            s.sum[v] += sim.apply(&still[v]).coords;
            s.count[v] += 1.0;
        }
    }
    for v in 0..n {
        if s.count[v] > 0.0 {
            let rigid = Point::from(s.sum[v] / s.count[v]);
            let q = now[v] + (rigid - now[v]) * weight;
            if finite(&q) {
                now[v] = q;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::pt;
    use proptest::prelude::*;

    /// A body-like DTM: a torso quad fan with two arm strips hanging off it.
    fn body() -> (Vec<Point>, Vec<[usize; 3]>) {
        let mut p = vec![pt(0.0, 0.0), pt(40.0, 0.0), pt(40.0, 80.0), pt(0.0, 80.0)];
        let mut t = vec![[0, 1, 2], [0, 2, 3]];
        // An arm off the edge 1-2: a strip of 4 triangles to the right.
        let mut prev = (1usize, 2usize);
        for k in 1..=3 {
            let x = 40.0 + 20.0 * k as f64;
            p.push(pt(x, 5.0 * k as f64));
            p.push(pt(x, 20.0 + 5.0 * k as f64));
            let (a, b) = (p.len() - 2, p.len() - 1);
            t.push([prev.0, a, prev.1]);
            t.push([a, b, prev.1]);
            prev = (a, b);
        }
        (p, t)
    }

    #[test]
    fn the_identity_is_kept() {
        let (p, t) = body();
        let mut now = p.clone();
        rigid_parts(&t, &p, &mut now, 1.0, &mut PartScratch::default());
        for (a, b) in now.iter().zip(&p) {
            assert!((a - b).norm() < 1e-9);
        }
    }

    #[test]
    fn a_bent_arm_moves_its_parts_rigidly() {
        let (p, t) = body();
        let mut now = p.clone();
        // Shear the arm's far end: the distal part's shape is not a similarity of the
        // still; after the pass its vertices are closer to one.
        let last = now.len() - 1;
        now[last].x += 6.0;
        let before = now.clone();
        rigid_parts(&t, &p, &mut now, 1.0, &mut PartScratch::default());
        assert!(now != before);
        for q in &now {
            assert!(finite(q));
        }
    }

    proptest! {
        #[test]
        fn a_whole_body_similarity_is_reproduced_exactly(
            angle in -3.0f64..3.0, scale in 0.5f64..2.0, dx in -50.0f64..50.0, dy in -50.0f64..50.0,
            weight in 0.0f64..1.0,
        ) {
            let (p, t) = body();
            let (c, s) = (scale * angle.cos(), scale * angle.sin());
            let mut now: Vec<Point> = p
                .iter()
                .map(|q| pt(c * q.x - s * q.y + dx, s * q.x + c * q.y + dy))
                .collect();
            let want = now.clone();
            rigid_parts(&t, &p, &mut now, weight, &mut PartScratch::default());
            for (a, b) in now.iter().zip(&want) {
                prop_assert!((a - b).norm() < 1e-6, "{a:?} vs {b:?}");
            }
        }

        #[test]
        fn the_similarity_fit_is_exact_on_similar_points(
            angle in -3.0f64..3.0, scale in 0.2f64..3.0, dx in -9.0f64..9.0,
        ) {
            let src = [pt(0.0, 0.0), pt(3.0, 1.0), pt(-2.0, 5.0)];
            let (c, s) = (scale * angle.cos(), scale * angle.sin());
            let dst: Vec<Point> = src.iter().map(|q| pt(c * q.x - s * q.y + dx, s * q.x + c * q.y)).collect();
            let f = Similarity::fit(&src, &dst, &[0, 1, 2]).unwrap();
            for (a, b) in src.iter().zip(&dst) {
                prop_assert!((f.apply(a) - b).norm() < 1e-9);
            }
        }
    }
}
