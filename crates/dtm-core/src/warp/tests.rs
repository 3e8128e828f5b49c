//! Tests of the warp: spline, grid interpolation, sampler, both methods, bad inputs.

use image::{Rgba, RgbaImage};
use proptest::prelude::*;

use super::grid::FIX;
use super::sample::{sample_f64, Src};
use super::tps::{fast_ln, phi_r2};
use super::*;
use crate::config::{Checker, Validate};
use crate::geom::{pt, Affine, Point};

/// A small deterministic generator (no `rand` dependency).
struct Lcg(u64);

impl Lcg {
    fn next_u32(&mut self) -> u32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 33) as u32
    }
    /// Uniform in `[lo, hi)`.
    fn f(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u32() as f64 / (1u64 << 31) as f64)
    }
}

fn cfg_plain() -> WarpConfig {
    WarpConfig {
        border_anchors_per_side: 0,
        ring_anchors: 0,
        regularization: 0.0,
        ..WarpConfig::default()
    }
}

/// `n` random points in `[x0, x1] × [y0, y1]`, at least `min_dist` apart.
fn spaced_points(
    rng: &mut Lcg,
    n: usize,
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    min_dist: f64,
) -> Vec<Point> {
    let mut v: Vec<Point> = Vec::new();
    let mut tries = 0;
    while v.len() < n && tries < 100_000 {
        tries += 1;
        let p = pt(rng.f(x0, x1), rng.f(y0, y1));
        if v.iter().all(|q| (q - p).norm() >= min_dist) {
            v.push(p);
        }
    }
    v
}

fn noise_image(w: u32, h: u32, seed: u64) -> RgbaImage {
    let mut rng = Lcg(seed);
    RgbaImage::from_fn(w, h, |_, _| {
        let v = rng.next_u32();
        Rgba([v as u8, (v >> 8) as u8, (v >> 16) as u8, (v >> 24) as u8])
    })
}

fn smooth_image(w: u32, h: u32) -> RgbaImage {
    RgbaImage::from_fn(w, h, |x, y| {
        let (x, y) = (x as f64, y as f64);
        Rgba([
            (128.0 + 100.0 * (x / 9.0).sin()) as u8,
            (128.0 + 100.0 * (y / 7.0).cos()) as u8,
            (128.0 + 100.0 * ((x + y) / 13.0).sin()) as u8,
            (128.0 + 120.0 * ((x - 2.0 * y) / 17.0).cos()) as u8,
        ])
    })
}

/// The backward map of the whole frame from the warper's optimised path, in pixels.
fn fast_map(w: &mut Warper) -> Vec<Point> {
    let (width, height) = w.size();
    let mut m = Vec::with_capacity((width * height) as usize);
    for y in 0..height {
        let (u, v) = w.map_row(y);
        m.extend(
            u.iter()
                .zip(v)
                .map(|(&u, &v)| pt(u as f64 / FIX, v as f64 / FIX)),
        );
    }
    m
}

/// Mean and max distance between the grid-interpolated map and the exact spline.
fn grid_error(w: &mut Warper) -> (f64, f64) {
    let (width, _) = w.size();
    let m = fast_map(w);
    let tps = w.spline().clone();
    let (mut sum, mut max) = (0.0, 0.0f64);
    for (i, q) in m.iter().enumerate() {
        let p = pt((i as u32 % width) as f64, (i as u32 / width) as f64);
        let e = (tps.eval(p) - q).norm();
        sum += e;
        max = max.max(e);
    }
    (sum / m.len() as f64, max)
}

/// Random fields on 640×480, 60 DTM-like points at least 20 px apart in the output; the
/// still position is the output position plus a displacement.
/// - smooth: a subject in the middle third of the frame, displaced by a smooth field
///   (sines of wavelength 250–600 px, amplitude 20 px);
/// - harsh: points all over the frame (down to 20 px from the border), each displaced
///   independently by up to ±30 px in x and y.
fn field(seed: u64, harsh: bool) -> (Vec<Point>, Vec<Point>) {
    let mut rng = Lcg(seed);
    let dst = if harsh {
        spaced_points(&mut rng, 60, 20.0, 620.0, 20.0, 460.0, 20.0)
    } else {
        spaced_points(&mut rng, 60, 220.0, 420.0, 80.0, 400.0, 20.0)
    };
    let (ax, ay) = (rng.f(0.0, 6.3), rng.f(0.0, 6.3));
    let (lx, ly) = (rng.f(250.0, 600.0), rng.f(250.0, 600.0));
    let src = dst
        .iter()
        .map(|p| {
            if harsh {
                pt(p.x + rng.f(-30.0, 30.0), p.y + rng.f(-30.0, 30.0))
            } else {
                let dx = 20.0 * (std::f64::consts::TAU * p.y / ly + ax).sin();
                let dy = 20.0 * (std::f64::consts::TAU * p.x / lx + ay).sin();
                pt(p.x + dx, p.y + dy)
            }
        })
        .collect();
    (dst, src)
}

