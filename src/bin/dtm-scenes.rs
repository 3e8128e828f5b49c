//! `dtm-scenes`: a helper for the comparison and soak scripts. Renders the built-in
//! ground-truth scenes to files and times this project's library calls on them, in
//! the same process, on one core (the library is single-threaded).
//!
//! ```text
//! dtm-scenes list
//! dtm-scenes render  --clip NAME --output FILE|PATTERN [--truth PATTERN] [--frames N]
//! dtm-scenes time-background --clip NAME [--frames N]     # one JSON line
//! dtm-scenes time-warp [--reps N] [--points FILE.json]    # one JSON line
//! dtm-scenes eval [--split dev|test|all] [--json FILE] [--sheets DIR] [--size WxH]
//!                 [--scenes a,b] [--photos DIR] [--config FILE]… [--set K=V]…
//! ```
//!
//! `eval` runs the real `transcode` pipeline on each scene of the zoo
//! (`dtm_retarget::scene::zoo`) and prints one row per scene plus mean and worst.
//!
//! Clips (`list`) are [`SceneConfig`]s with fixed seeds; the frames a script reads
//! back from a lossless (`.mkv`, FFV1) file are bit-identical to the ones rendered
//! here in memory.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use dtm_retarget::scene::{Motion, Scene, SceneConfig};
use dtm_retarget::segment::{BackgroundConfig, Segmentation, Segmenter, SilhouetteConfig};
use dtm_retarget::warp::{WarpConfig, Warper};
use image::{GrayImage, Rgba, RgbaImage};

#[derive(Parser)]
#[command(
    name = "dtm-scenes",
    about = "Render ground-truth scenes; time the library on them"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// List the clip names.
    List,
    /// Render a clip to a video file (.mkv = lossless FFV1, .mp4 = H.264) or a PNG
    /// pattern, and optionally its ground-truth masks (8-bit PNG, 255 = performer).
    Render {
        #[arg(long)]
        clip: String,
        #[arg(long)]
        output: String,
        #[arg(long)]
        truth: Option<String>,
        /// Override the clip's length (the motion is periodic; drift spans the clip).
        #[arg(long)]
        frames: Option<u32>,
    },
    /// Run the background model + silhouette extraction over a clip; print the mean
    /// time per frame and the F-measures against the ground truth as one JSON line.
    TimeBackground {
        #[arg(long)]
        clip: String,
        #[arg(long)]
        frames: Option<u32>,
    },
    /// Run the transcode pipeline on the scene zoo and score it against the truth:
    /// matte IoU and low-pass PSNR over the motion frames, jitter while holding still.
    Eval(EvalOpts),
    /// Time the warp (fit + grid + sampling) of a 640×480 still with 60 control
    /// points; write the points to `--points` for a peer to use the same ones.
    TimeWarp {
        #[arg(long, default_value_t = 200)]
        reps: u32,
        #[arg(long)]
        points: Option<PathBuf>,
    },
}

/// The named clips: 640×480, 30 fps, noise σ 3, ±5 % drift, cast shadow.
fn clip(name: &str) -> Result<SceneConfig> {
    let base = SceneConfig {
        still_frames: None,
        absent_frames: None,
        exposure_step: None,
        ..SceneConfig::demo()
    };
    Ok(match name {
        // The demo clip as `dtm-retarget demo` renders it.
        "demo" => SceneConfig::demo(),
        "dance" => SceneConfig {
            frames: 240,
            ..base
        },
        "wave" => SceneConfig {
            frames: 240,
            motion: Motion::Wave,
            seed: 11,
            ..base
        },
        // Stands motionless for 4 s after 1 s of dancing: plain MOG2 absorbs them.
        "still" => SceneConfig {
            frames: 240,
            still_frames: Some((60, 180)),
            seed: 12,
            ..base
        },
        // An auto-exposure jump of +8 % at frame 120.
        "exposure" => SceneConfig {
            frames: 240,
            motion: Motion::ElbowBend,
            exposure_step: Some((120, 1.08)),
            seed: 13,
            ..base
        },
        // The soak clip: dancing, leaving for 2 s every so often is not modelled
        // (absent_frames is one interval); 10 minutes by default.
        "soak" => SceneConfig {
            frames: 18_000,
            still_frames: Some((3000, 3090)),
            absent_frames: Some((9000, 9060)),
            ..base
        },
        _ => bail!("unknown clip `{name}` (try `dtm-scenes list`)"),
    })
}

