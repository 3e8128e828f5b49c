//! The bad-input matrix (README "Bad input"): each case with its documented outcome.
//! Exit codes: 0 ok, 2 bad input or config found before processing, 1 runtime failure;
//! every error one `error: …` line, never a panic. Inputs are generated here (fixed
//! seeds, no network). Cases already covered elsewhere: missing / not-a-video / empty /
//! truncated files, bad output patterns and paths (tests/cli.rs); odd sizes through
//! the H.264 round trip (tests/media.rs); a performer who leaves and comes back, and
//! one who never appears (tests/transcode.rs).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::*;
use dtm_retarget::config::Config;
use dtm_retarget::media::{open_writer, MkvCodec, Picture, Rational, Timing};
use dtm_retarget::pipeline::{load_subject, SubjectError};
use dtm_retarget::scene::{place_standing, subject_still, FigureSpec, Motion, Scene, SceneConfig};
use dtm_retarget::segment::{BackgroundConfig, Segmentation, Segmenter, SilhouetteConfig};
use image::{GrayImage, Luma, Rgb, RgbImage, Rgba, RgbaImage};

fn no_panic(o: &Output) {
    let e = stderr(o);
    assert!(
        !e.contains("panicked") && !e.contains("RUST_BACKTRACE") && !e.contains("internal error"),
        "no panic: {e}"
    );
}

fn ok(o: &Output) -> String {
    no_panic(o);
    assert_eq!(o.status.code(), Some(0), "exit 0; stderr: {}", stderr(o));
    stderr(o)
}

/// Exit code 2, stderr starting with `error: ` and naming `needle`.
fn usage_error(o: &Output, needle: &str) -> String {
    no_panic(o);
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "exit 2; stderr: {e}");
    assert!(e.starts_with("error: "), "one error line: {e}");
    assert!(e.contains(needle), "{needle:?} in {e}");
    e
}

fn ffmpeg(args: &[&str]) {
    let st = Command::new("ffmpeg")
        .args(["-v", "error", "-y"])
        .args(args)
        .status()
        .expect("ffmpeg runs (install ffmpeg)");
    assert!(st.success(), "ffmpeg {args:?}");
}

fn count_files(dir: &Path) -> usize {
    std::fs::read_dir(dir).map_or(0, |r| r.count())
}

/// A subject still with alpha (the built-in subject figure).
fn subject(dir: &Path, w: u32, h: u32) -> PathBuf {
    let spec = FigureSpec::subject();
    let pose = place_standing(&spec, w, h, 0.8);
    let p = dir.join(format!("subject-{w}x{h}.png"));
    subject_still(&spec, &pose, w, h, 3).save(&p).unwrap();
    p
}

/// Renders a scene to a lossless clip.
fn scene_clip(path: &Path, cfg: SceneConfig) -> Scene {
    let scene = Scene::new(cfg);
    let mut enc = Config::default().encoder;
    enc.mkv_codec = MkvCodec::Ffv1;
    let tb = Rational::new(1, 30);
    let mut w = open_writer(s(path), &enc, Rational::new(30, 1), tb).unwrap();
    for i in 0..scene.frame_count() {
        let t = Timing {
            index: u64::from(i),
            pts: i64::from(i),
            duration: 1,
            time_base: tb,
        };
        w.write(&t, Picture::Rgb(&scene.render(i).0)).unwrap();
    }
    w.finish().unwrap();
    scene
}

