//! Motion retargeting against the scene renderer's ground truth, end to end through the
//! library: TRUE performer masks → `Silhouette::from_mask` → `DtmTracker` →
//! `Retargeter` → `Warper` onto the subject's still. The truth of each frame is the
//! subject's own figure driven by the performer's joint angles
//! (`scene::retarget_pose`). Both warp methods are run and reported.
//!
//! Run with `cargo test --test retarget_truth -- --nocapture` to see the figures; with
//! `RT_DUMP=DIR` every scored frame is also written to DIR as a PNG (red: output matte,
//! green: true silhouette, yellow: both, blue: the subject's DTM).

use std::time::Instant;

use dtm_retarget::dtm::{DtmConfig, DtmFrame, DtmTracker};
use dtm_retarget::retarget::{MotionModel, RetargetConfig, Retargeter, SubjectPose};
use dtm_retarget::scene::{
    figure_bounds, figure_mask_into, place_standing, render_figure, retarget_pose, subject_still,
    FigureSpec, Motion, Pose, Scene, SceneConfig,
};
use dtm_retarget::segment::{Silhouette, SilhouetteConfig};
use dtm_retarget::warp::{sharpen_matte, soften_matte, WarpConfig, WarpMethod, Warper};
use image::{GrayImage, Luma, RgbImage, RgbaImage};

/// The mesh's transfer (`retarget.motion = "mesh"`): these tests warp the subject's
/// DTM with both warp methods (the rigid parts' figures are `tests/parts.rs`').
fn mesh() -> RetargetConfig {
    RetargetConfig {
        motion: MotionModel::Mesh,
        ..RetargetConfig::default()
    }
}

const W: u32 = 320;
const H: u32 = 240;

/// The subject's still: stocky figure, 60% of the frame height, shifted left.
fn subject() -> (Pose, RgbaImage, Silhouette) {
    let spec = FigureSpec::subject();
    let mut pose = place_standing(&spec, W, H, 0.6);
    pose.root.x -= 30.0;
    pose.root.y -= 8.0;
    let still = subject_still(&spec, &pose, W, H, 99);
    let alpha = GrayImage::from_fn(W, H, |x, y| Luma([still.get_pixel(x, y).0[3]]));
    let sil =
        Silhouette::from_mask(&alpha, &SilhouetteConfig::default()).expect("subject silhouette");
    (pose, still, sil)
}

/// The truth of one frame: [`retarget_pose`] (the subject's skeleton driven by the
/// performer's joint angles), with the root displacement scaled by the ratio of the two
/// figures' true standing heights (top of the head to the soles, from the renderer's
/// geometry). `retarget_pose` scales by the ratio of the `height_px` parameters, which is
/// not the bodies' height ratio when the proportions differ: the stocky subject stands
/// 0.955 `height_px` tall, the average performer 0.987, so that convention asks for a
/// translation 3.3 % larger than the visible height ratio gives.
fn truth_pose(perf_ref: &Pose, perf_now: &Pose, subj_ref: &Pose) -> Pose {
    let standing = |spec: &FigureSpec, p: &Pose| {
        let (lo, hi) = figure_bounds(spec, &Pose::standing(p.root, p.height_px));
        hi.y - lo.y
    };
    let ratio =
        standing(&FigureSpec::subject(), subj_ref) / standing(&FigureSpec::performer(), perf_ref);
    let mut t = retarget_pose(perf_ref, perf_now, subj_ref);
    t.root = subj_ref.root + (perf_now.root - perf_ref.root) * ratio;
    t
}

/// One retargeted frame: the subject's pose and the truth.
struct Step {
    pose: SubjectPose,
    truth: Pose,
}

struct Run {
    steps: Vec<Step>,
    retarget_ms: f64,
    warnings: Vec<String>,
}

