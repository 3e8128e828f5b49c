//! The subject as rigid body parts (`retarget.motion = "rigid_parts"`) on the zoo's
//! true silhouettes: the diagnosis of the pose and the parts alone, without the
//! background model (the whole pipeline's figures are `dtm-scenes eval`'s).

use dtm_retarget::dtm::{DtmConfig, DtmTracker, TrackState};
use dtm_retarget::retarget::{MotionModel, RetargetConfig, Retargeter};
use dtm_retarget::scene::zoo;
use dtm_retarget::scene::{figure_mask_into, Scene};
use dtm_retarget::segment::{Silhouette, SilhouetteConfig};
use dtm_retarget::warp::render_parts;
use image::{GrayImage, RgbaImage};

/// Per scene: the mean matte IoU over the motion frames, and the worst distance (px)
/// of a subject vertex from the drawn matte.
fn run(z: &zoo::ZooScene, motion: MotionModel) -> (f64, f64) {
    let scfg = SilhouetteConfig::default();
    let rcfg = RetargetConfig {
        motion,
        ..RetargetConfig::default()
    };
    let (sw, sh) = z.still_size;
    let mut still_mask = GrayImage::new(sw, sh);
    figure_mask_into(&z.subject, &z.subject_pose, &mut still_mask);
    let subject = Silhouette::from_mask(&still_mask, &scfg).expect("the subject's silhouette");
    let still = z.still();
    let scene = Scene::new(z.performer.clone());
    let backdrop = z.truth_backdrop();
    let (w, h) = (z.performer.width, z.performer.height);
    let mut tracker = DtmTracker::new(&DtmConfig::default());
    let mut rt: Option<Retargeter> = None;
    let (mut mask, mut out) = (GrayImage::new(w, h), RgbaImage::new(sw, sh));
    let (mut iou_sum, mut n, mut far) = (0.0, 0.0, 0.0f64);
    for i in 0..zoo::FRAMES {
        let sil = z
            .performer_mask_into(&scene, i, &mut mask)
            .then(|| Silhouette::from_mask(&mask, &scfg))
            .flatten();
        let frame = tracker.update(sil.as_ref());
        if frame.is_reference {
            rt = Retargeter::new(&rcfg, frame, sil.as_ref().unwrap(), &subject).ok();
        }
        let Some(r) = rt.as_mut() else { continue };
        if frame.state != TrackState::Tracking || !z.is_motion_frame(i) {
            continue;
        }
        let pose = r.update_seen(frame, sil.as_ref());
        let parts = pose.parts.as_ref().expect("rigid parts give their parts");
        render_parts(&still, parts, &mut out);
        far = far.max(worst_vertex_distance(&pose.now, &out));
        let (_, truth) = z.truth(&scene, i, &backdrop).expect("performer in view");
        iou_sum += iou(&out, &truth);
        n += 1.0;
    }
    assert!(n > 0.0, "{}: no scored frame", z.name);
    (iou_sum / n, far)
}

fn iou(out: &RgbaImage, truth: &GrayImage) -> f64 {
    let (mut inter, mut union) = (0u64, 0u64);
    for (o, t) in out.pixels().zip(truth.pixels()) {
        let (a, b) = (o.0[3] >= 128, t.0[0] > 0);
        inter += u64::from(a && b);
        union += u64::from(a || b);
    }
    inter as f64 / union.max(1) as f64
}

/// How far (px, capped at 20) the farthest of `vertices` inside the picture lies from
/// a pixel of the drawn matte.
fn worst_vertex_distance(vertices: &[dtm_retarget::geom::Point], out: &RgbaImage) -> f64 {
    let (w, h) = (out.width() as i64, out.height() as i64);
    let mut worst = 0.0f64;
    for v in vertices {
        let (cx, cy) = (v.x.round() as i64, v.y.round() as i64);
        if cx < 0 || cy < 0 || cx >= w || cy >= h {
            continue;
        }
        let mut best = 20.0f64;
        for dy in -20..=20i64 {
            for dx in -20..=20i64 {
                let (x, y) = (cx + dx, cy + dy);
                if x >= 0 && y >= 0 && x < w && y < h && out.get_pixel(x as u32, y as u32).0[3] > 0
                {
                    best = best.min(((dx * dx + dy * dy) as f64).sqrt());
                }
            }
        }
        worst = worst.max(best);
    }
    worst
}

fn scenes() -> Vec<zoo::ZooScene> {
    zoo::zoo(320, 240, std::path::Path::new("target/test-data/photos"))
}

#[test]
fn rigid_parts_follow_the_true_silhouettes_and_the_vertices_are_what_is_drawn() {
    let all = scenes();
    let (a, b) = all.split_at(all.len() / 2);
    let half = |zs: &[zoo::ZooScene]| -> Vec<(&'static str, f64, f64)> {
        zs.iter()
            .map(|z| {
                let (iou, far) = run(z, MotionModel::RigidParts);
                (z.name, iou, far)
            })
            .collect()
    };
    let mut scores = Vec::new();
    std::thread::scope(|s| {
        let other = s.spawn(|| half(b));
        scores.extend(half(a));
        scores.extend(other.join().expect("the other half"));
    });
    // A vertex may lie in a gap between an arm and the torso that the silhouette's
    // clean-up closes and the still's alpha leaves open: up to that gap's width from
    // the drawn matte. Measured 3.16 px at worst (2026-12-22, `arm_pivots =
    // "shoulder_top"`, where such a vertex goes with the torso; under 2.5 px with
    // "seam", where it went with the arm); a vertex left behind by its part lies
    // 15 px or more off.
    for (name, _, far) in &scores {
        assert!(
            *far <= 4.0,
            "{name}: a subject vertex lies {far:.1} px from the drawn matte"
        );
    }
    let scores: Vec<(&str, f64)> = scores.into_iter().map(|(n, i, _)| (n, i)).collect();
    let mean = scores.iter().map(|s| s.1).sum::<f64>() / scores.len() as f64;
    let worst = scores.iter().map(|s| s.1).fold(1.0, f64::min);
    eprintln!("rigid parts on true silhouettes: mean IoU {mean:.3}, worst {worst:.3}: {scores:?}");
    // Measured 0.919 and 0.825 (kick-logo) (2026-12-22, 320×240, the arms turning
    // from their shoulders' tops; 0.897 and 0.826 from their seams); the bounds leave
    // ≥ 0.03.
    assert!(mean >= 0.88, "mean IoU {mean:.3}");
    assert!(worst >= 0.79, "worst IoU {worst:.3}");
}
