//! Unfolding the subject's mesh: the last step of the motion transfer.
//!
//! A triangle whose subject position now is flipped or degenerate (while it is proper
//! in a reference shape: the still, or else the performer's frame now) folds the
//! warped texture over itself. The vertices of the folded triangles form a region;
//! the region's vertices are moved towards the shape's positions carried by the
//! similarity that best maps the shape onto *now* on the region's unfolded
//! surroundings (its ring of neighbouring vertices), by the smallest
//! of the blends ¼, ½, ¾, 1 after which no triangle touching the region is folded.
//! When no blend unfolds it, the region grows by one ring of triangles and the step is
//! repeated, up to a quarter of the mesh; a fold that needs more is left as it was
//! (one similarity over that much of the body would lose the pose). A similarity
//! keeps orientation, so a region moved fully never folds inside; only its seam can,
//! which is what the growing handles.

use super::parts::Similarity;
use crate::geom::{cross, Point};

/// Reusable buffers (no allocation per frame once grown).
#[derive(Debug, Default)]
pub(super) struct UnfoldScratch {
    in_region: Vec<bool>,
    in_ring: Vec<bool>,
    touching: Vec<usize>,
    original: Vec<Point>,
    target: Vec<Point>,
    marked: Vec<usize>,
}

/// The blends tried, smallest first.
const BLENDS: [f64; 4] = [0.25, 0.5, 0.75, 1.0];

/// The region never grows past this fraction of the vertices: a fold that only a
/// large part of the body could undo is left as it is (moving that much of the body to
/// one similarity would lose the pose).
const MAX_REGION_FRACTION: f64 = 0.25;

/// Whether triangle `t` is proper in `shape` and folded in `now`.
fn folded(t: &[usize; 3], shape: &[Point], now: &[Point]) -> bool {
    cross(&shape[t[0]], &shape[t[1]], &shape[t[2]]) > 0.0
        && !(cross(&now[t[0]], &now[t[1]], &now[t[2]]) > 0.0)
}

/// Unfolds `now` in place (see the module doc) towards `still` (the shape) in at most
/// `max_rounds` growths of the region (never past a quarter of the vertices; a fold
/// left is left as it was); returns the number of triangles still folded
/// (among those proper in `still`).
pub(super) fn unfold(
    tris: &[[usize; 3]],
    still: &[Point],
    now: &mut [Point],
    max_rounds: u32,
    s: &mut UnfoldScratch,
) -> usize {
    let n = now.len();
    let count = |now: &[Point]| tris.iter().filter(|t| folded(t, still, now)).count();
    if max_rounds == 0 || count(now) == 0 {
        return count(now);
    }
    s.in_region.clear();
    s.in_region.resize(n, false);
    for t in tris.iter().filter(|t| folded(t, still, now)) {
        for &v in t {
            s.in_region[v] = true;
        }
    }
    s.original.clear();
    s.original.extend_from_slice(now);
    for _ in 0..max_rounds {
        mark_ring(tris, s);
        let sim = fit_marked(still, &s.original, &s.in_ring, &mut s.marked)
            .or_else(|| fit_marked(still, &s.original, &s.in_region, &mut s.marked));
        if let Some(sim) = sim {
            s.target.clear();
            s.target.extend(still.iter().map(|p| sim.apply(p)));
            s.touching.clear();
            s.touching
                .extend((0..tris.len()).filter(|&k| tris[k].iter().any(|&v| s.in_region[v])));
            for &b in &BLENDS {
                for v in 0..n {
                    if s.in_region[v] {
                        now[v] = s.original[v] * (1.0 - b) + s.target[v].coords * b;
                    }
                }
                if !s.touching.iter().any(|&k| folded(&tris[k], still, now)) {
                    return count(now);
                }
            }
            now.copy_from_slice(&s.original);
        }
        if !grow(tris, s) {
            break;
        }
        let size = s.in_region.iter().filter(|&&r| r).count();
        if size as f64 > MAX_REGION_FRACTION * n as f64 {
            break;
        }
    }
    count(now)
}