/// Tracks the performer's clip and retargets every frame from the reference on.
fn run(motion: Motion, frames: u32, subj_ref: &Pose, subj_sil: &Silhouette) -> Run {
    let cfg = SceneConfig::in_view(W, H, motion);
    let scene = Scene::new(cfg.clone());
    let scfg = SilhouetteConfig::default();
    let mut tracker = DtmTracker::new(&DtmConfig::default());
    let mut rt: Option<(Retargeter, Pose)> = None;
    let mut steps = Vec::new();
    let mut mask = GrayImage::new(W, H);
    let mut spent = 0.0;
    let mut warnings = Vec::new();
    for i in 0..frames {
        let now = scene.pose_at(i).expect("performer in view");
        figure_mask_into(&cfg.figure, &now, &mut mask);
        let sil = Silhouette::from_mask(&mask, &scfg);
        let f = tracker.update(sil.as_ref());
        if f.is_reference && rt.is_none() {
            let r = Retargeter::new(&mesh(), f, sil.as_ref().unwrap(), subj_sil)
                .expect("correspondence");
            warnings = r.subject().warnings.clone();
            rt = Some((r, now));
        }
        let Some((r, perf_ref)) = rt.as_mut() else {
            continue;
        };
        let t0 = Instant::now();
        let pose = r.update(f).clone();
        spent += t0.elapsed().as_secs_f64();
        steps.push(Step {
            pose,
            truth: truth_pose(perf_ref, &now, subj_ref),
        });
    }
    let n = steps.len().max(1) as f64;
    Run {
        steps,
        retarget_ms: 1e3 * spent / n,
        warnings,
    }
}

/// Box blur of radius `r` of the RGB channels.
fn blur(img: &RgbImage, r: i64) -> Vec<[f64; 3]> {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let mut integ = vec![[0.0f64; 3]; ((w + 1) * (h + 1)) as usize];
    for y in 0..h {
        for x in 0..w {
            let p = img.get_pixel(x as u32, y as u32).0;
            for c in 0..3 {
                let i = |xx: i64, yy: i64| (yy * (w + 1) + xx) as usize;
                integ[i(x + 1, y + 1)][c] =
                    p[c] as f64 + integ[i(x, y + 1)][c] + integ[i(x + 1, y)][c] - integ[i(x, y)][c];
            }
        }
    }
    let mut out = vec![[0.0; 3]; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            let (x0, x1, y0, y1) = (
                (x - r).max(0),
                (x + r + 1).min(w),
                (y - r).max(0),
                (y + r + 1).min(h),
            );
            let a = ((x1 - x0) * (y1 - y0)) as f64;
            let i = |xx: i64, yy: i64| (yy * (w + 1) + xx) as usize;
            for c in 0..3 {
                out[(y * w + x) as usize][c] =
                    (integ[i(x1, y1)][c] - integ[i(x0, y1)][c] - integ[i(x1, y0)][c]
                        + integ[i(x0, y0)][c])
                        / a;
            }
        }
    }
    out
}

/// The mask eroded by a square of radius `r`.
fn erode(m: &GrayImage, r: i64) -> GrayImage {
    let (w, h) = (m.width() as i64, m.height() as i64);
    GrayImage::from_fn(m.width(), m.height(), |x, y| {
        let (x, y) = (x as i64, y as i64);
        for yy in y - r..=y + r {
            for xx in x - r..=x + r {
                if xx < 0
                    || yy < 0
                    || xx >= w
                    || yy >= h
                    || m.get_pixel(xx as u32, yy as u32).0[0] == 0
                {
                    return Luma([0]);
                }
            }
        }
        Luma([255])
    })
}

#[derive(Debug, Default)]
struct Score {
    mean_iou: f64,
    min_iou: f64,
    psnr_db: f64,
    warp_ms: f64,
}

