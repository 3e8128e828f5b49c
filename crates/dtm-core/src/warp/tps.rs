//! The thin-plate spline with its affine term: fit (nalgebra LU) and exact evaluation;
//! also the paper's other radial basis functions (`warp.rbf_kernel`).
//!
//! The spline maps points `x` of one plane to another:
//! `f(x) = a₀ + a₁ x̂ + a₂ ŷ + Σᵢ wᵢ φ(‖x̂ − ĉᵢ‖)` with `φ(r) = r² log r` (or a Gaussian
//! `exp(−r²/ε²)`, or a multiquadric `√(r² + ε²)`, ε in normalised units), where `x̂` is `x`
//! in *normalised* coordinates: centred on the middle of the control points' bounding box
//! and divided by the box's larger side. The normalisation keeps the linear system well
//! conditioned whatever the image size, and it fixes the meaning of the regularisation λ
//! (added to the kernel's diagonal): λ is the same for a 64-pixel and a 4000-pixel frame.
//! With λ = 0 the spline interpolates (and the normalisation changes nothing: the
//! interpolating thin-plate spline is invariant under similarity transforms).

// `!(a <= b)` is deliberate: it is also true for NaN, which must be rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{DMatrix, LU};

use super::WarpError;
use crate::geom::{finite, pt, Point};

/// `φ(r) = r² log r` as a function of `r²` (`½ r² ln r²`), exact (std `ln`); `φ(0) = 0`.
#[inline]
pub(crate) fn phi_r2(r2: f64) -> f64 {
    if r2 > 0.0 {
        0.5 * r2 * r2.ln()
    } else {
        0.0
    }
}

/// `ln x` for finite `x ≥ 0`, branch-free, absolute error below 1e-9 (for `x = 0` it
/// returns ≈ −709, so that `x · fast_ln(x) = 0`, which is exactly what `φ` needs).
///
/// Exponent from the bits, mantissa reduced to `[√½, √2)`, then the atanh series
/// `ln m = 2 (f + f³/3 + … + f⁹/9)` with `f = (m − 1)/(m + 1)`, `|f| ≤ 0.172`.
#[inline(always)]
pub(crate) fn fast_ln(x: f64) -> f64 {
    const SQRT_2: f64 = std::f64::consts::SQRT_2;
    const LN_2: f64 = std::f64::consts::LN_2;
    let bits = x.to_bits();
    // The biased exponent as a float, by the 2⁵² magic-number trick (no int → float
    // conversion, which SSE2/AVX2 lack for 64-bit lanes).
    const MAGIC: f64 = 4503599627370496.0; // 2⁵²
    let e = f64::from_bits(MAGIC.to_bits() | ((bits >> 52) & 0x7ff)) - (MAGIC + 1023.0);
    let m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    let big = m > SQRT_2;
    let m = if big { m * 0.5 } else { m };
    let e = if big { e + 1.0 } else { e };
    let f = (m - 1.0) / (m + 1.0);
    let f2 = f * f;
    let p = f
        * (2.0
            + f2 * (2.0 / 3.0
                + f2 * (2.0 / 5.0 + f2 * (2.0 / 7.0 + f2 * (2.0 / 9.0 + f2 * (2.0 / 11.0))))));
    e * LN_2 + p
}

/// The kernel of a spline, with its shape parameter in normalised units.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) enum Kernel {
    /// `r² log r`.
    #[default]
    ThinPlate,
    /// `exp(−r²/ε²)`, stored as `1/ε²`.
    Gaussian { inv_eps2: f64 },
    /// `√(r² + ε²)`, stored as `ε²`.
    Multiquadric { eps2: f64 },
}

impl Kernel {
    /// The kernel of `warp.rbf_kernel` with shape `eps` (normalised units, > 0).
    pub(crate) fn new(k: super::RbfKernel, eps: f64) -> Self {
        match k {
            super::RbfKernel::ThinPlate => Kernel::ThinPlate,
            super::RbfKernel::Gaussian => Kernel::Gaussian {
                inv_eps2: 1.0 / (eps * eps),
            },
            super::RbfKernel::Multiquadric => Kernel::Multiquadric { eps2: eps * eps },
        }
    }

    /// `φ` as a function of `r²` (std `ln`, `exp`, `sqrt`).
    #[inline]
    pub(crate) fn phi_r2(self, r2: f64) -> f64 {
        match self {
            Kernel::ThinPlate => phi_r2(r2),
            Kernel::Gaussian { inv_eps2 } => (-r2 * inv_eps2).exp(),
            Kernel::Multiquadric { eps2 } => (r2 + eps2).sqrt(),
        }
    }
}

