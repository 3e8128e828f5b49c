//! The backward map on a coarse grid of pixel centres, interpolated bilinearly per row.
//!
//! Nodes sit exactly on pixel centres: columns `0, s, 2s, …` (all `< width − 1`) and then
//! `width − 1`; rows likewise. So the last cell of a row or column may be narrower than
//! `s`, and every pixel lies in exactly one cell whose corners are pixels themselves (no
//! resampling of the grid, which would misplace the nodes by a fraction of a cell).
//!
//! Map values are kept in *fixed-point units* of 1/256 pixel of the still (`f32` on the
//! grid, `i32` per pixel) — the format the sampler consumes.

use super::tps::{fast_ln, Kernel, Tps};

/// Fixed-point scale of the per-pixel map: 8 fractional bits.
pub(crate) const FIX: f64 = 256.0;

/// Node positions along an axis of `len` pixels with step `step`.
pub(crate) fn nodes(len: u32, step: u32) -> Vec<u32> {
    if len == 0 {
        return Vec::new();
    }
    let mut v: Vec<u32> = (0..len - 1).step_by(step.max(1) as usize).collect();
    v.push(len - 1);
    v
}

/// Map values are clamped to `±LIMIT` fixed-point units (2²² px, the largest still side)
/// before conversion, so that the conversions below never overflow.
const LIMIT: f32 = 1_073_741_824.0;

/// Rounds a map value (fixed-point units) to the nearest integer (`floor(x + 0.5)`),
/// clamped to `±2³⁰`; NaN gives `−2³⁰`. Branch-free and vectorisable (Rust's saturating
/// `as` is not, and std `floor` is a library call on baseline x86-64).
#[inline(always)]
#[allow(clippy::manual_clamp)] // `clamp` would pass NaN through; `max`/`min` do not.
pub(crate) fn to_fix(x: f32) -> i32 {
    // `max`/`min` return the non-NaN operand, so `y` is finite and within ±2³⁰.
    let y = (x + 0.5).max(-LIMIT).min(LIMIT);
    // SAFETY: `y` is not NaN and |y| ≤ 2³⁰ < 2³¹.
    let t = unsafe { y.to_int_unchecked::<i32>() };
    t - ((t as f32) > y) as i32
}

/// [`to_fix`] for `f64`.
#[inline(always)]
#[allow(clippy::manual_clamp)]
pub(crate) fn to_fix64(x: f64) -> i32 {
    let l = LIMIT as f64;
    let y = (x + 0.5).max(-l).min(l);
    // SAFETY: `y` is not NaN and |y| ≤ 2³⁰ < 2³¹.
    let t = unsafe { y.to_int_unchecked::<i32>() };
    t - ((t as f64) > y) as i32
}

/// Runs `$body` (an expression calling an `#[inline(always)]` kernel) compiled for
/// AVX2 + FMA when `$simd` is set (checked at construction with
/// `is_x86_feature_detected!`), else for the baseline target. Single-threaded; only the
/// instruction set differs.
macro_rules! multiversion {
    ($simd:expr, $name:ident, ($($arg:ident: $ty:ty),*), $body:expr) => {{
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn $name($($arg: $ty),*) {
            $body
        }
        #[cfg(target_arch = "x86_64")]
        if $simd {
            // SAFETY: the CPU supports AVX2 and FMA (checked by the caller).
            unsafe { $name($($arg),*) };
            return;
        }
        $body
    }};
}
pub(crate) use multiversion;

