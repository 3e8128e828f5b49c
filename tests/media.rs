//! Encoder/decoder round trips through the real FFmpeg, checked with ffprobe.

mod common;

use common::*;
use dtm_retarget::config::Config;
use dtm_retarget::media::{open_source, open_writer, Picture, Rational, Timing};

#[test]
fn h264_mp4_round_trip_keeps_count_rate_duration_and_quality() {
    let d = tmpdir("h264");
    let p = d.join("clip.mp4");
    write_clip(&p, 60, 320, 240, 30, false);
    let (frames, rate, duration) = ffprobe(&p);
    assert_eq!(frames, 60);
    assert_eq!(rate, "30/1");
    assert!((duration - 2.0).abs() < 1e-3, "duration {duration}");
    let mut src = open_source(p.to_str().unwrap(), &Config::default().input).unwrap();
    assert_eq!(src.info().frame_rate, Rational::new(30, 1));
    let mut n = 0u32;
    let mut last = None;
    let mut worst = f64::INFINITY;
    while let Some((t, img)) = src.next_frame().unwrap() {
        assert_eq!(t.index, u64::from(n));
        if let Some(l) = last {
            assert!(t.seconds() > l, "timestamps increase");
        }
        last = Some(t.seconds());
        worst = worst.min(psnr(&img, &pattern_frame(n, 320, 240)));
        n += 1;
    }
    assert_eq!(n, 60);
    assert!(worst > 30.0, "PSNR after H.264 {worst:.1} dB");
    println!("H.264 crf 18 worst-frame PSNR: {worst:.1} dB");
}

#[test]
fn ffv1_is_exact() {
    let d = tmpdir("ffv1");
    let p = d.join("clip.mkv");
    write_clip(&p, 20, 161, 97, 25, true);
    let (frames, rate, _) = ffprobe(&p);
    assert_eq!(frames, 20);
    assert_eq!(rate, "25/1");
    let mut src = open_source(p.to_str().unwrap(), &Config::default().input).unwrap();
    let mut n = 0;
    while let Some((_, img)) = src.next_frame().unwrap() {
        assert_eq!(img, pattern_frame(n, 161, 97), "frame {n} differs");
        n += 1;
    }
    assert_eq!(n, 20);
}

#[test]
fn variable_frame_rate_timestamps_are_preserved() {
    let d = tmpdir("vfr");
    let p = d.join("vfr.mkv");
    let mut cfg = Config::default().encoder;
    cfg.mkv_codec = dtm_retarget::media::MkvCodec::Ffv1;
    let tb = Rational::new(1, 1000);
    let pts: Vec<i64> = vec![0, 33, 66, 150, 170, 400, 433];
    let mut w = open_writer(p.to_str().unwrap(), &cfg, Rational::new(30, 1), tb).unwrap();
    for (i, &t) in pts.iter().enumerate() {
        let dur = pts.get(i + 1).map_or(33, |n| n - t);
        let timing = Timing {
            index: i as u64,
            pts: t,
            duration: dur,
            time_base: tb,
        };
        w.write(&timing, Picture::Rgb(&pattern_frame(i as u32, 64, 48)))
            .unwrap();
    }
    w.finish().unwrap();
    let mut src = open_source(p.to_str().unwrap(), &Config::default().input).unwrap();
    let mut got = Vec::new();
    while let Some((t, _)) = src.next_frame().unwrap() {
        got.push((t.seconds() * 1000.0).round() as i64);
    }
    assert_eq!(got, pts);
}

#[test]
fn odd_sizes_are_padded_for_h264() {
    let d = tmpdir("odd");
    let p = d.join("odd.mp4");
    write_clip(&p, 5, 65, 33, 30, false);
    let mut src = open_source(p.to_str().unwrap(), &Config::default().input).unwrap();
    assert_eq!((src.info().width, src.info().height), (66, 34));
    let mut n = 0;
    while src.next_frame().unwrap().is_some() {
        n += 1;
    }
    assert_eq!(n, 5);
}

#[test]
fn png_sequences_in_and_out() {
    let d = tmpdir("png");
    let pat = d.join("seq/%04d.png");
    let mut w = open_writer(
        pat.to_str().unwrap(),
        &Config::default().encoder,
        Rational::new(30, 1),
        Rational::new(1, 30),
    )
    .unwrap();
    for i in 0..7u32 {
        let t = Timing {
            index: u64::from(i),
            pts: i64::from(i),
            duration: 1,
            time_base: Rational::new(1, 30),
        };
        w.write(&t, Picture::Rgb(&pattern_frame(i, 40, 30)))
            .unwrap();
    }
    w.finish().unwrap();
    assert!(d.join("seq/0006.png").exists());
    let mut src = open_source(pat.to_str().unwrap(), &Config::default().input).unwrap();
    assert_eq!(src.info().frames, Some(7));
    let mut n = 0;
    while let Some((t, img)) = src.next_frame().unwrap() {
        assert_eq!(img, pattern_frame(n, 40, 30));
        assert!((t.seconds() - f64::from(n) / 30.0).abs() < 1e-9);
        n += 1;
    }
    assert_eq!(n, 7);
}

