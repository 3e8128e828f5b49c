//! The background model and silhouette extraction against the synthetic renderer's
//! ground truth (`dtm_retarget::scene`): F-measure after the learning frames, cast
//! shadows, a performer standing still, brightness drift and an exposure step.

use dtm_retarget::scene::{FrameTruth, Motion, Scene, SceneConfig};
use dtm_retarget::segment::{BackgroundConfig, Segmentation, Segmenter, SilhouetteConfig};
use image::{GrayImage, RgbImage};

/// Pixel counts of one comparison.
#[derive(Clone, Copy, Debug, Default)]
struct Counts {
    tp: u64,
    fp: u64,
    fn_: u64,
}

impl Counts {
    fn add(&mut self, got: &GrayImage, truth: &GrayImage) {
        for (g, t) in got.as_raw().iter().zip(truth.as_raw()) {
            match (*g != 0, *t != 0) {
                (true, true) => self.tp += 1,
                (true, false) => self.fp += 1,
                (false, true) => self.fn_ += 1,
                _ => {}
            }
        }
    }

    fn f_measure(&self) -> f64 {
        let p = self.tp as f64 / (self.tp + self.fp).max(1) as f64;
        let r = self.tp as f64 / (self.tp + self.fn_).max(1) as f64;
        if p + r == 0.0 {
            0.0
        } else {
            2.0 * p * r / (p + r)
        }
    }
}

/// Per-frame results of a clip.
struct FrameResult {
    index: u32,
    sil: Counts,
    raw: Counts,
    found: bool,
    truth_px: u64,
    /// Shadow pixels inside the silhouette / raw foreground.
    shadow_in_sil: u64,
    shadow_in_raw: u64,
    shadow_px: u64,
}

fn count_overlap(a: &GrayImage, b: &GrayImage) -> u64 {
    a.as_raw()
        .iter()
        .zip(b.as_raw())
        .filter(|(x, y)| **x != 0 && **y != 0)
        .count() as u64
}

/// Runs the default segmenter over frames `[0, frames)` of `cfg` and compares every
/// frame after the learning frames with the truth.
fn run_clip(cfg: SceneConfig, frames: u32) -> Vec<FrameResult> {
    let scene = Scene::new(cfg.clone());
    let bg = BackgroundConfig::default();
    assert!(
        cfg.empty_frames >= bg.learn_frames,
        "the clip must start with the empty room"
    );
    let mut seg = Segmenter::new(&bg, &SilhouetteConfig::default(), cfg.width, cfg.height);
    let mut rgb = RgbImage::new(cfg.width, cfg.height);
    let mut truth = FrameTruth::new(cfg.width, cfg.height);
    let mut out = Segmentation::default();
    let empty = GrayImage::new(cfg.width, cfg.height);
    let mut results = Vec::new();
    for i in 0..frames {
        scene.render_into(i, &mut rgb, &mut truth);
        seg.process_into(&rgb, &mut out);
        assert_eq!(out.learning, i < bg.learn_frames, "frame {i}");
        if out.learning {
            continue;
        }
        let sil_mask = out.silhouette.as_ref().map_or(&empty, |s| &s.mask);
        let mut sil = Counts::default();
        sil.add(sil_mask, &truth.mask);
        let mut raw = Counts::default();
        raw.add(&out.foreground, &truth.mask);
        results.push(FrameResult {
            index: i,
            sil,
            raw,
            found: out.silhouette.is_some(),
            truth_px: truth.mask.as_raw().iter().filter(|v| **v != 0).count() as u64,
            shadow_in_sil: count_overlap(sil_mask, &truth.shadow),
            shadow_in_raw: count_overlap(&out.foreground, &truth.shadow),
            shadow_px: truth.shadow.as_raw().iter().filter(|v| **v != 0).count() as u64,
        });
    }
    results
}

fn total(rs: &[FrameResult], f: impl Fn(&FrameResult) -> Counts) -> Counts {
    rs.iter().map(f).fold(Counts::default(), |a, b| Counts {
        tp: a.tp + b.tp,
        fp: a.fp + b.fp,
        fn_: a.fn_ + b.fn_,
    })
}

/// A 320×240 clip: 30 empty frames (the default learning), then the performer.
fn clip(motion: Motion, frames: u32) -> SceneConfig {
    SceneConfig {
        width: 320,
        height: 240,
        frames,
        empty_frames: 30,
        noise_sigma: 3.0,
        drift_fraction: 0.05,
        exposure_step: None,
        still_frames: None,
        absent_frames: None,
        motion,
        ..SceneConfig::small_test()
    }
}

