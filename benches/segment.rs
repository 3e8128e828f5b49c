//! Benchmarks of the segmentation stage on realistic frames from the scene renderer
//! (textured room, moving textured performer, cast shadow, noise σ = 3, drift).
//!
//! - `model_update`: the background model alone (gain estimate + update + raw mask);
//! - `process`: the whole stage (model + clean-up + largest component + holes + contour);
//! - `cleanup`: the opening and closing of a realistic raw mask;
//! - `extract`: clean-up, largest component, holes and contour from a raw mask;
//! - `contour`: Moore tracing of a filled silhouette.

use std::time::{Duration, Instant};

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion};
use dtm_retarget::scene::{Scene, SceneConfig};
use dtm_retarget::segment::cleanup::{open_close, BitMask, MorphScratch};
use dtm_retarget::segment::contour::trace;
use dtm_retarget::segment::{
    BackgroundConfig, BackgroundModel, Segmentation, Segmenter, Silhouette, SilhouetteConfig,
    SilhouetteScratch,
};
use image::{GrayImage, RgbImage};

const SIZES: [(u32, u32); 2] = [(640, 480), (1280, 720)];
/// Frames of dancing played in order (3 s) after the 30 empty ones; the model is
/// reset to its state after learning whenever the clip wraps, so every measured frame
/// is a realistic one (no repeated-cycle absorption).
const CYCLE: u32 = 90;

struct Clip {
    empty: Vec<RgbImage>,
    moving: Vec<RgbImage>,
}

/// The demo clip at `w × h`: the 30 empty frames and `CYCLE` frames of dancing.
fn clip(w: u32, h: u32) -> Clip {
    let scene = Scene::new(SceneConfig {
        width: w,
        height: h,
        ..SceneConfig::demo()
    });
    let e = scene.config().empty_frames;
    Clip {
        empty: (0..e).map(|i| scene.render(i).0).collect(),
        moving: (0..CYCLE).map(|i| scene.render(e + i).0).collect(),
    }
}

/// Times `model0`'s update over the moving frames in turn, starting again from `model0`
/// at each pass.
fn bench_updates(c: &mut Criterion, name: &str, model0: &BackgroundModel, moving: &[RgbImage]) {
    let (w, h) = model0.size();
    let (mut gray, mut bits) = (GrayImage::new(w, h), BitMask::new(w, h));
    let mut model = model0.clone();
    let mut i = 0usize;
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut t = Duration::ZERO;
            for _ in 0..iters {
                if i.is_multiple_of(moving.len()) {
                    model = model0.clone();
                }
                let f = &moving[i % moving.len()];
                i += 1;
                let s = Instant::now();
                black_box(model.update(black_box(f), None, &mut gray, &mut bits));
                t += s.elapsed();
            }
            t
        })
    });
}

fn bench(c: &mut Criterion) {
    let bg = BackgroundConfig::default();
    let sil = SilhouetteConfig::default();
    for (w, h) in SIZES {
        let clip = clip(w, h);
        let id = format!("{w}x{h}");

        // Model update + raw mask alone.
        let mut model0 = BackgroundModel::new(&bg, w, h);
        let mut gray = GrayImage::new(w, h);
        let mut bits = BitMask::new(w, h);
        for f in &clip.empty {
            model0.update(f, None, &mut gray, &mut bits);
        }
        bench_updates(c, &format!("model_update/{id}"), &model0, &clip.moving);

        // The same with every shadow pixel left to the background (MOG2's rule): the
        // cost of giving the enclosed shadow regions back (shadow_enclosed_fraction).
        let mut bg_mog2 = bg.clone();
        bg_mog2.shadow_enclosed_fraction = 1.0;
        let mut model1 = model0.clone();
        model1.set_config(&bg_mog2);
        bench_updates(
            c,
            &format!("model_update_shadows_mog2/{id}"),
            &model1,
            &clip.moving,
        );

        // The fast path alone: the empty room after learning.
        let mut model_e = model0.clone();
        let mut i = 0usize;
        c.bench_function(&format!("model_update_empty_room/{id}"), |b| {
            b.iter(|| {
                let f = &clip.empty[i % clip.empty.len()];
                i += 1;
                black_box(model_e.update(black_box(f), None, &mut gray, &mut bits))
            })
        });

        // The whole stage.
        let mut seg0 = Segmenter::new(&bg, &sil, w, h);
        let mut out = Segmentation::default();
        for f in &clip.empty {
            seg0.process_into(f, &mut out);
        }
        let mut seg = seg0.clone();
        let raw_masks: Vec<GrayImage> = clip
            .moving
            .iter()
            .step_by(8)
            .map(|f| {
                seg.process_into(f, &mut out);
                out.foreground.clone()
            })
            .collect();
        let mut i = 0usize;
        let mut areas = 0u64;
        c.bench_function(&format!("process/{id}"), |b| {
            b.iter_custom(|iters| {
                let mut t = Duration::ZERO;
                for _ in 0..iters {
                    if i.is_multiple_of(clip.moving.len()) {
                        seg = seg0.clone();
                    }
                    let f = &clip.moving[i % clip.moving.len()];
                    i += 1;
                    let s = Instant::now();
                    seg.process_into(black_box(f), &mut out);
                    t += s.elapsed();
                    areas += out.silhouette.as_ref().map_or(0, |s| s.area as u64);
                }
                t
            })
        });
        eprintln!(
            "{id}: mean silhouette area {} px over {i} frames; last stats {:?}",
            areas / i.max(1) as u64,
            seg.model().stats()
        );

        // Clean-up alone.
        let packed: Vec<BitMask> = raw_masks
            .iter()
            .map(|m| {
                let mut b = BitMask::default();
                b.from_gray_into(m.as_raw(), w, h);
                b
            })
            .collect();
        let mut work = BitMask::new(w, h);
        let mut ms = MorphScratch::default();
        let mut i = 0usize;
        c.bench_with_input(BenchmarkId::new("cleanup", &id), &packed, |b, packed| {
            b.iter(|| {
                work.clone_from(&packed[i % packed.len()]);
                i += 1;
                open_close(&mut work, sil.open_radius_px, sil.close_radius_px, &mut ms);
                black_box(work.words()[0])
            })
        });

        // Clean-up + largest component + holes + contour, from a grey mask.
        let mut scratch = SilhouetteScratch::new();
        let mut s = Silhouette::default();
        let mut i = 0usize;
        c.bench_with_input(BenchmarkId::new("extract", &id), &raw_masks, |b, masks| {
            b.iter(|| {
                let m = &masks[i % masks.len()];
                i += 1;
                black_box(Silhouette::from_mask_into(m, &sil, &mut scratch, &mut s))
            })
        });

        // Contour tracing alone.
        let filled = Silhouette::from_mask(&raw_masks[0], &sil).expect("a silhouette");
        let mut fb = BitMask::default();
        fb.from_gray_into(filled.mask.as_raw(), w, h);
        let start = filled.contour[0];
        let mut contour = dtm_retarget::contour::Contour::new();
        c.bench_function(&format!("contour/{id}"), |b| {
            b.iter(|| {
                trace(black_box(&fb), start, &mut contour);
                black_box(contour.len())
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