/// Warps every step with `method` and compares with the truth.
fn score(run: &Run, still: &RgbaImage, method: WarpMethod, motion_from: usize) -> Score {
    let spec = FigureSpec::subject();
    let cfg = WarpConfig {
        method,
        ..WarpConfig::default()
    };
    let mut warper = Warper::new(&cfg, W, H);
    // As the warp stage does: a binary alpha is softened before and sharpened after.
    let soft = soften_matte(still, cfg.matte_soften_px);
    let mut out = RgbaImage::new(W, H);
    let (mut ious, mut se, mut cnt, mut spent) = (Vec::new(), 0.0, 0usize, 0.0);
    for step in run.steps.iter().skip(motion_from) {
        let t0 = Instant::now();
        warper
            .warp_into(
                soft.as_ref().unwrap_or(still),
                &step.pose.now,
                &step.pose.still,
                &step.pose.triangles,
                &mut out,
            )
            .expect("warp");
        if soft.is_some() {
            sharpen_matte(&mut out);
        }
        spent += t0.elapsed().as_secs_f64();
        let mut truth_rgb = RgbImage::new(W, H);
        let mut truth_mask = GrayImage::new(W, H);
        render_figure(&spec, &step.truth, &mut truth_rgb, &mut truth_mask);
        let (mut inter, mut uni) = (0usize, 0usize);
        for (o, t) in out.pixels().zip(truth_mask.pixels()) {
            let (a, b) = (o.0[3] >= 128, t.0[0] > 0);
            inter += (a && b) as usize;
            uni += (a || b) as usize;
        }
        ious.push(inter as f64 / uni.max(1) as f64);
        if let Ok(dir) = std::env::var("RT_DUMP") {
            let k = ious.len();
            let img = RgbImage::from_fn(W, H, |x, y| {
                let a = out.get_pixel(x, y).0[3] >= 128;
                let b = truth_mask.get_pixel(x, y).0[0] > 0;
                image::Rgb([if a { 255 } else { 0 }, if b { 255 } else { 0 }, 0])
            });
            static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
            if k == 1 {
                RUNS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            }
            let r = RUNS.load(std::sync::atomic::Ordering::SeqCst);
            let mut img = img;
            for t in &step.pose.triangles {
                for e in 0..3 {
                    let (a, b) = (step.pose.now[t[e]], step.pose.now[t[(e + 1) % 3]]);
                    for s in 0..=40 {
                        let q = a + (b - a) * (s as f64 / 40.0);
                        if q.x >= 0.0 && q.y >= 0.0 && (q.x as u32) < W && (q.y as u32) < H {
                            img.get_pixel_mut(q.x as u32, q.y as u32).0[2] = 255;
                        }
                    }
                }
            }
            img.save(format!("{dir}/r{r}_{:?}_{k:03}.png", method)).ok();
            eprintln!("dump {k} iou {:.3}", ious[k - 1]);
        }
        // Low-pass PSNR inside the subject (eroded by the blur radius, so that the
        // truth's blur sees only the figure).
        let out_rgb = RgbImage::from_fn(W, H, |x, y| {
            let p = out.get_pixel(x, y).0;
            image::Rgb([p[0], p[1], p[2]])
        });
        let (bo, bt) = (blur(&out_rgb, 4), blur(&truth_rgb, 4));
        let inside = erode(&truth_mask, 4);
        for (k, m) in inside.as_raw().iter().enumerate() {
            if *m > 0 {
                for c in 0..3 {
                    se += (bo[k][c] - bt[k][c]).powi(2);
                }
                cnt += 3;
            }
        }
    }
    let n = ious.len().max(1) as f64;
    let mse = se / cnt.max(1) as f64;
    Score {
        mean_iou: ious.iter().sum::<f64>() / n,
        min_iou: ious.iter().copied().fold(1.0, f64::min),
        psnr_db: 10.0 * (255.0f64 * 255.0 / mse.max(1e-12)).log10(),
        warp_ms: 1e3 * spent / n,
    }
}

fn report(
    name: &str,
    run: &Run,
    still: &RgbaImage,
    motion_from: usize,
) -> Vec<(WarpMethod, Score)> {
    let mut out = Vec::new();
    let flipped: usize = run.steps.iter().map(|s| s.pose.flipped).sum();
    let verts: usize =
        run.steps.iter().map(|s| s.pose.ids.len()).sum::<usize>() / run.steps.len().max(1);
    for method in [WarpMethod::Tps, WarpMethod::PiecewiseAffine] {
        let s = score(run, still, method, motion_from);
        println!(
            "{name:>9} {:>16}: IoU mean {:.4} min {:.4} | low-pass PSNR inside {:.2} dB | warp {:.1} ms/frame | \
             retarget {:.3} ms/frame | {} frames, ~{verts} vertices, {flipped} flipped triangle-frames, warnings {:?}",
            format!("{method:?}"),
            s.mean_iou,
            s.min_iou,
            s.psnr_db,
            s.warp_ms,
            run.retarget_ms,
            run.steps.len() - motion_from,
            run.warnings
        );
        out.push((method, s));
    }
    out
}

/// The lower bound of the mean IoU (the PSNR bounds, a little under what we
/// measure, are given per test).
const MIN_MEAN_IOU: f64 = 0.9;

/// Runs a motion clip end to end and checks both warp methods against bounds.
fn check(name: &str, motion: Motion, frames: u32, min_iou: f64, min_psnr: f64) {
    let (subj_ref, still, subj_sil) = subject();
    let run = run(motion, frames, &subj_ref, &subj_sil);
    assert!(run.steps.len() as u32 > frames * 2 / 3);
    for (m, s) in report(name, &run, &still, 1) {
        assert!(s.mean_iou >= min_iou, "{m:?}: {s:?}");
        assert!(s.psnr_db >= min_psnr, "{m:?}: {s:?}");
    }
}