/// A fitted thin-plate spline `ℝ² → ℝ²` (see the module documentation).
///
/// ```
/// use dtm_core::geom::pt;
/// use dtm_core::warp::Tps;
///
/// let from = [pt(0.0, 0.0), pt(100.0, 0.0), pt(0.0, 100.0), pt(100.0, 100.0), pt(50.0, 50.0)];
/// let to = [pt(0.0, 0.0), pt(100.0, 0.0), pt(0.0, 100.0), pt(100.0, 100.0), pt(60.0, 45.0)];
/// let tps = Tps::fit(&from, &to, 0.0).unwrap();
/// let p = tps.eval(pt(50.0, 50.0));
/// assert!((p.x - 60.0).abs() < 1e-9 && (p.y - 45.0).abs() < 1e-9);
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tps {
    /// Centres (the `from` points), normalised: x.
    pub(crate) cx: Vec<f64>,
    /// Centres, normalised: y.
    pub(crate) cy: Vec<f64>,
    /// Kernel weights of the output's x.
    pub(crate) wu: Vec<f64>,
    /// Kernel weights of the output's y.
    pub(crate) wv: Vec<f64>,
    /// Affine part of the output's x: `a₀ + a₁ x̂ + a₂ ŷ`.
    pub(crate) au: [f64; 3],
    /// Affine part of the output's y.
    pub(crate) av: [f64; 3],
    /// Normalisation: `x̂ = (x − shift) · inv_scale`.
    pub(crate) shift: [f64; 2],
    /// Normalisation factor (1 / the larger side of the bounding box).
    pub(crate) inv_scale: f64,
    /// The radial basis function (set before fitting; thin plate by default).
    pub(crate) kernel: Kernel,
}

/// Reusable buffers of the fit, so that a per-frame fit does not reallocate its matrices.
#[derive(Debug, Default)]
pub(crate) struct TpsScratch {
    mat: DMatrix<f64>,
    copy: DMatrix<f64>,
    rhs: DMatrix<f64>,
    sol: DMatrix<f64>,
    resid: DMatrix<f64>,
}

/// Resizes `m` to `r × c` (keeping its allocation when it is large enough).
fn shape(m: &mut DMatrix<f64>, r: usize, c: usize) {
    if m.shape() != (r, c) {
        m.resize_mut(r, c, 0.0);
    }
}

impl Tps {
    /// Fits the spline taking `from[i]` to `to[i]` (at least 3 points, not all on one
    /// line). `regularization` (λ ≥ 0) is added to the kernel's diagonal in normalised
    /// coordinates: 0 interpolates exactly, larger values smooth (the spline then passes
    /// near, not through, the points).
    ///
    /// Errors: [`WarpError::SizeMismatch`], [`WarpError::TooFewPoints`],
    /// [`WarpError::NonFinite`] (a coordinate or λ is NaN/∞, or λ < 0) and
    /// [`WarpError::Singular`] (duplicate points with different targets and λ = 0, all
    /// points on one line, …).
    pub fn fit(from: &[Point], to: &[Point], regularization: f64) -> Result<Tps, WarpError> {
        Self::fit_kernel(from, to, regularization, super::RbfKernel::ThinPlate, 0.1)
    }

    /// [`Tps::fit`] with another radial basis function; `shape` is ε of the Gaussian
    /// and multiquadric kernels as a fraction of the points' extent (the normalised
    /// unit; > 0).
    pub fn fit_kernel(
        from: &[Point],
        to: &[Point],
        regularization: f64,
        kernel: super::RbfKernel,
        shape: f64,
    ) -> Result<Tps, WarpError> {
        let mut tps = Tps {
            kernel: Kernel::new(kernel, shape),
            ..Tps::default()
        };
        tps.fit_into(from, to, regularization, &mut TpsScratch::default())?;
        Ok(tps)
    }

    /// Number of control points.
    pub fn len(&self) -> usize {
        self.cx.len()
    }

    /// `true` when the spline has no control points (the default, unfitted spline, which
    /// maps everything to the origin).
    pub fn is_empty(&self) -> bool {
        self.cx.is_empty()
    }

    /// Evaluates the spline at `p` exactly (every kernel term, std `ln`).
    pub fn eval(&self, p: Point) -> Point {
        let x = (p.x - self.shift[0]) * self.inv_scale;
        let y = (p.y - self.shift[1]) * self.inv_scale;
        let mut u = self.au[0] + self.au[1] * x + self.au[2] * y;
        let mut v = self.av[0] + self.av[1] * x + self.av[2] * y;
        for k in 0..self.cx.len() {
            let dx = x - self.cx[k];
            let dy = y - self.cy[k];
            let phi = self.kernel.phi_r2(dx * dx + dy * dy);
            u += self.wu[k] * phi;
            v += self.wv[k] * phi;
        }
        pt(u, v)
    }