#[test]
fn fast_ln_is_accurate() {
    let mut x = 1e-12;
    while x < 1e6 {
        let e = (fast_ln(x) - x.ln()).abs();
        assert!(e < 1e-9, "ln({x}): {} vs {}", fast_ln(x), x.ln());
        x *= 1.0137;
    }
    assert_eq!(0.0 * fast_ln(0.0), 0.0);
    assert_eq!(phi_r2(0.0), 0.0);
    assert!((phi_r2(4.0) - 4.0 * 2f64.ln()).abs() < 1e-12);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// With λ = 0 the spline passes through every control point.
    #[test]
    fn spline_reproduces_its_control_points(
        pts in prop::collection::vec((0.0f64..640.0, 0.0f64..480.0, -40.0f64..40.0, -40.0f64..40.0), 3..50)
    ) {
        let mut from = Vec::new();
        let mut to = Vec::new();
        for (x, y, dx, dy) in pts {
            let p = pt(x, y);
            if from.iter().all(|q: &Point| (q - p).norm() > 2.0) {
                from.push(p);
                to.push(pt(x + dx, y + dy));
            }
        }
        prop_assume!(from.len() >= 3);
        // Not (nearly) collinear.
        let a = Affine::fit(&from, &from);
        prop_assume!(a.is_some());
        let area = (0..from.len()).map(|k| crate::geom::cross(&from[0], &from[1], &from[k]).abs()).fold(0.0, f64::max);
        prop_assume!(area > 100.0);
        match Tps::fit(&from, &to, 0.0) {
            Ok(tps) => {
                for (f, t) in from.iter().zip(&to) {
                    let e = (tps.eval(*f) - t).norm();
                    prop_assert!(e < 1e-6, "error {e} at {f:?}");
                }
            }
            Err(e) => prop_assert!(false, "fit failed: {e}"),
        }
    }

    /// The paper's other kernels (Gaussian, multiquadric, with the affine term)
    /// interpolate their control points too, for any shape parameter in a usable range,
    /// and reproduce affine maps.
    #[test]
    fn every_kernel_reproduces_its_control_points_and_affine_maps(
        seed in 0u64..1000,
        gaussian in any::<bool>(),
        shape in 0.05f64..0.5,
        a in (0.5f64..1.5, -0.5f64..0.5, -0.5f64..0.5, 0.5f64..1.5),
    ) {
        let kernel = if gaussian { RbfKernel::Gaussian } else { RbfKernel::Multiquadric };
        let mut rng = Lcg(seed);
        let from = spaced_points(&mut rng, 20, 0.0, 640.0, 0.0, 480.0, 30.0);
        let to: Vec<Point> = from.iter().map(|p| pt(p.x + rng.f(-30.0, 30.0), p.y + rng.f(-30.0, 30.0))).collect();
        let tps = Tps::fit_kernel(&from, &to, 0.0, kernel, shape).unwrap();
        for (f, t) in from.iter().zip(&to) {
            let e = (tps.eval(*f) - t).norm();
            prop_assert!(e < 1e-5, "{kernel:?} ε {shape}: error {e} at {f:?}");
        }
        let m = Affine {
            a: nalgebra::Matrix2::new(a.0, a.1, a.2, a.3),
            t: nalgebra::Vector2::new(5.0, -7.0),
        };
        let to: Vec<Point> = from.iter().map(|p| m.apply(p)).collect();
        let tps = Tps::fit_kernel(&from, &to, 0.0, kernel, shape).unwrap();
        for _ in 0..20 {
            let p = pt(rng.f(0.0, 640.0), rng.f(0.0, 480.0));
            prop_assert!((tps.eval(p) - m.apply(&p)).norm() < 1e-5);
        }
    }

    /// An affine motion of all the control points is reproduced exactly (the kernel
    /// weights vanish).
    #[test]
    fn spline_reproduces_affine_maps(
        a in (0.5f64..1.5, -0.5f64..0.5, -0.5f64..0.5, 0.5f64..1.5, -100.0f64..100.0, -100.0f64..100.0),
        seed in 0u64..1000,
    ) {
        let m = Affine {
            a: nalgebra::Matrix2::new(a.0, a.1, a.2, a.3),
            t: nalgebra::Vector2::new(a.4, a.5),
        };
        let mut rng = Lcg(seed);
        let from = spaced_points(&mut rng, 20, 0.0, 640.0, 0.0, 480.0, 10.0);
        let to: Vec<Point> = from.iter().map(|p| m.apply(p)).collect();
        let tps = Tps::fit(&from, &to, 0.0).unwrap();
        for _ in 0..50 {
            let p = pt(rng.f(-100.0, 740.0), rng.f(-100.0, 580.0));
            prop_assert!((tps.eval(p) - m.apply(&p)).norm() < 1e-6);
        }
    }

    /// No input panics: arbitrary (also non-finite, huge, duplicate) points and sizes.
    #[test]
    fn arbitrary_inputs_never_panic(
        pts in prop::collection::vec((prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(1e300), -1e4f64..1e4, Just(3.0)],
                                      prop_oneof![Just(f64::NEG_INFINITY), Just(-1e300), -1e4f64..1e4, Just(3.0)]), 0..12),
        tris in prop::collection::vec((0usize..14, 0usize..14, 0usize..14), 0..6),
        ow in 0u32..5, oh in 0u32..5, sw in 0u32..5, sh in 0u32..5,
        method in prop_oneof![Just(WarpMethod::Tps), Just(WarpMethod::PiecewiseAffine)],
        outside in prop_oneof![Just(Outside::Clamp), Just(Outside::Transparent)],
        lambda in prop_oneof![Just(0.0), Just(1e-6), Just(1.0)],
    ) {
        let pts: Vec<Point> = pts.into_iter().map(|(x, y)| pt(x, y)).collect();
        let src: Vec<Point> = pts.iter().rev().copied().collect();
        let tris: Vec<[usize; 3]> = tris.into_iter().map(|(a, b, c)| [a, b, c]).collect();
        let cfg = WarpConfig { method, outside, regularization: lambda, ..WarpConfig::default() };
        let mut w = Warper::new(&cfg, ow, oh);
        let still = noise_image(sw, sh, 1);
        let _ = w.warp(&still, &pts, &src, &tris);
        let _ = Tps::fit(&pts, &src, lambda);
    }
}