/// `in_ring` = the vertices outside the region that share a triangle with it.
fn mark_ring(tris: &[[usize; 3]], s: &mut UnfoldScratch) {
    s.in_ring.clear();
    s.in_ring.resize(s.in_region.len(), false);
    for t in tris {
        if t.iter().any(|&v| s.in_region[v]) {
            for &v in t {
                if !s.in_region[v] {
                    s.in_ring[v] = true;
                }
            }
        }
    }
}

/// Adds the ring to the region; false when there was nothing to add.
fn grow(tris: &[[usize; 3]], s: &mut UnfoldScratch) -> bool {
    mark_ring(tris, s);
    let mut any = false;
    for v in 0..s.in_region.len() {
        if s.in_ring[v] {
            s.in_region[v] = true;
            any = true;
        }
    }
    any
}

/// The least-squares similarity from `from` to `to` over the marked vertices.
fn fit_marked(
    from: &[Point],
    to: &[Point],
    mark: &[bool],
    idx: &mut Vec<usize>,
) -> Option<Similarity> {
    idx.clear();
    idx.extend((0..mark.len()).filter(|&v| mark[v]));
    Similarity::fit(from, to, idx)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A regular grid of `k × k` vertices (spacing 10) and its triangles, counter-
    /// clockwise on screen as the DTM's are (`cross > 0`).
    fn grid(k: usize) -> (Vec<Point>, Vec<[usize; 3]>) {
        let pts: Vec<Point> = (0..k * k)
            .map(|i| Point::new((i % k) as f64 * 10.0, (i / k) as f64 * 10.0))
            .collect();
        let mut tris = Vec::new();
        for y in 0..k - 1 {
            for x in 0..k - 1 {
                let (a, b) = (y * k + x, y * k + x + 1);
                let (c, d) = (a + k, b + k);
                for t in [[a, b, d], [a, d, c]] {
                    let proper = cross(&pts[t[0]], &pts[t[1]], &pts[t[2]]) > 0.0;
                    tris.push(if proper { t } else { [t[0], t[2], t[1]] });
                }
            }
        }
        (pts, tris)
    }

    #[test]
    fn an_unfolded_mesh_is_left_exactly_as_it_is() {
        let (still, tris) = grid(5);
        let mut now: Vec<Point> = still
            .iter()
            .map(|p| Point::new(p.x * 1.3 + 4.0, p.y * 0.9))
            .collect();
        let before = now.clone();
        let left = unfold(&tris, &still, &mut now, 8, &mut UnfoldScratch::default());
        assert_eq!(left, 0);
        assert_eq!(now, before);
    }

    #[test]
    fn a_vertex_pushed_through_its_neighbours_is_pulled_back() {
        let (still, tris) = grid(7);
        let mut now = still.clone();
        now[24] = Point::new(50.0, 50.0); // the centre vertex, thrown past a corner
        let mut s = UnfoldScratch::default();
        assert!(tris.iter().any(|t| folded(t, &still, &now)));
        let left = unfold(&tris, &still, &mut now, 8, &mut s);
        assert_eq!(left, 0);
        // Only the folded region moved.
        assert_eq!(now[0], still[0]);
        assert_eq!(now[48], still[48]);
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
        /// A few vertices thrown up to 2.5 spacings are unfolded, under any similarity.
        #[test]
        fn enough_rounds_unfold_any_mesh(
            moves in proptest::collection::vec((0usize..144, -25.0f64..25.0, -25.0f64..25.0), 1..4),
            angle in -3.0f64..3.0,
            scale in 0.5f64..2.0,
        ) {
            let (still, tris) = grid(12);
            let (c, s_) = (angle.cos() * scale, angle.sin() * scale);
            let mut now: Vec<Point> = still
                .iter()
                .map(|p| Point::new(100.0 + c * p.x - s_ * p.y, 50.0 + s_ * p.x + c * p.y))
                .collect();
            for (v, dx, dy) in moves {
                now[v].x += dx;
                now[v].y += dy;
            }
            let left = unfold(&tris, &still, &mut now, 16, &mut UnfoldScratch::default());
            prop_assert_eq!(left, 0);
        }
    }
}
