//! Piecewise-affine backward map: each output triangle by its own affine map onto the
//! corresponding still triangle, rasterised row by row with edge functions.
//!
//! A pixel belongs to a triangle when its centre lies inside or on an edge (within
//! 1e-7 px). Pixels on an edge shared by two triangles are written by both, with equal
//! values (adjacent affine maps agree on their common edge), so the patches tile without
//! gaps. Where output triangles overlap (a fold of the mesh), the later triangle in the
//! list wins. Degenerate (zero-area) output triangles are skipped.

// `!(a <= b)` is deliberate: it is also true for NaN, which must be rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::grid::{to_fix64, FIX};
use crate::geom::{cross, Affine, Point};

/// Tolerance of the inside test, in pixels.
const EPS: f64 = 1e-7;

/// One output triangle, ready for rasterisation.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TriRaster {
    /// First and last output row whose centre may be inside.
    y0: usize,
    y1: usize,
    /// Edge functions `a x + b y + c`, signed distances, ≥ 0 inside; then `1 / a`
    /// (0 when the edge is horizontal).
    edges: [[f64; 4]; 3],
    /// The affine map in fixed-point units: `u = m0 x + m1 y + m2`, `v = m3 x + m4 y + m5`.
    m: [f64; 6],
}

/// Output triangle `t`'s corners and doubled signed area; `None` when degenerate (or
/// not finite).
fn output_triangle(t: &[usize; 3], dst: &[Point]) -> Option<([Point; 3], f64)> {
    let d = [dst[t[0]], dst[t[1]], dst[t[2]]];
    let area2 = cross(&d[0], &d[1], &d[2]);
    (area2.abs() > 1e-9).then_some((d, area2))
}

/// The edge functions of output triangle `d` (non-degenerate, `sign` = the sign of its
/// doubled area): `a x + b y + c` is the signed distance to each edge's line, ≥ 0 inside,
/// shifted by `margin` (≥ 0 up to `margin` outside); then `1 / a` (0 for a horizontal
/// edge).
fn edge_functions(d: &[Point; 3], sign: f64, margin: f64) -> [[f64; 4]; 3] {
    let mut edges = [[0.0; 4]; 3];
    for (e, (p, q)) in edges
        .iter_mut()
        .zip([(d[0], d[1]), (d[1], d[2]), (d[2], d[0])])
    {
        // cross(p, q, x) = a x + b y + c, same sign as the area inside.
        let (ex, ey) = (q.x - p.x, q.y - p.y);
        let k = sign / (ex * ex + ey * ey).sqrt();
        let a = -ey * k;
        let inv_a = if a.abs() > 1e-12 { 1.0 / a } else { 0.0 };
        *e = [a, ex * k, (ey * p.x - ex * p.y) * k + margin, inv_a];
    }
    edges
}

/// The columns `[x0, x1]` of row `yf` inside all three edge functions, within
/// `[xl, xr]`; `None` when empty.
#[inline(always)]
fn row_span(edges: &[[f64; 4]; 3], yf: f64, mut xl: f64, mut xr: f64) -> Option<(usize, usize)> {
    for e in edges {
        // Need a x ≥ r.
        let r = -(e[1] * yf + e[2]) - EPS;
        if e[0] > 1e-12 {
            xl = xl.max(r * e[3]);
        } else if e[0] < -1e-12 {
            xr = xr.min(r * e[3]);
        } else if r > 0.0 {
            return None;
        }
    }
    let (xl, xr) = (xl.ceil(), xr.floor());
    (xl <= xr).then_some((xl as usize, xr as usize))
}

/// Rasterisation data of `tris` (indices into `dst`/`src`, already checked) for a
/// `width × height` output; appended to `out` (cleared first).
pub(crate) fn build(
    tris: &[[usize; 3]],
    dst: &[Point],
    src: &[Point],
    width: u32,
    height: u32,
    out: &mut Vec<TriRaster>,
) {
    out.clear();
    if width == 0 || height == 0 {
        return;
    }
    for t in tris {
        let Some((d, area2)) = output_triangle(t, dst) else {
            continue;
        };
        let s = [src[t[0]], src[t[1]], src[t[2]]];
        let Some(map) = Affine::from_triangles(&d, &s) else {
            continue;
        };
        let edges = edge_functions(&d, area2.signum(), 0.0);
        let ymin = d.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
        let ymax = d.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max);
        let y0 = (ymin - EPS).ceil().max(0.0);
        let y1 = (ymax + EPS).floor().min(height as f64 - 1.0);
        if !(y0 <= y1) {
            continue;
        }
        let m = [
            map.a[(0, 0)] * FIX,
            map.a[(0, 1)] * FIX,
            map.t[0] * FIX,
            map.a[(1, 0)] * FIX,
            map.a[(1, 1)] * FIX,
            map.t[1] * FIX,
        ];
        if m.iter().all(|v| v.is_finite()) {
            out.push(TriRaster {
                y0: y0 as usize,
                y1: y1 as usize,
                edges,
                m,
            });
        }
    }
}