#[test]
fn identity_warp_is_the_identity() {
    let still = noise_image(97, 61, 7);
    let mut rng = Lcg(3);
    let pts = spaced_points(&mut rng, 30, 5.0, 90.0, 5.0, 55.0, 6.0);
    let tris: Vec<[usize; 3]> = (0..pts.len() - 2).map(|i| [i, i + 1, i + 2]).collect();
    let kernels = [
        RbfKernel::ThinPlate,
        RbfKernel::Gaussian,
        RbfKernel::Multiquadric,
    ];
    for (method, rbf_kernel) in [WarpMethod::Tps, WarpMethod::PiecewiseAffine]
        .into_iter()
        .flat_map(|m| kernels.map(|k| (m, k)))
    {
        for outside in [Outside::Clamp, Outside::Transparent] {
            for matte in [-1.0, WarpConfig::default().matte_margin_frac_size] {
                let cfg = WarpConfig {
                    method,
                    rbf_kernel,
                    outside,
                    matte_margin_frac_size: matte,
                    ..WarpConfig::default()
                };
                let out = Warper::new(&cfg, 97, 61)
                    .warp(&still, &pts, &pts, &tris)
                    .unwrap();
                // The colour is the still's everywhere; so is the matte without the
                // limit (this still is opaque everywhere, not a subject: with the
                // limit its alpha is kept only near the triangles).
                for (a, b) in out.pixels().zip(still.pixels()) {
                    assert_eq!(
                        a.0[..3],
                        b.0[..3],
                        "{method:?} {rbf_kernel:?} {outside:?} {matte}"
                    );
                    if matte < 0.0 {
                        assert_eq!(a.0[3], b.0[3], "{method:?} {outside:?}");
                    } else {
                        assert!(a.0[3] == b.0[3] || a.0[3] == 0);
                    }
                }
            }
        }
    }
}

/// A limb that moves away leaves no "ghost" in the matte: outside the subject's DTM
/// the background's spline lands on the limb's old place in the still, and without
/// the limit that place would count as subject.
#[test]
fn moved_limb_leaves_no_ghost_in_the_matte() {
    let (w, h) = (80u32, 60u32);
    let inside = |x: u32, y: u32| {
        (30..=50).contains(&x) && (10..=50).contains(&y)
            || (50..=70).contains(&x) && (20..=26).contains(&y)
    };
    let still = RgbaImage::from_fn(w, h, |x, y| {
        if inside(x, y) {
            Rgba([200, 50, 50, 255])
        } else {
            Rgba([20, 120, 20, 0])
        }
    });
    // Body: two triangles; arm: two triangles, raised by 60° about its base (the
    // base vertices stay, like a shoulder's).
    let mut src = vec![
        pt(30.0, 10.0),
        pt(50.0, 10.0),
        pt(50.0, 50.0),
        pt(30.0, 50.0),
        pt(50.0, 20.0),
        pt(70.0, 20.0),
        pt(70.0, 26.0),
        pt(50.0, 26.0),
    ];
    let (s60, c60) = (-std::f64::consts::FRAC_PI_3).sin_cos();
    let mut dst = src.clone();
    for p in &mut dst[5..7] {
        let (dx, dy) = (p.x - 50.0, p.y - 23.0);
        *p = pt(50.0 + c60 * dx - s60 * dy, 23.0 + s60 * dx + c60 * dy);
    }
    // Background points held in place around the arm's old place (in a real DTM the
    // torso's side and the hip do this): there the map stays near the identity.
    for q in [
        pt(62.0, 32.0),
        pt(74.0, 30.0),
        pt(77.0, 22.0),
        pt(74.0, 15.0),
    ] {
        src.push(q);
        dst.push(q);
    }
    let tris = vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]];
    // Piecewise-affine: each triangle exactly (the spline alone, with only the corners
    // as control points, bends the thin arm).
    let method = WarpMethod::PiecewiseAffine;
    {
        let alpha = |matte: f64, x: u32, y: u32| {
            let cfg = WarpConfig {
                method,
                matte_margin_frac_size: matte,
                ..WarpConfig::default()
            };
            let out = Warper::new(&cfg, w, h)
                .warp(&still, &dst, &src, &tris)
                .unwrap();
            out.get_pixel(x, y).0[3]
        };
        // The arm's new place is subject either way.
        assert_eq!(alpha(0.05, 57, 10), 255, "{method:?}");
        assert_eq!(alpha(-1.0, 57, 10), 255, "{method:?}");
        // Its old place: a ghost without the limit, background with it.
        assert!(
            alpha(-1.0, 67, 23) >= 128,
            "{method:?}: the test shows no ghost"
        );
        assert_eq!(alpha(0.05, 67, 23), 0, "{method:?}");
        // The body stays.
        assert_eq!(alpha(0.05, 40, 40), 255, "{method:?}");
        let mut warper = Warper::new(&WarpConfig::default(), w, h);
        // An identity motion takes nothing out: the output is the still.
        let out = warper.warp(&still, &src, &src, &tris).unwrap();
        assert_eq!(out.as_raw(), still.as_raw());
    }
}

