//! Benchmarks of the live input/output conversions at 640×480 and 1280×720: YUYV → RGB
//! (camera), MJPEG → RGB (camera), RGB → YUYV and RGB → YU12 (virtual camera).
//!
//! `cargo bench --bench camera`

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use dtm_retarget::camera::convert::{
    mjpeg_to_rgb_into, rgb_to_yu12_into, rgb_to_yuyv_into, yuyv_to_rgb_into,
};
use dtm_retarget::scene::{Scene, SceneConfig};
use image::RgbImage;

fn frame(w: u32, h: u32) -> RgbImage {
    let scene = Scene::new(SceneConfig {
        width: w,
        height: h,
        ..SceneConfig::demo()
    });
    scene.render(60).0
}

fn bench(c: &mut Criterion) {
    for (w, h) in [(640u32, 480u32), (1280, 720)] {
        let img = frame(w, h);
        let mut yuyv = Vec::new();
        rgb_to_yuyv_into(&img, &mut yuyv);
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 85)
            .encode_image(&img)
            .unwrap();
        let mut out = RgbImage::new(w, h);
        let mut buf = Vec::new();
        c.bench_function(&format!("camera/yuyv_to_rgb/{w}x{h}"), |b| {
            b.iter(|| yuyv_to_rgb_into(black_box(&yuyv), w as usize * 2, &mut out).unwrap())
        });
        c.bench_function(&format!("camera/yuyv_to_rgb_plain/{w}x{h}"), |b| {
            b.iter(|| {
                dtm_retarget::camera::convert::yuyv_to_rgb_reference_into(
                    black_box(&yuyv),
                    w as usize * 2,
                    &mut out,
                )
                .unwrap()
            })
        });
        c.bench_function(&format!("camera/mjpeg_to_rgb/{w}x{h}"), |b| {
            b.iter(|| mjpeg_to_rgb_into(black_box(&jpeg), &mut out).unwrap())
        });
        c.bench_function(&format!("vcam/rgb_to_yuyv/{w}x{h}"), |b| {
            b.iter(|| rgb_to_yuyv_into(black_box(&img), &mut buf))
        });
        c.bench_function(&format!("vcam/rgb_to_yu12/{w}x{h}"), |b| {
            b.iter(|| rgb_to_yu12_into(black_box(&img), &mut buf))
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