const CLIPS: [&str; 6] = ["demo", "dance", "wave", "still", "exposure", "soak"];

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

fn run() -> Result<()> {
    match Cli::parse().cmd {
        Cmd::List => {
            for c in CLIPS {
                let s = clip(c)?;
                println!(
                    "{c}\t{}x{}\t{} frames\t{:?}",
                    s.width, s.height, s.frames, s.motion
                );
            }
            Ok(())
        }
        Cmd::Render {
            clip: name,
            output,
            truth,
            frames,
        } => render(&name, &output, truth.as_deref(), frames),
        Cmd::TimeBackground { clip: name, frames } => time_background(&name, frames),
        Cmd::TimeWarp { reps, points } => time_warp(reps, points),
        Cmd::Eval(opts) => eval(&opts),
    }
}

#[derive(clap::Args)]
struct EvalOpts {
    /// Which half: dev (tune on it), test (report on it) or all.
    #[arg(long, default_value = "all")]
    split: String,
    /// Write every score and the summary as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write a contact sheet per scene (performer | result | truth at five frames, PNG).
    #[arg(long)]
    sheets: Option<PathBuf>,
    /// Frame and still size.
    #[arg(long, default_value = "480x360")]
    size: String,
    /// Only these scenes (comma-separated names).
    #[arg(long)]
    scenes: Option<String>,
    /// The folder with the zoo's photographs (default: target/test-data/photos).
    #[arg(long)]
    photos: Option<PathBuf>,
    /// Keep each scene's files (performer.mkv, still.png) in this folder
    /// (default: a temporary folder, removed at the end).
    #[arg(long)]
    work: Option<PathBuf>,
    /// Config files, as for dtm-retarget (later wins).
    #[arg(long)]
    config: Vec<PathBuf>,
    /// Config overrides `section.key=value`.
    #[arg(long)]
    set: Vec<String>,
}

fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once('x')
        .with_context(|| format!("--size {s}: expected WIDTHxHEIGHT, e.g. 480x360"))?;
    let w: u32 = w
        .parse()
        .with_context(|| format!("--size {s}: bad width"))?;
    let h: u32 = h
        .parse()
        .with_context(|| format!("--size {s}: bad height"))?;
    if !(64..=4096).contains(&w) || !(48..=4096).contains(&h) {
        bail!("--size {s}: expected a width in [64, 4096] and a height in [48, 4096]");
    }
    Ok((w, h))
}

