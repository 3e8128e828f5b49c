//! The command line: outputs, exit codes and one-line errors for bad input.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::*;

/// Exit code 2 and exactly one `error:` line naming `needle`, no panic, no backtrace.
fn assert_usage_error(o: &Output, needle: &str) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "exit code; stderr: {e}");
    assert!(e.starts_with("error: "), "stderr starts with error: — {e}");
    assert!(e.contains(needle), "stderr names {needle:?}: {e}");
    assert!(
        !e.contains("panicked") && !e.contains("RUST_BACKTRACE"),
        "no panic: {e}"
    );
}

#[test]
fn analyze_writes_one_mask_per_frame_and_an_overlay() {
    let d = tmpdir("cli-analyze");
    let clip = d.join("in.mkv");
    write_clip(&clip, 12, 96, 64, 30, true);
    let masks = d.join("masks/%05d.png");
    let overlay = d.join("overlay.mp4");
    let stats = d.join("stats.json");
    let o = analyze(
        &clip,
        &[
            "--performer-masks",
            s(&masks),
            "--overlay",
            s(&overlay),
            "--stats-json",
            s(&stats),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for i in 0..12 {
        let m = image::open(d.join(format!("masks/{i:05}.png"))).unwrap();
        assert_eq!(m.color(), image::ColorType::L8, "8-bit grey masks");
        assert_eq!((m.width(), m.height()), (96, 64));
    }
    assert!(!d.join("masks/00012.png").exists());
    let (frames, rate, duration) = ffprobe(&overlay);
    assert_eq!(frames, 12);
    assert_eq!(rate, "30/1");
    assert!((duration - 0.4).abs() < 1e-3, "{duration}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(v["frames"], 12);
    let names: Vec<&str> = v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    assert!(names.contains(&"background"), "{names:?}");
}

#[test]
fn a_missing_file_is_a_usage_error() {
    let o = run(&["analyze", "--performer", "/nonexistent/clip.mp4", "--quiet"]);
    assert_usage_error(&o, "no such file");
}

#[test]
fn a_file_that_is_not_a_video_is_a_usage_error() {
    let d = tmpdir("cli-notvideo");
    let p = d.join("notes.mp4");
    std::fs::write(&p, "this is not a video, just some text\n".repeat(50)).unwrap();
    let o = run(&["analyze", "--performer", s(&p), "--quiet"]);
    assert_usage_error(&o, "cannot open as a video");
}

#[test]
fn a_video_with_no_frames_is_a_usage_error() {
    let d = tmpdir("cli-noframes");
    let p = d.join("empty.mkv");
    let st = Command::new("ffmpeg")
        .args([
            "-v",
            "error",
            "-y",
            "-f",
            "lavfi",
            "-i",
            "testsrc=size=64x48:rate=10",
            "-frames:v",
            "0",
            "-c:v",
            "ffv1",
        ])
        .arg(&p)
        .status()
        .expect("ffmpeg runs");
    assert!(st.success());
    let o = run(&["analyze", "--performer", s(&p), "--quiet"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.starts_with("error: ")
            && (e.contains("no decodable video frame") || e.contains("no video stream")),
        "{e}"
    );
}

#[test]
fn a_truncated_video_decodes_what_it_can_and_says_so() {
    let d = tmpdir("cli-trunc");
    let full = d.join("full.mkv");
    write_clip(&full, 60, 128, 96, 30, false);
    let bytes = std::fs::read(&full).unwrap();
    // Cut the file in the middle and corrupt a stretch before the cut.
    let mut cut = bytes[..bytes.len() * 6 / 10].to_vec();
    let mid = cut.len() / 2;
    for b in &mut cut[mid..mid + 400] {
        *b = 0x5a;
    }
    let p = d.join("trunc.mkv");
    std::fs::write(&p, cut).unwrap();
    let masks = d.join("m/%05d.png");
    let o = analyze(&p, &["--performer-masks", s(&masks)]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{e}");
    let written = std::fs::read_dir(d.join("m")).unwrap().count();
    assert!(written > 5 && written < 60, "decoded {written} of 60");
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn an_output_pattern_without_a_frame_number_is_a_usage_error() {
    let d = tmpdir("cli-pattern");
    let clip = d.join("in.mkv");
    write_clip(&clip, 3, 32, 32, 30, true);
    let o = analyze(&clip, &["--performer-masks", s(&d.join("mask.png"))]);
    assert_usage_error(&o, "frame number");
    // Named by the flag the user gave, not the pipeline's internal key.
    assert_usage_error(&o, "command line: --performer-masks = ");
    assert!(!stderr(&o).contains("sinks["), "{}", stderr(&o));
}

#[test]
fn an_unwritable_output_is_a_usage_error() {
    let d = tmpdir("cli-unwritable");
    let clip = d.join("in.mkv");
    write_clip(&clip, 3, 32, 32, 30, true);
    let o = analyze(&clip, &["--overlay", "/proc/dtm-no/x/overlay.mp4"]);
    assert_usage_error(&o, "overlay.mp4");
    // A missing folder is created for every kind of output.
    let o = analyze(&clip, &["--overlay", s(&d.join("new/dir/overlay.mp4"))]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(ffprobe(&d.join("new/dir/overlay.mp4")).0, 3);
    let (masks, log, stats) = (
        d.join("m/masks/%05d.png"),
        d.join("l/log/dtm.jsonl"),
        d.join("s/stats/run.json"),
    );
    let o = analyze(
        &clip,
        &[
            "--performer-masks",
            s(&masks),
            "--dtm-log",
            s(&log),
            "--stats-json",
            s(&stats),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(d.join("m/masks/00002.png").exists());
    assert!(log.exists() && stats.exists());
    let o = analyze(&clip, &["--stats-json", "/proc/dtm-no/x/run.json"]);
    assert_usage_error(&o, "--stats-json");
    let o = analyze(&clip, &["--performer-masks", "/proc/dtm-no/%05d.png"]);
    assert_usage_error(&o, "/proc/dtm-no");
}

#[test]
fn config_errors_are_all_listed_with_key_value_and_range() {
    let d = tmpdir("cli-config");
    let clip = d.join("in.mkv");
    write_clip(&clip, 3, 32, 32, 30, true);
    let cfg = d.join("bad.toml");
    std::fs::write(
        &cfg,
        "[links]\ncapacity_frames = 0\nbogus = true\n[encoder]\ncrf = \"high\"\n",
    )
    .unwrap();
    let o = analyze(&clip, &["--config", s(&cfg), "--set", "background.nope=1"]);
    assert_usage_error(&o, "links.capacity_frames");
    let e = stderr(&o);
    for needle in ["links.bogus", "encoder.crf", "background.nope", "[1, 1024]"] {
        assert!(e.contains(needle), "{needle} missing in {e}");
    }
    let o = analyze(&clip, &["--set", "encoder.crf=99"]);
    assert_usage_error(&o, "encoder.crf = 99");
}

#[test]
fn validate_and_config_commands() {
    let o = run(&["config"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        text.contains("[background]") && text.contains("capacity_frames = 4"),
        "{text}"
    );
    let o = run(&["config", "--set", "links.capacity_frames=9"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("capacity_frames = 9"));
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for entry in std::fs::read_dir(root.join("pipelines")).unwrap() {
        let p = entry.unwrap().path();
        let o = run(&["validate", s(&p)]);
        assert!(o.status.success(), "{}: {}", p.display(), stderr(&o));
    }
    let o = run(&["validate", s(&root.join("config/default.toml"))]);
    assert!(o.status.success(), "{}", stderr(&o));
    let d = tmpdir("cli-validate");
    let bad = d.join("p.toml");
    std::fs::write(&bad, "[source]\npath = \"x.mp4\"\n[[sinks]]\ncontent = \"overlay\"\npath = \"o.avi\"\n[config.links]\ncapacity_frames = 0\n")
        .unwrap();
    let o = run(&["validate", s(&bad)]);
    assert_usage_error(&o, "sinks[0].content");
    let e = stderr(&o);
    assert!(
        e.contains("sinks[0].path") && e.contains("links.capacity_frames"),
        "{e}"
    );
    // Each link validates itself, wherever it is set.
    std::fs::write(
        &bad,
        "[source]\npath = \"x.mp4\"\n[[stages]]\nkind = \"background\"\nlink = { capacity_frames = 5000, policy = \"block\" }\n[[sinks]]\ncontent = \"overlay\"\npath = \"o.mp4\"\nlink = { capacity_frames = 0, policy = \"block\" }\n",
    )
    .unwrap();
    let o = run(&["validate", s(&bad)]);
    assert_usage_error(&o, "stages[0].link.capacity_frames");
    let e = stderr(&o);
    assert!(
        e.contains("sinks[0].link.capacity_frames = 0") && e.contains("[1, 1024]"),
        "{e}"
    );
}

#[test]
fn run_executes_a_pipeline_file_with_overrides() {
    let d = tmpdir("cli-run");
    let clip = d.join("in.mkv");
    write_clip(&clip, 6, 48, 32, 30, true);
    let p = d.join("p.toml");
    let out = d.join("copy.mkv");
    std::fs::write(
        &p,
        format!(
            "name = \"copy\"\n[source]\npath = \"missing.mkv\"\n[[stages]]\nkind = \"background\"\n[[sinks]]\ncontent = \"input\"\npath = \"{}\"\n[config.encoder]\nmkv_codec = \"ffv1\"\n",
            s(&out)
        ),
    )
    .unwrap();
    let o = run(&[
        "run",
        s(&p),
        "--set",
        &format!("source.path={}", s(&clip)),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(ffprobe(&out).0, 6);
}

#[cfg(unix)]
#[test]
fn sigint_leaves_a_playable_file() {
    let d = tmpdir("cli-sigint");
    let clip = d.join("long.mkv");
    write_clip(&clip, 900, 320, 240, 30, false);
    let out = d.join("out.mp4");
    let child = bin()
        .args([
            "analyze",
            "--performer",
            s(&clip),
            "--overlay",
            s(&out),
            "--quiet",
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let _ = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let (frames, _, duration) = ffprobe(&out);
    assert!(
        frames > 0 && frames < 900,
        "interrupted run wrote {frames} frames"
    );
    assert!(
        (duration - frames as f64 / 30.0).abs() < 0.05,
        "{frames} frames, {duration} s"
    );
}

#[test]
fn a_shaking_camera_is_warned_about() {
    let d = tmpdir("cli-shake");
    let clip = d.join("shake.mkv");
    let base = pattern_frame(0, 320, 240);
    // Steady for 40 frames (the model learns), then the whole view jumps around.
    let frames = (0..70u32).map(|i| {
        let (dx, dy) = if i < 40 {
            (0, 0)
        } else {
            (
                [9i64, -7, 5, -11, 8][i as usize % 5],
                [-6i64, 8, -9, 4, 7][i as usize % 5],
            )
        };
        image::RgbImage::from_fn(320, 240, |x, y| {
            let sx = (i64::from(x) + dx).clamp(0, 319) as u32;
            let sy = (i64::from(y) + dy).clamp(0, 239) as u32;
            *base.get_pixel(sx, sy)
        })
    });
    write_frames(&clip, 30, true, frames);
    let o = bin()
        .args(["analyze", "--performer", s(&clip), "--quiet"])
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("most of the picture changed at once"),
        "no global-motion warning: {err}"
    );
    // One warning, not one per frame.
    assert_eq!(
        err.matches("most of the picture changed").count(),
        1,
        "{err}"
    );
}

/// The bytes and the frame count of a file, to show that a refused run left it alone.
fn fingerprint(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap()
}

#[test]
fn an_output_that_is_an_input_is_refused_and_the_input_kept() {
    let d = tmpdir("cli-overwrite");
    let clip = d.join("a.mp4");
    write_clip(&clip, 40, 64, 48, 30, false);
    let still = d.join("still.png");
    write_subject(&still);
    std::os::unix::fs::symlink(&clip, d.join("link.mp4")).unwrap();
    std::fs::hard_link(&clip, d.join("hard.mp4")).unwrap();
    let before = fingerprint(&clip);
    for out in ["a.mp4", "link.mp4", "hard.mp4"] {
        let o = transcode(&clip, &still, &d.join(out), &[]);
        assert_usage_error(&o, "--output");
        assert!(stderr(&o).contains("--performer"), "{}", stderr(&o));
        let o = analyze(&clip, &["--overlay", s(&d.join(out))]);
        assert_usage_error(&o, "--overlay");
        assert_eq!(fingerprint(&clip), before, "{out} changed the input");
    }
    // A subject still that a PNG pattern output would write over.
    let numbered = d.join("00003.png");
    write_subject(&numbered);
    let masks = d.join("%05d.png");
    let o = transcode(
        &clip,
        &numbered,
        &d.join("o.mp4"),
        &["--subject-masks", s(&masks)],
    );
    assert_usage_error(&o, "--subject-masks");
    assert!(stderr(&o).contains("--subject "), "{}", stderr(&o));
    let o = transcode(
        &clip,
        &still,
        &d.join("o.mp4"),
        &["--overlay", s(&d.join("o.mp4"))],
    );
    assert_usage_error(&o, "--overlay");
    let o = transcode(&clip, &still, &d.join("o.mp4"), &["--stats-json", s(&clip)]);
    assert_usage_error(&o, "--stats-json");
    assert_eq!(fingerprint(&clip), before);
    assert_eq!(ffprobe(&clip).0, 40);
    assert!(!d.join("o.mp4").exists(), "a refused run creates no output");
}

#[test]
fn a_failed_run_keeps_the_earlier_output_and_a_good_run_replaces_it() {
    let d = tmpdir("cli-staged");
    let clip = d.join("in.mkv");
    write_clip(&clip, 30, 64, 48, 30, true);
    let out = d.join("overlay.mp4");
    std::fs::write(&out, b"an earlier result").unwrap();
    let partials = || -> Vec<std::path::PathBuf> {
        std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.to_string_lossy().contains(".partial"))
            .collect()
    };
    // `analyze` writing an overlay to `to`, its dtm stage failing at frame 10.
    let failing = |to: &Path| {
        bin()
            .args([
                "analyze",
                "--performer",
                s(&clip),
                "--overlay",
                s(to),
                "--quiet",
            ])
            .env("DTM_TEST_FAIL_STAGE", "dtm:10")
            .output()
            .unwrap()
    };
    // The run fails, the earlier file stays, and what was encoded is kept, playable,
    // beside it.
    let o = failing(&out);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(std::fs::read(&out).unwrap(), b"an earlier result");
    let kept = partials();
    assert_eq!(kept.len(), 1, "{kept:?}");
    let n = ffprobe(&kept[0]).0;
    assert!((1..=10).contains(&n), "{n} frames kept");
    std::fs::remove_file(&kept[0]).unwrap();
    // A failed run with no earlier file leaves its playable part at the target.
    let fresh = d.join("fresh.mp4");
    let o = failing(&fresh);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let n = ffprobe(&fresh).0;
    assert!((1..=10).contains(&n), "{n} frames kept");
    // A run that finishes replaces the earlier file and leaves nothing beside it.
    let o = analyze(&clip, &["--overlay", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(ffprobe(&out).0, 30);
    assert!(partials().is_empty(), "{:?}", partials());
}

#[test]
fn a_run_ends_with_a_summary_line() {
    let d = tmpdir("cli-summary");
    let clip = d.join("in.mkv");
    write_clip(&clip, 30, 64, 48, 30, true);
    let out = d.join("overlay.mp4");
    let o = bin()
        .args(["analyze", "--performer", s(&clip), "--overlay", s(&out)])
        .output()
        .unwrap();
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    let last = e.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("tracked ") && last.contains(" of 30 frames (searching "),
        "{e}"
    );
    assert!(
        last.contains(&format!("wrote {} (30 frames, 1.0 s)", out.display())),
        "{e}"
    );
}
