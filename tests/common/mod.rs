//! Helpers shared by the integration tests: synthetic clips and ffprobe.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

use dtm_retarget::config::Config;
use dtm_retarget::media::{open_writer, Picture, Rational, Timing};
use image::RgbImage;

/// A deterministic test frame: a gradient with a square moving one pixel per frame.
pub fn pattern_frame(i: u32, w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        let sq = x >= (10 + i) % w && x < (10 + i) % w + 16 && y >= h / 3 && y < h / 3 + 16;
        if sq {
            image::Rgb([250, 40, 40])
        } else {
            image::Rgb([
                (x * 255 / w.max(1)) as u8,
                (y * 255 / h.max(1)) as u8,
                ((x + y + i) % 256) as u8,
            ])
        }
    })
}

/// Writes `n` pattern frames at `fps` to `path` (codec by extension; `ffv1` for .mkv
/// when `lossless`).
pub fn write_clip(path: &Path, n: u32, w: u32, h: u32, fps: i32, lossless: bool) {
    write_frames(path, fps, lossless, (0..n).map(|i| pattern_frame(i, w, h)));
}

/// Writes `frames` at `fps` to `path`, frame `i` at pts `i` (codec by extension;
/// `ffv1` for .mkv when `lossless`).
pub fn write_frames(path: &Path, fps: i32, lossless: bool, frames: impl Iterator<Item = RgbImage>) {
    let mut cfg = Config::default().encoder;
    if lossless {
        cfg.mkv_codec = dtm_retarget::media::MkvCodec::Ffv1;
    }
    let tb = Rational::new(1, fps);
    let mut wr = open_writer(path.to_str().unwrap(), &cfg, Rational::new(fps, 1), tb).unwrap();
    for (i, img) in frames.enumerate() {
        let t = Timing {
            index: i as u64,
            pts: i as i64,
            duration: 1,
            time_base: tb,
        };
        wr.write(&t, Picture::Rgb(&img)).unwrap();
    }
    wr.finish().unwrap();
}

/// Renders `scene` at 30 fps to `path` (lossless for .mkv).
pub fn write_scene(path: &Path, scene: &dtm_retarget::scene::Scene) {
    write_frames(
        path,
        30,
        true,
        (0..scene.frame_count()).map(|i| scene.render(i).0),
    );
}

/// The renderer's subject still (240×270, alpha = silhouette) at `path`.
pub fn write_subject(path: &Path) {
    use dtm_retarget::scene::{place_standing, subject_still, FigureSpec};
    let spec = FigureSpec::subject();
    let pose = place_standing(&spec, 240, 270, 0.8);
    subject_still(&spec, &pose, 240, 270, 3).save(path).unwrap();
}

/// ffprobe's view of the first video stream: (frames counted by decoding, avg frame
/// rate, duration in seconds of the container).
pub fn ffprobe(path: &Path) -> (u64, String, f64) {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args([
            "-show_entries",
            "stream=nb_read_frames,avg_frame_rate:format=duration",
        ])
        .args(["-of", "default=noprint_wrappers=1"])
        .arg(path)
        .output()
        .expect("ffprobe runs (install ffmpeg)");
    assert!(
        out.status.success(),
        "ffprobe failed on {}: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    let get = |k: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{k}=")))
            .unwrap_or_else(|| panic!("no {k} in {text}"))
            .to_string()
    };
    (
        get("nb_read_frames").parse().unwrap(),
        get("avg_frame_rate"),
        get("duration").parse().unwrap(),
    )
}

/// PSNR of two RGB images, dB.
pub fn psnr(a: &RgbImage, b: &RgbImage) -> f64 {
    assert_eq!(a.dimensions(), b.dimensions());
    let mse: f64 = a
        .as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(&x, &y)| (f64::from(x) - f64::from(y)).powi(2))
        .sum::<f64>()
        / a.as_raw().len() as f64;
    if mse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (255.0f64 * 255.0 / mse).log10()
    }
}

/// A fresh temporary directory for one test.
pub fn tmpdir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("dtm-retarget-tests-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dtm-retarget"))
}

/// Runs the binary with `args`.
pub fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

/// `dtm-retarget transcode --performer clip --subject still --output out <extra> --quiet`.
pub fn transcode(clip: &Path, still: &Path, out: &Path, extra: &[&str]) -> Output {
    let base = [
        "transcode",
        "--performer",
        s(clip),
        "--subject",
        s(still),
        "--output",
        s(out),
    ];
    bin()
        .args(base)
        .args(extra)
        .arg("--quiet")
        .output()
        .expect("the binary runs")
}

/// `dtm-retarget analyze --performer clip <extra> --quiet`.
pub fn analyze(clip: &Path, extra: &[&str]) -> Output {
    bin()
        .args(["analyze", "--performer", s(clip)])
        .args(extra)
        .arg("--quiet")
        .output()
        .expect("the binary runs")
}

/// A path as `&str`.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A process's stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// Runs the ffmpeg CLI quietly, overwriting: `ffmpeg -v error -y ARGS… OUT`.
pub fn ffmpeg(args: &[&str], out: &Path) {
    let ok = Command::new("ffmpeg")
        .args(["-v", "error", "-y"])
        .args(args)
        .arg(out)
        .status()
        .expect("ffmpeg runs");
    assert!(ok.success(), "ffmpeg {args:?} {}", out.display());
}