/// Output and still of different sizes, no subject motion: the output is the still
/// resized (the border anchors map rectangle onto rectangle).
#[test]
fn different_sizes_map_rectangle_onto_rectangle() {
    let mut w = Warper::new(&WarpConfig::default(), 64, 48);
    let dst = [pt(20.0, 10.0), pt(40.0, 12.0), pt(30.0, 30.0)];
    let src: Vec<Point> = dst
        .iter()
        .map(|p| output_to_still(*p, (64, 48), (128, 96)))
        .collect();
    w.fit((128, 96), &dst, &src, &[]).unwrap();
    for (y, x) in [(0u32, 0u32), (47, 63), (20, 33), (0, 63)] {
        let (u, v) = w.map_row(y);
        let q = pt(u[x as usize] as f64 / FIX, v[x as usize] as f64 / FIX);
        let e = (q - output_to_still(pt(x as f64, y as f64), (64, 48), (128, 96))).norm();
        assert!(e < 0.01, "({x}, {y}): {q:?} error {e}");
    }
}

#[test]
fn affine_motion_is_reproduced_in_the_image() {
    let still = noise_image(160, 120, 11);
    let m = Affine {
        a: nalgebra::Matrix2::new(0.9, 0.2, -0.15, 1.1),
        t: nalgebra::Vector2::new(12.0, -7.0),
    };
    let mut rng = Lcg(5);
    let src = spaced_points(&mut rng, 40, 0.0, 160.0, 0.0, 120.0, 8.0);
    let dst: Vec<Point> = src.iter().map(|p| m.apply(p)).collect();
    let inv = m.inverse().unwrap();
    for outside in [Outside::Clamp, Outside::Transparent] {
        let cfg = WarpConfig {
            outside,
            ..cfg_plain()
        };
        let out = Warper::new(&cfg, 160, 120)
            .warp(&still, &dst, &src, &[])
            .unwrap();
        let (mut sum, mut max) = (0.0, 0.0f64);
        for (x, y, p) in out.enumerate_pixels() {
            let q = inv.apply(&pt(x as f64, y as f64));
            let r = sample_f64(&still, q.x, q.y, outside);
            for c in 0..4 {
                let e = (p.0[c] as f64 - r[c]).abs();
                sum += e;
                max = max.max(e);
            }
        }
        let mean = sum / (160.0 * 120.0 * 4.0);
        // Map quantised to 1/256 px on a noise texture (gradients up to 255/px), plus the
        // sampler's rounding.
        assert!(
            mean < 0.5 && max <= 3.0,
            "{outside:?}: mean {mean} max {max}"
        );
    }
}

/// Grid interpolation against the exact spline at every pixel, 640×480. Measured (this
/// crate, default anchors, λ = 1e-6): see the `eprintln!` output with `--nocapture`.
#[test]
fn grid_interpolation_error_is_bounded() {
    let mut report = String::new();
    let mut worst = Vec::new();
    for (name, harsh, seeds) in [("smooth", false, [1u64, 2, 3]), ("harsh", true, [4, 5, 6])] {
        for step in [8u32, 16] {
            let (mut mean_all, mut max_all) = (0.0f64, 0.0f64);
            for seed in seeds {
                let (dst, src) = field(seed, harsh);
                let cfg = WarpConfig {
                    grid_step_px: step,
                    ..WarpConfig::default()
                };
                let mut w = Warper::new(&cfg, 640, 480);
                w.fit((640, 480), &dst, &src, &[]).unwrap();
                let (mean, max) = grid_error(&mut w);
                mean_all = mean_all.max(mean);
                max_all = max_all.max(max);
            }
            report +=
                &format!("{name} step {step}: worst mean {mean_all:.4} px, max {max_all:.3} px\n");
            worst.push((harsh, step, mean_all, max_all));
        }
    }
    eprintln!("{report}");
    for (harsh, step, mean, max) in worst {
        let (mean_bound, max_bound) = match (harsh, step) {
            (false, 8) => (0.03, 0.4),
            (false, _) => (0.1, 1.2),
            (true, 8) => (0.2, 5.0),
            (true, _) => (0.8, 12.0),
        };
        assert!(mean < mean_bound && max < max_bound, "{report}");
    }
}

/// Step 1 is the exact spline at every pixel (up to the 1/256 px quantisation).
#[test]
fn grid_step_one_is_exact() {
    let (dst, src) = field(9, false);
    let cfg = WarpConfig {
        grid_step_px: 1,
        ..WarpConfig::default()
    };
    let mut w = Warper::new(&cfg, 640, 480);
    w.fit((640, 480), &dst, &src, &[]).unwrap();
    let (_, max) = grid_error(&mut w);
    // Each coordinate rounded to 1/256 px: at most ½ unit each.
    assert!(max < 0.75 / FIX, "max {max}");
}

/// The fixed-point sampler against f64 bilinear interpolation at the same positions.
#[test]
fn fixed_point_sampler_matches_f64_reference() {
    let still = noise_image(37, 23, 17);
    let src = Src::new(still.as_raw(), 37, 23).unwrap();
    let mut rng = Lcg(99);
    let n = 20_000;
    let u: Vec<i32> = (0..n)
        .map(|_| rng.f(-3.0 * FIX, 40.0 * FIX) as i32)
        .collect();
    let v: Vec<i32> = (0..n)
        .map(|_| rng.f(-3.0 * FIX, 26.0 * FIX) as i32)
        .collect();
    let mut out = vec![0u8; n * 4];
    for (outside, simd) in [
        (Outside::Clamp, false),
        (Outside::Transparent, false),
        (Outside::Clamp, true),
        (Outside::Transparent, true),
    ] {
        let simd = simd && super::grid::simd_available();
        src.sample_row(&u, &v, &mut out, outside, simd);
        let mut scalar = vec![0u8; n * 4];
        src.sample_row(&u, &v, &mut scalar, outside, false);
        assert_eq!(out, scalar, "SIMD and scalar samplers differ");
        let mut max = 0.0f64;
        for i in 0..n {
            let r = sample_f64(&still, u[i] as f64 / FIX, v[i] as f64 / FIX, outside);
            for c in 0..4 {
                max = max.max((out[4 * i + c] as f64 - r[c]).abs());
            }
        }
        assert!(max <= 1.5 + 1e-9, "{outside:?}: max {max}");
    }
    // Integer positions are exact.
    let u: Vec<i32> = (0..37 * 23).map(|i| (i % 37) << 8).collect();
    let v: Vec<i32> = (0..37 * 23).map(|i| (i / 37) << 8).collect();
    let mut out = vec![0u8; 37 * 23 * 4];
    for simd in [false, super::grid::simd_available()] {
        src.sample_row(&u, &v, &mut out, Outside::Clamp, simd);
        assert_eq!(&out[..], still.as_raw().as_slice());
    }
}