/// Overwrites, in output row `y`, the map of every pixel inside a triangle.
pub(crate) fn fill_row(
    tris: &[TriRaster],
    y: usize,
    row_u: &mut [i32],
    row_v: &mut [i32],
    simd: bool,
) {
    super::grid::multiversion!(
        simd,
        fill_row_avx2,
        (tris: &[TriRaster], y: usize, row_u: &mut [i32], row_v: &mut [i32]),
        fill_row_kernel(tris, y, row_u, row_v)
    );
}

#[inline(always)]
fn fill_row_kernel(tris: &[TriRaster], y: usize, row_u: &mut [i32], row_v: &mut [i32]) {
    let w = row_u.len().min(row_v.len());
    if w == 0 {
        return;
    }
    let yf = y as f64;
    for t in tris {
        if y < t.y0 || y > t.y1 {
            continue;
        }
        let Some((x0, x1)) = row_span(&t.edges, yf, 0.0, (w - 1) as f64) else {
            continue;
        };
        let bu = t.m[1] * yf + t.m[2];
        let bv = t.m[4] * yf + t.m[5];
        for (x, (u, v)) in (x0..=x1).zip(row_u[x0..=x1].iter_mut().zip(row_v[x0..=x1].iter_mut())) {
            let xf = x as f64;
            *u = to_fix64(t.m[0] * xf + bu);
            *v = to_fix64(t.m[3] * xf + bv);
        }
    }
}

/// One output triangle of the matte's cover: its edge functions (signed distances, ≥ 0
/// inside; then `1 / a`) and the rows it may touch once grown by the margin.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CoverTri {
    y0: usize,
    y1: usize,
    /// Columns it may touch (its bounding box grown by the margin), inclusive.
    x0: f64,
    x1: f64,
    edges: [[f64; 4]; 3],
}

/// The cover of `tris` (indices into `dst`, already checked) grown by `margin` px: a
/// pixel is covered when its centre is within `margin` of every edge line of a
/// triangle and within its bounding box grown by `margin` (which bounds the spikes of
/// thin triangles). Appended to `out` (cleared first).
pub(crate) fn build_cover(
    tris: &[[usize; 3]],
    dst: &[Point],
    margin: f64,
    width: u32,
    height: u32,
    out: &mut Vec<CoverTri>,
) {
    out.clear();
    if width == 0 || height == 0 {
        return;
    }
    for t in tris {
        let Some((d, area2)) = output_triangle(t, dst) else {
            continue;
        };
        let edges = edge_functions(&d, area2.signum(), margin);
        let f =
            |g: fn(f64, f64) -> f64, init: f64, c: fn(&Point) -> f64| d.iter().map(c).fold(init, g);
        let (xmin, xmax) = (
            f(f64::min, f64::INFINITY, |p| p.x),
            f(f64::max, f64::NEG_INFINITY, |p| p.x),
        );
        let (ymin, ymax) = (
            f(f64::min, f64::INFINITY, |p| p.y),
            f(f64::max, f64::NEG_INFINITY, |p| p.y),
        );
        let y0 = (ymin - margin - EPS).ceil().max(0.0);
        let y1 = (ymax + margin + EPS).floor().min(height as f64 - 1.0);
        if !(y0 <= y1) || !edges.iter().flatten().all(|v| v.is_finite()) {
            continue;
        }
        out.push(CoverTri {
            y0: y0 as usize,
            y1: y1 as usize,
            x0: (xmin - margin - EPS).ceil().max(0.0),
            x1: (xmax + margin + EPS).floor(),
            edges,
        });
    }
}

/// Marks (sets to 1) the pixels of output row `y` that the cover contains; `row` is
/// cleared first.
pub(crate) fn cover_row(tris: &[CoverTri], y: usize, row: &mut [u8]) {
    row.fill(0);
    let w = row.len();
    if w == 0 {
        return;
    }
    let yf = y as f64;
    for t in tris {
        if y < t.y0 || y > t.y1 {
            continue;
        }
        if let Some((x0, x1)) = row_span(&t.edges, yf, t.x0, t.x1.min((w - 1) as f64)) {
            row[x0..=x1].fill(1);
        }
    }
}
