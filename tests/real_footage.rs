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

/// The number of pixels set (> 127) in an 8-bit mask.
fn area(m: &image::GrayImage) -> u64 {
    m.pixels().filter(|p| p.0[0] > 127).count() as u64
}

/// The distance (px, capped at `cap`) from `(x, y)` to the nearest set pixel of `m`.
fn distance_to_mask(m: &image::GrayImage, x: f64, y: f64, cap: i64) -> f64 {
    let (cx, cy) = (x.round() as i64, y.round() as i64);
    let mut best = cap as f64;
    for dy in -cap..=cap {
        for dx in -cap..=cap {
            let (px, py) = (cx + dx, cy + dy);
            if px < 0 || py < 0 || px >= i64::from(m.width()) || py >= i64::from(m.height()) {
                continue;
            }
            if m.get_pixel(px as u32, py as u32).0[0] > 127 {
                let d = ((px as f64 - x).powi(2) + (py as f64 - y).powi(2)).sqrt();
                best = best.min(d);
            }
        }
    }
    best
}

/// The subject stays whole in the still on vtest (a small pedestrian, a tall subject:
/// a large size ratio), and the log's subject vertices inside the picture are what is
/// drawn. Before the parts' whole box was kept inside, the matte fell under half its
/// area in 227 of 795 frames.
#[test]
fn on_vtest_the_subject_stays_whole_and_the_log_shows_what_is_drawn() {
    let Some(clip) = footage() else { return };
    let d = common::tmpdir("vtest-subject");
    let still = d.join("subject.png");
    common::write_subject(&still);
    let still_area = image::open(&still)
        .unwrap()
        .to_rgba8()
        .pixels()
        .filter(|p| p.0[3] >= 128)
        .count() as f64;
    let log = d.join("dtm.jsonl");
    let o = common::transcode(
        &clip,
        &still,
        &d.join("out.mp4"),
        &[
            "--subject-masks",
            common::s(&d.join("sm/%05d.png")),
            "--dtm-log",
            common::s(&log),
        ],
    );
    assert!(o.status.success(), "{}", common::stderr(&o));
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&log)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 795);
    let (mut small, mut far, mut vertices, mut posed) = (Vec::new(), 0usize, 0usize, 0usize);
    let mut outside = 0usize;
    for (i, l) in lines.iter().enumerate() {
        let m = image::open(d.join(format!("sm/{i:05}.png")))
            .unwrap()
            .to_luma8();
        let ratio = area(&m) as f64 / still_area;
        if ratio < 0.5 {
            small.push((i, ratio));
        }
        let Some(vs) = l["subject_vertices"].as_array().filter(|v| !v.is_empty()) else {
            continue;
        };
        posed += 1;
        for v in vs {
            let (x, y) = (v["x"].as_f64().unwrap(), v["y"].as_f64().unwrap());
            vertices += 1;
            // A limb may reach out of the picture (keep.rs), where no matte is drawn.
            if x < 0.0 || y < 0.0 || x > f64::from(m.width() - 1) || y > f64::from(m.height() - 1) {
                outside += 1;
            } else if distance_to_mask(&m, x, y, 4) > 2.0 {
                far += 1;
            }
        }
    }
    assert!(posed > 300, "a subject pose in only {posed} of 795 frames");
    assert!(
        small.is_empty() && far == 0 && outside * 100 < vertices,
        "the subject's matte under half its still area in {} frames ({:?} …); \
         {far} of {vertices} logged subject vertices inside the picture more than 2 px \
         from the written matte, {outside} outside the picture (at most 1 % may be)",
        small.len(),
        &small[..small.len().min(5)]
    );
}