/// Mean and largest difference (grey levels, all four channels) between `out`, what
/// `w` warped from `still`, and the plain reference: `w`'s spline evaluated exactly at
/// every pixel, sampled bilinearly in f64.
fn error_against_exact_spline(w: &Warper, still: &RgbaImage, out: &RgbaImage) -> (f64, f64) {
    let tps = w.spline();
    let (mut sum, mut max) = (0.0, 0.0f64);
    for (x, y, p) in out.enumerate_pixels() {
        let q = tps.eval(pt(x as f64, y as f64));
        let r = sample_f64(still, q.x, q.y, Outside::Clamp);
        for c in 0..4 {
            let e = (p.0[c] as f64 - r[c]).abs();
            sum += e;
            max = max.max(e);
        }
    }
    (sum / (out.width() as f64 * out.height() as f64 * 4.0), max)
}

/// The whole optimised path (grid + fixed point) against the plain reference (exact
/// spline per pixel + f64 bilinear), on a smooth still.
#[test]
fn optimised_path_matches_plain_reference() {
    let still = smooth_image(640, 480);
    for (seed, harsh) in [(21u64, false), (22, true)] {
        let (dst, src) = field(seed, harsh);
        let mut w = Warper::new(&WarpConfig::default(), 640, 480);
        let out = w.warp(&still, &dst, &src, &[]).unwrap();
        let (mean, max) = error_against_exact_spline(&w, &still, &out);
        eprintln!("harsh={harsh}: mean {mean:.3} max {max:.2} grey levels");
        // Gradients of the still ≤ 100/7 ≈ 14 levels/px.
        // Measured: smooth mean 0.30, max 3.4; harsh mean 0.80, max 27.6 (grid error up to
        // 3.6 px there).
        let (mean_bound, max_bound) = if harsh { (1.2, 40.0) } else { (0.5, 6.0) };
        assert!(
            mean < mean_bound && max <= max_bound,
            "harsh={harsh}: mean {mean} max {max}"
        );
    }
}

/// The grid path of the paper's other kernels (std exp / sqrt) against their exact
/// spline per pixel.
#[test]
fn other_kernels_grid_matches_their_exact_spline() {
    let still = smooth_image(640, 480);
    let (dst, src) = field(21, false);
    for rbf_kernel in [RbfKernel::Gaussian, RbfKernel::Multiquadric] {
        let cfg = WarpConfig {
            method: WarpMethod::Tps,
            rbf_kernel,
            rbf_shape_frac_size: 0.3,
            ..WarpConfig::default()
        };
        let mut w = Warper::new(&cfg, 640, 480);
        let out = w.warp(&still, &dst, &src, &[]).unwrap();
        let (mean, max) = error_against_exact_spline(&w, &still, &out);
        eprintln!("{rbf_kernel:?}: mean {mean:.3} max {max:.2} grey levels");
        assert!(
            mean < 1.0 && max <= 20.0,
            "{rbf_kernel:?}: mean {mean} max {max}"
        );
    }
}

/// A small mesh: a fan of triangles around a centre, moved by a non-affine motion.
fn mesh() -> (Vec<Point>, Vec<Point>, Vec<[usize; 3]>) {
    let dst: Vec<Point> = [
        (80.0, 60.0),
        (60.0, 30.0),
        (100.0, 30.0),
        (120.0, 60.0),
        (100.0, 90.0),
        (60.0, 90.0),
        (40.0, 60.0),
    ]
    .iter()
    .map(|&(x, y)| pt(x, y))
    .collect();
    let src: Vec<Point> = dst
        .iter()
        .enumerate()
        .map(|(i, p)| {
            pt(
                p.x + 6.0 * (i as f64).sin() + 3.0,
                p.y - 5.0 * (i as f64 * 0.7).cos(),
            )
        })
        .collect();
    let tris = (1..7)
        .map(|i| [0, i, if i == 6 { 1 } else { i + 1 }])
        .collect();
    (dst, src, tris)
}

