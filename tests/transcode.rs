//! `transcode`: frame count and timestamps, the subject's errors, a performer who never
//! appears, one who leaves and comes back.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use dtm_retarget::scene::{Motion, Scene, SceneConfig};
use image::{GrayImage, Luma, Rgba, RgbaImage};

/// Renders a performer clip (lossless) and writes a subject still with alpha.
fn inputs(dir: &Path, cfg: SceneConfig) -> (PathBuf, PathBuf) {
    let scene = Scene::new(cfg);
    let clip = dir.join("performer.mkv");
    write_scene(&clip, &scene);
    let still = dir.join("subject.png");
    write_subject(&still);
    (clip, still)
}

fn small(frames: u32, motion: Motion) -> SceneConfig {
    SceneConfig {
        frames,
        motion,
        ..SceneConfig::small_test()
    }
}

#[test]
fn output_has_the_inputs_frames_and_timestamps() {
    let d = tmpdir("tc-frames");
    let (clip, still) = inputs(&d, small(45, Motion::Wave));
    let out = d.join("out.mp4");
    let log = d.join("dtm.jsonl");
    let masks = d.join("sm/%05d.png");
    let o = transcode(
        &clip,
        &still,
        &out,
        &["--dtm-log", s(&log), "--subject-masks", s(&masks)],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (frames, rate, duration) = ffprobe(&out);
    let (in_frames, in_rate, in_duration) = ffprobe(&clip);
    assert_eq!(frames, in_frames);
    assert_eq!(frames, 45);
    assert_eq!(rate, in_rate);
    assert!(
        (duration - in_duration).abs() < 1e-3,
        "{duration} vs {in_duration}"
    );
    // Output frames have the still's size.
    let m = image::open(d.join("sm/00044.png")).unwrap();
    assert_eq!((m.width(), m.height()), (240, 270));
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&log)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 45);
    assert!(lines.iter().all(|l| l.get("subject_vertices").is_some()));
    let tracked: Vec<&serde_json::Value> =
        lines.iter().filter(|l| l["state"] == "tracking").collect();
    assert!(!tracked.is_empty());
    assert!(tracked
        .iter()
        .any(|l| !l["subject_vertices"].as_array().unwrap().is_empty()));
    let pts: Vec<f64> = lines.iter().map(|l| l["pts"].as_f64().unwrap()).collect();
    assert!(pts.windows(2).all(|w| w[1] > w[0]), "monotonic timestamps");
}

fn expect_subject_error(dir: &Path, clip: &Path, args: &[&str], needle: &str) {
    let out = dir.join("x.mp4");
    let o = bin()
        .args([
            "transcode",
            "--performer",
            s(clip),
            "--output",
            s(&out),
            "--quiet",
        ])
        .args(args)
        .output()
        .unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.starts_with("error: ") && e.contains(needle),
        "{needle:?} in {e}"
    );
    assert!(!e.contains("panicked"));
}

#[test]
fn unusable_subjects_are_usage_errors() {
    let d = tmpdir("tc-subject");
    let clip = d.join("c.mkv");
    write_clip(&clip, 3, 64, 48, 30, true);
    // No alpha, no mask.
    let plain = d.join("plain.png");
    image::RgbImage::from_pixel(40, 40, image::Rgb([9, 9, 9]))
        .save(&plain)
        .unwrap();
    expect_subject_error(&d, &clip, &["--subject", s(&plain)], "no silhouette");
    // Empty mask.
    let empty = d.join("empty.png");
    GrayImage::new(40, 40).save(&empty).unwrap();
    expect_subject_error(
        &d,
        &clip,
        &["--subject", s(&plain), "--subject-mask", s(&empty)],
        "empty",
    );
    // A mask of another size.
    let other = d.join("other.png");
    GrayImage::from_pixel(41, 40, Luma([255]))
        .save(&other)
        .unwrap();
    expect_subject_error(
        &d,
        &clip,
        &["--subject", s(&plain), "--subject-mask", s(&other)],
        "41, 40",
    );
    // Two disjoint blobs in the alpha.
    let two = d.join("two.png");
    RgbaImage::from_fn(60, 40, |x, y| {
        let inside = (5..20).contains(&x) && (5..35).contains(&y)
            || (35..55).contains(&x) && (5..35).contains(&y);
        Rgba([200, 100, 50, if inside { 255 } else { 0 }])
    })
    .save(&two)
    .unwrap();
    expect_subject_error(&d, &clip, &["--subject", s(&two)], "separate parts");
    // Not an image at all.
    let junk = d.join("junk.png");
    std::fs::write(&junk, "not a png").unwrap();
    expect_subject_error(
        &d,
        &clip,
        &["--subject", s(&junk)],
        "cannot read the subject image",
    );
}

