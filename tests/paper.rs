//! The paper's method, step by step and all together (`config/paper.toml`), end to end
//! through `transcode` on a generated clip: exit 0, every frame out, and the DTM log's
//! and `--stats-json`'s measurement counters say which path ran.

mod common;

use std::path::Path;

use common::*;
use dtm_retarget::scene::{Motion, Scene, SceneConfig};

/// Frames of the generated clip (the background model learns the first 30).
const FRAMES: u32 = 70;

fn inputs(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let scene = Scene::new(SceneConfig {
        frames: FRAMES,
        motion: Motion::Dance,
        still_frames: None,
        ..SceneConfig::small_test()
    });
    let clip = dir.join("performer.mkv");
    write_scene(&clip, &scene);
    let still = dir.join("subject.png");
    write_subject(&still);
    (clip, still)
}

/// Runs `transcode` with `extra`; returns the DTM log's lines and `--stats-json`.
fn run_mode(name: &str, extra: &[&str]) -> (Vec<serde_json::Value>, serde_json::Value) {
    let d = tmpdir(&format!("paper-{name}"));
    let (clip, still) = inputs(&d);
    let out = d.join("out.mp4");
    let log = d.join("dtm.jsonl");
    let stats = d.join("stats.json");
    let mut args = vec!["--dtm-log", s(&log), "--stats-json", s(&stats), "--stats"];
    args.extend_from_slice(extra);
    let o = transcode(&clip, &still, &out, &args);
    assert!(o.status.success(), "{name}: {}", stderr(&o));
    assert_eq!(
        ffprobe(&out).0,
        u64::from(FRAMES),
        "{name}: every frame out"
    );
    let lines = std::fs::read_to_string(&log)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect::<Vec<serde_json::Value>>();
    assert_eq!(
        lines.len(),
        FRAMES as usize,
        "{name}: one log line per frame"
    );
    let stats = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    (lines, stats)
}

fn total(lines: &[serde_json::Value], key: &str) -> u64 {
    lines
        .iter()
        .map(|l| l["measurement"][key].as_u64().expect("a measurement count"))
        .sum()
}

#[test]
fn the_default_measures_by_contour_patch_and_eq2_by_eq2_alone() {
    let (lines, stats) = run_mode("default", &[]);
    assert!(
        total(&lines, "patch") > 0,
        "the default uses the contour patch"
    );
    assert_eq!(
        stats["dtm"]["vertices_by_patch"].as_u64(),
        Some(total(&lines, "patch"))
    );
    assert_eq!(
        stats["dtm"]["vertices_by_eq2"].as_u64(),
        Some(total(&lines, "eq2"))
    );
    let tracking = stats["dtm"]["frames_tracking"].as_u64().unwrap();
    let all = ["frames_tracking", "frames_searching", "frames_lost"]
        .map(|k| stats["dtm"][k].as_u64().unwrap())
        .iter()
        .sum::<u64>();
    assert_eq!(all, u64::from(FRAMES), "{}", stats["dtm"]);
    let missed = [
        "frames_missed_too_small",
        "frames_missed_out_of_view",
        "frames_missed_others_only",
    ]
    .map(|k| stats["dtm"][k].as_u64().unwrap())
    .iter()
    .sum::<u64>();
    assert!(missed <= all - tracking, "{}", stats["dtm"]);
    assert!(tracking > 10, "{tracking} frames tracked: {}", stats["dtm"]);

    let (lines, stats) = run_mode("eq2", &["--set", "dtm.measurement=eq2"]);
    assert_eq!(total(&lines, "patch"), 0, "eq2: no contour patch");
    assert!(total(&lines, "eq2") > 0);
    assert!(lines
        .iter()
        .all(|l| l["measurement"]["rigid_snap"] == false));
    assert_eq!(stats["dtm"]["vertices_by_patch"].as_u64(), Some(0));
}

#[test]
fn the_decomposition_transfer_and_every_rbf_kernel_run_end_to_end() {
    for (name, extra) in [
        (
            "decomposition",
            &["--set", "retarget.transfer=decomposition"][..],
        ),
        ("tps-thin-plate", &["--set", "warp.method=tps"][..]),
        (
            "tps-gaussian",
            &[
                "--set",
                "warp.method=tps",
                "--set",
                "warp.rbf_kernel=gaussian",
            ][..],
        ),
        (
            "pa-multiquadric",
            &[
                "--set",
                "warp.rbf_kernel=multiquadric",
                "--set",
                "warp.rbf_shape_frac_size=0.3",
            ][..],
        ),
    ] {
        let (lines, _) = run_mode(name, extra);
        let posed = lines
            .iter()
            .filter(|l| {
                l["subject_vertices"]
                    .as_array()
                    .is_some_and(|v| !v.is_empty())
            })
            .count();
        assert!(posed > 25, "{name}: the subject is posed in {posed} frames");
    }
}

#[test]
fn the_paper_preset_selects_the_paper_everywhere() {
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/paper.toml");
    let (lines, stats) = run_mode("preset", &["--config", s(&preset)]);
    assert_eq!(total(&lines, "patch"), 0);
    assert!(stats["dtm"]["vertices_by_eq2"].as_u64().unwrap() > 0);
    let cfg = dtm_retarget::config::ConfigLoader::load(&[preset.clone()], &[]).expect("it loads");
    assert_eq!(cfg.dtm.measurement, dtm_retarget::dtm::Measurement::Eq2);
    assert_eq!(
        cfg.retarget.transfer,
        dtm_retarget::retarget::Transfer::Decomposition
    );
    assert_eq!(cfg.warp.method, dtm_retarget::warp::WarpMethod::Tps);
    assert_eq!(
        cfg.warp.rbf_kernel,
        dtm_retarget::warp::RbfKernel::ThinPlate
    );
}