fn eval(o: &EvalOpts) -> Result<()> {
    use dtm_retarget::pipeline::evaluate::{contact_sheet, evaluate, SceneScore};
    use dtm_retarget::scene::zoo::{self, Split};
    let which = match o.split.as_str() {
        "dev" => Some(Split::Dev),
        "test" => Some(Split::Test),
        "all" => None,
        other => bail!("--split {other}: expected dev, test or all"),
    };
    let (w, h) = parse_size(&o.size)?;
    let cfg = dtm_retarget::config::ConfigLoader::load(&o.config, &o.set)?;
    let photos = o
        .photos
        .clone()
        .unwrap_or_else(|| PathBuf::from("target/test-data/photos"));
    let mut scenes = zoo::split(zoo::zoo(w, h, &photos), which);
    if let Some(names) = &o.scenes {
        let want: Vec<&str> = names.split(',').map(str::trim).collect();
        for n in &want {
            if !scenes.iter().any(|s| s.name == *n) {
                bail!("--scenes: no scene {n} in this split");
            }
        }
        scenes.retain(|s| want.contains(&s.name));
    }
    let work = o.work.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("dtm-scenes-eval-{}", std::process::id()))
    });
    if let Some(d) = &o.sheets {
        std::fs::create_dir_all(d).with_context(|| format!("--sheets {}", d.display()))?;
    }
    println!(
        "{:<18} {:<5} {:>7} {:>7} {:>8} {:>9} {:>8} {:>8} {:>7} {:>7} {:>7} {:>6} {:>5}",
        "scene",
        "split",
        "IoU",
        "IoU min",
        "PSNR dB",
        "still IoU",
        "still dB",
        "jitter",
        "ms r+w",
        "ms dtm",
        "sil IoU",
        "off px",
        "area"
    );
    let sheet_at: Vec<u32> = (0..5)
        .map(|k| zoo::EMPTY_FRAMES + zoo::SETTLE_FRAMES + 8 + k * 27)
        .collect();
    let mut all: Vec<SceneScore> = Vec::new();
    for s in &scenes {
        let (score, frames) = evaluate(s, &cfg, &work.join(s.name), &sheet_at)?;
        println!(
            "{:<18} {:<5} {:>7.3} {:>7.3} {:>8.2} {:>9.3} {:>8.2} {:>8.3} {:>7.2} {:>7.2} {:>7.3} {:>6.2} {:>5.2}",
            score.name,
            score.split,
            score.iou,
            score.iou_min,
            score.psnr_db,
            score.still_iou,
            score.still_psnr_db,
            score.jitter_px,
            score.retarget_warp_ms,
            score.dtm_ms,
            score.silhouette_iou,
            score.centroid_offset_px,
            score.area_ratio
        );
        if let Some(d) = &o.sheets {
            let p = d.join(format!("{}.png", s.name));
            contact_sheet(&frames, 180)
                .save(&p)
                .with_context(|| format!("cannot write {}", p.display()))?;
        }
        all.push(score);
    }
    if o.work.is_none() {
        let _ = std::fs::remove_dir_all(&work);
    }
    let halves: Vec<(&str, Vec<SceneScore>)> = ["dev", "test"]
        .into_iter()
        .map(|h| (h, all.iter().filter(|s| s.split == h).cloned().collect()))
        .filter(|(_, v): &(&str, Vec<SceneScore>)| !v.is_empty())
        .collect();
    let mut summaries = serde_json::Map::new();
    for (half, scores) in &halves {
        let summary = summarise(scores);
        for (label, v) in [("mean", &summary.mean), ("worst", &summary.worst)] {
            println!(
                "{:<18} {:<5} {:>7.3} {:>7.3} {:>8.2} {:>9.3} {:>8.2} {:>8.3} {:>7.2} {:>7.2} {:>7.3} {:>6.2} {:>5.2}",
                label, half, v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10]
            );
        }
        summaries.insert(
            half.to_string(),
            serde_json::json!({"scenes": scores.len(), "mean": summary.mean, "worst": summary.worst}),
        );
    }
    if let Some(p) = &o.json {
        let doc = serde_json::json!({
            "size": [w, h],
            "split": o.split,
            "scenes": all,
            "summary": summaries,
            "columns": ["iou", "iou_min", "psnr_db", "still_iou", "still_psnr_db", "jitter_px", "retarget_warp_ms", "dtm_ms", "silhouette_iou", "centroid_offset_px", "area_ratio"],
        });
        std::fs::write(p, serde_json::to_string_pretty(&doc)?)
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(())
}

struct Summary {
    mean: [f64; 11],
    worst: [f64; 11],
}

/// Which columns of a score are better high (IoU, PSNR) and which low (jitter, time).
/// The area ratio's "worst" is its largest (it is a diagnosis, read with its mean).
const HIGHER_IS_BETTER: [bool; 11] = [
    true, true, true, true, true, false, false, false, true, false, false,
];

/// Mean and worst of each column (worst: lowest IoU and PSNR, highest jitter and time).
fn summarise(all: &[dtm_retarget::pipeline::evaluate::SceneScore]) -> Summary {
    let n = all.len().max(1) as f64;
    let mut mean = [0.0; 11];
    let mut worst = HIGHER_IS_BETTER.map(|b| if b { f64::INFINITY } else { 0.0 });
    for s in all {
        let c = [
            s.iou,
            s.iou_min,
            s.psnr_db,
            s.still_iou,
            s.still_psnr_db,
            s.jitter_px,
            s.retarget_warp_ms,
            s.dtm_ms,
            s.silhouette_iou,
            s.centroid_offset_px,
            s.area_ratio,
        ];
        for k in 0..11 {
            mean[k] += c[k] / n;
            worst[k] = if HIGHER_IS_BETTER[k] {
                worst[k].min(c[k])
            } else {
                worst[k].max(c[k])
            };
        }
    }
    Summary { mean, worst }
}

fn scene(name: &str, frames: Option<u32>) -> Result<Scene> {
    let mut cfg = clip(name)?;
    if let Some(n) = frames {
        cfg.frames = n;
    }
    Ok(Scene::new(cfg))
}