#[test]
fn a_performer_who_never_appears_gives_the_still_and_a_warning() {
    let d = tmpdir("tc-absent");
    let (clip, still) = inputs(
        &d,
        SceneConfig {
            empty_frames: 1000,
            ..small(20, Motion::Wave)
        },
    );
    let pat = d.join("out/%05d.png");
    let o = transcode(&clip, &still, &pat, &[]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(e.contains("warning: no performer"), "{e}");
    let want = image::open(&still).unwrap().to_rgb8();
    for i in [0, 10, 19] {
        let got = image::open(d.join(format!("out/{i:05}.png")))
            .unwrap()
            .to_rgb8();
        assert_eq!(got, want, "frame {i} is the still");
    }
}

#[test]
fn a_performer_who_leaves_and_comes_back() {
    let d = tmpdir("tc-leave");
    // The background model learns the empty room for its first 30 frames.
    let cfg = SceneConfig {
        empty_frames: 35,
        still_frames: None,
        absent_frames: Some((60, 72)),
        ..small(100, Motion::Wave)
    };
    let (clip, still) = inputs(&d, cfg);
    let log = d.join("dtm.jsonl");
    let out = d.join("o.mkv");
    let o = bin()
        .args([
            "transcode",
            "--performer",
            s(&clip),
            "--subject",
            s(&still),
            "--output",
            s(&out),
        ])
        .args(["--dtm-log", s(&log), "--quiet"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let states: Vec<String> = std::fs::read_to_string(&log)
        .unwrap()
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["state"]
                .as_str()
                .unwrap()
                .to_string()
        })
        .collect();
    assert_eq!(states.len(), 100);
    assert!(states[..35].iter().all(|s| s == "searching"), "{states:?}");
    assert!(states[45..60].iter().all(|s| s == "tracking"), "{states:?}");
    assert!(states[62..70].iter().all(|s| s == "lost"), "{states:?}");
    assert!(states[85..].iter().all(|s| s == "tracking"), "{states:?}");
    assert_eq!(ffprobe(&out).0, 100);
}

/// Fraction of `mask`'s pixels that are set.
fn coverage(path: &Path) -> u64 {
    image::open(path)
        .unwrap()
        .into_luma8()
        .pixels()
        .filter(|p| p.0[0] > 127)
        .count() as u64
}

#[test]
fn a_small_performer_walking_keeps_a_tall_subject_in_the_picture() {
    let d = tmpdir("tc-keep");
    // A performer 35 % of the frame tall walks 100 px; the still's subject is about
    // 2.6 times taller, so the scaled walk (≈ 260 px) would carry it out of the
    // 240 px wide still.
    let cfg = SceneConfig {
        frames: 110,
        height_fraction: 0.35,
        still_frames: None,
        settle_frames: 20,
        motion: Motion::Translate {
            dx_px_per_s: 40.0,
            dy_px_per_s: 0.0,
        },
        ..SceneConfig::small_test()
    };
    let (clip, still) = inputs(&d, cfg);
    let still_area = image::open(&still)
        .unwrap()
        .into_rgba8()
        .pixels()
        .filter(|p| p.0[3] > 127)
        .count() as u64;
    let run = |name: &str, extra: &[&str]| -> (Vec<u64>, String, PathBuf) {
        let masks = d.join(format!("{name}/%05d.png"));
        let log = d.join(format!("{name}.jsonl"));
        let mut args = vec!["--subject-masks", s(&masks), "--dtm-log", s(&log)];
        args.extend_from_slice(extra);
        let o = transcode(&clip, &still, &d.join(format!("{name}.mp4")), &args);
        assert!(o.status.success(), "{}", stderr(&o));
        let areas = (80..110)
            .map(|i| coverage(&d.join(format!("{name}/{i:05}.png"))))
            .collect();
        (areas, stderr(&o), log)
    };
    let (kept, err, _) = run("kept", &[]);
    assert!(
        kept.iter().all(|&a| a * 2 >= still_area),
        "subject areas {kept:?} of {still_area}"
    );
    assert_eq!(err.matches("held inside it").count(), 1, "{err}");
    // The same run without the limit loses the subject: the test can fail.
    let (free, _, _) = run("free", &["--set", "retarget.keep_in_frame=false"]);
    assert!(
        free.iter().any(|&a| a * 2 < still_area),
        "subject areas {free:?} of {still_area}"
    );
}

/// An RGBA still 60×40 whose alpha is set where `inside(x, y)`.
fn still_with(path: &Path, inside: impl Fn(u32, u32) -> bool) {
    RgbaImage::from_fn(60, 40, |x, y| {
        Rgba([200, 100, 50, if inside(x, y) { 255 } else { 0 }])
    })
    .save(path)
    .unwrap();
}

#[test]
fn subject_masks_with_extra_parts_inverted_masks_and_other_sized_backgrounds() {
    let d = tmpdir("tc-subject-parts");
    let clip = d.join("c.mkv");
    write_clip(&clip, 3, 64, 48, 30, true);
    // Two large parts: refused, both sizes and positions named.
    let two = d.join("two.png");
    still_with(&two, |x, y| {
        (5..20).contains(&x) && (5..35).contains(&y)
            || (35..50).contains(&x) && (5..30).contains(&y)
    });
    expect_subject_error(
        &d,
        &clip,
        &["--subject", s(&two)],
        "450 px at x 5–19, y 5–34",
    );
    expect_subject_error(
        &d,
        &clip,
        &["--subject", s(&two)],
        "375 px at x 35–49, y 5–29",
    );
    // A large part and a small one: the largest is kept, with a warning naming both.
    let extra = d.join("extra.png");
    still_with(&extra, |x, y| {
        (5..20).contains(&x) && (5..35).contains(&y)
            || (40..46).contains(&x) && (5..11).contains(&y)
    });
    let o = transcode(&clip, &extra, &d.join("extra.mp4"), &[]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("keeping the largest (450 px")
            && e.contains("dropping 36 px at x 40–45, y 5–10"),
        "{e}"
    );
    // An inverted mask (white = background): refused with a hint.
    let inv = d.join("inverted.png");
    still_with(&inv, |x, y| {
        !((20..40).contains(&x) && (8..38).contains(&y))
    });
    expect_subject_error(&d, &clip, &["--subject", s(&inv)], "looks inverted");
    // A background of another size is scaled to cover the still, with a warning.
    let good = d.join("good.png");
    still_with(&good, |x, y| (20..40).contains(&x) && (8..38).contains(&y));
    let bg = d.join("bg.png");
    image::RgbImage::from_pixel(30, 10, image::Rgb([0, 90, 0]))
        .save(&bg)
        .unwrap();
    let o = transcode(&clip, &good, &d.join("bg.mp4"), &["--background", s(&bg)]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(e.contains("scaled to cover the still"), "{e}");
}

/// `(codec_type, duration)` of each stream of `path`, by ffprobe.
fn streams(path: &Path) -> Vec<(String, f64)> {
    let o = std::process::Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-show_entries",
            "stream=codec_type,duration",
            "-of",
            "csv=p=0",
        ])
        .arg(path)
        .output()
        .unwrap();
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter_map(|l| {
            let (t, d) = l.split_once(',')?;
            Some((t.to_string(), d.parse().unwrap_or(f64::NAN)))
        })
        .collect()
}