#[test]
fn piecewise_affine_maps_vertices_exactly_and_agrees_with_tps_outside() {
    let (dst, src, tris) = mesh();
    let (wd, ht) = (161u32, 121u32);
    let pa_cfg = WarpConfig {
        method: WarpMethod::PiecewiseAffine,
        regularization: 0.0,
        ..WarpConfig::default()
    };
    let tps_cfg = WarpConfig {
        method: WarpMethod::Tps,
        ..pa_cfg.clone()
    };
    let mut pa = Warper::new(&pa_cfg, wd, ht);
    let mut tp = Warper::new(&tps_cfg, wd, ht);
    pa.fit((wd, ht), &dst, &src, &tris).unwrap();
    tp.fit((wd, ht), &dst, &src, &tris).unwrap();
    let mpa = fast_map(&mut pa);
    let mtp = fast_map(&mut tp);
    // Vertices (on pixel centres) map exactly, to the 1/256 px quantisation.
    for (d, s) in dst.iter().zip(&src) {
        let q = mpa[(d.y as u32 * wd + d.x as u32) as usize];
        assert!((q - s).norm() <= 0.75 / FIX, "{d:?} → {q:?}, want {s:?}");
    }
    // Inside a triangle: its affine map.
    for t in &tris {
        let dt = [dst[t[0]], dst[t[1]], dst[t[2]]];
        let st = [src[t[0]], src[t[1]], src[t[2]]];
        let m = Affine::from_triangles(&dt, &st).unwrap();
        let c = pt(
            ((dt[0].x + dt[1].x + dt[2].x) / 3.0).round(),
            ((dt[0].y + dt[1].y + dt[2].y) / 3.0).round(),
        );
        let q = mpa[(c.y as u32 * wd + c.x as u32) as usize];
        assert!((q - m.apply(&c)).norm() <= 0.75 / FIX);
    }
    // Outside the triangles: exactly the TPS map; every pixel is covered by one or the other.
    let inside = |p: Point| {
        tris.iter().any(|t| {
            let (a, b, c) = (dst[t[0]], dst[t[1]], dst[t[2]]);
            let (d1, d2, d3) = (
                crate::geom::cross(&a, &b, &p),
                crate::geom::cross(&b, &c, &p),
                crate::geom::cross(&c, &a, &p),
            );
            (d1 >= -1e-9 && d2 >= -1e-9 && d3 >= -1e-9) || (d1 <= 1e-9 && d2 <= 1e-9 && d3 <= 1e-9)
        })
    };
    let mut covered = 0;
    for (i, (a, b)) in mpa.iter().zip(&mtp).enumerate() {
        let p = pt((i as u32 % wd) as f64, (i as u32 / wd) as f64);
        if inside(p) {
            covered += 1;
        } else {
            assert_eq!(a, b, "pixel {p:?} outside the mesh differs");
        }
    }
    assert!(covered > 3000, "{covered}");
    // The exact spline passes through the anchors, and on the frame's border (outside
    // the mesh) the map is the spline's, to the grid's accuracy.
    let (cd, cs) = pa.control_points();
    assert!(cd.len() >= dst.len() + 16);
    for (d, s) in cd.iter().zip(cs).skip(dst.len()) {
        assert!((pa.spline().eval(*d) - s).norm() < 1e-6);
    }
    for x in 0..wd {
        for y in [0, ht - 1] {
            let q = mpa[(y * wd + x) as usize];
            let e = (q - pa.spline().eval(pt(x as f64, y as f64))).norm();
            assert!(e < 0.25, "border ({x}, {y}) → {q:?}: {e}");
        }
    }
}

#[test]
fn piecewise_affine_shows_each_triangle_affinely_warped() {
    let (dst, src, tris) = mesh();
    let still = noise_image(161, 121, 5);
    let cfg = WarpConfig {
        method: WarpMethod::PiecewiseAffine,
        ..WarpConfig::default()
    };
    let out = Warper::new(&cfg, 161, 121)
        .warp(&still, &dst, &src, &tris)
        .unwrap();
    let t = tris[2];
    let dt = [dst[t[0]], dst[t[1]], dst[t[2]]];
    let m = Affine::from_triangles(&dt, &[src[t[0]], src[t[1]], src[t[2]]]).unwrap();
    let c = pt(
        ((dt[0].x + dt[1].x + dt[2].x) / 3.0).round(),
        ((dt[0].y + dt[1].y + dt[2].y) / 3.0).round(),
    );
    for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (-1.0, -1.0)] {
        let p = pt(c.x + dx, c.y + dy);
        let q = m.apply(&p);
        let r = sample_f64(&still, q.x, q.y, Outside::Clamp);
        let o = out.get_pixel(p.x as u32, p.y as u32).0;
        for k in 0..4 {
            assert!(
                (o[k] as f64 - r[k]).abs() <= 3.0,
                "{p:?} channel {k}: {} vs {}",
                o[k],
                r[k]
            );
        }
    }
}

