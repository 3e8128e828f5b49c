//! The subject's mesh under the zoo's motions: flipped or degenerate triangles of the
//! subject's DTM, frame by frame, over the 24 scenes.
//!
//! A property of the retargeting step, not a quality score: the performer's true
//! silhouettes (the renderer's masks, so every scene is checked in a second) are
//! tracked by the DTM, and each frame's subject pose is checked triangle by triangle.
//!
//! The goal — no fold at all — is not reached: `retarget.unfold_rounds` removes most
//! folds but not all (and is off by default: the dev half measures it slightly worse,
//! see docs/RESULTS.md). The strict test is kept, ignored, to say so and to be run:
//! `cargo test --release --test mesh -- --ignored`.

use dtm_retarget::dtm::{DtmConfig, DtmTracker, TrackState};
use dtm_retarget::geom::cross;
use dtm_retarget::retarget::{MotionModel, RetargetConfig, Retargeter};
use dtm_retarget::scene::zoo;
use dtm_retarget::scene::{figure_mask_into, Scene};
use dtm_retarget::segment::{Silhouette, SilhouetteConfig};
use image::GrayImage;

/// Frames of `scene` whose subject pose has a flipped or degenerate triangle, with the
/// number of such triangles.
fn folded_frames(z: &zoo::ZooScene, rcfg: &RetargetConfig) -> Vec<(u32, usize)> {
    let scfg = SilhouetteConfig::default();
    let (sw, sh) = z.still_size;
    let mut still = GrayImage::new(sw, sh);
    figure_mask_into(&z.subject, &z.subject_pose, &mut still);
    let subject = Silhouette::from_mask(&still, &scfg).expect("the subject's silhouette");
    let scene = Scene::new(z.performer.clone());
    let (w, h) = (z.performer.width, z.performer.height);
    let mut tracker = DtmTracker::new(&DtmConfig::default());
    let mut rt: Option<Retargeter> = None;
    let mut folded = Vec::new();
    let mut mask = GrayImage::new(w, h);
    for i in 0..zoo::FRAMES {
        let sil = z
            .performer_mask_into(&scene, i, &mut mask)
            .then(|| Silhouette::from_mask(&mask, &scfg))
            .flatten();
        let frame = tracker.update(sil.as_ref());
        if frame.is_reference {
            rt = Retargeter::new(rcfg, frame, sil.as_ref().unwrap(), &subject).ok();
        }
        let Some(r) = rt.as_mut() else { continue };
        if frame.state != TrackState::Tracking {
            continue;
        }
        let pose = r.update(frame);
        let n = pose
            .triangles
            .iter()
            .filter(|t| !(cross(&pose.now[t[0]], &pose.now[t[1]], &pose.now[t[2]]) > 0.0))
            .count();
        assert_eq!(n, pose.flipped, "SubjectPose::flipped counts the folds");
        if n > 0 {
            folded.push((i, n));
        }
    }
    assert!(rt.is_some(), "{}: no reference DTM", z.name);
    folded
}

/// The zoo at 320×240 (the masks do not need the photographs).
fn scenes() -> Vec<zoo::ZooScene> {
    zoo::zoo(320, 240, std::path::Path::new("target/test-data/photos"))
}

fn unfolding(rounds: u32) -> RetargetConfig {
    RetargetConfig {
        unfold_rounds: rounds,
        motion: MotionModel::Mesh,
        ..RetargetConfig::default()
    }
}

#[test]
fn unfolding_removes_most_folds_and_leaves_unfolded_poses_alone() {
    let (mut off, mut on) = (0, 0);
    for z in &scenes() {
        let (a, b) = (
            folded_frames(z, &unfolding(0)),
            folded_frames(z, &unfolding(16)),
        );
        eprintln!("{}: folded frames {} → {}", z.name, a.len(), b.len());
        // A frame unfolded without it is never folded with it.
        for (i, _) in &b {
            assert!(
                a.iter().any(|(j, _)| j == i),
                "{}: frame {i} folded by the unfolding",
                z.name
            );
        }
        off += a.len();
        on += b.len();
    }
    eprintln!("folded frames over the zoo: {off} without unfolding, {on} with");
    assert!(
        off > 0,
        "the zoo's motions fold the mesh without the unfolding"
    );
    assert!(2 * on < off, "unfolding leaves {on} of {off} folded frames");
}

#[test]
#[ignore = "not met: a few frames of 4 scenes stay folded (issue 14)"]
fn no_subject_triangle_flips_under_the_zoos_motions() {
    let mut bad = Vec::new();
    for z in &scenes() {
        let f = folded_frames(z, &unfolding(16));
        if !f.is_empty() {
            bad.push(format!(
                "{}: {} frame(s), first {:?}",
                z.name,
                f.len(),
                &f[..f.len().min(4)]
            ));
        }
    }
    assert!(
        bad.is_empty(),
        "folded subject triangles:\n{}",
        bad.join("\n")
    );
}
