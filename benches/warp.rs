//! Benchmarks of the backward RBF warp (paper 4.2): 640×480 output with 60 DTM vertices
//! (+ the default anchors), each stage and the whole `warp_into`, for both methods; and
//! the whole warp at 1280×720.
//!
//! `cargo bench --bench warp`

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use dtm_retarget::warp::{Tps, WarpConfig, WarpMethod, Warper};
use image::{Rgba, RgbaImage};

fn still(w: u32, h: u32) -> RgbaImage {
    RgbaImage::from_fn(w, h, |x, y| {
        Rgba([(x ^ y) as u8, (x * 3) as u8, (y * 5) as u8, 255])
    })
}

fn benches(c: &mut Criterion) {
    for (w, h, stages) in [(640u32, 480u32, true), (1280, 720, false)] {
        let (dst, src, tris) = dtm_retarget::scene::warp_fixture(w, h);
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
            // The softened matte's sharpening, which the warp stage adds after
            // `warp_into` when the still's alpha is binary (a lookup per pixel).
            c.bench_function(&format!("{w}x{h}/sharpen_matte"), |b| {
                b.iter(|| dtm_retarget::warp::sharpen_matte(black_box(&mut out)))
            });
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
