//! The DTM's tessellation (paper 2.3): a constrained Delaunay triangulation (spade)
//! whose constraint edges are the polygon's edges, keeping only the triangles inside,
//! so that the triangles tile a simple polygon exactly.
//!
//! Non-simple polygons never panic: constraint edges that would cross an earlier one
//! are skipped (`try_add_constraint`), and the inside is then decided by the even-odd
//! rule at each triangle's centroid. The tracker makes its polygons simple first
//! ([`simplify_ring`]).

use spade::handles::FixedVertexHandle;
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};

use super::DtmError;
use crate::geom::{cross, pt, Point};

/// Triangulates a polygon: the constrained Delaunay triangulation of its vertices with
/// its edges as constraints, only the triangles inside. Returns triples of indices
/// into `polygon`, each oriented with [`cross`] > 0 (clockwise on screen, y down).
///
/// For a simple polygon (either orientation) the triangles tile it exactly. Duplicate
/// vertices are merged (the first index is used); a non-simple polygon gets a best
/// effort (crossing edges skipped, inside by the even-odd rule).
///
/// # Errors
/// [`DtmError::TooFewPoints`], [`DtmError::NonFinite`], [`DtmError::Degenerate`]
/// (all points on one line).
///
/// # Example
/// ```
/// use dtm_core::dtm::triangulate;
/// use dtm_core::geom::{pt, triangle_area};
/// // An L-shaped polygon: the CDT must not bridge the notch.
/// let poly = [pt(0.0, 0.0), pt(4.0, 0.0), pt(4.0, 1.0), pt(1.0, 1.0), pt(1.0, 3.0), pt(0.0, 3.0)];
/// let tris = triangulate(&poly).unwrap();
/// assert_eq!(tris.len(), 4);
/// let area: f64 = tris.iter().map(|t| triangle_area(&poly[t[0]], &poly[t[1]], &poly[t[2]])).sum();
/// assert!((area - 6.0).abs() < 1e-9);
/// ```
pub fn triangulate(polygon: &[Point]) -> Result<Vec<[usize; 3]>, DtmError> {
    let mut out = Vec::new();
    triangulate_into(polygon, &mut out)?;
    Ok(out)
}

/// [`triangulate`] into a reusable buffer.
pub(crate) fn triangulate_into(
    polygon: &[Point],
    out: &mut Vec<[usize; 3]>,
) -> Result<(), DtmError> {
    out.clear();
    if polygon.iter().any(|p| !p.x.is_finite() || !p.y.is_finite()) {
        return Err(DtmError::NonFinite);
    }
    if polygon.len() < 3 {
        return Err(DtmError::TooFewPoints(polygon.len()));
    }
    let mut cdt: ConstrainedDelaunayTriangulation<Point2<f64>> =
        ConstrainedDelaunayTriangulation::new();
    let mut handles: Vec<FixedVertexHandle> = Vec::with_capacity(polygon.len());
    let mut owner: Vec<usize> = Vec::with_capacity(polygon.len()); // vertex index → polygon index
    for (i, p) in polygon.iter().enumerate() {
        let h = cdt
            .insert(Point2::new(p.x, p.y))
            .map_err(|e| DtmError::Triangulation(format!("{e:?}")))?;
        if h.index() >= owner.len() {
            owner.resize(h.index() + 1, usize::MAX);
        }
        if owner[h.index()] == usize::MAX {
            owner[h.index()] = i;
        }
        handles.push(h);
    }
    if cdt.num_vertices() < 3 {
        return Err(DtmError::TooFewPoints(cdt.num_vertices()));
    }
    if cdt.num_inner_faces() == 0 {
        return Err(DtmError::Degenerate);
    }
    let n = polygon.len();
    let mut conflict = false;
    for i in 0..n {
        let (a, b) = (handles[i], handles[(i + 1) % n]);
        if a == b || cdt.exists_constraint(a, b) {
            continue;
        }
        if cdt.try_add_constraint(a, b).is_empty() {
            conflict = true;
        }
    }
    let nf = cdt.num_all_faces();
    let mut inside = vec![false; nf];
    if !conflict {
        // Parity flood fill: crossing a constraint edge toggles inside/outside.
        let mut parity = vec![u8::MAX; nf];
        let mut stack = Vec::new();
        for f in cdt.inner_faces() {
            for e in f.adjacent_edges() {
                if e.rev().face().is_outer() && parity[f.fix().index()] == u8::MAX {
                    parity[f.fix().index()] = cdt.is_constraint_edge(e.as_undirected().fix()) as u8;
                    stack.push(f.fix());
                }
            }
        }
        while let Some(fx) = stack.pop() {
            let f = cdt.face(fx);
            let pf = parity[fx.index()];
            for e in f.adjacent_edges() {
                if let Some(g) = e.rev().face().as_inner() {
                    let gi = g.fix().index();
                    if parity[gi] == u8::MAX {
                        parity[gi] = pf ^ (cdt.is_constraint_edge(e.as_undirected().fix()) as u8);
                        stack.push(g.fix());
                    }
                }
            }
        }
        for (i, p) in parity.iter().enumerate() {
            inside[i] = *p == 1;
        }
    }
    for f in cdt.inner_faces() {
        let vs = f.vertices();
        let idx = [
            vs[0].fix().index(),
            vs[1].fix().index(),
            vs[2].fix().index(),
        ];
        let mut t = [owner[idx[0]], owner[idx[1]], owner[idx[2]]];
        if t.iter().any(|&k| k == usize::MAX) {
            continue; // a vertex spade created itself (does not happen without splits)
        }
        let keep = if conflict {
            let c = centroid3(&polygon[t[0]], &polygon[t[1]], &polygon[t[2]]);
            point_in_polygon(&c, polygon)
        } else {
            inside[f.fix().index()]
        };
        if !keep {
            continue;
        }
        let o = cross(&polygon[t[0]], &polygon[t[1]], &polygon[t[2]]);
        if o == 0.0 {
            continue;
        }
        if o < 0.0 {
            t.swap(1, 2);
        }
        out.push(t);
    }
    Ok(())
}