fn render(name: &str, output: &str, truth: Option<&str>, frames: Option<u32>) -> Result<()> {
    let scene = scene(name, frames)?;
    dtm_retarget::pipeline::evaluate::render_clip(&scene, output, truth)
        .map_err(|e| anyhow::anyhow!(e))?;
    Ok(())
}

#[derive(Default, Clone, Copy)]
struct Counts {
    tp: u64,
    fp: u64,
    fn_: u64,
}

impl Counts {
    fn add(&mut self, got: &GrayImage, truth: &GrayImage) {
        for (g, t) in got.as_raw().iter().zip(truth.as_raw()) {
            match (*g >= 128, *t >= 128) {
                (true, true) => self.tp += 1,
                (true, false) => self.fp += 1,
                (false, true) => self.fn_ += 1,
                _ => {}
            }
        }
    }

    fn f(&self) -> f64 {
        let d = 2 * self.tp + self.fp + self.fn_;
        if d == 0 {
            1.0
        } else {
            2.0 * self.tp as f64 / d as f64
        }
    }
}

fn time_background(name: &str, frames: Option<u32>) -> Result<()> {
    let scene = scene(name, frames)?;
    let sc = scene.config().clone();
    let bg = BackgroundConfig::default();
    let mut seg = Segmenter::new(&bg, &SilhouetteConfig::default(), sc.width, sc.height);
    // Render everything first so that only the library call is timed.
    let n = scene.frame_count();
    let mut clip = Vec::with_capacity(n as usize);
    for i in 0..n {
        clip.push(scene.render(i));
    }
    let mut out = Segmentation::default();
    let empty = GrayImage::new(sc.width, sc.height);
    let (mut raw, mut sil) = (Counts::default(), Counts::default());
    let mut times = Vec::with_capacity(n as usize);
    let mut global = 0u32;
    for (i, (rgb, truth)) in clip.iter().enumerate() {
        let t0 = Instant::now();
        seg.process_into(rgb, &mut out);
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        global += u32::from(out.global_change);
        if i as u32 >= bg.learn_frames {
            raw.add(&out.foreground, &truth.mask);
            sil.add(
                out.silhouette.as_ref().map_or(&empty, |s| &s.mask),
                &truth.mask,
            );
        }
    }
    // Learning frames only copy the frame into the model: time the frames after them.
    let timed = &times[(bg.learn_frames as usize).min(times.len())..];
    let mean = timed.iter().sum::<f64>() / timed.len().max(1) as f64;
    let mut sorted = timed.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    println!(
        "{}",
        serde_json::json!({
            "clip": name, "frames": n, "width": sc.width, "height": sc.height,
            "learn_frames": bg.learn_frames, "ms_mean": mean, "ms_median": median,
            "f_raw": raw.f(), "f_silhouette": sil.f(), "global_change_frames": global,
        })
    );
    Ok(())
}

fn time_warp(reps: u32, points: Option<PathBuf>) -> Result<()> {
    let (w, h) = (640u32, 480u32);
    let (dst, src, tris) = dtm_retarget::scene::warp_fixture(w, h);
    let still = RgbaImage::from_fn(w, h, |x, y| {
        Rgba([(x ^ y) as u8, (x * 3) as u8, (y * 5) as u8, 255])
    });
    let cfg = WarpConfig::default();
    let mut warper = Warper::new(&cfg, w, h);
    let mut out = RgbaImage::new(w, h);
    warper.warp_into(&still, &dst, &src, &tris, &mut out)?;
    let (cdst, csrc) = warper.control_points();
    let n_ctrl = cdst.len();
    if let Some(p) = points {
        let j = serde_json::json!({
            "width": w, "height": h,
            "dst": cdst.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
            "src": csrc.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
            "dtm_vertices": dst.len(),
        });
        std::fs::write(&p, j.to_string())
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    let mut times = Vec::with_capacity(reps as usize);
    for _ in 0..reps {
        let t0 = Instant::now();
        warper.warp_into(&still, &dst, &src, &tris, &mut out)?;
        times.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{}",
        serde_json::json!({
            "width": w, "height": h, "method": format!("{:?}", cfg.method),
            "dtm_vertices": dst.len(), "control_points": n_ctrl, "reps": reps,
            "ms_median": times[times.len() / 2], "ms_min": times[0],
        })
    );
    Ok(())
}