fn dtm_log(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn probe_size(path: &Path) -> (u32, u32) {
    let o = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-show_entries"])
        .args(["stream=width,height", "-of", "csv=p=0"])
        .arg(path)
        .output()
        .unwrap();
    let t = String::from_utf8_lossy(&o.stdout);
    let mut it = t.trim().split(',').map(|v| v.parse().unwrap());
    (it.next().unwrap(), it.next().unwrap())
}

/// Corrupt packets in the middle of a stream: skipped, counted in one `warning:`
/// line, and everything after them decoded; `transcode` writes the decoded frames.
#[test]
fn corrupt_packets_mid_stream_are_skipped_counted_and_the_rest_decoded() {
    let d = tmpdir("bad-corrupt");
    let clean = d.join("clean.mkv");
    // FFV1 with slice CRCs: a damaged packet is detected, not concealed.
    ffmpeg(&[
        "-f",
        "lavfi",
        "-i",
        "testsrc=size=128x96:rate=30",
        "-frames:v",
        "90",
        "-c:v",
        "ffv1",
        "-level",
        "3",
        "-slicecrc",
        "1",
        s(&clean),
    ]);
    // Where packets 40–43 lie in the file (ffprobe), then damage their middles.
    let o = Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-show_entries",
            "packet=pos,size",
        ])
        .args(["-of", "json"])
        .arg(&clean)
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let mut bytes = std::fs::read(&clean).unwrap();
    for p in &v["packets"].as_array().unwrap()[40..44] {
        let pos: usize = p["pos"].as_str().unwrap().parse().unwrap();
        let size: usize = p["size"].as_str().unwrap().parse().unwrap();
        for b in &mut bytes[pos + size / 3..pos + size * 2 / 3] {
            *b ^= 0x55;
        }
    }
    let bad = d.join("corrupt.mkv");
    std::fs::write(&bad, bytes).unwrap();
    let masks = d.join("m/%05d.png");
    let e = ok(&analyze(&bad, &["--performer-masks", s(&masks)]));
    assert!(
        e.contains("warning: ") && e.contains("skipped 4 undecodable"),
        "{e}"
    );
    assert_eq!(
        count_files(&d.join("m")),
        86,
        "every other frame is decoded"
    );
    // Frames after the damage are there, named by their decoded index.
    assert!(d.join("m/00085.png").exists());
    let out = d.join("out.mkv");
    let still = subject(&d, 120, 135);
    let e = ok(&transcode(&bad, &still, &out, &[]));
    assert!(e.contains("skipped 4"), "{e}");
    assert_eq!(ffprobe(&out).0, 86);
}

/// A resolution change mid-stream: every frame is scaled to the stream's first size,
/// nothing is lost, exit 0.
#[test]
fn a_resolution_change_mid_stream_is_scaled_to_the_first_size() {
    let d = tmpdir("bad-resize");
    let (a, b) = (d.join("a.ts"), d.join("b.ts"));
    ffmpeg(&[
        "-f",
        "lavfi",
        "-i",
        "testsrc=size=128x96:rate=30",
        "-frames:v",
        "30",
        "-c:v",
        "libx264",
        "-pix_fmt",
        "yuv420p",
        s(&a),
    ]);
    ffmpeg(&[
        "-f",
        "lavfi",
        "-i",
        "testsrc=size=160x120:rate=30",
        "-frames:v",
        "30",
        "-c:v",
        "libx264",
        "-pix_fmt",
        "yuv420p",
        "-output_ts_offset",
        "1",
        s(&b),
    ]);
    let mut both = std::fs::read(&a).unwrap();
    both.extend(std::fs::read(&b).unwrap());
    let clip = d.join("both.ts");
    std::fs::write(&clip, both).unwrap();
    let masks = d.join("m/%05d.png");
    let o = analyze(&clip, &["--performer-masks", s(&masks)]);
    ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("the frame size changed to 160×120 at frame 30; 30 frame(s) scaled to the first size 128×96"),
        "{err}"
    );
    assert_eq!(count_files(&d.join("m")), 60);
    for i in [0, 29, 30, 59] {
        let m = image::open(d.join(format!("m/{i:05}.png"))).unwrap();
        assert_eq!((m.width(), m.height()), (128, 96), "frame {i}");
    }
    // The source counts the rescaled frames and knows where the change happened.
    use dtm_retarget::media::{FrameSource, VideoFileSource};
    let mut src = VideoFileSource::open(&clip, &Config::default().input).unwrap();
    let mut n = 0;
    while let Some((_, img)) = src.next_frame().unwrap() {
        assert_eq!(img.dimensions(), (128, 96));
        n += 1;
    }
    assert_eq!(n, 60);
    assert_eq!(src.resized_frames(), (30, Some((30, (160, 120)))));
}

/// 1×1 frames: accepted (no performer can be found); an H.264 output is padded to 2×2.
#[test]
fn one_by_one_frames_work() {
    let d = tmpdir("bad-1x1");
    let clip = d.join("one.mkv");
    write_clip(&clip, 5, 1, 1, 30, true);
    let masks = d.join("m/%05d.png");
    let overlay = d.join("o.mp4");
    ok(&analyze(
        &clip,
        &["--performer-masks", s(&masks), "--overlay", s(&overlay)],
    ));
    assert_eq!(count_files(&d.join("m")), 5);
    let m = image::open(d.join("m/00004.png")).unwrap().to_luma8();
    assert_eq!((m.width(), m.height(), m.get_pixel(0, 0).0[0]), (1, 1, 0));
    assert_eq!(ffprobe(&overlay).0, 5);
    assert_eq!(probe_size(&overlay), (2, 2));
    let still = subject(&d, 60, 68);
    let out = d.join("t/%05d.png");
    let e = ok(&transcode(&clip, &still, &out, &[]));
    assert!(e.contains("warning: no performer"), "{e}");
    assert_eq!(count_files(&d.join("t")), 5);
}

