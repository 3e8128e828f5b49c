//! Soak: a long generated 640×480 clip (10 minutes at 30 fps by default) through
//! `transcode`: memory stays flat, no frame is lost, the output's duration is exact.
//!
//! Ignored in the normal suite (it takes ~10 minutes in a release build);
//! `scripts/soak.sh` runs it in CI:
//! `cargo test --release --test soak -- --ignored --nocapture`.
//! `DTM_SOAK_SECONDS` shortens it (e.g. 60 for a quick check).

mod common;

use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::*;
use dtm_retarget::scene::{place_standing, subject_still, FigureSpec};

/// VmRSS and VmHWM of a process, kB.
fn rss_kb(pid: u32) -> Option<(u64, u64)> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let get = |k: &str| {
        s.lines()
            .find(|l| l.starts_with(k))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse().ok())
    };
    Some((get("VmRSS:")?, get("VmHWM:")?))
}

/// Counts newlines appended to a file since the last call.
struct LineCounter {
    file: Option<std::fs::File>,
    lines: u64,
}

impl LineCounter {
    fn poll(&mut self, path: &Path) -> u64 {
        if self.file.is_none() {
            self.file = std::fs::File::open(path).ok();
        }
        if let Some(f) = &mut self.file {
            let mut buf = Vec::new();
            if f.read_to_end(&mut buf).is_ok() {
                self.lines += buf.iter().filter(|&&b| b == b'\n').count() as u64;
            }
        }
        self.lines
    }
}

#[test]
#[ignore = "10 minutes of video: run by scripts/soak.sh (release build)"]
fn ten_minutes_through_transcode_with_flat_memory() {
    let seconds: u32 = std::env::var("DTM_SOAK_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(600);
    let frames = seconds * 30;
    let d = tmpdir("soak");
    let clip = d.join("performer.mp4");
    let scenes = env!("CARGO_BIN_EXE_dtm-scenes");
    let t0 = Instant::now();
    let st = Command::new(scenes)
        .args(["render", "--clip", "soak", "--frames", &frames.to_string()])
        .arg("--output")
        .arg(&clip)
        .status()
        .expect("dtm-scenes runs");
    assert!(st.success());
    let render_s = t0.elapsed().as_secs_f64();
    let (in_frames, in_rate, in_duration) = ffprobe(&clip);
    assert_eq!(in_frames, u64::from(frames), "the generated clip");
    let still = d.join("subject.png");
    let spec = FigureSpec::subject();
    let pose = place_standing(&spec, 480, 540, 0.8);
    subject_still(&spec, &pose, 480, 540, 11)
        .save(&still)
        .unwrap();
    let out = d.join("out.mp4");
    let log = d.join("dtm.jsonl");
    let stats = d.join("stats.json");
    let t1 = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_dtm-retarget"))
        .arg("transcode")
        .arg("--performer")
        .arg(&clip)
        .arg("--subject")
        .arg(&still)
        .arg("--output")
        .arg(&out)
        .arg("--dtm-log")
        .arg(&log)
        .arg("--stats-json")
        .arg(&stats)
        .arg("--quiet")
        .stderr(Stdio::piped())
        .spawn()
        .expect("dtm-retarget runs");
    let pid = child.id();
    // (content seconds, RSS kB) samples; content from the DTM log's line count.
    let mut samples: Vec<(f64, u64)> = Vec::new();
    let mut hwm = 0;
    let mut lines = LineCounter {
        file: None,
        lines: 0,
    };
    while child.try_wait().unwrap().is_none() {
        if let Some((rss, h)) = rss_kb(pid) {
            hwm = hwm.max(h);
            samples.push((lines.poll(&log) as f64 / 30.0, rss));
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    let o = child.wait_with_output().unwrap();
    let wall = t1.elapsed().as_secs_f64();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    // No frame lost, the duration exact.
    let (out_frames, out_rate, out_duration) = ffprobe(&out);
    assert_eq!(out_frames, in_frames, "frames out == frames in");
    assert_eq!(out_rate, in_rate);
    assert!(
        (out_duration - in_duration).abs() < 1e-3
            && (out_duration - f64::from(seconds)).abs() < 1e-3,
        "duration {out_duration} s vs input {in_duration} s"
    );
    assert_eq!(
        lines.poll(&log),
        u64::from(frames),
        "one DTM log line per frame"
    );
    // Memory: RSS around 1, 5 and 10 minutes of content (or 10 %, 50 %, 100 %): the
    // largest sample in the 10 s of content before each mark; the last mark excludes
    // the end of the run (encoder drain and the MP4's faststart pass), reported apart.
    let end = f64::from(seconds);
    let window = |lo: f64, hi: f64| {
        samples
            .iter()
            .filter(|s| s.0 > lo && s.0 <= hi)
            .map(|s| s.1)
            .max()
            .unwrap_or(0)
    };
    let marks: Vec<f64> = if seconds >= 600 {
        vec![60.0, 300.0, end - 1.0]
    } else {
        vec![0.1 * end, 0.5 * end, end - 1.0]
    };
    let rss: Vec<u64> = marks.iter().map(|&t| window(t - 10.0, t)).collect();
    let steady = window(marks[0], end - 1.0);
    let finish = samples
        .iter()
        .filter(|s| s.0 > end - 1.0)
        .map(|s| s.1)
        .max()
        .unwrap_or(0);
    println!(
        "soak: {frames} frames ({seconds} s of 640x480 @ 30 fps): render {render_s:.0} s, transcode {wall:.0} s ({:.1} fps)",
        f64::from(frames) / wall
    );
    for (t, r) in marks.iter().zip(&rss) {
        println!(
            "soak: RSS at {:.0} s of content: {:.1} MiB",
            t,
            *r as f64 / 1024.0
        );
    }
    println!(
        "soak: max RSS from {:.0} s to the end of the content: {:.1} MiB; while finishing: {:.1} MiB; VmHWM {:.1} MiB",
        marks[0],
        steady as f64 / 1024.0,
        finish as f64 / 1024.0,
        hwm as f64 / 1024.0
    );
    println!("soak: frames in {in_frames}, out {out_frames}; duration in {in_duration:.3} s, out {out_duration:.3} s");
    // Flat: after the first mark, at most 10 % (or 16 MiB) more.
    let allowed = rss[0] + (rss[0] / 10).max(16 * 1024);
    assert!(
        steady <= allowed,
        "memory grows with length: {rss:?} kB at {marks:?} s, max {steady} kB"
    );
    // The clip and the output are ~700 MB: keep them only when something failed.
    let _ = std::fs::remove_dir_all(&d);
}