#[test]
fn bad_inputs_give_errors() {
    let still = noise_image(32, 24, 1);
    let mut w = Warper::new(&cfg_plain(), 32, 24);
    let tri = [pt(1.0, 1.0), pt(20.0, 2.0), pt(5.0, 20.0)];
    // Too few points.
    assert!(matches!(
        w.warp(&still, &tri[..2], &tri[..2], &[]),
        Err(WarpError::TooFewPoints { got: 2, .. })
    ));
    // Lengths differ.
    assert!(matches!(
        w.warp(&still, &tri, &tri[..2], &[]),
        Err(WarpError::SizeMismatch { .. })
    ));
    // NaN.
    let nan = [pt(f64::NAN, 1.0), tri[1], tri[2]];
    assert!(matches!(
        w.warp(&still, &nan, &tri, &[]),
        Err(WarpError::NonFinite { .. })
    ));
    assert!(matches!(
        w.warp(&still, &tri, &nan, &[]),
        Err(WarpError::NonFinite { .. })
    ));
    // Collinear.
    let line = [pt(0.0, 0.0), pt(1.0, 1.0), pt(2.0, 2.0), pt(5.0, 5.0)];
    assert_eq!(w.warp(&still, &line, &line, &[]), Err(WarpError::Singular));
    // Duplicate point with two different targets, λ = 0.
    let dup = [tri[0], tri[1], tri[2], tri[0]];
    let dup_to = [tri[0], tri[1], tri[2], pt(9.0, 9.0)];
    assert_eq!(w.warp(&still, &dup, &dup_to, &[]), Err(WarpError::Singular));
    assert_eq!(
        Tps::fit(&dup, &dup_to, 0.0).unwrap_err(),
        WarpError::Singular
    );
    // … is fine with λ > 0 (the default).
    let mut reg = Warper::new(&WarpConfig::default(), 32, 24);
    assert!(reg.warp(&still, &dup, &dup_to, &[]).is_ok());
    // All points coincide.
    assert_eq!(
        Tps::fit(&[tri[0]; 4], &tri[..].repeat(2)[..4], 0.0).unwrap_err(),
        WarpError::Singular
    );
    // Bad λ.
    assert!(matches!(
        Tps::fit(&tri, &tri, f64::NAN),
        Err(WarpError::NonFinite { .. })
    ));
    assert!(matches!(
        Tps::fit(&tri, &tri, -1.0),
        Err(WarpError::NonFinite { .. })
    ));
    // Triangle index out of range.
    assert!(matches!(
        w.warp(&still, &tri, &tri, &[[0, 1, 3]]),
        Err(WarpError::BadTriangle { vertex: 3, .. })
    ));
    // Wrong output size, empty still.
    let mut small = RgbaImage::new(3, 3);
    assert!(matches!(
        w.warp_into(&still, &tri, &tri, &[], &mut small),
        Err(WarpError::ImageSize { .. })
    ));
    assert!(matches!(
        w.warp(&RgbaImage::new(0, 5), &tri, &tri, &[]),
        Err(WarpError::BadStill { .. })
    ));
    // Render before a fit, and with a still of another size than the fit's.
    let mut fresh = Warper::new(&cfg_plain(), 32, 24);
    let mut out = RgbaImage::new(32, 24);
    assert_eq!(fresh.render(&still, &mut out), Err(WarpError::NotFitted));
    fresh.fit((32, 24), &tri, &tri, &[]).unwrap();
    assert!(matches!(
        fresh.render(&noise_image(5, 5, 1), &mut out),
        Err(WarpError::ImageSize { .. })
    ));
    assert!(fresh.map_row(24).0.is_empty());
    // A failed fit invalidates the previous one.
    assert!(fresh.fit((32, 24), &nan, &tri, &[]).is_err());
    assert_eq!(fresh.render(&still, &mut out), Err(WarpError::NotFitted));
}

#[test]
fn tiny_and_empty_images_work() {
    let cfg = WarpConfig::default();
    let one = noise_image(1, 1, 3);
    let p = [pt(0.0, 0.0), pt(0.3, 0.0), pt(0.0, 0.3)];
    let out = Warper::new(&cfg, 1, 1)
        .warp(&one, &p, &p, &[[0, 1, 2]])
        .unwrap();
    assert_eq!(out.as_raw(), one.as_raw());
    // Only anchors (no subject): the 1×1 output is the still's pixel.
    let out = Warper::new(&cfg, 1, 1).warp(&one, &[], &[], &[]).unwrap();
    assert_eq!(out.as_raw(), one.as_raw());
    // Empty output: nothing to draw.
    let out = Warper::new(&cfg, 0, 0).warp(&one, &p, &p, &[]).unwrap();
    assert_eq!(out.dimensions(), (0, 0));
    let out = Warper::new(&cfg, 5, 0).warp(&one, &p, &p, &[]).unwrap();
    assert_eq!(out.dimensions(), (5, 0));
    // A 1-pixel-wide still and output of another size.
    let col = noise_image(1, 7, 4);
    let out = Warper::new(&cfg, 3, 2).warp(&col, &[], &[], &[]).unwrap();
    assert_eq!(out.dimensions(), (3, 2));
}

#[test]
fn border_anchors_lie_on_the_frame_boundary() {
    assert!(border_anchors(10, 10, 0).is_empty());
    assert!(border_anchors(0, 10, 3).is_empty());
    let a = border_anchors(641, 481, 4);
    assert_eq!(a.len(), 16);
    assert_eq!(a[0], pt(-0.5, -0.5));
    assert_eq!(a[4], pt(640.5, -0.5));
    assert_eq!(a[8], pt(640.5, 480.5));
    assert_eq!(a[12], pt(-0.5, 480.5));
    for p in &a {
        assert!(p.x == -0.5 || p.x == 640.5 || p.y == -0.5 || p.y == 480.5);
    }
    let (d, s) = border_anchor_pairs((64, 48), (128, 96), 2);
    assert_eq!(d.len(), 8);
    assert_eq!(s[0], pt(-0.5, -0.5));
    assert_eq!(s[2], pt(127.5, -0.5));
    assert_eq!(s[4], pt(127.5, 95.5));
    assert_eq!(
        output_to_still(pt(31.5, 23.5), (64, 48), (128, 96)),
        pt(63.5, 47.5)
    );
}

#[test]
fn ring_anchors_surround_the_subject_and_stay_in_frame() {
    let cfg = WarpConfig {
        border_anchors_per_side: 2,
        ring_anchors: 12,
        ring_margin_fraction: 0.5,
        ..WarpConfig::default()
    };
    let mut w = Warper::new(&cfg, 200, 100);
    let dst = [pt(90.0, 40.0), pt(110.0, 40.0), pt(100.0, 60.0)];
    let src = [pt(92.0, 42.0), pt(112.0, 41.0), pt(101.0, 62.0)];
    w.fit((200, 100), &dst, &src, &[]).unwrap();
    let (cd, cs) = w.control_points();
    assert_eq!(cd.len(), 3 + 8 + 12);
    for (d, s) in cd.iter().zip(cs).skip(3 + 8) {
        assert_eq!(d, s, "ring anchors are held in place");
        assert!(d.x >= 0.5 && d.x <= 198.5 && d.y >= 0.5 && d.y <= 98.5);
        // Outside the subject's box (80..122 × 30..72 after a 0.5 × 22 margin ≈ 11 px).
        assert!(
            d.x <= 90.0 - 10.0 || d.x >= 112.0 + 10.0 || d.y <= 40.0 - 10.0 || d.y >= 62.0 + 10.0,
            "{d:?}"
        );
    }
}

