//! Backward radial-basis-function texture mapping (paper 4.2).
//! Plain library: no threads, no I/O.
//!
//! Each output frame is made by *inverse* mapping, as in the paper: a thin-plate spline
//! ([`Tps`], φ(r) = r² log r plus an affine term) is fitted from the control points'
//! positions in the **output** frame to their positions in the **still**, then every
//! output pixel is mapped back into the still and sampled bilinearly. Every frame maps
//! from the original still (never frame *i* from frame *i − 1*), so errors do not
//! accumulate. The still's alpha is carried along: the warped alpha is the subject's
//! matte.
//!
//! # Coordinates
//! Every point is in pixel coordinates of its own image (x right, y down, origin at the
//! centre of the top-left pixel): `dst_pts` in the output frame, `src_pts` in the still.
//! The output and the still may differ in size. Fixed anchors hold the background: the
//! [`Warper`] appends, after the caller's points,
//! - [`border_anchors`] of the output (on the frame's outer boundary, the rectangle
//!   `[-0.5, w - 0.5] × [-0.5, h - 0.5]`), each mapped to the same place of the still's
//!   boundary ([`output_to_still`]: the output rectangle scaled onto the still's);
//! - optionally a ring of anchors around the subject (see [`WarpConfig::ring_anchors`]),
//!   also mapped to their own place scaled into the still.
//!
//! A caller who wants other anchors sets both counts to 0 and passes its own anchor pairs
//! after the DTM vertices ([`border_anchor_pairs`] builds the border ones).
//!
//! # Speed
//! The spline is evaluated exactly only on a coarse grid of pixel centres
//! ([`WarpConfig::grid_step_px`]) and interpolated bilinearly in between; the sampler is
//! fixed-point. See `benches/warp.rs` for the figures.
//!
//! # Methods
//! - [`WarpMethod::Tps`]: the spline everywhere.
//! - [`WarpMethod::PiecewiseAffine`]: each DTM triangle (output triangle → still triangle)
//!   by its own affine map, exact at its vertices; the spline outside the triangles.

// `!(a <= b)` is deliberate: it is also true for NaN, which must be rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod affine;
mod composite;
mod grid;
mod layered;
mod matte;
mod plate;
mod sample;
mod tps;

#[cfg(test)]
mod tests;

use image::RgbaImage;
use serde::{Deserialize, Serialize};

use crate::geom::{finite, pt, Point};
use crate::param_choices;

pub use composite::{composite, composite_in, empty_output, Backdrop};
pub use layered::{
    render_parts, render_parts_in, PartLayout, PartMotion, PartSpec, PartsScratch, RigidParts,
    NO_PART,
};
pub use matte::{is_binary_matte, sharpen_matte, sharpen_matte_in, soften_matte};
pub use plate::{clean_plate, cover};
pub use sample::Outside;
pub use tps::Tps;

use affine::{CoverTri, TriRaster};
use grid::Grid;
use tps::{Kernel, TpsScratch};

/// How the still is mapped onto the output.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum WarpMethod {
    /// One thin-plate spline for the whole frame (`"tps"`).
    Tps,
    /// Each DTM triangle by its own affine map, the spline outside the triangles
    /// (`"piecewise_affine"`; the default, see docs/WARP.md).
    #[default]
    PiecewiseAffine,
}

/// The radial basis function of the spline (`warp.rbf_kernel`, paper 4.2), each with
/// the affine term; `r` in the spline's normalised coordinates (see [`Tps`]) and `ε` =
/// `warp.rbf_shape_frac_size` for the last two.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum RbfKernel {
    /// `φ(r) = r² log r` (`"thin_plate"`, the default).
    #[default]
    ThinPlate,
    /// `φ(r) = exp(−r²/ε²)` (`"gaussian"`).
    Gaussian,
    /// `φ(r) = √(r² + ε²)` (`"multiquadric"`).
    Multiquadric,
}

param_choices!(WarpMethod { Tps => "tps", PiecewiseAffine => "piecewise_affine" });
param_choices!(RbfKernel {
    ThinPlate => "thin_plate",
    Gaussian => "gaussian",
    Multiquadric => "multiquadric",
});
param_choices!(Outside { Clamp => "clamp", Transparent => "transparent" });

