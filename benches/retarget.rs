//! Retarget + warp per 640×480 frame on one core (the quality issue's speed target:
//! together ≤ 3 ms), on DTM frames tracked beforehand from the zoo's dev scenes (the
//! renderer's true silhouettes):
//! - `rigid_parts/…` (the default): the parts fitted to the silhouette
//!   (`Retargeter::update_seen`) and drawn as the warp stage draws them (the empty
//!   frame copied, then `render_parts_in` and the matte's sharpening within the box
//!   the parts reach); `rigid_parts/render` draws the same frames' parts alone (fitted
//!   beforehand); `rigid_parts/reference` builds a scene's retargeter (its part model
//!   once per reference pose: the label images of both bodies);
//! - `mesh/…`: the mesh's transfer (`Retargeter::update`) and the texture mapping
//!   (`Warper::warp_into`, the default piecewise-affine warp).
//!
//! Each sample times every frame (they differ in how hard they are to fit) and
//! reports the mean per frame. `cargo bench --bench retarget`

use criterion::{black_box, criterion_group, criterion_main, Bencher, Criterion};
use dtm_retarget::dtm::{DtmConfig, DtmFrame, DtmTracker, TrackState};
use dtm_retarget::retarget::{MotionModel, RetargetConfig, Retargeter};
use dtm_retarget::scene::{zoo, Scene};
use dtm_retarget::segment::{Silhouette, SilhouetteConfig};
use dtm_retarget::warp::{
    render_parts, render_parts_in, sharpen_matte, sharpen_matte_in, soften_matte, PartsScratch,
    WarpConfig, Warper,
};
use image::{GrayImage, RgbaImage};
use std::time::Instant;

/// One scene's reference (DTM frame and silhouette), subject silhouette and still, and
/// its first [`FRAMES_PER_SCENE`] tracked frames with their silhouettes.
struct Tracked {
    reference: (DtmFrame, Silhouette),
    subject: Silhouette,
    still: RgbaImage,
    frames: Vec<(DtmFrame, Silhouette)>,
}

/// Tracked frames kept per scene (each holds a 640×480 mask).
const FRAMES_PER_SCENE: usize = 40;

fn tracked(z: &zoo::ZooScene) -> Option<Tracked> {
    let scfg = SilhouetteConfig::default();
    let still = z.still();
    let alpha = GrayImage::from_fn(still.width(), still.height(), |x, y| {
        image::Luma([still.get_pixel(x, y)[3]])
    });
    let subject = Silhouette::from_mask(&alpha, &scfg)?;
    let scene = Scene::new(z.performer.clone());
    let mut mask = GrayImage::new(z.performer.width, z.performer.height);
    let mut tracker = DtmTracker::new(&DtmConfig::default());
    let (mut reference, mut frames) = (None, Vec::new());
    for i in 0..zoo::FRAMES {
        let sil = z
            .performer_mask_into(&scene, i, &mut mask)
            .then(|| Silhouette::from_mask(&mask, &scfg))
            .flatten();
        let f = tracker.update(sil.as_ref());
        if f.is_reference && reference.is_none() {
            reference = Some((f.clone(), sil.clone()?));
        } else if reference.is_some()
            && f.state == TrackState::Tracking
            && frames.len() < FRAMES_PER_SCENE
        {
            frames.push((f.clone(), sil?));
        }
    }
    Some(Tracked {
        reference: reference?,
        subject,
        still,
        frames,
    })
}

/// Times `f` over a sweep of `n` items (`f(0)`, …, `f(n − 1)`) per iteration and
/// reports the mean per item.
fn per_item<R>(b: &mut Bencher, n: usize, mut f: impl FnMut(usize) -> R) {
    b.iter_custom(|iters| {
        let t = Instant::now();
        for _ in 0..iters {
            for k in 0..n {
                black_box(f(k));
            }
        }
        t.elapsed() / n.max(1) as u32
    });
}