/// RGBA pictures whose alpha is not written (the output's path) give their colour,
/// exactly through FFV1, and RGB PNGs without an alpha channel.
#[test]
fn opaque_pictures_are_written_as_their_colour() {
    let d = tmpdir("opaque");
    let frames: Vec<image::RgbaImage> = (0..5u32)
        .map(|i| {
            let rgb = pattern_frame(i, 41, 23);
            image::RgbaImage::from_fn(41, 23, |x, y| {
                let [r, g, b] = rgb.get_pixel(x, y).0;
                image::Rgba([r, g, b, ((x * 13 + y * 7 + i) % 256) as u8])
            })
        })
        .collect();
    let mut cfg = Config::default().encoder;
    cfg.mkv_codec = dtm_retarget::media::MkvCodec::Ffv1;
    let tb = Rational::new(1, 25);
    for path in [d.join("clip.mkv"), d.join("seq/%02d.png")] {
        let mut w = open_writer(path.to_str().unwrap(), &cfg, Rational::new(25, 1), tb).unwrap();
        for (i, f) in frames.iter().enumerate() {
            let t = Timing {
                index: i as u64,
                pts: i as i64,
                duration: 1,
                time_base: tb,
            };
            w.write(&t, Picture::Opaque(f)).unwrap();
        }
        w.finish().unwrap();
        let mut src = open_source(path.to_str().unwrap(), &Config::default().input).unwrap();
        let mut n = 0;
        while let Some((_, img)) = src.next_frame().unwrap() {
            assert_eq!(
                img,
                pattern_frame(n, 41, 23),
                "{}: frame {n}",
                path.display()
            );
            n += 1;
        }
        assert_eq!(n, 5, "{}", path.display());
    }
    let png = image::open(d.join("seq/03.png")).unwrap();
    assert_eq!(png.color(), image::ColorType::Rgb8);
}

/// A PNG of frame 0 of `clip` as the ffmpeg CLI decodes it (autorotate on).
fn ffmpeg_frame0(clip: &std::path::Path, png: &std::path::Path) -> image::RgbImage {
    ffmpeg(&["-i", s(clip), "-frames:v", "1"], png);
    image::open(png).unwrap().to_rgb8()
}

#[test]
fn a_rotation_tag_is_applied_and_outputs_are_upright() {
    let d = tmpdir("media-rotation");
    let plain = d.join("plain.mp4");
    let testsrc = [
        "-f",
        "lavfi",
        "-i",
        "testsrc=size=160x96:rate=30",
        "-t",
        "1",
    ];
    let h264 = ["-c:v", "libx264", "-pix_fmt", "yuv420p", "-crf", "12"];
    ffmpeg(&[&testsrc[..], &h264[..]].concat(), &plain);
    for tag in ["90", "180", "270"] {
        let rotated = d.join(format!("rot{tag}.mp4"));
        let rotate = format!("rotate={tag}");
        ffmpeg(
            &["-i", s(&plain), "-c", "copy", "-metadata:s:v:0", &rotate],
            &rotated,
        );
        // What a player shows.
        let want = ffmpeg_frame0(&rotated, &d.join(format!("want{tag}.png")));
        let out = d.join(format!("overlay{tag}.mkv"));
        let o = analyze(
            &rotated,
            &["--overlay", s(&out), "--set", "encoder.mkv_codec=\"ffv1\""],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        let got = ffmpeg_frame0(&out, &d.join(format!("got{tag}.png")));
        assert_eq!(got.dimensions(), want.dimensions(), "rotate={tag}");
        let p = psnr(&got, &want);
        assert!(
            p > 35.0,
            "rotate={tag}: {p:.1} dB against the upright frame"
        );
        // The output is upright itself: no rotation tag left in it.
        let side = std::process::Command::new("ffprobe")
            .args([
                "-v",
                "error",
                "-show_entries",
                "stream_side_data",
                "-of",
                "compact",
            ])
            .arg(&out)
            .output()
            .unwrap();
        assert!(!String::from_utf8_lossy(&side.stdout).contains("Display Matrix"));
    }
}
