//! The subject's outline follows the performer's along the DTM's boundary ring (beyond
//! the paper; docs/RETARGET.md).
//!
//! After the least-squares transfer (and the legs' placement), each vertex is compared
//! with what its neighbours along the ring say: its nearest reference vertices along
//! the ring ([`RING_NEIGHBOURS`], alternating sides), and the affine map `F` that
//! carries them from their performer positions now to their subject positions now.
//!
//! - A vertex **born** during tracking moves towards `F`'s image of its own performer
//!   position now (weight `born_vertex_blend`). Its least-squares position rests on a
//!   reference position pulled back through its neighbours' motion, which at a joint
//!   (an elbow that bends, a torso side that an arm uncovers) mixes two body parts; the
//!   performer's outline now, carried over by the neighbours, does not.
//! - A **reference** vertex moves towards the same neighbours' estimate in displacement
//!   form (weight `ring_blend`): the neighbours' subject motion (still → now, an affine
//!   fit) at its still position, plus its own deviation from the neighbours' performer
//!   motion (reference → now), carried over by `F`'s linear part. For an affine motion
//!   of the whole performer the performer fit is that motion (the deviation is zero)
//!   and the subject fit is the subject's exact motion, so reference vertices stay
//!   exact. Born vertices do not: `F` carries the performer's outline, not the
//!   correspondence that gave them their still positions, so under a whole-body affine
//!   motion they move off the still positions' exact image by as much as the
//!   correspondence is not affine over their neighbours (the translation clip: −0.0005
//!   IoU over seven sizes, docs/RETARGET.md).
//!
//! A fit over nearly collinear neighbours can be finite but wild: a vertex moves at most
//! as far as its farthest neighbour lies from it (else it stays).

use crate::geom::{finite, Affine, Point};

/// Reference vertices along the ring that a vertex is compared with.
pub(crate) const RING_NEIGHBOURS: usize = 8;

/// Reusable buffers of [`follow_ring`].
#[derive(Clone, Debug, Default)]
pub(crate) struct RingScratch {
    placed: Vec<Point>,
    near: Vec<usize>,
}

/// One frame as [`follow_ring`] sees it, every slice in ring order: `is_ref[i]` —
/// vertex `i` is a reference vertex; `p0` / `pnow` — the performer's reference / current
/// positions; `s0` — the still's.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RingFrame<'a> {
    is_ref: &'a [bool],
    p0: &'a [Point],
    pnow: &'a [Point],
    s0: &'a [Point],
}

impl<'a> RingFrame<'a> {
    pub(crate) fn new(
        is_ref: &'a [bool],
        p0: &'a [Point],
        pnow: &'a [Point],
        s0: &'a [Point],
    ) -> Self {
        Self {
            is_ref,
            p0,
            pnow,
            s0,
        }
    }
}

