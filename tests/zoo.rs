//! Four scenes of the zoo's test half at 320×240 through the real transcode pipeline
//! (`dtm_retarget::pipeline::evaluate`: the clip decoded from a lossless file, the
//! background model, the DTM, retargeting and the warp), scored against the truth.
//!
//! The bounds sit 0.02 IoU and 1 dB under the values measured when they were set
//! (stated beside each); the whole zoo is `scripts/eval.sh` (`dtm-scenes eval`).
//! The photographs come from Debian's opencv-doc (`scripts/fetch-footage.sh`); without
//! them a scene over a photograph is skipped, unless `DTM_REQUIRE_FOOTAGE=1`.

mod common;

use std::path::PathBuf;

use dtm_retarget::config::Config;
use dtm_retarget::pipeline::evaluate::evaluate;
use dtm_retarget::scene::zoo::{self, Split};

fn photos() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/test-data/photos")
}

/// Scores `name` at 320×240 and checks it against the bounds.
fn check(name: &str, min_iou: f64, min_psnr_db: f64, max_jitter_px: f64) {
    let scenes = zoo::zoo(320, 240, &photos());
    let scene = scenes.iter().find(|s| s.name == name).expect("a zoo scene");
    assert_eq!(scene.split, Split::Test, "CI scores the test half only");
    let missing = scene.photos_missing();
    if !missing.is_empty() {
        assert!(
            std::env::var("DTM_REQUIRE_FOOTAGE").as_deref() != Ok("1"),
            "{missing:?} missing: run scripts/fetch-footage.sh"
        );
        eprintln!("skipping {name}: {missing:?} not found (scripts/fetch-footage.sh)");
        return;
    }
    let dir = common::tmpdir(&format!("zoo-{name}"));
    let (s, _) = evaluate(scene, &Config::default(), &dir, &[]).expect("the pipeline runs");
    eprintln!(
        "{name}: IoU {:.3} (min {:.3}), PSNR {:.2} dB (still {:.2}), jitter {:.3} px, {} frames",
        s.iou, s.iou_min, s.psnr_db, s.still_psnr_db, s.jitter_px, s.frames
    );
    assert!(s.frames > 100, "{} frames scored", s.frames);
    assert!(s.iou >= min_iou, "{name}: IoU {:.3} < {min_iou}", s.iou);
    assert!(
        s.psnr_db >= min_psnr_db,
        "{name}: PSNR {:.2} dB < {min_psnr_db}",
        s.psnr_db
    );
    assert!(
        s.jitter_px <= max_jitter_px,
        "{name}: jitter {:.3} px > {max_jitter_px}",
        s.jitter_px
    );
}

// Measured 2026-12-22 at 320×240 with the default config (rigid parts, the arms turning
// from their shoulders' tops, the shadow regions enclosed by the performer given back to
// it): IoU, PSNR, jitter. With every shadow pixel left to the background
// (`background.shadow_enclosed_fraction = 1`, MOG2's rule) these four measured 0.925 /
// 27.36 dB, 0.966 / 33.93 dB, 0.928 / 25.97 dB and 0.886 / 22.00 dB; with that and the
// arms turning from their seams 0.903 / 23.55 dB, 0.937 / 27.58 dB, 0.904 / 23.52 dB and
// 0.861 / 20.12 dB; with that and the mesh (`retarget.motion = "mesh"`) 0.914 / 26.79
// dB, 0.935 / 25.63 dB, 0.932 / 23.01 dB and 0.779 / 16.25 dB.

#[test]
fn squat_checks() {
    // measured 0.925, 27.33 dB, 0.011 px
    check("squat-checks", 0.905, 26.33, 0.5);
}

#[test]
fn armsrest_logo_over_a_photograph() {
    // measured 0.967, 34.03 dB, 0.000 px
    check("armsrest-logo", 0.947, 33.03, 0.5);
}

#[test]
fn bend_dots() {
    // measured 0.928, 26.03 dB, 0.007 px
    check("bend-dots", 0.908, 25.03, 0.5);
}

#[test]
fn desk_onearm() {
    // measured 0.940, 25.58 dB, 0.046 px (the still left unchanged: 21.28 dB); the
    // webcam framing was the zoo's weak spot while its checked shirt's dark squares
    // against the wall passed for shadow (0.886, 22.00 dB)
    check("desk-onearm", 0.920, 24.58, 0.5);
}