// The targets (docs/RETARGET.md), all met. Measured (piecewise_affine / tps):
// Wave 0.928 / 0.929, PSNR 31.1 / 30.3 dB; Dance 0.901 / 0.902, PSNR 27.5 / 29.2 dB
// (0.880 before born vertices followed the performer's outline along the ring; 0.902
// averaged over seven performer sizes); the translation (0.97,
// `whole_body_translation_is_reproduced` below) 0.975 / 0.973 (the tracker's rigid snap
// and the softened matte; perfect tracking 0.977).

#[test]
fn wave_matches_the_truth() {
    check("wave", Motion::Wave, 64, MIN_MEAN_IOU, 28.0);
}

/// The PSNR bound a little under the measured 27.5 dB: the born vertices' positions now
/// follow the performer's outline while their still positions (the texture) stay where
/// the correspondence put them, which costs Dance 1.4 dB (docs/RETARGET.md).
#[test]
fn dance_matches_the_truth() {
    check("dance", Motion::Dance, 64, MIN_MEAN_IOU, 26.5);
}

#[test]
fn still_performer_leaves_the_still_unchanged() {
    let (subj_ref, still, subj_sil) = subject();
    let run = run(Motion::Still, 12, &subj_ref, &subj_sil);
    assert!(run.steps.len() > 5);
    for method in [WarpMethod::Tps, WarpMethod::PiecewiseAffine] {
        let cfg = WarpConfig {
            method,
            ..WarpConfig::default()
        };
        let mut warper = Warper::new(&cfg, W, H);
        // The warp stage's path: the binary alpha softened, the warped one sharpened.
        let soft = soften_matte(&still, cfg.matte_soften_px).expect("a binary alpha");
        let mut worst = 0u8;
        for step in &run.steps {
            assert_eq!(step.pose.now, step.pose.still);
            let mut out = warper
                .warp(
                    &soft,
                    &step.pose.now,
                    &step.pose.still,
                    &step.pose.triangles,
                )
                .expect("warp");
            sharpen_matte(&mut out);
            for (a, b) in out.as_raw().iter().zip(still.as_raw()) {
                worst = worst.max(a.abs_diff(*b));
            }
        }
        println!(
            "still performer, {method:?}: largest difference from the still {worst} grey level(s)"
        );
        assert!(worst <= 1, "{method:?}: {worst}");
    }
}

fn translation(min_iou: f64) {
    let (subj_ref, still, subj_sil) = subject();
    let run = run(
        Motion::Translate {
            dx_px_per_s: 45.0,
            dy_px_per_s: -6.0,
        },
        40,
        &subj_ref,
        &subj_sil,
    );
    assert!(run.steps.len() > 30);
    for (m, s) in report("translate", &run, &still, 1) {
        assert!(s.mean_iou >= min_iou, "{m:?}: {s:?}");
    }
}

#[test]
fn whole_body_translation_is_reproduced() {
    translation(0.97);
}