#[test]
fn f_measure_on_moving_performer_with_shadow_and_drift() {
    let rs = run_clip(clip(Motion::Dance, 150), 150);
    let sil = total(&rs, |r| r.sil);
    let raw = total(&rs, |r| r.raw);
    let worst = rs.iter().map(|r| r.sil.f_measure()).fold(1.0, f64::min);
    eprintln!(
        "dance: silhouette F = {:.4}, raw F = {:.4}, worst frame F = {worst:.4}",
        sil.f_measure(),
        raw.f_measure()
    );
    assert!(rs.iter().all(|r| r.found));
    assert!(
        sil.f_measure() >= 0.95,
        "silhouette F = {:.4}",
        sil.f_measure()
    );
    assert!(worst >= 0.90, "worst frame F = {worst:.4}");
}

#[test]
fn cast_shadow_is_not_foreground() {
    let rs = run_clip(clip(Motion::Wave, 120), 120);
    let shadow: u64 = rs.iter().map(|r| r.shadow_px).sum();
    let in_sil: u64 = rs.iter().map(|r| r.shadow_in_sil).sum();
    let in_raw: u64 = rs.iter().map(|r| r.shadow_in_raw).sum();
    let (fs, fr) = (in_sil as f64 / shadow as f64, in_raw as f64 / shadow as f64);
    eprintln!(
        "shadow: {shadow} px, {:.2}% in the silhouette, {:.2}% in the raw mask",
        100.0 * fs,
        100.0 * fr
    );
    assert!(shadow > 1000, "the clip must have a shadow");
    assert!(
        fs < 0.03,
        "{:.2}% of the shadow is in the silhouette",
        100.0 * fs
    );
    assert!(
        fr < 0.03,
        "{:.2}% of the shadow is in the raw mask",
        100.0 * fr
    );
    let sil = total(&rs, |r| r.sil);
    assert!(
        sil.f_measure() >= 0.95,
        "silhouette F = {:.4}",
        sil.f_measure()
    );
}

#[test]
fn performer_standing_still_for_three_seconds_is_still_found() {
    // Enters at frame 30, moves for 1 s, stands still for 3 s (90 frames), moves again.
    let cfg = SceneConfig {
        still_frames: Some((60, 150)),
        ..clip(Motion::Wave, 165)
    };
    let rs = run_clip(cfg, 165);
    let still: Vec<&FrameResult> = rs.iter().filter(|r| (60..150).contains(&r.index)).collect();
    let last = still.last().unwrap();
    let still_total = still.iter().fold(Counts::default(), |a, r| Counts {
        tp: a.tp + r.sil.tp,
        fp: a.fp + r.sil.fp,
        fn_: a.fn_ + r.sil.fn_,
    });
    let recall_last = last.sil.tp as f64 / last.truth_px as f64;
    eprintln!(
        "still: F over the still period = {:.4}, last still frame F = {:.4}, recall {:.4}",
        still_total.f_measure(),
        last.sil.f_measure(),
        recall_last
    );
    assert!(still.iter().all(|r| r.found));
    assert!(
        still_total.f_measure() >= 0.95,
        "F = {:.4}",
        still_total.f_measure()
    );
    assert!(
        last.sil.f_measure() >= 0.95,
        "last still frame F = {:.4}",
        last.sil.f_measure()
    );
    let after = total(&rs[rs.len() - 10..], |r| r.sil);
    assert!(
        after.f_measure() >= 0.90,
        "after moving again F = {:.4}",
        after.f_measure()
    );
}

#[test]
fn brightness_drift_and_exposure_step_do_not_flood_the_mask() {
    // Empty room for the whole clip: ±5% drift over 150 frames (the full sinusoid
    // period), then an auto-exposure jump of ×1.08 at frame 100. Nothing may appear.
    let cfg = SceneConfig {
        frames: 150,
        empty_frames: 1000,
        drift_fraction: 0.05,
        exposure_step: Some((100, 1.08)),
        ..clip(Motion::Dance, 150)
    };
    let rs = run_clip(cfg, 150);
    let area = 320.0 * 240.0;
    let worst = rs.iter().map(|r| r.raw.fp).max().unwrap() as f64 / area;
    eprintln!(
        "drift: worst raw false-positive fraction {:.4}%",
        100.0 * worst
    );
    assert!(
        worst < 0.005,
        "raw mask flooded: {:.3}% of the frame",
        100.0 * worst
    );
    assert!(
        rs.iter().all(|r| !r.found),
        "a silhouette appeared in the empty room"
    );
}

#[test]
fn demo_clip_with_drift_exposure_step_still_and_absence() {
    // The demo timeline at half resolution: still over 120–149, exposure ×1.08 at 160,
    // absent over 200–214.
    let cfg = SceneConfig {
        width: 320,
        height: 240,
        ..SceneConfig::demo()
    };
    let rs = run_clip(cfg, 240);
    let present: Vec<&FrameResult> = rs
        .iter()
        .filter(|r| !(200..215).contains(&r.index))
        .collect();
    let f = present.iter().fold(Counts::default(), |a, r| Counts {
        tp: a.tp + r.sil.tp,
        fp: a.fp + r.sil.fp,
        fn_: a.fn_ + r.sil.fn_,
    });
    let absent_fp = rs
        .iter()
        .filter(|r| (200..215).contains(&r.index))
        .map(|r| r.sil.fp)
        .max()
        .unwrap();
    eprintln!(
        "demo: F = {:.4} while present; worst false silhouette while absent: {absent_fp} px",
        f.f_measure()
    );
    assert!(f.f_measure() >= 0.95, "F = {:.4}", f.f_measure());
    assert!(
        absent_fp < 400,
        "{absent_fp} px of silhouette while the room is empty"
    );
}