    /// [`Tps::fit`] into `self`, reusing `self`'s vectors and the scratch matrices.
    /// On error `self` is left unusable (a later successful fit repairs it).
    pub(crate) fn fit_into(
        &mut self,
        from: &[Point],
        to: &[Point],
        lambda: f64,
        s: &mut TpsScratch,
    ) -> Result<(), WarpError> {
        let n = from.len();
        if to.len() != n {
            return Err(WarpError::SizeMismatch {
                what: "spline targets",
                expected: n,
                got: to.len(),
            });
        }
        if n < 3 {
            return Err(WarpError::TooFewPoints { got: n, needed: 3 });
        }
        if !(lambda.is_finite() && lambda >= 0.0) {
            return Err(WarpError::NonFinite {
                what: "regularization (must be finite and ≥ 0)",
            });
        }
        if !from.iter().all(finite) || !to.iter().all(finite) {
            return Err(WarpError::NonFinite {
                what: "control point",
            });
        }
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in from {
            x0 = x0.min(p.x);
            x1 = x1.max(p.x);
            y0 = y0.min(p.y);
            y1 = y1.max(p.y);
        }
        let side = (x1 - x0).max(y1 - y0);
        let inv = 1.0 / side;
        if !(side > 0.0 && inv.is_finite() && side.is_finite()) {
            return Err(WarpError::Singular);
        }
        self.shift = [0.5 * (x0 + x1), 0.5 * (y0 + y1)];
        self.inv_scale = inv;
        self.cx.clear();
        self.cy.clear();
        self.cx
            .extend(from.iter().map(|p| (p.x - self.shift[0]) * inv));
        self.cy
            .extend(from.iter().map(|p| (p.y - self.shift[1]) * inv));

        // [K + λI  P] [w]   [d]
        // [Pᵀ      0] [a] = [0]
        let m = n + 3;
        shape(&mut s.mat, m, m);
        shape(&mut s.copy, m, m);
        shape(&mut s.rhs, m, 2);
        shape(&mut s.sol, m, 2);
        shape(&mut s.resid, m, 2);
        let mat = &mut s.mat;
        for j in 0..n {
            for i in 0..j {
                let dx = self.cx[i] - self.cx[j];
                let dy = self.cy[i] - self.cy[j];
                let k = self.kernel.phi_r2(dx * dx + dy * dy);
                mat[(i, j)] = k;
                mat[(j, i)] = k;
            }
            mat[(j, j)] = self.kernel.phi_r2(0.0) + lambda;
            for (c, val) in [1.0, self.cx[j], self.cy[j]].into_iter().enumerate() {
                mat[(j, n + c)] = val;
                mat[(n + c, j)] = val;
            }
        }
        for i in n..m {
            for j in n..m {
                mat[(i, j)] = 0.0;
            }
        }
        for (i, p) in to.iter().enumerate() {
            s.rhs[(i, 0)] = p.x;
            s.rhs[(i, 1)] = p.y;
        }
        for i in n..m {
            s.rhs[(i, 0)] = 0.0;
            s.rhs[(i, 1)] = 0.0;
        }
        s.copy.copy_from(&s.mat);
        s.sol.copy_from(&s.rhs);
        let lu = LU::new(std::mem::take(&mut s.mat));
        let solved = lu.solve_mut(&mut s.sol);
        // Take the matrix's buffer back (same size: no reallocation).
        s.mat = lu.l_unpack();
        if !solved || s.sol.iter().any(|v| !v.is_finite()) {
            return Err(WarpError::Singular);
        }
        // Reject near-singular systems by their residual: LU on an (almost) singular
        // matrix returns huge weights that do not solve the system.
        s.resid.copy_from(&s.rhs);
        s.resid.gemm(1.0, &s.copy, &s.sol, -1.0);
        let scale = s.rhs.amax().max(1.0);
        let resid = s.resid.amax();
        if !(resid <= 1e-6 * scale) {
            return Err(WarpError::Singular);
        }
        self.wu.clear();
        self.wv.clear();
        self.wu.extend((0..n).map(|i| s.sol[(i, 0)]));
        self.wv.extend((0..n).map(|i| s.sol[(i, 1)]));
        self.au = [s.sol[(n, 0)], s.sol[(n + 1, 0)], s.sol[(n + 2, 0)]];
        self.av = [s.sol[(n, 1)], s.sol[(n + 1, 1)], s.sol[(n + 2, 1)]];
        Ok(())
    }
}