#[test]
#[ignore]
fn diagnose_translate_tracking() {
    let (subj_ref, _still, subj_sil) = subject();
    let mut cfg = SceneConfig::small_test();
    cfg.width = W;
    cfg.height = H;
    cfg.motion = Motion::Translate {
        dx_px_per_s: 45.0,
        dy_px_per_s: -6.0,
    };
    cfg.still_frames = None;
    cfg.empty_frames = 0;
    let scene = Scene::new(cfg.clone());
    let mut tracker = DtmTracker::new(&DtmConfig::default());
    let mut rt: Option<(Retargeter, Pose)> = None;
    let mut mask = GrayImage::new(W, H);
    for i in 0..20 {
        let now = scene.pose_at(i).unwrap();
        figure_mask_into(&cfg.figure, &now, &mut mask);
        let sil = Silhouette::from_mask(&mask, &SilhouetteConfig::default());
        let f = tracker.update(sil.as_ref()).clone();
        if f.is_reference && rt.is_none() {
            rt = Some((
                Retargeter::new(&mesh(), &f, sil.as_ref().unwrap(), &subj_sil).unwrap(),
                now,
            ));
        }
        let Some((r, pr)) = rt.as_mut() else { continue };
        let k = r.size_ratio();
        let p = r.update(&f).clone();
        let t = retarget_pose(pr, &now, &subj_ref).root - subj_ref.root;
        let mean = p
            .now
            .iter()
            .zip(&p.still)
            .fold(nalgebra::Vector2::zeros(), |a, (n, s)| a + (n - s))
            / p.now.len() as f64;
        let root = f.graph.root.map(|r| f.triangles[r].v);
        let d = now.root - pr.root;
        let bad: Vec<(u32, f64)> = f
            .vertices
            .iter()
            .filter_map(|v| {
                tracker
                    .reference_position(v.id)
                    .map(|r| (v.id, (v.pos - r - d).norm()))
            })
            .filter(|x| x.1 > 3.0)
            .collect();
        println!("  mis-tracked (id, px): {bad:.1?}");
        let (mut sum, mut cnt) = (nalgebra::Vector2::zeros(), 0.0);
        for v in &f.vertices {
            if let Some(r) = tracker.reference_position(v.id) {
                sum += v.pos - r;
                cnt += 1.0;
            }
        }
        println!(
            "  performer mean disp (tracker refp) {:?} over {cnt}",
            sum / cnt
        );
        let kd = d * r.size_ratio();
        let errs: Vec<(u32, f64)> = p
            .ids
            .iter()
            .zip(p.now.iter().zip(&p.still))
            .map(|(&id, (n, s))| (id, (n - s - kd).norm()))
            .filter(|e| e.1 > 1.0)
            .collect();
        println!("  subject vertex errors > 1 px (id, px): {errs:.1?}");
        println!("frame {i}: {:?} verts {} born {:?} died {:?} flipped {} mean disp {:?} truth {:?} k {k:.3} root {root:?} perf disp {:?}", f.state, f.vertices.len(), f.born, f.died, p.flipped, mean, t, now.root - pr.root);
    }
}

/// Isolates the retarget + warp side: the retargeter is fed the performer's reference
/// DTM translated by the true displacement (perfect tracking) on the translation clip.
/// What is left is the size ratio (measured on the silhouettes) and the binary matte's
/// half-pixel quantisation. Measured: IoU mean 0.970 (tps) / 0.971 (piecewise_affine),
/// min 0.952.
#[test]
fn translation_with_perfect_tracking_is_reproduced() {
    use dtm_retarget::geom::Affine;
    let motion = Motion::Translate {
        dx_px_per_s: 45.0,
        dy_px_per_s: -6.0,
    };
    let run = perfect_tracking(
        motion,
        40,
        |pr, now, rf| {
            let d = now.root - pr.root;
            let mut g = rf.clone();
            for v in &mut g.vertices {
                v.pos += d;
            }
            for n in &mut g.graph.nodes {
                *n += d;
            }
            for t in &mut g.triangles {
                t.motion_ref = Affine::translation(d.x, d.y);
            }
            g
        },
        |pose, pr, now, k| {
            // The subject moves as a whole by k·d.
            let kd = (now.root - pr.root) * k;
            for (n, s) in pose.now.iter().zip(&pose.still) {
                assert!((n - s - kd).norm() < 1e-6, "{n:?} {s:?} {kd:?}");
            }
        },
    );
    assert!(run.steps.len() > 30);
    let (_, still, _) = subject();
    for (m, s) in report("perfect", &run, &still, 1) {
        assert!(s.mean_iou >= 0.96, "{m:?}: {s:?}");
        assert!(s.min_iou >= 0.94, "{m:?}: {s:?}");
    }
}

/// Tracks `motion` with the real tracker only up to the reference frame; from there
/// the retargeter is fed `perfect(performer's reference pose, pose now, reference DTM)`
/// instead of the tracker's frames, and `check(subject pose, reference pose, pose now,
/// size ratio)` sees each result.
fn perfect_tracking(
    motion: Motion,
    frames: u32,
    mut perfect: impl FnMut(&Pose, &Pose, &DtmFrame) -> DtmFrame,
    mut check: impl FnMut(&SubjectPose, &Pose, &Pose, f64),
) -> Run {
    let (subj_ref, _still, subj_sil) = subject();
    let cfg = SceneConfig::in_view(W, H, motion);
    let scene = Scene::new(cfg.clone());
    let mut tracker = DtmTracker::new(&DtmConfig::default());
    let mut mask = GrayImage::new(W, H);
    let mut rt: Option<(Retargeter, Pose, DtmFrame)> = None;
    let mut steps = Vec::new();
    for i in 0..frames {
        let now = scene.pose_at(i).expect("performer in view");
        if rt.is_none() {
            figure_mask_into(&cfg.figure, &now, &mut mask);
            let sil = Silhouette::from_mask(&mask, &SilhouetteConfig::default());
            let f = tracker.update(sil.as_ref());
            if f.is_reference {
                let r = Retargeter::new(&mesh(), f, sil.as_ref().expect("silhouette"), &subj_sil)
                    .expect("correspondence");
                rt = Some((r, now.clone(), f.clone()));
            }
        }
        let Some((r, pr, rf)) = rt.as_mut() else {
            continue;
        };
        let mut g = perfect(pr, &now, rf);
        g.is_reference = false;
        let pose = r.update(&g).clone();
        check(&pose, pr, &now, r.size_ratio());
        steps.push(Step {
            pose,
            truth: truth_pose(pr, &now, &subj_ref),
        });
    }
    Run {
        steps,
        retarget_ms: 0.0,
        warnings: vec![],
    }
}