/// Whether the AVX2 + FMA builds of the kernels may be used on this CPU.
pub(crate) fn simd_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The grid and its per-frame values.
#[derive(Clone, Debug, Default)]
pub(crate) struct Grid {
    /// Node columns (pixel x).
    pub xs: Vec<u32>,
    /// Node rows (pixel y).
    pub ys: Vec<u32>,
    /// Per output row: the grid rows above and below, and the weight of the one below.
    row_i0: Vec<u32>,
    row_i1: Vec<u32>,
    row_wy: Vec<f32>,
    /// Per cell of a row: 1 / its width in pixels.
    cell_inv: Vec<f32>,
    /// Map at the nodes, row-major, fixed-point units: x then y of the still.
    pub gu: Vec<f32>,
    pub gv: Vec<f32>,
    /// Scratch: normalised node x, and the f64 accumulators of one grid row.
    nx: Vec<f64>,
    acc_u: Vec<f64>,
    acc_v: Vec<f64>,
    /// Scratch: one output row's node values after vertical interpolation.
    col_u: Vec<f32>,
    col_v: Vec<f32>,
    /// `0, 1, 2, …` (one cell's width), for the per-pixel interpolation.
    ramp: Vec<f32>,
    /// Use the AVX2 + FMA kernels.
    simd: bool,
}

impl Grid {
    /// The grid of a `width × height` output with node spacing `step` pixels.
    pub fn new(width: u32, height: u32, step: u32) -> Self {
        let xs = nodes(width, step);
        let ys = nodes(height, step);
        let (gx, gy) = (xs.len(), ys.len());
        let mut g = Grid {
            cell_inv: xs.windows(2).map(|w| 1.0 / (w[1] - w[0]) as f32).collect(),
            gu: vec![0.0; gx * gy],
            gv: vec![0.0; gx * gy],
            nx: vec![0.0; gx],
            acc_u: vec![0.0; gx],
            acc_v: vec![0.0; gx],
            col_u: vec![0.0; gx],
            col_v: vec![0.0; gx],
            ramp: (0..step.max(1)).map(|k| k as f32).collect(),
            simd: simd_available(),
            ..Default::default()
        };
        let mut i = 0usize;
        for y in 0..height {
            while i + 1 < gy && ys[i + 1] <= y {
                i += 1;
            }
            let i1 = (i + 1).min(gy - 1);
            let wy = if i1 > i {
                (y - ys[i]) as f32 / (ys[i1] - ys[i]) as f32
            } else {
                0.0
            };
            g.row_i0.push(i as u32);
            g.row_i1.push(i1 as u32);
            g.row_wy.push(wy);
        }
        g.xs = xs;
        g.ys = ys;
        g
    }

    /// Evaluates `tps` at every node (fast `ln`, f64), storing fixed-point units.
    ///
    /// Loop order: for each grid row, for each centre, over the row's nodes — the
    /// innermost loop is independent per node, so it vectorises.
    pub fn evaluate(&mut self, tps: &Tps) {
        let inv = tps.inv_scale;
        for (n, &x) in self.nx.iter_mut().zip(&self.xs) {
            *n = (x as f64 - tps.shift[0]) * inv;
        }
        let simd = self.simd;
        let g = self;
        multiversion!(simd, evaluate_avx2, (g: &mut Grid, tps: &Tps), evaluate_kernel(g, tps));
    }

    /// Fills the map of output row `y` (fixed-point units) by bilinear interpolation of
    /// the nodes. `row_u`/`row_v` have the output's width; `y` is a valid row.
    pub fn row_map(&mut self, y: usize, row_u: &mut [i32], row_v: &mut [i32]) {
        if self.xs.is_empty() || y >= self.row_wy.len() {
            return;
        }
        let simd = self.simd;
        let g = self;
        multiversion!(
            simd,
            row_map_avx2,
            (g: &mut Grid, y: usize, row_u: &mut [i32], row_v: &mut [i32]),
            row_map_kernel(g, y, row_u, row_v)
        );
    }
}