/// Moves `now` (the subject's positions, in ring order) as the module docs say;
/// `born_weight` and `ref_weight` are the two blends (0 = leave as is, 1 = fully).
pub(crate) fn follow_ring(
    f: &RingFrame,
    born_weight: f64,
    ref_weight: f64,
    now: &mut [Point],
    s: &mut RingScratch,
) {
    let RingFrame {
        is_ref,
        p0,
        pnow,
        s0,
    } = *f;
    let n = now.len();
    if is_ref.len() != n || p0.len() != n || pnow.len() != n || s0.len() != n {
        return;
    }
    let refs = is_ref.iter().filter(|&&r| r).count();
    if n < 4 || refs < 4 {
        return;
    }
    // Every vertex is compared with the least-squares positions, not with neighbours
    // already moved.
    s.placed.clear();
    s.placed.extend_from_slice(now);
    for u in 0..n {
        let w = if is_ref[u] { ref_weight } else { born_weight };
        // (A NaN weight counts as 0.)
        if w.is_nan() || w <= 0.0 {
            continue;
        }
        let want = RING_NEIGHBOURS.min(refs - usize::from(is_ref[u]));
        s.near.clear();
        let mut d = 1;
        while s.near.len() < want && d <= n / 2 {
            for i in [(u + d) % n, (u + n - d) % n] {
                if s.near.len() < want && is_ref[i] && i != u && !s.near.contains(&i) {
                    s.near.push(i);
                }
            }
            d += 1;
        }
        let placed = &s.placed;
        let Some(fw) = Affine::fit_weighted(s.near.iter().map(|&i| (pnow[i], placed[i], 1.0)))
        else {
            continue;
        };
        let q = if is_ref[u] {
            let a = Affine::fit_weighted(s.near.iter().map(|&i| (p0[i], pnow[i], 1.0)));
            let b = Affine::fit_weighted(s.near.iter().map(|&i| (s0[i], placed[i], 1.0)));
            let (Some(a), Some(b)) = (a, b) else {
                continue;
            };
            b.apply(&s0[u]) + fw.a * (pnow[u] - a.apply(&p0[u]))
        } else {
            fw.apply(&pnow[u])
        };
        let reach = s
            .near
            .iter()
            .map(|&i| (placed[i] - placed[u]).norm())
            .fold(0.0, f64::max);
        if finite(&q) && (q - placed[u]).norm() <= reach {
            now[u] += (q - now[u]) * w;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::pt;
    use nalgebra::Matrix2;

    /// An irregular ring of `n` points (a star-ish outline).
    fn ring(n: usize) -> Vec<Point> {
        (0..n)
            .map(|i| {
                let a = i as f64 / n as f64 * std::f64::consts::TAU;
                let r = 10.0 + 3.0 * (3.0 * a).sin() + (i % 2) as f64;
                pt(50.0 + r * a.cos(), 40.0 + 1.3 * r * a.sin())
            })
            .collect()
    }

    fn affine(a: [f64; 4], t: [f64; 2]) -> Affine {
        Affine {
            a: Matrix2::new(a[0], a[1], a[2], a[3]),
            t: nalgebra::Vector2::new(t[0], t[1]),
        }
    }

    #[test]
    fn a_whole_body_affine_motion_stays_exact() {
        let p0 = ring(14);
        // A correspondence that is not affine: the still is a bent copy.
        let s0: Vec<Point> = p0
            .iter()
            .map(|p| {
                pt(
                    2.0 * p.x + 0.01 * p.y * p.y,
                    1.5 * p.y + 3.0 * (p.x * 0.2).sin(),
                )
            })
            .collect();
        let m = affine([0.9, -0.3, 0.35, 1.05], [4.0, -2.0]);
        let pnow: Vec<Point> = p0.iter().map(|p| m.apply(p)).collect();
        // The subject's exact motion, affine in the still's coordinates.
        let b = affine([0.9, -0.3, 0.35, 1.05], [7.0, 1.0]);
        let exact: Vec<Point> = s0.iter().map(|s| b.apply(s)).collect();
        let mut now = exact.clone();
        let is_ref = vec![true; p0.len()];
        let f = RingFrame::new(&is_ref, &p0, &pnow, &s0);
        follow_ring(&f, 1.0, 1.0, &mut now, &mut RingScratch::default());
        for (q, e) in now.iter().zip(&exact) {
            assert!((q - e).norm() < 1e-9, "{q:?} {e:?}");
        }
        // A reference vertex the least squares put off (its neighbours exact) goes back
        // to its exact position at weight 1, half way at weight 0.5.
        for (w, back) in [(1.0, 1.0), (0.5, 0.5)] {
            let mut now = exact.clone();
            let off = nalgebra::Vector2::new(1.5, -2.5);
            now[3] += off;
            follow_ring(&f, 0.0, w, &mut now, &mut RingScratch::default());
            let want = exact[3] + off * (1.0 - back);
            assert!((now[3] - want).norm() < 1e-9, "{w}: {:?} {want:?}", now[3]);
        }
    }

    #[test]
    fn a_born_vertex_follows_the_performers_outline() {
        let pnow = ring(12);
        // The subject now is an affine image of the performer now.
        let g = affine([1.4, 0.2, -0.1, 1.2], [-5.0, 3.0]);
        let exact: Vec<Point> = pnow.iter().map(|p| g.apply(p)).collect();
        let mut now = exact.clone();
        // Vertex 5 was born: its least-squares position is off, and so are its
        // (pulled-back) reference and still positions, which must not matter.
        now[5] += nalgebra::Vector2::new(3.0, -2.0);
        let mut is_ref = vec![true; pnow.len()];
        is_ref[5] = false;
        let mut p0 = pnow.clone();
        p0[5] = pt(0.0, 0.0);
        let mut s0 = exact.clone();
        s0[5] = pt(-9.0, 9.0);
        let mut half = now.clone();
        let f = RingFrame::new(&is_ref, &p0, &pnow, &s0);
        follow_ring(&f, 1.0, 0.0, &mut now, &mut RingScratch::default());
        for (q, e) in now.iter().zip(&exact) {
            assert!((q - e).norm() < 1e-9, "{q:?} {e:?}");
        }
        // Half the weight: half way; reference vertices untouched at weight 0.
        follow_ring(&f, 0.5, 0.0, &mut half, &mut RingScratch::default());
        let want = exact[5] + nalgebra::Vector2::new(1.5, -1.0);
        assert!((half[5] - want).norm() < 1e-9, "{:?}", half[5]);
        for i in (0..12).filter(|&i| i != 5) {
            assert_eq!(half[i], exact[i]);
        }
    }

    #[test]
    fn born_neighbours_across_the_rings_start_follow_it_too() {
        let pnow = ring(12);
        let g = affine([0.8, -0.4, 0.3, 1.1], [2.0, 6.0]);
        let exact: Vec<Point> = pnow.iter().map(|p| g.apply(p)).collect();
        let mut now = exact.clone();
        now[0] += nalgebra::Vector2::new(-2.0, 1.0);
        now[11] += nalgebra::Vector2::new(2.5, 2.0);
        let mut is_ref = vec![true; 12];
        is_ref[0] = false;
        is_ref[11] = false;
        let f = RingFrame::new(&is_ref, &pnow, &pnow, &exact);
        follow_ring(&f, 1.0, 0.0, &mut now, &mut RingScratch::default());
        for (q, e) in now.iter().zip(&exact) {
            assert!((q - e).norm() < 1e-9, "{q:?} {e:?}");
        }
    }

    #[test]
    fn too_few_reference_vertices_change_nothing() {
        let p = ring(6);
        let mut now = p.clone();
        now[0].x += 1.0;
        let before = now.clone();
        let is_ref = [true, true, true, false, false, false];
        let f = RingFrame::new(&is_ref, &p, &p, &p);
        follow_ring(&f, 1.0, 1.0, &mut now, &mut RingScratch::default());
        assert_eq!(now, before);
    }
}