fn centroid3(a: &Point, b: &Point, c: &Point) -> Point {
    pt((a.x + b.x + c.x) / 3.0, (a.y + b.y + c.y) / 3.0)
}

/// Even-odd point-in-polygon test (points on the boundary may go either way).
pub(crate) fn point_in_polygon(p: &Point, poly: &[Point]) -> bool {
    let n = poly.len();
    let mut inside = false;
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (a, b) = (&poly[i], &poly[j]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
            if p.x < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

fn orient(a: &Point, b: &Point, c: &Point) -> i8 {
    let v = cross(a, b, c);
    if v > 0.0 {
        1
    } else if v < 0.0 {
        -1
    } else {
        0
    }
}

fn on_segment(a: &Point, b: &Point, p: &Point) -> bool {
    p.x >= a.x.min(b.x) && p.x <= a.x.max(b.x) && p.y >= a.y.min(b.y) && p.y <= a.y.max(b.y)
}

/// Do the closed segments `ab` and `cd` share a point?
pub(crate) fn segments_intersect(a: &Point, b: &Point, c: &Point, d: &Point) -> bool {
    let (o1, o2, o3, o4) = (
        orient(a, b, c),
        orient(a, b, d),
        orient(c, d, a),
        orient(c, d, b),
    );
    if o1 != o2 && o3 != o4 && o1 != 0 && o2 != 0 && o3 != 0 && o4 != 0 {
        return true;
    }
    (o1 == 0 && on_segment(a, b, c))
        || (o2 == 0 && on_segment(a, b, d))
        || (o3 == 0 && on_segment(c, d, a))
        || (o4 == 0 && on_segment(c, d, b))
        || (o1 != o2 && o3 != o4)
}

/// Two edges of the ring `pts[ring[..]]` that touch although they should not, or
/// `None` when the ring is a simple polygon. Edges are numbered by their first ring
/// position. Adjacent edges may only share their common vertex.
pub(crate) fn find_intersection(pts: &[Point], ring: &[usize]) -> Option<(usize, usize)> {
    let m = ring.len();
    if m < 3 {
        return Some((0, 0));
    }
    let p = |k: usize| &pts[ring[k % m]];
    for i in 0..m {
        let (a, b) = (p(i), p(i + 1));
        if a == b {
            return Some((i, i));
        }
        // Adjacent edge i+1: only their shared vertex b in common (no fold-back).
        let c = p(i + 2);
        if orient(a, b, c) == 0 && (c - b).dot(&(a - b)) > 0.0 {
            return Some((i, (i + 1) % m));
        }
        for j in i + 2..m {
            if i == 0 && j == m - 1 {
                continue; // adjacent through the closing vertex
            }
            if segments_intersect(a, b, p(j), p(j + 1)) {
                return Some((i, j));
            }
        }
    }
    None
}

/// Whether `polygon` is a simple polygon: at least three vertices, no repeated
/// vertex, no two edges touching except adjacent edges at their common vertex, and
/// a non-zero area.
pub fn is_simple(polygon: &[Point]) -> bool {
    let ring: Vec<usize> = (0..polygon.len()).collect();
    if polygon.iter().any(|p| !p.x.is_finite() || !p.y.is_finite()) {
        return false;
    }
    find_intersection(polygon, &ring).is_none() && signed_area(polygon, &ring).abs() > 0.0
}

/// Signed area of the ring (positive when clockwise on screen).
pub(crate) fn signed_area(pts: &[Point], ring: &[usize]) -> f64 {
    let m = ring.len();
    let mut a = 0.0;
    for k in 0..m {
        let (p, q) = (&pts[ring[k]], &pts[ring[(k + 1) % m]]);
        a += p.x * q.y - q.x * p.y;
    }
    0.5 * a
}

/// Makes the ring `pts[ring[..]]` simple by removing vertices: while two edges touch,
/// the vertex of the four involved with the smallest triangle (with its ring
/// neighbours), weighted by `weight`, is removed. Stops at three vertices; returns
/// whether the result is simple with non-zero area.
pub(crate) fn simplify_ring(
    pts: &[Point],
    ring: &mut Vec<usize>,
    weight: &dyn Fn(usize) -> f64,
) -> bool {
    loop {
        let m = ring.len();
        if m < 3 {
            return false;
        }
        let Some((i, j)) = find_intersection(pts, ring) else {
            return signed_area(pts, ring).abs() > 0.0;
        };
        if m == 3 {
            return false;
        }
        let mut best = (f64::INFINITY, i);
        for k in [i, i + 1, j, j + 1] {
            let k = k % m;
            let a = &pts[ring[(k + m - 1) % m]];
            let b = &pts[ring[k]];
            let c = &pts[ring[(k + 1) % m]];
            let v = 0.5 * cross(a, b, c).abs() * weight(ring[k]);
            if v < best.0 {
                best = (v, k);
            }
        }
        ring.remove(best.1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::triangle_area;
    use proptest::prelude::*;

    fn poly_area(p: &[Point]) -> f64 {
        let ring: Vec<usize> = (0..p.len()).collect();
        signed_area(p, &ring).abs()
    }

    fn check_tiling(poly: &[Point]) {
        let tris = triangulate(poly).expect("simple polygon triangulates");
        let sum: f64 = tris
            .iter()
            .map(|t| triangle_area(&poly[t[0]], &poly[t[1]], &poly[t[2]]))
            .sum();
        let a = poly_area(poly);
        assert!((sum - a).abs() <= 1e-6 * a.max(1.0), "area {sum} vs {a}");
        for t in &tris {
            assert!(cross(&poly[t[0]], &poly[t[1]], &poly[t[2]]) > 0.0);
            let c = centroid3(&poly[t[0]], &poly[t[1]], &poly[t[2]]);
            assert!(point_in_polygon(&c, poly), "centroid {c:?} outside");
        }
    }

    #[test]
    fn l_shape_and_comb() {
        let l = [
            pt(0.0, 0.0),
            pt(4.0, 0.0),
            pt(4.0, 1.0),
            pt(1.0, 1.0),
            pt(1.0, 3.0),
            pt(0.0, 3.0),
        ];
        check_tiling(&l);
        let mut rev = l.to_vec();
        rev.reverse();
        check_tiling(&rev);
        // A comb: arms close together must not be bridged.
        let mut comb = vec![pt(0.0, 0.0)];
        for k in 0..5 {
            let x = 2.0 * k as f64;
            comb.extend([
                pt(x + 1.0, 0.0),
                pt(x + 1.0, 10.0),
                pt(x + 2.0, 10.0),
                pt(x + 2.0, 0.0),
            ]);
        }
        comb.extend([pt(11.0, 0.0), pt(11.0, -1.0), pt(0.0, -1.0)]);
        assert!(is_simple(&comb));
        check_tiling(&comb);
    }

    #[test]
    fn degenerate_and_non_simple_do_not_panic() {
        assert!(triangulate(&[]).is_err());
        assert!(triangulate(&[pt(0.0, 0.0), pt(1.0, 1.0)]).is_err());
        assert!(matches!(
            triangulate(&[pt(0.0, 0.0), pt(1.0, 1.0), pt(2.0, 2.0)]),
            Err(DtmError::Degenerate)
        ));
        assert!(triangulate(&[pt(0.0, 0.0); 5]).is_err());
        assert!(triangulate(&[pt(0.0, 0.0), pt(f64::NAN, 1.0), pt(2.0, 0.0)]).is_err());
        // Bow tie (crossing edges), a touching figure eight, a spike.
        let bow = [pt(0.0, 0.0), pt(2.0, 2.0), pt(2.0, 0.0), pt(0.0, 2.0)];
        assert!(!is_simple(&bow));
        let _ = triangulate(&bow);
        let eight = [
            pt(0.0, 0.0),
            pt(2.0, 0.0),
            pt(2.0, 2.0),
            pt(4.0, 2.0),
            pt(4.0, 4.0),
            pt(2.0, 4.0),
            pt(2.0, 2.0),
            pt(0.0, 2.0),
        ];
        assert!(!is_simple(&eight));
        let _ = triangulate(&eight);
        let spike = [
            pt(0.0, 0.0),
            pt(4.0, 0.0),
            pt(4.0, 4.0),
            pt(6.0, 4.0),
            pt(4.0, 4.0),
            pt(0.0, 4.0),
        ];
        assert!(!is_simple(&spike));
        let _ = triangulate(&spike);
        let mut ring: Vec<usize> = (0..bow.len()).collect();
        let _ = simplify_ring(&bow, &mut ring, &|_| 1.0);
        let mut ring: Vec<usize> = (0..eight.len()).collect();
        assert!(simplify_ring(&eight, &mut ring, &|_| 1.0));
        check_tiling(&ring.iter().map(|&k| eight[k]).collect::<Vec<_>>());
    }

    fn star(radii: &[f64]) -> Vec<Point> {
        let n = radii.len();
        radii
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                pt(
                    (r * a.cos() * 100.0).round() / 4.0,
                    (r * a.sin() * 100.0).round() / 4.0,
                )
            })
            .collect()
    }

    /// A random rectilinear polygon: the boundary of a union of cells of a histogram
    /// (columns of random heights) — simple by construction.
    fn histogram(h: &[u8]) -> Vec<Point> {
        let mut p = vec![pt(0.0, 0.0)];
        let mut last = 0.0;
        for (k, &hk) in h.iter().enumerate() {
            let y = -(hk as f64 + 1.0);
            if y != last {
                p.push(pt(k as f64, last));
                p.push(pt(k as f64, y));
            }
            last = y;
        }
        p.push(pt(h.len() as f64, last));
        p.push(pt(h.len() as f64, 0.0));
        p.dedup();
        p
    }

    proptest! {
        #[test]
        fn star_polygons_are_tiled(radii in proptest::collection::vec(0.2f64..1.0, 3..40)) {
            let poly = star(&radii);
            if is_simple(&poly) {
                check_tiling(&poly);
            } else {
                let _ = triangulate(&poly);
            }
        }

        #[test]
        fn rectilinear_polygons_are_tiled(h in proptest::collection::vec(0u8..8, 1..30)) {
            let poly = histogram(&h);
            prop_assert!(is_simple(&poly));
            check_tiling(&poly);
        }

        #[test]
        fn random_rings_never_panic(pts in proptest::collection::vec((0i32..6, 0i32..6), 0..14)) {
            let poly: Vec<Point> = pts.iter().map(|&(x, y)| pt(x as f64, y as f64)).collect();
            let _ = triangulate(&poly);
            let _ = is_simple(&poly);
            let mut ring: Vec<usize> = (0..poly.len()).collect();
            if simplify_ring(&poly, &mut ring, &|_| 1.0) {
                let sub: Vec<Point> = ring.iter().map(|&k| poly[k]).collect();
                check_tiling(&sub);
            }
        }
    }
}