/// The ceiling of retarget + warp on articulated motion: the retargeter is fed the
/// performer's reference DTM with every vertex moved rigidly with the body part
/// (skeleton bone) nearest to it in the reference pose, i.e. tracking that follows the
/// material points exactly (except where the skin stretches at a joint).
fn articulated_perfect_tracking(
    name: &str,
    motion: Motion,
    frames: u32,
) -> Vec<(WarpMethod, Score)> {
    use dtm_retarget::geom::{segment_distance, Affine, Point};
    let figure = SceneConfig::small_test().figure;
    let bones = |pose: &Pose| dtm_retarget::scene::bones(&figure, pose);
    let seg_dist = |p: Point, (a, b): (Point, Point)| segment_distance(&a, &b, &p);
    // Each reference vertex's bone, found at the first call.
    let mut owner: Vec<usize> = Vec::new();
    let run = perfect_tracking(
        motion,
        frames,
        |pr, now, rf| {
            let (b0, b1) = (bones(pr), bones(now));
            if owner.is_empty() {
                owner = rf
                    .vertices
                    .iter()
                    .map(|v| {
                        (0..b0.len())
                            .min_by(|&x, &y| {
                                seg_dist(v.pos, b0[x]).total_cmp(&seg_dist(v.pos, b0[y]))
                            })
                            .expect("bones")
                    })
                    .collect();
            }
            let mut g = rf.clone();
            for (v, &k) in g.vertices.iter_mut().zip(&owner) {
                let ((a0, e0), (a1, e1)) = (b0[k], b1[k]);
                let (u0, u1) = (e0 - a0, e1 - a1);
                let (s, c) = (u1.y.atan2(u1.x) - u0.y.atan2(u0.x)).sin_cos();
                let q = v.pos - a0;
                v.pos = a1 + nalgebra::Vector2::new(c * q.x - s * q.y, s * q.x + c * q.y);
            }
            let pos =
                |f: &DtmFrame, id: u32| f.vertices.iter().find(|v| v.id == id).expect("id").pos;
            let moved = g.clone();
            for (k, t) in g.triangles.iter_mut().enumerate() {
                let a = t.v.map(|id| pos(rf, id));
                let b = t.v.map(|id| pos(&moved, id));
                t.motion_ref = Affine::from_triangles(&a, &b).unwrap_or(Affine::identity());
                if let Some(n) = g.graph.nodes.get_mut(k) {
                    *n = Point::new(
                        (b[0].x + b[1].x + b[2].x) / 3.0,
                        (b[0].y + b[1].y + b[2].y) / 3.0,
                    );
                }
            }
            g
        },
        |_, _, _, _| {},
    );
    let (_, still, _) = subject();
    report(name, &run, &still, 1)
}

/// Measured: Wave 0.894, Dance 0.911 (both methods; 0.77 / 0.75 before the whole-body
/// prior and the 1-ring motions, 0.892 / 0.884 before the legs turned about their
/// hips) — on Dance above the real tracker's 0.901, so the transfer and the warp reach
/// the target when the tracking is exact; on Wave below the tracker's 0.928: with the
/// reference triangles kept, the triangles around a shoulder shear without bound as the
/// arm rises, where the tracker re-triangulates (docs/notes/retarget-history.md).
#[test]
fn wave_and_dance_with_perfect_tracking() {
    for (name, motion, min) in [
        ("wave*", Motion::Wave, 0.87),
        ("dance*", Motion::Dance, 0.9),
    ] {
        for (m, s) in articulated_perfect_tracking(name, motion, 64) {
            assert!(s.mean_iou >= min, "{name} {m:?}: {s:?}");
        }
    }
}