crate::params! {
    /// Texture mapping (paper 4.2). With retarget.motion = "rigid_parts" (the default)
    /// the parts are drawn rigidly and of this section only matte_soften_px applies;
    /// the other keys are the mesh's warp.
    pub struct WarpConfig {
        /// Texture mapping: "tps" (one thin-plate spline for the whole frame) or
        /// "piecewise_affine" (each DTM triangle by its own affine map, the spline
        /// outside the triangles). Default piecewise_affine: on the scene zoo's dev half
        /// it scores IoU 0.853 / 20.15 dB against tps's 0.851 / 19.60 dB, ahead on 10 of
        /// 12 scenes (docs/RESULTS.md; the paper's choice is tps, docs/PAPER.md).
        method: WarpMethod = WarpMethod::PiecewiseAffine; ""; (choice);
        /// The spline's radial basis function (paper 4.2), each with the affine term:
        /// "thin_plate" (r² log r), "gaussian" (exp(−r²/ε²)) or "multiquadric"
        /// (√(r² + ε²)). Default thin_plate (the paper names all three and uses none in
        /// particular).
        rbf_kernel: RbfKernel = RbfKernel::ThinPlate; ""; (choice);
        /// ε of the gaussian and multiquadric kernels, as a fraction of the control
        /// points' extent (the larger side of their bounding box: about the output's
        /// larger side, as anchors sit on its border). Unused by thin_plate. Chosen on
        /// the zoo's dev half with warp.method = "tps" among 0.03, 0.1, 0.3 and 1 (the
        /// paper gives no value): 0.03 is best for multiquadric and within 0.01 IoU of
        /// the best for gaussian (docs/PAPER.md).
        rbf_shape_frac_size: f64 = 0.03; "fraction"; (range 0.001, 10.0);
        /// Spacing of the grid of pixel centres where the spline is evaluated exactly;
        /// the map is interpolated bilinearly in between (1 = exact at every pixel).
        grid_step_px: u32 = 8; "px"; (range 1, 256);
        /// Regularisation λ added to the spline's kernel diagonal, in normalised
        /// coordinates (the control points' bounding box has side 1); 0 = exact
        /// interpolation.
        regularization: f64 = 1e-6; "none"; (range 0.0, 1.0);
        /// Anchors per side of the output frame's boundary, mapped to the still's
        /// boundary so that the background stays in place (4 × this in all); 0 = none.
        border_anchors_per_side: u32 = 4; "points"; (range 0, 64);
        /// Anchors on a rectangle around the subject (its output and still positions),
        /// each held at its own place; those outside the frame are dropped; 0 = none.
        ring_anchors: u32 = 16; "points"; (range 0, 256);
        /// Gap between the subject's bounding box and that ring, as a fraction of the
        /// box's larger side (at least 2 px).
        ring_margin_fraction: f64 = 0.25; "fraction"; (range 0.0, 4.0);
        /// Output pixels whose source lies outside the still: "clamp" (nearest edge
        /// pixel) or "transparent" (RGBA 0, 0, 0, 0).
        outside: Outside = Outside::Clamp; ""; (choice);
        /// The matte (output alpha) is kept only within this distance of the subject's
        /// current DTM triangles; outside them the map is the background's spline, which
        /// lands on a moved limb's old place in the still (a "ghost" that would count as
        /// subject). It must span the gap between the DTM polygon and the subject's
        /// outline (else a still performer loses its edges). Negative = no limit.
        matte_margin_frac_size: f64 = 0.05;
            "fraction of the DTM's size (sqrt of its area), at least 1 px"; (range -1.0, 10.0);
        /// A binary still alpha (a mask, or a hard alpha channel) is smoothed by a
        /// Gaussian of this sigma before warping and the warped alpha sharpened again,
        /// so that the matte's edge follows the motion by fractions of a pixel instead
        /// of jumping by whole pixels (an identity warp still gives the binary matte
        /// back exactly). A soft alpha is used as it is. 0 = off. Default 1: matte IoU
        /// +0.002 to +0.005 (docs/WARP.md).
        matte_soften_px: f64 = 1.0; "px"; (range 0.0, 8.0);
    }
}

/// Smallest margin of the matte's cover, px.
const MIN_MATTE_MARGIN_PX: f64 = 1.0;