/// A 2-second 160×120 H.264 clip with a 440 Hz tone at `rate` Hz, encoded by `audio`.
fn clip_with_sound(clip: &Path, rate: u32, audio: &[&str]) {
    let tone = format!("sine=frequency=440:sample_rate={rate}");
    let mut args = vec!["-f", "lavfi", "-i", "testsrc=size=160x120:rate=30"];
    args.extend(["-f", "lavfi", "-i", &tone, "-t", "2"]);
    args.extend(["-c:v", "libx264", "-pix_fmt", "yuv420p"]);
    args.extend(audio);
    args.push("-shortest");
    ffmpeg(&args, clip);
}

#[test]
fn the_performers_audio_is_carried_into_the_output_in_sync() {
    let d = tmpdir("tc-audio");
    let clip = d.join("with-sound.mp4");
    clip_with_sound(&clip, 44100, &["-c:a", "aac"]);
    let still = d.join("still.png");
    write_subject(&still);
    let input = streams(&clip);
    let audio_in = input
        .iter()
        .find(|s| s.0 == "audio")
        .expect("an audio stream")
        .1;
    for out in ["out.mp4", "out.mkv"] {
        let o = transcode(&clip, &still, &d.join(out), &[]);
        assert!(o.status.success(), "{}", stderr(&o));
        let s = streams(&d.join(out));
        assert_eq!(
            s.iter().filter(|s| s.0 == "audio").count(),
            1,
            "{out}: {s:?}"
        );
        assert_eq!(ffprobe(&d.join(out)).0, 60, "{out}: every frame");
        if out.ends_with(".mp4") {
            let a = s.iter().find(|s| s.0 == "audio").unwrap().1;
            let v = s.iter().find(|s| s.0 == "video").unwrap().1;
            assert!(
                (a - audio_in).abs() < 0.03,
                "audio {a} s, input {audio_in} s"
            );
            assert!((v - 2.0).abs() < 0.02, "video {v} s");
        }
    }
    let o = transcode(&clip, &still, &d.join("silent.mp4"), &["--no-audio"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = streams(&d.join("silent.mp4"));
    assert!(s.iter().all(|s| s.0 == "video"), "{s:?}");
}

#[test]
fn audio_the_output_cannot_hold_is_re_encoded_to_aac() {
    let d = tmpdir("tc-audio-aac");
    let clip = d.join("pcm.mov");
    clip_with_sound(&clip, 48000, &["-c:a", "pcm_s16le", "-ac", "2"]);
    let still = d.join("still.png");
    write_subject(&still);
    let out = d.join("out.mp4");
    let o = transcode(&clip, &still, &out, &[]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(!e.contains("no audio"), "{e}");
    let probe = std::process::Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-select_streams",
            "a",
            "-show_entries",
            "stream=codec_name,channels,sample_rate,duration",
            "-of",
            "csv=p=0",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let line = String::from_utf8_lossy(&probe.stdout).trim().to_string();
    let f: Vec<&str> = line.split(',').collect();
    assert_eq!(f[..3], ["aac", "48000", "2"], "{line}");
    let dur: f64 = f[3].parse().unwrap();
    assert!((dur - 2.0).abs() < 0.03, "audio {dur} s: {line}");
    assert_eq!(ffprobe(&out).0, 60, "every frame");
}
