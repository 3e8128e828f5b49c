//! The paper's motion transfer (4.1) as written: `retarget.transfer = "decomposition"`.
//!
//! Each performer triangle's motion from the reference frame is split on the stick
//! figure (one node per triangle, its centroid):
//! - the whole body's translation `T`: the root node's;
//! - each node's rotation `θᵢ` and scale `sᵢ`: the turn and the change of length of its
//!   vector to the root, measured in the root's own frame (the root triangle's linear
//!   motion `A_r` taken out: `A_r⁻¹(nodeᵢ − root)` now against then);
//! - the remainder, each triangle's local affine `Lᵢ = (A_r·sᵢR(θᵢ))⁻¹ Aᵢ`.
//!
//! On the subject: the root node moves by `k·T` (`k` the size ratio), each node to
//! `root′ + A_r·sᵢR(θᵢ)·(nodeᵢ′ − root′)` (its own vector in the still), and each
//! triangle's vertices to `nodeᵢ′now + A_r·sᵢR(θᵢ)·Lᵢ·(v − nodeᵢ′)`; a vertex shared by
//! several triangles takes the mean of their estimates. Nothing else: no least-squares
//! solve, no whole-body prior, no hip pivot, no ring pass.
//!
//! Measuring the node rotations in the root's frame is what makes the split exact for
//! a whole-body affine motion `M` (then `A_r = Aᵢ = M`, `θᵢ = 0`, `sᵢ = 1`, `Lᵢ = I`,
//! and the subject moves by `p ↦ root′ + kT + M(p − root′)`); measured in the image's
//! frame, a shear or an uneven scale of the whole body would turn the subject's nodes
//! by the performer's angles instead.

use nalgebra::{Matrix2, Vector2};

use super::motion::{centroid3, finite_m};
use crate::geom::{Affine, Point};

/// Reusable buffers.
#[derive(Debug, Default)]
pub(super) struct DecomposeScratch {
    sum: Vec<Vector2<f64>>,
    count: Vec<u32>,
}

/// The inputs of one frame's transfer, indices into the frame's vertices.
pub(super) struct Decomposition<'a> {
    /// Triangles (counter-clockwise on screen, `cross > 0`).
    pub tris: &'a [[usize; 3]],
    /// The performer's vertices in the reference frame.
    pub p0: &'a [Point],
    /// The performer's vertices now.
    pub pnow: &'a [Point],
    /// The subject's vertices in the still.
    pub s0: &'a [Point],
    /// Each triangle's fallback linear motion (used when its own is degenerate).
    pub fallback: &'a [Matrix2<f64>],
    /// The root triangle.
    pub root: usize,
    /// The size ratio subject / performer.
    pub k: f64,
}

fn centroid(v: &[Point], t: &[usize; 3]) -> Point {
    centroid3(&[v[t[0]], v[t[1]], v[t[2]]])
}

/// The similarity `sR(θ)` that turns and stretches `a` onto `b` (identity when either
/// is too short).
fn turn_and_stretch(a: Vector2<f64>, b: Vector2<f64>, eps: f64) -> Matrix2<f64> {
    if a.norm() <= eps || b.norm() <= eps {
        return Matrix2::identity();
    }
    let (c, s) = (a.dot(&b), a.x * b.y - a.y * b.x);
    let n = a.norm_squared();
    Matrix2::new(c / n, -s / n, s / n, c / n)
}

impl Decomposition<'_> {
    /// Each triangle's own linear motion (its affine map reference → now), else the
    /// fallback.
    fn linear(&self, k: usize) -> Matrix2<f64> {
        let t = &self.tris[k];
        let a = [self.p0[t[0]], self.p0[t[1]], self.p0[t[2]]];
        let b = [self.pnow[t[0]], self.pnow[t[1]], self.pnow[t[2]]];
        match Affine::from_triangles(&a, &b) {
            Some(m) if finite_m(&m.a) => m.a,
            _ => self.fallback[k],
        }
    }

    /// The subject's vertices now, into `out` (cleared first).
    pub fn apply(&self, out: &mut Vec<Point>, s: &mut DecomposeScratch) {
        let n = self.s0.len();
        if self.p0 == self.pnow {
            out.clear();
            out.extend_from_slice(self.s0);
            return;
        }
        s.sum.clear();
        s.sum.resize(n, Vector2::zeros());
        s.count.clear();
        s.count.resize(n, 0);
        let r = &self.tris[self.root];
        let (r0, rn, rs) = (
            centroid(self.p0, r),
            centroid(self.pnow, r),
            centroid(self.s0, r),
        );
        let kt = (rn - r0) * self.k;
        let ar = self.linear(self.root);
        let ar_inv = ar.try_inverse().filter(finite_m);
        let eps = 1e-9 * (1.0 + r0.coords.norm());
        for (k, t) in self.tris.iter().enumerate() {
            let ai = self.linear(k);
            // The node's turn and stretch about the root, in the root's frame.
            let turn = match ar_inv {
                Some(inv) if k != self.root => turn_and_stretch(
                    centroid(self.p0, t) - r0,
                    inv * (centroid(self.pnow, t) - rn),
                    eps,
                ),
                _ => Matrix2::identity(),
            };
            let node_lin = if ar_inv.is_some() { ar * turn } else { turn };
            let local = node_lin
                .try_inverse()
                .map(|inv| inv * ai)
                .filter(finite_m)
                .unwrap_or_else(Matrix2::identity);
            let cs = centroid(self.s0, t);
            // Displacements (exactly zero for an identity motion).
            let node_d = kt + (node_lin - Matrix2::identity()) * (cs - rs);
            let tri_lin = node_lin * local;
            for &v in t {
                let d = node_d + (tri_lin - Matrix2::identity()) * (self.s0[v] - cs);
                if d.x.is_finite() && d.y.is_finite() {
                    s.sum[v] += d;
                    s.count[v] += 1;
                }
            }
        }
        out.clear();
        out.extend((0..n).map(|v| {
            if s.count[v] > 0 {
                self.s0[v] + s.sum[v] / f64::from(s.count[v])
            } else {
                self.s0[v] + kt
            }
        }));
    }
}