/// Errors of the warp. No input makes it panic.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum WarpError {
    /// Fewer control points (anchors included) than the spline needs.
    #[error("too few control points: {got} (the spline needs at least {needed})")]
    TooFewPoints {
        /// Points given (with anchors).
        got: usize,
        /// Points needed.
        needed: usize,
    },
    /// The spline's linear system is singular or too ill-conditioned: duplicate points
    /// with different targets (with λ = 0), all points on one line, …
    #[error("the spline's linear system is singular (duplicate or collinear control points?)")]
    Singular,
    /// Two lists that must have the same length do not.
    #[error("size mismatch: {what}: expected {expected}, got {got}")]
    SizeMismatch {
        /// What was compared.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// The output image does not have the warper's size.
    #[error("output image is {got:?}, the warper was made for {expected:?}")]
    ImageSize {
        /// The warper's `(width, height)`.
        expected: (u32, u32),
        /// The image's.
        got: (u32, u32),
    },
    /// The still is empty or too large (each side must be in `1..2²²`).
    #[error("unusable still image size {width}×{height} (each side must be in 1..4194304)")]
    BadStill {
        /// Width.
        width: u32,
        /// Height.
        height: u32,
    },
    /// A NaN or infinite value among the inputs.
    #[error("non-finite input: {what}")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// A triangle refers to a point that does not exist.
    #[error("triangle {index} refers to point {vertex}, but there are {points} points")]
    BadTriangle {
        /// Index of the triangle.
        index: usize,
        /// The bad vertex index.
        vertex: usize,
        /// Number of (caller's) points.
        points: usize,
    },
    /// [`Warper::render`] before a successful [`Warper::fit`].
    #[error("nothing to render: no successful fit yet")]
    NotFitted,
}

/// Points on the boundary of a `width × height` image (the rectangle
/// `[-0.5, width - 0.5] × [-0.5, height - 0.5]`, pixel-centre coordinates): `per_side`
/// evenly spaced points per side starting at its first corner, clockwise from the
/// top-left corner — `4 · per_side` points, the corners included once. Empty when
/// `per_side` is 0 or the image is empty.
pub fn border_anchors(width: u32, height: u32, per_side: u32) -> Vec<Point> {
    let mut v = Vec::new();
    push_border_anchors(width, height, per_side, &mut v);
    v
}

fn push_border_anchors(width: u32, height: u32, per_side: u32, out: &mut Vec<Point>) {
    if per_side == 0 || width == 0 || height == 0 {
        return;
    }
    let (x0, y0, x1, y1) = (-0.5, -0.5, width as f64 - 0.5, height as f64 - 0.5);
    let k = per_side as f64;
    for i in 0..per_side {
        let t = i as f64 / k;
        out.push(pt(x0 + (x1 - x0) * t, y0));
    }
    for i in 0..per_side {
        let t = i as f64 / k;
        out.push(pt(x1, y0 + (y1 - y0) * t));
    }
    for i in 0..per_side {
        let t = i as f64 / k;
        out.push(pt(x1 - (x1 - x0) * t, y1));
    }
    for i in 0..per_side {
        let t = i as f64 / k;
        out.push(pt(x0, y1 - (y1 - y0) * t));
    }
}

/// Maps a point of a `out_size` output to the same relative place of a `still_size`
/// still: the output's rectangle `[-0.5, w - 0.5] × [-0.5, h - 0.5]` scaled onto the
/// still's. Both sizes must be non-zero.
pub fn output_to_still(p: Point, out_size: (u32, u32), still_size: (u32, u32)) -> Point {
    let sx = still_size.0 as f64 / out_size.0 as f64;
    let sy = still_size.1 as f64 / out_size.1 as f64;
    pt((p.x + 0.5) * sx - 0.5, (p.y + 0.5) * sy - 0.5)
}

/// Border anchor pairs for a caller that supplies its own anchors: the output's
/// [`border_anchors`] and the same points mapped into the still by [`output_to_still`].
/// Returns `(in_output, in_still)`.
pub fn border_anchor_pairs(
    out_size: (u32, u32),
    still_size: (u32, u32),
    per_side: u32,
) -> (Vec<Point>, Vec<Point>) {
    let dst = border_anchors(out_size.0, out_size.1, per_side);
    if still_size.0 == 0 || still_size.1 == 0 {
        return (Vec::new(), Vec::new());
    }
    let src = dst
        .iter()
        .map(|p| output_to_still(*p, out_size, still_size))
        .collect();
    (dst, src)
}

