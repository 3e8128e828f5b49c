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
    // Outputs are staged beside their target and renamed when the run ends
    // (src/media/staged.rs), so while it runs the log grows under its staged name.
    let staged_log = d.join(format!(".dtm.jsonl.{pid}.partial.jsonl"));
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
            samples.push((lines.poll(&staged_log) as f64 / 30.0, rss));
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
    // Memory. RSS swings by ±10 MiB from second to second with how full the links and
    // the encoder's lookahead are (up to ~30 frames of 1–2 MB in flight), so single
    // samples say little. Printed: the largest sample in the 10 s of content before 1, 5
    // and 10 minutes (or 10 %, 50 %, 100 %). Asserted: (1) the largest sample after the
    // warm-up window (30–150 s of content, or 5–25 %) exceeds the largest sample inside
    // it by at most 10 % (or 16 MiB): a leak of more than ~1.2 KB per frame fails. The
    // least-squares trend after the warm-up is printed, not asserted (on a 2-minute run
    // the slow swings extrapolate to ±50 MiB per 10 minutes).
    // The end of the run (encoder drain, the MP4's faststart pass) is reported apart.
    let end = f64::from(seconds);
    let window = |lo: f64, hi: f64| {
        samples
            .iter()
            .filter(|s| s.0 > lo && s.0 <= hi)
            .map(|s| s.1)
            .max()
            .unwrap_or(0)
    };
    let (marks, warm): (Vec<f64>, (f64, f64)) = if seconds >= 600 {
        (vec![60.0, 300.0, end - 1.0], (30.0, 150.0))
    } else {
        (
            vec![0.1 * end, 0.5 * end, end - 1.0],
            (0.05 * end, 0.25 * end),
        )
    };
    let rss: Vec<u64> = marks.iter().map(|&t| window(t - 10.0, t)).collect();
    let baseline = window(warm.0, warm.1);
    let steady = window(warm.1, end - 1.0);
    let finish = samples
        .iter()
        .filter(|s| s.0 > end - 1.0)
        .map(|s| s.1)
        .max()
        .unwrap_or(0);
    // Trend: least-squares slope of RSS (kB) over content seconds after the warm-up.
    let after: Vec<(f64, f64)> = samples
        .iter()
        .filter(|s| s.0 > warm.0 && s.0 <= end - 1.0)
        .map(|s| (s.0, s.1 as f64))
        .collect();
    let n = after.len() as f64;
    let (mx, my) = (
        after.iter().map(|p| p.0).sum::<f64>() / n,
        after.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = after.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = after.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let slope_kb_per_s = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    let trend_mib_per_10min = slope_kb_per_s * 600.0 / 1024.0;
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
        "soak: max RSS {:.0}–{:.0} s of content: {:.1} MiB; after: {:.1} MiB; trend {:+.1} MiB per 10 min ({} samples); while finishing: {:.1} MiB; VmHWM {:.1} MiB",
        warm.0,
        warm.1,
        baseline as f64 / 1024.0,
        steady as f64 / 1024.0,
        trend_mib_per_10min,
        after.len(),
        finish as f64 / 1024.0,
        hwm as f64 / 1024.0
    );
    println!("soak: frames in {in_frames}, out {out_frames}; duration in {in_duration:.3} s, out {out_duration:.3} s");
    let allowed = baseline + (baseline / 10).max(16 * 1024);
    assert!(
        baseline > 0 && steady <= allowed,
        "memory grows with length: max {steady} kB after {:.0} s of content vs {baseline} kB before (marks {rss:?} kB at {marks:?} s)",
        warm.1
    );
    // The clip and the output are ~700 MB: keep them only when something failed.
    let _ = std::fs::remove_dir_all(&d);
}