#[inline(always)]
fn evaluate_kernel(g: &mut Grid, tps: &Tps) {
    let gx = g.xs.len();
    let inv = tps.inv_scale;
    // φ = ½ r² ln r²: fold the ½ into the weights.
    for (row, &y) in g.ys.iter().enumerate() {
        let yh = (y as f64 - tps.shift[1]) * inv;
        let (bu, bv) = (tps.au[0] + tps.au[2] * yh, tps.av[0] + tps.av[2] * yh);
        for ((au, av), &x) in g.acc_u.iter_mut().zip(g.acc_v.iter_mut()).zip(&g.nx) {
            *au = bu + tps.au[1] * x;
            *av = bv + tps.av[1] * x;
        }
        if tps.kernel == Kernel::ThinPlate {
            for k in 0..tps.cx.len() {
                let cx = tps.cx[k];
                let dy = yh - tps.cy[k];
                let dy2 = dy * dy;
                let (wu, wv) = (0.5 * tps.wu[k], 0.5 * tps.wv[k]);
                for ((au, av), &x) in g.acc_u.iter_mut().zip(g.acc_v.iter_mut()).zip(&g.nx) {
                    let dx = x - cx;
                    let r2 = dx * dx + dy2;
                    let k = r2 * fast_ln(r2);
                    *au += wu * k;
                    *av += wv * k;
                }
            }
        } else {
            // The paper's other kernels (std exp / sqrt; not the default).
            for k in 0..tps.cx.len() {
                let dy = yh - tps.cy[k];
                let (wu, wv) = (tps.wu[k], tps.wv[k]);
                for ((au, av), &x) in g.acc_u.iter_mut().zip(g.acc_v.iter_mut()).zip(&g.nx) {
                    let dx = x - tps.cx[k];
                    let phi = tps.kernel.phi_r2(dx * dx + dy * dy);
                    *au += wu * phi;
                    *av += wv * phi;
                }
            }
        }
        let base = row * gx;
        let lim = LIMIT as f64;
        for (o, a) in g.gu[base..base + gx].iter_mut().zip(&g.acc_u) {
            *o = (a * FIX).max(-lim).min(lim) as f32;
        }
        for (o, a) in g.gv[base..base + gx].iter_mut().zip(&g.acc_v) {
            *o = (a * FIX).max(-lim).min(lim) as f32;
        }
    }
}

#[inline(always)]
fn row_map_kernel(g: &mut Grid, y: usize, row_u: &mut [i32], row_v: &mut [i32]) {
    let gx = g.xs.len();
    let (i0, i1) = (g.row_i0[y] as usize * gx, g.row_i1[y] as usize * gx);
    let wy = g.row_wy[y];
    {
        let (t_u, b_u) = (&g.gu[i0..i0 + gx], &g.gu[i1..i1 + gx]);
        let (t_v, b_v) = (&g.gv[i0..i0 + gx], &g.gv[i1..i1 + gx]);
        for (c, (t, b)) in g.col_u.iter_mut().zip(t_u.iter().zip(b_u)) {
            *c = t + (b - t) * wy;
        }
        for (c, (t, b)) in g.col_v.iter_mut().zip(t_v.iter().zip(b_v)) {
            *c = t + (b - t) * wy;
        }
    }
    for j in 0..gx - 1 {
        let (x0, x1) = (g.xs[j] as usize, g.xs[j + 1] as usize);
        let (a_u, a_v) = (g.col_u[j], g.col_v[j]);
        let d_u = (g.col_u[j + 1] - a_u) * g.cell_inv[j];
        let d_v = (g.col_v[j + 1] - a_v) * g.cell_inv[j];
        let ru = &mut row_u[x0..x1];
        let rv = &mut row_v[x0..x1];
        for ((u, v), &t) in ru.iter_mut().zip(rv.iter_mut()).zip(&g.ramp) {
            *u = to_fix(a_u + d_u * t);
            *v = to_fix(a_v + d_v * t);
        }
    }
    let last = g.xs[gx - 1] as usize;
    row_u[last] = to_fix(g.col_u[gx - 1]);
    row_v[last] = to_fix(g.col_v[gx - 1]);
}