#[test]
#[ignore = "debugging aid: writes PNGs to /tmp/segdbg"]
fn dump_debug_frames() {
    let cfg = clip(Motion::Dance, 150);
    let scene = Scene::new(cfg.clone());
    let mut seg = Segmenter::new(
        &BackgroundConfig::default(),
        &SilhouetteConfig::default(),
        cfg.width,
        cfg.height,
    );
    std::fs::create_dir_all("/tmp/segdbg").unwrap();
    for i in 0..150 {
        let (rgb, truth) = scene.render(i);
        let out = seg.process(&rgb);
        if i % 20 == 5 && !out.learning {
            rgb.save(format!("/tmp/segdbg/{i:03}_rgb.png")).unwrap();
            out.foreground
                .save(format!("/tmp/segdbg/{i:03}_raw.png"))
                .unwrap();
            truth
                .mask
                .save(format!("/tmp/segdbg/{i:03}_truth.png"))
                .unwrap();
            if let Some(s) = &out.silhouette {
                // Red: missed, green: correct, blue: extra.
                let cmp = RgbImage::from_fn(cfg.width, cfg.height, |x, y| {
                    let (g, t) = (
                        s.mask.get_pixel(x, y)[0] != 0,
                        truth.mask.get_pixel(x, y)[0] != 0,
                    );
                    image::Rgb([
                        if t && !g { 255 } else { 0 },
                        if t && g { 160 } else { 0 },
                        if g && !t { 255 } else { 0 },
                    ])
                });
                cmp.save(format!("/tmp/segdbg/{i:03}_cmp.png")).unwrap();
            }
            eprintln!("{i}: {:?}", seg.model().stats());
        }
    }
}

#[test]
#[ignore = "debugging aid: colour statistics of missed pixels"]
fn debug_missed_colours() {
    let cfg = clip(Motion::Dance, 150);
    let scene = Scene::new(cfg.clone());
    let mut seg = Segmenter::new(
        &BackgroundConfig::default(),
        &SilhouetteConfig::default(),
        cfg.width,
        cfg.height,
    );
    let bgimg = scene.background().clone();
    let mut hist_a = [0u32; 20];
    let mut hist_d = [0u32; 20];
    let mut sh_a = [0u32; 20];
    let mut sh_d = [0u32; 20];
    for i in 0..90 {
        let (rgb, truth) = scene.render(i);
        let out = seg.process(&rgb);
        if out.learning {
            continue;
        }
        let g = scene.gain_at(i);
        for (idx, (p, b)) in rgb.pixels().zip(bgimg.pixels()).enumerate() {
            let (x, y) = (idx as u32 % cfg.width, idx as u32 / cfg.width);
            let t = truth.mask.get_pixel(x, y)[0] != 0;
            let s = truth.shadow.get_pixel(x, y)[0] != 0;
            let f = out.foreground.get_pixel(x, y)[0] != 0;
            let m: Vec<f64> = b.0.iter().map(|&v| v as f64 * g).collect();
            let xv: Vec<f64> = p.0.iter().map(|&v| v as f64).collect();
            let mm: f64 = m.iter().map(|v| v * v).sum();
            let a = xv.iter().zip(&m).map(|(a, b)| a * b).sum::<f64>() / mm;
            let d2: f64 = xv.iter().zip(&m).map(|(x, m)| (a * m - x).powi(2)).sum();
            let ai = ((a * 10.0) as usize).min(19);
            let di = ((d2.sqrt()) as usize / 2).min(19);
            if t && !f {
                hist_a[ai] += 1;
                hist_d[di] += 1;
                if i == 85 && idx % 7 == 0 {
                    eprintln!(
                        "missed at {x},{y}: x {:?} bg {:?} a {a:.3} dist {:.2}",
                        p.0,
                        m.iter().map(|v| *v as i32).collect::<Vec<_>>(),
                        d2.sqrt()
                    );
                }
            }
            if s && a > 0.5 && a < 1.0 {
                sh_a[ai] += 1;
                sh_d[di] += 1;
            }
        }
    }
    eprintln!("missed fg: brightness ratio x10 {hist_a:?}\n  distortion/2 {hist_d:?}");
    eprintln!("shadow: brightness ratio x10 {sh_a:?}\n  distortion/2 {sh_d:?}");
}
