//! Real footage: OpenCV's sample `vtest.avi` (pedestrians, static camera, 768×576),
//! fetched from Debian's opencv-doc package by `scripts/test.sh` — never committed.
//!
//! `DTM_VTEST` names the file. Without it the test looks in `target/test-data/`; when
//! `DTM_REQUIRE_FOOTAGE=1` (set by scripts/test.sh and CI) a missing file is a failure.

mod common;

use std::path::PathBuf;
use std::process::Command;

fn footage() -> Option<PathBuf> {
    let p = std::env::var_os("DTM_VTEST")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/test-data/vtest.avi")
        });
    if p.exists() {
        return Some(p);
    }
    assert!(
        std::env::var("DTM_REQUIRE_FOOTAGE").as_deref() != Ok("1"),
        "{} is missing: run scripts/test.sh, which fetches it from Debian's opencv-doc",
        p.display()
    );
    eprintln!(
        "skipping: {} not found (scripts/test.sh fetches it)",
        p.display()
    );
    None
}

#[test]
fn vtest_goes_through_analyze() {
    let Some(clip) = footage() else { return };
    let d = common::tmpdir("vtest");
    let masks = d.join("masks/%05d.png");
    let stats = d.join("stats.json");
    let o = Command::new(env!("CARGO_BIN_EXE_dtm-retarget"))
        .args(["analyze", "--performer"])
        .arg(&clip)
        .arg("--performer-masks")
        .arg(&masks)
        .arg("--stats-json")
        .arg(&stats)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(v["frames"], 795, "vtest.avi has 795 frames");
    let n = std::fs::read_dir(d.join("masks")).unwrap().count();
    assert_eq!(n, 795);
    // People walk through the scene: some frames must have a silhouette.
    let non_empty = (0..795)
        .step_by(25)
        .filter(|i| {
            image::open(d.join(format!("masks/{i:05}.png")))
                .unwrap()
                .to_luma8()
                .pixels()
                .any(|p| p.0[0] == 255)
        })
        .count();
    assert!(
        non_empty > 10,
        "only {non_empty} of 32 sampled frames have a silhouette"
    );
}

/// Centroids of the 8-bit masks `dir/00000.png…` (None where empty).
fn centroids(dir: &std::path::Path, n: usize) -> Vec<Option<(f64, f64)>> {
    (0..n)
        .map(|i| {
            let m = image::open(dir.join(format!("{i:05}.png")))
                .unwrap()
                .to_luma8();
            let (mut sx, mut sy, mut k) = (0.0, 0.0, 0.0);
            for (x, y, p) in m.enumerate_pixels() {
                if p.0[0] > 127 {
                    sx += f64::from(x);
                    sy += f64::from(y);
                    k += 1.0;
                }
            }
            (k > 0.0).then(|| (sx / k, sy / k))
        })
        .collect()
}

#[test]
fn vtest_follows_one_pedestrian() {
    let Some(clip) = footage() else { return };
    let d = common::tmpdir("vtest-follow");
    let still = d.join("subject.png");
    common::write_subject(&still);
    let o = common::transcode(
        &clip,
        &still,
        &d.join("out.mp4"),
        &["--performer-masks", common::s(&d.join("pm/%05d.png"))],
    );
    assert!(o.status.success(), "{}", common::stderr(&o));
    // The followed performer's centroid jumps by more than 40 px between consecutive
    // frames at most twice (the largest component hopped between people 34 times).
    let c = centroids(&d.join("pm"), 795);
    let jumps: Vec<usize> = (1..c.len())
        .filter(|&i| match (c[i - 1], c[i]) {
            (Some(a), Some(b)) => ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt() > 40.0,
            _ => false,
        })
        .collect();
    assert!(
        jumps.len() <= 2,
        "centroid jumps > 40 px at frames {jumps:?}"
    );
    let tracked = c.iter().filter(|c| c.is_some()).count();
    assert!(tracked > 300, "a performer in only {tracked} of 795 frames");
}
