//! Benchmarks of the backward RBF warp (paper 4.2): 640×480 output with 60 DTM vertices
//! (+ the default anchors), each stage and the whole `warp_into`, for both methods; and
//! the whole warp at 1280×720.
//!
//! `cargo bench --bench warp`

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use dtm_retarget::geom::{pt, Point};
use dtm_retarget::warp::{Tps, WarpConfig, WarpMethod, Warper};
use image::{Rgba, RgbaImage};

/// A body-like mesh of 60 vertices (a jittered 6 × 10 lattice, 90 triangles) in a
/// `w × h` frame, in the still (`src`) and bent and moved in the output (`dst`).
fn scene(w: u32, h: u32) -> (Vec<Point>, Vec<Point>, Vec<[usize; 3]>) {
    let (cols, rows) = (6usize, 10usize);
    let (bw, bh) = (w as f64 * 0.19, h as f64 * 0.62);
    let (x0, y0) = (w as f64 * 0.4, h as f64 * 0.18);
    let mut src = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            let jitter = ((r * 7 + c * 13) % 5) as f64 - 2.0;
            src.push(pt(
                x0 + bw * c as f64 / (cols - 1) as f64 + jitter,
                y0 + bh * r as f64 / (rows - 1) as f64 - jitter,
            ));
        }
    }
    let dst = src
        .iter()
        .map(|p| {
            pt(
                p.x + 0.03 * w as f64 + 0.04 * w as f64 * (p.y / (0.12 * h as f64)).sin(),
                p.y + 0.02 * h as f64,
            )
        })
        .collect();
    let mut tris = Vec::new();
    for r in 0..rows - 1 {
        for c in 0..cols - 1 {
            let i = r * cols + c;
            tris.push([i, i + 1, i + cols]);
            tris.push([i + 1, i + cols + 1, i + cols]);
        }
    }
    (dst, src, tris)
}

fn still(w: u32, h: u32) -> RgbaImage {
    RgbaImage::from_fn(w, h, |x, y| {
        Rgba([(x ^ y) as u8, (x * 3) as u8, (y * 5) as u8, 255])
    })
}

fn benches(c: &mut Criterion) {
    for (w, h, stages) in [(640u32, 480u32, true), (1280, 720, false)] {
        let (dst, src, tris) = scene(w, h);
        let img = still(w, h);
        let mut out = RgbaImage::new(w, h);
        for method in [WarpMethod::Tps, WarpMethod::PiecewiseAffine] {
            let cfg = WarpConfig {
                method,
                ..WarpConfig::default()
            };
            let name = match method {
                WarpMethod::Tps => "tps",
                WarpMethod::PiecewiseAffine => "piecewise_affine",
            };
            let mut warper = Warper::new(&cfg, w, h);
            warper.fit((w, h), &dst, &src, &tris).unwrap();
            if stages {
                let (n, _) = warper.control_points();
                eprintln!(
                    "{w}x{h}: {} control points (60 DTM vertices + anchors)",
                    n.len()
                );
                c.bench_function(&format!("{w}x{h}/{name}/fit"), |b| {
                    b.iter(|| {
                        warper
                            .fit((w, h), black_box(&dst), black_box(&src), &tris)
                            .unwrap()
                    })
                });
                c.bench_function(&format!("{w}x{h}/{name}/grid_eval"), |b| {
                    b.iter(|| warper.evaluate_grid())
                });
                c.bench_function(&format!("{w}x{h}/{name}/render(interp+sample)"), |b| {
                    b.iter(|| warper.render(black_box(&img), &mut out).unwrap())
                });
            }
            c.bench_function(&format!("{w}x{h}/{name}/warp_into"), |b| {
                b.iter(|| {
                    warper
                        .warp_into(black_box(&img), &dst, &src, &tris, &mut out)
                        .unwrap()
                })
            });
        }
        if stages {
            // The allocating one-shot fit, and the exact spline at every pixel (the
            // baseline that the grid avoids).
            let mut warper = Warper::new(&WarpConfig::default(), w, h);
            warper.fit((w, h), &dst, &src, &tris).unwrap();
            let (cd, cs) = warper.control_points();
            let (cd, cs) = (cd.to_vec(), cs.to_vec());
            c.bench_function(&format!("{w}x{h}/Tps::fit"), |b| {
                b.iter(|| Tps::fit(black_box(&cd), &cs, 1e-6).unwrap())
            });
            let exact = WarpConfig {
                grid_step_px: 1,
                ..WarpConfig::default()
            };
            let mut warper = Warper::new(&exact, w, h);
            warper.fit((w, h), &dst, &src, &tris).unwrap();
            let mut g = c.benchmark_group("baseline");
            g.sample_size(10);
            g.bench_function(
                format!("{w}x{h}/exact_tps_every_pixel(grid_step_px=1)"),
                |b| b.iter(|| warper.evaluate_grid()),
            );
            g.finish();
        }
    }
}

criterion_group!(warp, benches);
criterion_main!(warp);