/// 8K frames (7680×4320): accepted and processed at full size.
#[test]
fn eight_k_frames_work() {
    let d = tmpdir("bad-8k");
    let clip = d.join("8k.mkv");
    write_clip(&clip, 3, 7680, 4320, 30, true);
    let masks = d.join("m/%05d.png");
    ok(&analyze(
        &clip,
        &[
            "--performer-masks",
            s(&masks),
            "--set",
            "background.learn_frames=1",
        ],
    ));
    assert_eq!(count_files(&d.join("m")), 3);
    let m = image::open(d.join("m/00002.png")).unwrap();
    assert_eq!((m.width(), m.height()), (7680, 4320));
}

/// Odd widths and heights: H.264 (yuv420p) outputs are padded to even by repeating the
/// last column/row; PNG and FFV1 outputs keep the exact size.
#[test]
fn odd_sizes_are_padded_for_h264_and_kept_elsewhere() {
    let d = tmpdir("bad-odd");
    let clip = d.join("odd.mkv");
    scene_clip(
        &clip,
        SceneConfig {
            width: 161,
            height: 121,
            frames: 40,
            empty_frames: 30,
            ..SceneConfig::small_test()
        },
    );
    let still = subject(&d, 121, 135);
    let out = d.join("out.mp4");
    let lossless = d.join("out.mkv");
    let masks = d.join("sm/%05d.png");
    ok(&transcode(
        &clip,
        &still,
        &out,
        &[
            "--subject-masks",
            s(&masks),
            "--overlay",
            s(&lossless),
            "--set",
            "encoder.mkv_codec=ffv1",
        ],
    ));
    assert_eq!(probe_size(&out), (122, 136));
    assert_eq!(ffprobe(&out).0, 40);
    let m = image::open(d.join("sm/00039.png")).unwrap();
    assert_eq!((m.width(), m.height()), (121, 135));
    assert_eq!(
        probe_size(&lossless),
        (161, 121),
        "FFV1 keeps the exact size"
    );
}

/// Grey (+ mask), grey+alpha, 16-bit and palette PNG subjects are converted; their
/// silhouette is the one of the same picture as 8-bit RGBA.
#[test]
fn grey_16_bit_and_palette_png_subjects_are_converted() {
    let d = tmpdir("bad-subject-formats");
    let (w, h) = (90u32, 110u32);
    let spec = FigureSpec::subject();
    let pose = place_standing(&spec, w, h, 0.8);
    let rgba = subject_still(&spec, &pose, w, h, 5);
    let reference = d.join("rgba8.png");
    rgba.save(&reference).unwrap();
    let cfg = SilhouetteConfig::default();
    let want = load_subject(&reference, None, &cfg)
        .unwrap()
        .silhouette
        .area;
    let alpha = GrayImage::from_fn(w, h, |x, y| Luma([rgba.get_pixel(x, y).0[3]]));
    // Grey without alpha, with a mask beside it.
    let grey = d.join("grey.png");
    image::DynamicImage::ImageRgba8(rgba.clone())
        .to_luma8()
        .save(&grey)
        .unwrap();
    let mask = d.join("mask.png");
    alpha.save(&mask).unwrap();
    assert_eq!(
        load_subject(&grey, Some(&mask), &cfg)
            .unwrap()
            .silhouette
            .area,
        want
    );
    // Grey without alpha and without a mask: no silhouette (exit 2 on the CLI).
    assert!(matches!(
        load_subject(&grey, None, &cfg),
        Err(SubjectError::NoSilhouette(_))
    ));
    // Grey + alpha.
    let la = d.join("grey-alpha.png");
    image::DynamicImage::ImageRgba8(rgba.clone())
        .to_luma_alpha8()
        .save(&la)
        .unwrap();
    assert_eq!(load_subject(&la, None, &cfg).unwrap().silhouette.area, want);
    // 16 bits per channel with alpha, and 16-bit grey + a 16-bit mask.
    let rgba16 = d.join("rgba16.png");
    image::DynamicImage::ImageRgba8(rgba.clone())
        .to_rgba16()
        .save(&rgba16)
        .unwrap();
    assert_eq!(
        load_subject(&rgba16, None, &cfg).unwrap().silhouette.area,
        want
    );
    let grey16 = d.join("grey16.png");
    image::DynamicImage::ImageRgba8(rgba.clone())
        .to_luma16()
        .save(&grey16)
        .unwrap();
    let mask16 = d.join("mask16.png");
    image::DynamicImage::ImageLuma8(alpha)
        .to_luma16()
        .save(&mask16)
        .unwrap();
    assert_eq!(
        load_subject(&grey16, Some(&mask16), &cfg)
            .unwrap()
            .silhouette
            .area,
        want
    );
    // Palette with a transparent entry (tRNS), made by ffmpeg's palette filters.
    let pal = d.join("palette.png");
    ffmpeg(&[
        "-i",
        s(&reference),
        "-filter_complex",
        "split[a][b];[a]palettegen=reserve_transparent=1[p];[b][p]paletteuse=alpha_threshold=128",
        s(&pal),
    ]);
    let head = std::fs::read(&pal).unwrap();
    assert_eq!(head[25], 3, "colour type 3 (palette)");
    assert_eq!(
        load_subject(&pal, None, &cfg).unwrap().silhouette.area,
        want
    );
    // And the palette one end to end.
    let clip = d.join("c.mkv");
    write_clip(&clip, 3, 64, 48, 30, true);
    let out = d.join("o/%05d.png");
    ok(&transcode(&clip, &pal, &out, &[]));
    let o = image::open(d.join("o/00002.png")).unwrap();
    assert_eq!((o.width(), o.height()), (w, h));
}