/// The backward warp of one output size, with all its buffers (no per-frame allocation
/// of image-sized data; the only per-frame allocation is nalgebra's LU pivot list).
///
/// [`Warper::warp_into`] = [`Warper::fit`] + [`Warper::evaluate_grid`] +
/// [`Warper::render`]; the stages are public for callers that reuse a fit and for
/// benchmarks.
///
/// ```
/// use dtm_core::geom::pt;
/// use dtm_core::warp::{WarpConfig, WarpMethod, Warper};
/// use image::{Rgba, RgbaImage};
///
/// let still = RgbaImage::from_fn(64, 48, |x, y| Rgba([(x * 4) as u8, (y * 5) as u8, 0, 255]));
/// // Three DTM vertices: the subject's reference pose in the still, and where they are now.
/// let src = [pt(20.0, 10.0), pt(40.0, 10.0), pt(30.0, 30.0)];
/// let dst = [pt(22.0, 12.0), pt(42.0, 11.0), pt(31.0, 33.0)];
/// let cfg = WarpConfig { method: WarpMethod::PiecewiseAffine, ..WarpConfig::default() };
/// let mut warper = Warper::new(&cfg, 64, 48);
/// let out = warper.warp(&still, &dst, &src, &[[0, 1, 2]]).unwrap();
/// assert_eq!(out.dimensions(), (64, 48));
/// // The output pixel at a vertex shows the still at the vertex's reference position.
/// assert_eq!(out.get_pixel(22, 12), still.get_pixel(20, 10));
/// // Far from the subject the border anchors keep the background in place...
/// assert_eq!(out.get_pixel(0, 47).0[..3], still.get_pixel(0, 47).0[..3]);
/// // ...and it is not subject: the matte is kept only near the subject's DTM.
/// assert_eq!(out.get_pixel(0, 47).0[3], 0);
/// assert_eq!(out.get_pixel(31, 18).0[3], 255);
/// ```
#[derive(Debug)]
pub struct Warper {
    cfg: WarpConfig,
    width: u32,
    height: u32,
    grid: Grid,
    tps: Tps,
    scratch: TpsScratch,
    ctrl_dst: Vec<Point>,
    ctrl_src: Vec<Point>,
    tris: Vec<TriRaster>,
    /// The matte's cover (empty: no limit).
    cover: Vec<CoverTri>,
    row_cover: Vec<u8>,
    row_u: Vec<i32>,
    row_v: Vec<i32>,
    /// Size of the still of the current fit; `None` when there is no valid fit.
    fitted: Option<(u32, u32)>,
    grid_ready: bool,
    /// The CPU has AVX2 + FMA: use those builds of the kernels.
    simd: bool,
}