fn bench(c: &mut Criterion) {
    // The dev half's scenes (photographs are not needed: the backdrops fall back).
    let photos = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/test-data/photos");
    let scenes: Vec<Tracked> = zoo::split(zoo::zoo(640, 480, &photos), Some(zoo::Split::Dev))
        .iter()
        .filter(|z| z.photos_missing().is_empty())
        .filter_map(tracked)
        .collect();
    assert!(!scenes.is_empty(), "no scene tracked");
    let wcfg = WarpConfig::default();
    let mut group = c.benchmark_group("640x480");
    group.sample_size(10);
    group.measurement_time(std::time::Duration::from_secs(20));
    let mut out = RgbaImage::new(640, 480);
    let empty = RgbaImage::new(640, 480);
    let mut scratch = PartsScratch::default();
    let soft: Vec<Option<RgbaImage>> = scenes
        .iter()
        .map(|t| soften_matte(&t.still, wcfg.matte_soften_px))
        .collect();
    let retargeters = |motion: MotionModel| -> Vec<Retargeter> {
        let rcfg = RetargetConfig {
            motion,
            ..RetargetConfig::default()
        };
        scenes
            .iter()
            .map(|t| Retargeter::new(&rcfg, &t.reference.0, &t.reference.1, &t.subject).unwrap())
            .collect()
    };
    let (mut parts, mut mesh) = (
        retargeters(MotionModel::RigidParts),
        retargeters(MotionModel::Mesh),
    );
    let mut warper = Warper::new(&wcfg, 640, 480);
    eprintln!(
        "{} dev scenes, {} tracked frames",
        scenes.len(),
        scenes.iter().map(|t| t.frames.len()).sum::<usize>()
    );
    // Every tracked frame, scene by scene: each sample times all of them (they differ
    // in how hard they are to fit) and reports the mean per frame.
    let order: Vec<(usize, usize)> = (scenes.iter().enumerate())
        .flat_map(|(s, t)| (0..t.frames.len()).map(move |f| (s, f)))
        .collect();
    group.bench_function("rigid_parts/retarget+render", |b| {
        per_item(b, order.len(), |k| {
            let (s, f) = order[k];
            let t = &scenes[s];
            let (frame, sil) = &t.frames[f];
            let pose = parts[s].update_seen(frame, Some(sil));
            let img = soft[s].as_ref().unwrap_or(&t.still);
            // As the warp stage draws: the empty frame, then the parts and the matte's
            // sharpening within the box they reach.
            out.copy_from_slice(empty.as_raw());
            if let Some(p) = &pose.parts {
                if let Some(rect) = render_parts_in(img, p, &mut scratch, &mut out) {
                    if soft[s].is_some() {
                        sharpen_matte_in(&mut out, rect);
                    }
                }
            }
            black_box(out.get_pixel(320, 240)[3])
        })
    });
    group.bench_function("rigid_parts/retarget", |b| {
        per_item(b, order.len(), |k| {
            let (s, f) = order[k];
            let (frame, sil) = &scenes[s].frames[f];
            black_box(parts[s].update_seen(frame, Some(sil)).now.len())
        })
    });
    group.bench_function("rigid_parts/reference", |b| {
        let rcfg = RetargetConfig::default();
        per_item(b, scenes.len(), |r| {
            let t = &scenes[r];
            let built = Retargeter::new(&rcfg, &t.reference.0, &t.reference.1, &t.subject);
            black_box(built.is_ok())
        })
    });
    // Every tracked frame's parts, fitted once (a retargeter of its own per scene).
    let poses: Vec<(usize, dtm_retarget::warp::RigidParts)> = {
        let mut fit = retargeters(MotionModel::RigidParts);
        let mut poses = Vec::new();
        for (s, t) in scenes.iter().enumerate() {
            for (frame, sil) in &t.frames {
                poses.extend(
                    fit[s]
                        .update_seen(frame, Some(sil))
                        .parts
                        .clone()
                        .map(|p| (s, p)),
                );
            }
        }
        poses
    };
    group.bench_function("rigid_parts/render", |b| {
        per_item(b, poses.len(), |k| {
            let (s, p) = &poses[k];
            render_parts(soft[*s].as_ref().unwrap_or(&scenes[*s].still), p, &mut out);
            black_box(out.get_pixel(320, 240)[3])
        })
    });
    group.bench_function("mesh/retarget+warp", |b| {
        per_item(b, order.len(), |k| {
            let (s, f) = order[k];
            let t = &scenes[s];
            let pose = mesh[s].update(&t.frames[f].0);
            let img = soft[s].as_ref().unwrap_or(&t.still);
            if warper
                .warp_into(img, &pose.now, &pose.still, &pose.triangles, &mut out)
                .is_ok()
                && soft[s].is_some()
            {
                sharpen_matte(&mut out);
            }
            black_box(out.get_pixel(320, 240)[3])
        })
    });
    group.bench_function("mesh/retarget", |b| {
        per_item(b, order.len(), |k| {
            let (s, f) = order[k];
            black_box(mesh[s].update(&scenes[s].frames[f].0).now.len())
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