/// A PNG whose header says `w × h` (the pixel data is junk): enough for the size check.
fn png_header_only(path: &Path, w: u32, h: u32) {
    fn crc(data: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &b in data {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    let mut f = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = b"IHDR".to_vec();
    chunk.extend(w.to_be_bytes());
    chunk.extend(h.to_be_bytes());
    chunk.extend([8, 6, 0, 0, 0]);
    f.extend(13u32.to_be_bytes());
    f.extend(&chunk);
    f.extend(crc(&chunk).to_be_bytes());
    let mut idat = b"IDAT".to_vec();
    idat.extend([0x78, 0x9c, 0, 0, 0]);
    f.extend(5u32.to_be_bytes());
    f.extend(&idat);
    f.extend(crc(&idat).to_be_bytes());
    std::fs::write(path, f).unwrap();
}

/// A huge subject image: refused from its header, before decoding, with exit 2 (the
/// output has the still's size; at most 8192 per side and 8192×4320 pixels); a large
/// one within the limit (4096×2160) is accepted.
#[test]
fn huge_subject_images_are_refused_before_decoding() {
    let d = tmpdir("bad-huge-subject");
    let clip = d.join("c.mkv");
    write_clip(&clip, 3, 64, 48, 30, true);
    for (w, h) in [(30_000u32, 20_000u32), (8193, 100), (8192, 4400)] {
        let p = d.join(format!("huge-{w}x{h}.png"));
        png_header_only(&p, w, h);
        let t = std::time::Instant::now();
        let o = transcode(&clip, &p, &d.join("o.mp4"), &[]);
        let e = usage_error(&o, "scale it down");
        assert!(e.contains(&format!("({w}, {h})")), "{e}");
        assert!(t.elapsed().as_secs() < 20, "refused without decoding");
    }
    let big = d.join("big.png");
    let (w, h) = (4096u32, 2160u32);
    RgbaImage::from_fn(w, h, |x, y| {
        let inside = (x as i64 - 2048).pow(2) * 4 + (y as i64 - 1080).pow(2) < 900 * 900;
        Rgba([
            (x / 16) as u8,
            (y / 9) as u8,
            90,
            if inside { 255 } else { 0 },
        ])
    })
    .save(&big)
    .unwrap();
    let s = load_subject(&big, None, &SilhouetteConfig::default()).unwrap();
    assert_eq!(s.image.dimensions(), (w, h));
    assert!(s.silhouette.area > 1_000_000);
}

/// A performer who walks into the frame's border (and partly out of it): tracked while
/// touching it, no vertex outside the frame, every frame written, exit 0.
#[test]
fn a_performer_touching_the_frame_border_is_tracked() {
    let d = tmpdir("bad-border");
    let clip = d.join("c.mkv");
    let cfg = SceneConfig {
        frames: 110,
        empty_frames: 30,
        still_frames: None,
        motion: Motion::Translate {
            dx_px_per_s: 90.0,
            dy_px_per_s: 0.0,
        },
        ..SceneConfig::small_test()
    };
    let scene = scene_clip(&clip, cfg.clone());
    let still = subject(&d, 160, 180);
    let log = d.join("dtm.jsonl");
    let out = d.join("o.mkv");
    ok(&transcode(&clip, &still, &out, &["--dtm-log", s(&log)]));
    assert_eq!(ffprobe(&out).0, 110);
    let lines = dtm_log(&log);
    let mut touching = 0;
    for (i, l) in lines.iter().enumerate() {
        let truth = scene.render(i as u32).1.mask;
        let at_border = (0..cfg.height).any(|y| truth.get_pixel(cfg.width - 1, y).0[0] > 0);
        if !at_border {
            continue;
        }
        touching += 1;
        assert_ne!(l["state"], "searching", "frame {i}");
        for v in l["vertices"].as_array().unwrap() {
            let (x, y) = (v["x"].as_f64().unwrap(), v["y"].as_f64().unwrap());
            assert!(
                x >= -1.0 && x <= f64::from(cfg.width) && y >= -1.0 && y <= f64::from(cfg.height),
                "frame {i}: {v}"
            );
        }
    }
    assert!(
        touching >= 10,
        "the performer reaches the border ({touching} frames)"
    );
}

/// A textured background with noise, and blobs of colour (people) on it.
fn people_frame(i: u32, people: &[(f64, f64, f64, f64)], w: u32, h: u32) -> RgbImage {
    let mut rng = dtm_retarget::scene::rng::SplitMix64::new(u64::from(i) * 7919 + 1);
    RgbImage::from_fn(w, h, |x, y| {
        let n = (rng.next_f64() * 6.0) as i32 - 3;
        let inside = people.iter().any(|&(cx, cy, rx, ry)| {
            let (u, v) = ((f64::from(x) - cx) / rx, (f64::from(y) - cy) / ry);
            u * u + v * v <= 1.0
        });
        let base = if inside {
            [200, 60, 40]
        } else {
            [
                ((x * 7 + y * 3) % 120 + 60) as i32,
                ((x ^ y) % 90 + 80) as i32,
                110,
            ]
        };
        Rgb(base.map(|c| (c + n).clamp(0, 255) as u8))
    })
}

/// Two people in view: the larger silhouette is the performer; the other is ignored
/// (not in the mask, no error).
#[test]
fn two_people_in_view_the_larger_is_the_performer() {
    let d = tmpdir("bad-two");
    let clip = d.join("two.mkv");
    let (w, h) = (160u32, 120u32);
    let mut enc = Config::default().encoder;
    enc.mkv_codec = MkvCodec::Ffv1;
    let tb = Rational::new(1, 30);
    let mut wr = open_writer(s(&clip), &enc, Rational::new(30, 1), tb).unwrap();
    for i in 0..60u32 {
        let people: Vec<(f64, f64, f64, f64)> = if i < 35 {
            vec![]
        } else {
            vec![
                (50.0 + f64::from(i - 35) * 0.5, 60.0, 16.0, 40.0),
                (125.0, 70.0, 9.0, 24.0),
            ]
        };
        let t = Timing {
            index: u64::from(i),
            pts: i64::from(i),
            duration: 1,
            time_base: tb,
        };
        wr.write(&t, Picture::Rgb(&people_frame(i, &people, w, h)))
            .unwrap();
    }
    wr.finish().unwrap();
    let masks = d.join("m/%05d.png");
    ok(&analyze(&clip, &["--performer-masks", s(&masks)]));
    for i in 40..60u32 {
        let m = image::open(d.join(format!("m/{i:05}.png")))
            .unwrap()
            .to_luma8();
        let cx = 50 + (i - 35) / 2;
        assert_eq!(
            m.get_pixel(cx, 60).0[0],
            255,
            "frame {i}: the larger person is the performer"
        );
        assert_eq!(m.get_pixel(125, 70).0[0], 0, "frame {i}: the other is not");
    }
}

/// A shaking camera (global motion): the segmenter flags the frames on which most of
/// the picture changed at once (`Segmentation::global_change`), and not the steady
/// ones — an exposure step included.
#[test]
fn a_shaking_camera_is_flagged_as_global_motion() {
    let cfg = SceneConfig {
        frames: 100,
        exposure_step: Some((45, 1.08)),
        still_frames: None,
        ..SceneConfig::small_test()
    };
    let scene = Scene::new(cfg.clone());
    let bg = BackgroundConfig::default();
    let mut seg = Segmenter::new(&bg, &SilhouetteConfig::default(), cfg.width, cfg.height);
    let mut out = Segmentation::default();
    let mut rng = dtm_retarget::scene::rng::SplitMix64::new(99);
    let (mut steady_flagged, mut shaken_flagged, mut shaken) = (0, 0, 0);
    for i in 0..cfg.frames {
        let img = scene.render(i).0;
        let shake = (70..90).contains(&i);
        let frame = if shake {
            let dx = (rng.next_f64() * 17.0) as i64 - 8;
            let dy = (rng.next_f64() * 17.0) as i64 - 8;
            let dx = if dx.abs() < 3 { 5 } else { dx };
            RgbImage::from_fn(cfg.width, cfg.height, |x, y| {
                let sx = (i64::from(x) + dx).clamp(0, i64::from(cfg.width) - 1) as u32;
                let sy = (i64::from(y) + dy).clamp(0, i64::from(cfg.height) - 1) as u32;
                *img.get_pixel(sx, sy)
            })
        } else {
            img
        };
        seg.process_into(&frame, &mut out);
        if out.learning {
            assert!(!out.global_change);
            continue;
        }
        if shake {
            shaken += 1;
            shaken_flagged += usize::from(out.global_change);
        } else if i < 70 {
            steady_flagged += usize::from(out.global_change);
        }
    }
    assert_eq!(
        steady_flagged, 0,
        "no false alarm on a steady camera (exposure step included)"
    );
    assert!(
        shaken_flagged * 10 >= shaken * 8,
        "{shaken_flagged} of {shaken} shaken frames flagged"
    );
}

/// A config file in which every key is wrong: every problem is reported at once (one
/// `error:` line with the count, then one indented line per problem), exit 2.
#[test]
fn a_config_where_every_key_is_wrong_reports_every_error_at_once() {
    let d = tmpdir("bad-config");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let defaults: toml::Table = std::fs::read_to_string(root.join("config/default.toml"))
        .unwrap()
        .parse()
        .unwrap();
    let mut bad = toml::Table::new();
    let mut keys = Vec::new();
    for (section, v) in &defaults {
        let toml::Value::Table(t) = v else { continue };
        let mut sec = toml::Table::new();
        for (k, v) in t {
            // The wrong type for every key.
            let wrong = match v {
                toml::Value::String(_) => toml::Value::Integer(12345),
                toml::Value::Table(_) => toml::Value::Boolean(true),
                _ => toml::Value::String("wrong".into()),
            };
            sec.insert(k.clone(), wrong);
            keys.push(format!("{section}.{k}"));
        }
        sec.insert("no_such_key".into(), toml::Value::Integer(1));
        keys.push(format!("{section}.no_such_key"));
        bad.insert(section.clone(), toml::Value::Table(sec));
    }
    bad.insert("no_such_section".into(), toml::Value::Integer(1));
    keys.push("no_such_section".into());
    let file = d.join("all-wrong.toml");
    std::fs::write(&file, toml::to_string(&bad).unwrap()).unwrap();
    for o in [
        run(&["validate", s(&file)]),
        run(&["config", "--config", s(&file)]),
    ] {
        let e = usage_error(&o, &format!("{} configuration problem(s)", keys.len()));
        for k in &keys {
            assert!(e.contains(&format!(" {k} = ")), "{k} missing in {e}");
        }
    }
    // Right types, wrong values: each named with its range or allowed values.
    let o = run(&[
        "config",
        "--set",
        "links.capacity_frames=-1",
        "--set",
        "links.policy=sometimes",
        "--set",
        "encoder.crf=99",
        "--set",
        "warp.method=bogus",
        "--set",
        "background.learn_frames=-5",
    ]);
    let e = usage_error(&o, "5 configuration problem(s)");
    for k in [
        "links.capacity_frames",
        "links.policy",
        "encoder.crf",
        "warp.method",
        "background.learn_frames",
    ] {
        assert!(e.contains(k), "{k} in {e}");
    }
}