impl Warper {
    /// A warper for `out_width × out_height` outputs (0 is allowed: nothing to draw).
    /// The configuration is taken as is (validate it with [`Validate`](crate::config::Validate) first); a
    /// `grid_step_px` of 0 is treated as 1.
    pub fn new(cfg: &WarpConfig, out_width: u32, out_height: u32) -> Self {
        Warper {
            cfg: cfg.clone(),
            width: out_width,
            height: out_height,
            grid: Grid::new(out_width, out_height, cfg.grid_step_px.max(1)),
            tps: Tps::default(),
            scratch: TpsScratch::default(),
            ctrl_dst: Vec::new(),
            ctrl_src: Vec::new(),
            tris: Vec::new(),
            cover: Vec::new(),
            row_cover: vec![0; out_width as usize],
            row_u: vec![0; out_width as usize],
            row_v: vec![0; out_width as usize],
            fitted: None,
            grid_ready: false,
            simd: grid::simd_available(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &WarpConfig {
        &self.cfg
    }

    /// The output size `(width, height)`.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Warps `still` into `out` (which must have the warper's size).
    ///
    /// - `dst_pts`: control points in the output frame (the subject's current DTM
    ///   vertices); `src_pts`: the same points in the still (its reference DTM). The
    ///   configured anchors are appended after them.
    /// - `triangles`: DTM triangles, indices into the points; used by
    ///   [`WarpMethod::PiecewiseAffine`] (checked, then ignored, by [`WarpMethod::Tps`]).
    ///
    /// On error `out` is left untouched.
    pub fn warp_into(
        &mut self,
        still: &RgbaImage,
        dst_pts: &[Point],
        src_pts: &[Point],
        triangles: &[[usize; 3]],
        out: &mut RgbaImage,
    ) -> Result<(), WarpError> {
        if out.dimensions() != (self.width, self.height) {
            return Err(WarpError::ImageSize {
                expected: (self.width, self.height),
                got: out.dimensions(),
            });
        }
        self.fit(still.dimensions(), dst_pts, src_pts, triangles)?;
        self.evaluate_grid();
        self.render(still, out)
    }

    /// [`Warper::warp_into`] into a new image.
    pub fn warp(
        &mut self,
        still: &RgbaImage,
        dst_pts: &[Point],
        src_pts: &[Point],
        triangles: &[[usize; 3]],
    ) -> Result<RgbaImage, WarpError> {
        let mut out = RgbaImage::new(self.width, self.height);
        self.warp_into(still, dst_pts, src_pts, triangles, &mut out)?;
        Ok(out)
    }

    /// Stage 1: checks the inputs, appends the anchors, fits the spline and (for
    /// piecewise-affine) prepares the triangles, for a still of `still_size`.
    pub fn fit(
        &mut self,
        still_size: (u32, u32),
        dst_pts: &[Point],
        src_pts: &[Point],
        triangles: &[[usize; 3]],
    ) -> Result<(), WarpError> {
        self.fitted = None;
        self.grid_ready = false;
        let (sw, sh) = still_size;
        if sw == 0 || sh == 0 || sw >= 1 << 22 || sh >= 1 << 22 {
            return Err(WarpError::BadStill {
                width: sw,
                height: sh,
            });
        }
        let n = dst_pts.len();
        if src_pts.len() != n {
            return Err(WarpError::SizeMismatch {
                what: "src_pts vs dst_pts",
                expected: n,
                got: src_pts.len(),
            });
        }
        if !dst_pts.iter().all(finite) {
            return Err(WarpError::NonFinite { what: "dst_pts" });
        }
        if !src_pts.iter().all(finite) {
            return Err(WarpError::NonFinite { what: "src_pts" });
        }
        for (index, t) in triangles.iter().enumerate() {
            if let Some(&vertex) = t.iter().find(|&&v| v >= n) {
                return Err(WarpError::BadTriangle {
                    index,
                    vertex,
                    points: n,
                });
            }
        }
        self.build_controls(still_size, dst_pts, src_pts);
        self.tps.kernel = Kernel::new(self.cfg.rbf_kernel, self.cfg.rbf_shape_frac_size);
        self.tps.fit_into(
            &self.ctrl_dst,
            &self.ctrl_src,
            self.cfg.regularization,
            &mut self.scratch,
        )?;
        if self.cfg.method == WarpMethod::PiecewiseAffine {
            affine::build(
                triangles,
                dst_pts,
                src_pts,
                self.width,
                self.height,
                &mut self.tris,
            );
        } else {
            self.tris.clear();
        }
        if self.cfg.matte_margin_frac_size >= 0.0 && !triangles.is_empty() {
            // Size: √ of the DTM's area now.
            let area: f64 = triangles
                .iter()
                .map(|t| {
                    0.5 * crate::geom::cross(&dst_pts[t[0]], &dst_pts[t[1]], &dst_pts[t[2]]).abs()
                })
                .sum();
            let margin = (self.cfg.matte_margin_frac_size * area.sqrt()).max(MIN_MATTE_MARGIN_PX);
            affine::build_cover(
                triangles,
                dst_pts,
                margin,
                self.width,
                self.height,
                &mut self.cover,
            );
        } else {
            self.cover.clear();
        }
        self.fitted = Some(still_size);
        Ok(())
    }

    /// Control points with anchors, as fitted: `(in_output, in_still)`.
    pub fn control_points(&self) -> (&[Point], &[Point]) {
        (&self.ctrl_dst, &self.ctrl_src)
    }

    /// The fitted spline (output → still pixel coordinates).
    pub fn spline(&self) -> &Tps {
        &self.tps
    }

    fn build_controls(&mut self, still_size: (u32, u32), dst: &[Point], src: &[Point]) {
        let out_size = (self.width, self.height);
        self.ctrl_dst.clear();
        self.ctrl_src.clear();
        self.ctrl_dst.extend_from_slice(dst);
        self.ctrl_src.extend_from_slice(src);
        if self.width == 0 || self.height == 0 {
            return;
        }
        let n = dst.len();
        push_border_anchors(
            self.width,
            self.height,
            self.cfg.border_anchors_per_side,
            &mut self.ctrl_dst,
        );
        for i in n..self.ctrl_dst.len() {
            let p = output_to_still(self.ctrl_dst[i], out_size, still_size);
            self.ctrl_src.push(p);
        }
        if self.cfg.ring_anchors == 0 || n == 0 {
            return;
        }
        // Bounding box of the subject in output coordinates: its output position and
        // its still position scaled into the output.
        let (sx, sy) = (
            self.width as f64 / still_size.0 as f64,
            self.height as f64 / still_size.1 as f64,
        );
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        let scaled = src
            .iter()
            .map(|p| pt((p.x + 0.5) * sx - 0.5, (p.y + 0.5) * sy - 0.5));
        for p in dst.iter().copied().chain(scaled) {
            x0 = x0.min(p.x);
            x1 = x1.max(p.x);
            y0 = y0.min(p.y);
            y1 = y1.max(p.y);
        }
        let m = (self.cfg.ring_margin_fraction * (x1 - x0).max(y1 - y0)).max(2.0);
        let (x0, x1, y0, y1) = (x0 - m, x1 + m, y0 - m, y1 + m);
        let (bw, bh) = (x1 - x0, y1 - y0);
        let perimeter = 2.0 * (bw + bh);
        if !(perimeter.is_finite() && perimeter > 0.0) {
            return;
        }
        let count = self.cfg.ring_anchors;
        let (fx0, fy0, fx1, fy1) = (0.5, 0.5, self.width as f64 - 1.5, self.height as f64 - 1.5);
        for i in 0..count {
            // Arc length from the top-left corner, clockwise.
            let t = perimeter * i as f64 / count as f64;
            let p = if t < bw {
                pt(x0 + t, y0)
            } else if t < bw + bh {
                pt(x1, y0 + (t - bw))
            } else if t < 2.0 * bw + bh {
                pt(x1 - (t - bw - bh), y1)
            } else {
                pt(x0, y1 - (t - 2.0 * bw - bh))
            };
            // Keep only points inside the frame, at least 1 px from its boundary (and
            // so from the border anchors).
            if p.x >= fx0 && p.x <= fx1 && p.y >= fy0 && p.y <= fy1 {
                self.ctrl_dst.push(p);
                self.ctrl_src.push(output_to_still(p, out_size, still_size));
            }
        }
    }

    /// Stage 2: evaluates the fitted spline exactly at the grid nodes (again, if it was
    /// already done for this fit). Does nothing without a fit.
    pub fn evaluate_grid(&mut self) {
        if self.fitted.is_some() {
            self.grid.evaluate(&self.tps);
            self.grid_ready = true;
        }
    }

    fn ensure_grid(&mut self) {
        if !self.grid_ready {
            self.evaluate_grid();
        }
    }

    /// Fills the backward map of output row `y` into the row buffers and returns them:
    /// still coordinates in fixed point, 1/256 px (divide by 256 for pixels). Empty
    /// slices when there is no fit or `y` is out of range.
    pub fn map_row(&mut self, y: u32) -> (&[i32], &[i32]) {
        if self.fitted.is_none() || y >= self.height {
            return (&[], &[]);
        }
        self.ensure_grid();
        self.fill_row(y as usize);
        (&self.row_u, &self.row_v)
    }

    fn fill_row(&mut self, y: usize) {
        self.grid.row_map(y, &mut self.row_u, &mut self.row_v);
        if !self.tris.is_empty() {
            affine::fill_row(&self.tris, y, &mut self.row_u, &mut self.row_v, self.simd);
        }
    }

    /// Stage 3: maps every output pixel back into `still` (which must have the size
    /// given to [`Warper::fit`]) and samples it into `out`.
    pub fn render(&mut self, still: &RgbaImage, out: &mut RgbaImage) -> Result<(), WarpError> {
        let Some(size) = self.fitted else {
            return Err(WarpError::NotFitted);
        };
        if still.dimensions() != size {
            return Err(WarpError::ImageSize {
                expected: size,
                got: still.dimensions(),
            });
        }
        if out.dimensions() != (self.width, self.height) {
            return Err(WarpError::ImageSize {
                expected: (self.width, self.height),
                got: out.dimensions(),
            });
        }
        if self.width == 0 || self.height == 0 {
            return Ok(());
        }
        let src = sample::Src::new(still.as_raw(), size.0, size.1).ok_or(WarpError::BadStill {
            width: size.0,
            height: size.1,
        })?;
        self.ensure_grid();
        let outside = self.cfg.outside;
        let row_bytes = self.width as usize * 4;
        for (y, row) in out.chunks_exact_mut(row_bytes).enumerate() {
            self.fill_row(y);
            src.sample_row(&self.row_u, &self.row_v, row, outside, self.simd);
            if !self.cover.is_empty() {
                // Outside the cover the map is the background's: where a limb has
                // moved away it lands on the limb's old place in the still (a ghost).
                affine::cover_row(&self.cover, y, &mut self.row_cover);
                for (px, &c) in row.chunks_exact_mut(4).zip(&self.row_cover) {
                    if c != 0 {
                        continue;
                    }
                    px[3] = 0;
                }
            }
        }
        Ok(())
    }
}