#[test]
fn config_validation_names_every_bad_key() {
    let mut c = Checker::new();
    WarpConfig::default().validate("warp", &mut c);
    assert!(c.issues().is_empty(), "{:?}", c.issues());
    let bad = WarpConfig {
        method: WarpMethod::PiecewiseAffine,
        rbf_kernel: RbfKernel::Gaussian,
        rbf_shape_frac_size: 0.0,
        grid_step_px: 0,
        regularization: f64::NAN,
        border_anchors_per_side: 65,
        ring_anchors: 1000,
        ring_margin_fraction: -1.0,
        outside: Outside::Transparent,
        matte_margin_frac_size: 20.0,
        matte_soften_px: -0.5,
    };
    let mut c = Checker::new();
    bad.validate("warp", &mut c);
    let keys: Vec<&str> = c.issues().iter().map(|i| i.key.as_str()).collect();
    for k in [
        "rbf_shape_frac_size",
        "grid_step_px",
        "regularization",
        "border_anchors_per_side",
        "ring_anchors",
        "ring_margin_fraction",
        "matte_margin_frac_size",
        "matte_soften_px",
    ] {
        assert!(keys.contains(&format!("warp.{k}").as_str()), "{keys:?}");
    }
    let parsed: WarpConfig =
        toml::from_str("method = \"piecewise_affine\"\noutside = \"transparent\"").unwrap();
    assert_eq!(parsed.method, WarpMethod::PiecewiseAffine);
    assert_eq!(parsed.outside, Outside::Transparent);
    assert!(toml::from_str::<WarpConfig>("method = \"bogus\"").is_err());
    assert!(toml::from_str::<WarpConfig>("rbf_kernel = \"cubic\"").is_err());
    assert!(toml::from_str::<WarpConfig>("grid_step = 3").is_err());
}

/// A binary disc moved by tenths of a pixel: with the softened matte the thresholded
/// matte's centroid follows the motion (error ≤ 0.1 px) and matches the disc rendered
/// at its new place better than the binary matte warped as it is, whose edge moves by
/// whole pixels. An unmoved softened matte is the binary one exactly.
#[test]
fn softened_matte_follows_sub_pixel_motion() {
    let (w, h, r) = (80u32, 60u32, 14.0);
    let c0 = pt(40.3, 29.8);
    let disc = |c: Point| {
        RgbaImage::from_fn(w, h, |x, y| {
            let inside = (pt(x as f64, y as f64) - c).norm() <= r;
            Rgba([200, 100, 50, if inside { 255 } else { 0 }])
        })
    };
    let still = disc(c0);
    let soft = soften_matte(&still, 1.0).expect("binary");
    assert!(soften_matte(&soft, 1.0).is_none(), "a soft alpha is kept");
    assert!(soften_matte(&still, 0.0).is_none());
    let mut rng = Lcg(3);
    let src = spaced_points(&mut rng, 30, 0.0, w as f64, 0.0, h as f64, 8.0);
    let mut warper = Warper::new(&cfg_plain(), w, h);
    let (mut err_hard, mut err_soft, mut iou_hard, mut iou_soft) = (0.0, 0.0, 0.0, 0.0);
    for k in 0..10 {
        let t = nalgebra::Vector2::new(0.1 * k as f64, 0.07 * k as f64);
        let dst: Vec<Point> = src.iter().map(|p| p + t).collect();
        let truth = disc(c0 + t);
        for soft_path in [false, true] {
            let mut out = warper
                .warp(if soft_path { &soft } else { &still }, &dst, &src, &[])
                .unwrap();
            if soft_path {
                sharpen_matte(&mut out);
                if k == 0 {
                    assert_eq!(out, still, "identity");
                }
            }
            let (mut n, mut sx, mut inter, mut uni) = (0.0, 0.0, 0.0, 0.0);
            for (x, y, p) in out.enumerate_pixels() {
                let a = p.0[3] >= 128;
                let b = truth.get_pixel(x, y).0[3] == 255;
                if a {
                    n += 1.0;
                    sx += x as f64;
                }
                inter += f64::from(u8::from(a && b));
                uni += f64::from(u8::from(a || b));
            }
            // The true disc's raster centroid: what a perfect matte would give.
            let (mut tn, mut tx) = (0.0, 0.0);
            for (x, _, p) in truth.enumerate_pixels() {
                if p.0[3] == 255 {
                    tn += 1.0;
                    tx += x as f64;
                }
            }
            let e = (sx / n - (c0.x + t.x)).abs().max((sx / n - tx / tn).abs());
            if soft_path {
                err_soft += e / 10.0;
                iou_soft += inter / uni / 10.0;
            } else {
                err_hard += e / 10.0;
                iou_hard += inter / uni / 10.0;
            }
        }
    }
    eprintln!(
        "sub-pixel motion: centroid error hard {err_hard:.3} px, soft {err_soft:.3} px; IoU hard {iou_hard:.4}, soft {iou_soft:.4}"
    );
    assert!(
        err_soft <= 0.1 && err_soft < err_hard,
        "{err_soft} vs {err_hard}"
    );
    assert!(iou_soft > iou_hard, "{iou_soft} vs {iou_hard}");
}
