//! Per-frame cost of the DTM stage at 640×480: critical points + triangulation +
//! tracking + update, on silhouettes precomputed before timing.

use criterion::{criterion_group, criterion_main, Criterion};
use dtm_retarget::dtm::{critical_points, triangulate, DtmConfig, DtmTracker};
use dtm_retarget::geom::Point;
use dtm_retarget::scene::{figure_mask_into, Motion, Scene, SceneConfig};
use dtm_retarget::segment::{Silhouette, SilhouetteConfig};
use image::GrayImage;

/// True silhouettes of a 640×480 scene-renderer clip (Dance then Wave), 90 frames each.
fn silhouettes() -> Vec<Silhouette> {
    let scfg = SilhouetteConfig::default();
    let mut out = Vec::new();
    for motion in [Motion::Dance, Motion::Wave] {
        let mut cfg = SceneConfig::demo();
        cfg.motion = motion;
        cfg.still_frames = None;
        cfg.absent_frames = None;
        let scene = Scene::new(cfg.clone());
        for i in cfg.empty_frames..cfg.empty_frames + 90 {
            let Some(pose) = scene.pose_at(i) else {
                continue;
            };
            let mut m = GrayImage::new(cfg.width, cfg.height);
            figure_mask_into(&cfg.figure, &pose, &mut m);
            out.extend(Silhouette::from_mask(&m, &scfg));
        }
    }
    out
}

fn bench(c: &mut Criterion) {
    let sils = silhouettes();
    assert!(!sils.is_empty());
    let cfg = DtmConfig {
        stable_frames: 1,
        ..DtmConfig::default()
    };
    eprintln!(
        "contour lengths {}..{} px",
        sils.iter().map(|s| s.contour.len()).min().unwrap_or(0),
        sils.iter().map(|s| s.contour.len()).max().unwrap_or(0)
    );

    c.bench_function("dtm/critical_points", |b| {
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % sils.len();
            critical_points(&sils[k].contour, &cfg)
        })
    });

    let cp = critical_points(&sils[0].contour, &cfg);
    let poly: Vec<Point> = cp.critical.iter().map(|&i| cp.pseudo[i].pos).collect();
    c.bench_function("dtm/triangulate", |b| {
        b.iter(|| triangulate(&poly).map(|t| t.len()))
    });

    c.bench_function("dtm/tracker_update_per_frame", |b| {
        let mut tr = DtmTracker::new(&cfg);
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % sils.len();
            if k == 0 {
                tr = DtmTracker::new(&cfg);
            }
            tr.update(Some(&sils[k])).triangles.len()
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
