//! Scores the real `transcode` pipeline on a scene of the zoo ([`crate::scene::zoo`]).
//!
//! The performer's clip is rendered to a lossless file and read back through the
//! decoder, the still is written as a PNG and loaded like a user's; the pipeline is
//! the one `transcode` builds (background model, DTM, retargeting, warp), with a
//! collecting sink in place of the encoder. Per frame it scores:
//! - the matte IoU: the output's alpha (≥ 128) against the true subject's silhouette,
//!   averaged over the motion frames;
//! - the low-pass PSNR: output and truth both blurred with a Gaussian of σ 2 px and
//!   compared inside the union of the two mattes dilated by 3 px, the squared error
//!   pooled over the motion frames;
//! - the jitter while the performer holds still: the RMS displacement of the subject's
//!   vertices (matched by id) from one frame to the next, averaged over the hold.

use std::path::Path;
use std::sync::{Arc, Mutex};

use image::{GrayImage, RgbImage};

use super::{build_with, transcode_spec, BuildOptions, Frame, SubjectSpec, TranscodeOutputs};
use crate::config::Config;
use crate::geom::Point;
use crate::media::{open_writer, MkvCodec, Picture, Rational, Timing};
use crate::runtime::{BoxError, LinkSpec, Sink, StopToken};
use crate::scene::zoo::ZooScene;
use crate::scene::{FrameTruth, Scene};

/// What one scene scored.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SceneScore {
    /// The scene's name.
    pub name: String,
    /// `dev` or `test`.
    pub split: String,
    /// Mean matte IoU over the motion frames.
    pub iou: f64,
    /// Worst frame's matte IoU.
    pub iou_min: f64,
    /// Low-pass PSNR (dB), pooled over the motion frames.
    pub psnr_db: f64,
    /// Low-pass PSNR of the still left unchanged (its own matte with the truth's), for
    /// comparison.
    pub still_psnr_db: f64,
    /// Mean matte IoU of the still left unchanged.
    pub still_iou: f64,
    /// Mean vertex motion while the performer holds still, pixels per frame.
    pub jitter_px: f64,
    /// Frames scored for IoU and PSNR.
    pub frames: u32,
    /// The retarget and warp stages' mean CPU time per frame (their threads'), ms.
    pub retarget_warp_ms: f64,
    /// The dtm stage's mean CPU time per frame in that run, ms.
    pub dtm_ms: f64,
    /// Mean IoU of the background model's performer silhouette against the performer's
    /// true mask over the motion frames (diagnosis: how much the input limits the rest).
    pub silhouette_iou: f64,
    /// Mean distance between the output matte's centroid and the truth's over the motion
    /// frames, pixels (diagnosis: placement against shape).
    pub centroid_offset_px: f64,
    /// Mean ratio of the output matte's area to the truth's over the motion frames.
    pub area_ratio: f64,
}

/// Errors of an evaluation.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A photograph of the scene is missing.
    #[error("scene {scene}: missing photograph {path} (run scripts/fetch-footage.sh)")]
    MissingPhoto {
        /// The scene.
        scene: String,
        /// The file.
        path: String,
    },
    /// Writing the scene's files failed.
    #[error("scene {scene}: cannot write its files")]
    Files {
        /// The scene.
        scene: String,
        /// The cause.
        #[source]
        source: BoxError,
    },
    /// The pipeline could not be built or failed.
    #[error("scene {scene}: the pipeline failed")]
    Pipeline {
        /// The scene.
        scene: String,
        /// The cause.
        #[source]
        source: BoxError,
    },
}

/// Frames kept for a contact sheet: (index, performer, result, truth).
pub type SheetFrame = (u32, RgbImage, RgbImage, RgbImage);

/// Runs `scene` through the pipeline with `cfg`, its files in `dir`; keeps the frames
/// `sheet` names (performer | result | truth) for a contact sheet.
pub fn evaluate(
    scene: &ZooScene,
    cfg: &Config,
    dir: &Path,
    sheet: &[u32],
) -> Result<(SceneScore, Vec<SheetFrame>), EvalError> {
    if let Some(path) = scene.photos_missing().into_iter().next() {
        return Err(EvalError::MissingPhoto {
            scene: scene.name.into(),
            path,
        });
    }
    let files = |source: BoxError| EvalError::Files {
        scene: scene.name.into(),
        source,
    };
    std::fs::create_dir_all(dir).map_err(|e| files(e.into()))?;
    let clip = dir.join("performer.mkv");
    let still_path = dir.join("still.png");
    let performer = Scene::new(scene.performer.clone());
    render_clip(&performer, &clip.to_string_lossy(), None).map_err(files)?;
    scene
        .still()
        .save(&still_path)
        .map_err(|e| files(e.into()))?;

    let failed = |source: BoxError| EvalError::Pipeline {
        scene: scene.name.into(),
        source,
    };
    let subject = SubjectSpec {
        image: still_path.to_string_lossy().into_owned(),
        mask: None,
        background: None,
    };
    let mut spec = transcode_spec(
        &clip.to_string_lossy(),
        subject,
        &TranscodeOutputs::default(),
    );
    spec.sinks.clear();
    let (mut p, _) =
        build_with(&spec, cfg, BuildOptions::default()).map_err(|e| failed(e.into()))?;
    let state = Arc::new(Mutex::new(Collector::new(scene, performer, sheet)));
    p.sink(
        "score",
        Box::new(Scoring(state.clone())),
        LinkSpec::default(),
    );
    let report = p.run(&StopToken::new()).map_err(|e| failed(e.into()))?;
    let ms = report
        .stages
        .iter()
        .filter(|s| s.stage == "retarget" || s.stage == "warp")
        .map(|s| s.cpu_mean_ms)
        .sum();
    let dtm_ms = report.stage("dtm").map_or(0.0, |s| s.cpu_mean_ms);
    let mut c = state.lock().unwrap_or_else(|p| p.into_inner());
    let score = c.score(ms, dtm_ms);
    Ok((score, std::mem::take(&mut c.sheet)))
}

/// Renders `scene` to `output` (a video file — `.mkv` is lossless FFV1 — or a PNG
/// pattern) at the scene's frame rate, and its true masks to `truth` when given
/// (8-bit, 255 = performer).
pub fn render_clip(scene: &Scene, output: &str, truth: Option<&str>) -> Result<(), BoxError> {
    let sc = scene.config();
    let mut enc = Config::default().encoder;
    enc.mkv_codec = MkvCodec::Ffv1;
    let fps = Rational::new((sc.fps * 1000.0).round() as i32, 1000);
    let tb = Rational::new(fps.den, fps.num);
    let mut w = open_writer(output, &enc, fps, tb)?;
    let mut masks = match truth {
        Some(p) => Some(open_writer(p, &enc, fps, tb)?),
        None => None,
    };
    let mut rgb = RgbImage::new(sc.width, sc.height);
    let mut t = FrameTruth::new(sc.width, sc.height);
    for i in 0..scene.frame_count() {
        scene.render_into(i, &mut rgb, &mut t);
        let timing = Timing {
            index: u64::from(i),
            pts: i64::from(i),
            duration: 1,
            time_base: tb,
        };
        w.write(&timing, Picture::Rgb(&rgb))?;
        if let Some(m) = &mut masks {
            m.write(&timing, Picture::Gray(&t.mask))?;
        }
    }
    w.finish()?;
    if let Some(m) = &mut masks {
        m.finish()?;
    }
    Ok(())
}

struct Collector {
    scene: ZooScene,
    performer: Scene,
    backdrop: RgbImage,
    still_rgb_blurred: Vec<f32>,
    still_matte: GrayImage,
    still_ious: Vec<f64>,
    silhouette_ious: Vec<f64>,
    offsets: Vec<f64>,
    area_ratios: Vec<f64>,
    performer_mask: GrayImage,
    performer_rgb: RgbImage,
    n_still: f64,
    sheet_at: Vec<u32>,
    sheet: Vec<SheetFrame>,
    ious: Vec<f64>,
    se: f64,
    se_still: f64,
    n: f64,
    jitter: Vec<f64>,
    last: Option<(Vec<u32>, Vec<Point>)>,
    blur: Blur,
}

impl Collector {
    fn new(scene: &ZooScene, performer: Scene, sheet: &[u32]) -> Self {
        let still = scene.still();
        let still_rgb = RgbImage::from_fn(still.width(), still.height(), |x, y| {
            let p = still.get_pixel(x, y).0;
            image::Rgb([p[0], p[1], p[2]])
        });
        let still_matte = GrayImage::from_fn(still.width(), still.height(), |x, y| {
            image::Luma([if still.get_pixel(x, y).0[3] >= 128 {
                255
            } else {
                0
            }])
        });
        let blur = Blur::new(2.0);
        Self {
            scene: scene.clone(),
            performer,
            backdrop: scene.truth_backdrop(),
            still_rgb_blurred: blur.apply(&still_rgb),
            still_matte,
            still_ious: Vec::new(),
            silhouette_ious: Vec::new(),
            offsets: Vec::new(),
            area_ratios: Vec::new(),
            performer_mask: GrayImage::new(1, 1),
            performer_rgb: RgbImage::new(1, 1),
            n_still: 0.0,
            sheet_at: sheet.to_vec(),
            sheet: Vec::new(),
            ious: Vec::new(),
            se: 0.0,
            se_still: 0.0,
            n: 0.0,
            jitter: Vec::new(),
            last: None,
            blur,
        }
    }

    fn consume(&mut self, f: &Frame) {
        let i = f.timing.index as u32;
        let Some(out) = f.output.as_deref() else {
            return;
        };
        let rgb = RgbImage::from_fn(out.width(), out.height(), |x, y| {
            let p = out.get_pixel(x, y).0;
            image::Rgb([p[0], p[1], p[2]])
        });
        let matte = GrayImage::from_fn(out.width(), out.height(), |x, y| {
            image::Luma([if out.get_pixel(x, y).0[3] >= 128 {
                255
            } else {
                0
            }])
        });
        self.track_jitter(i, f);
        let Some((truth, tmask)) = self.scene.truth(&self.performer, i, &self.backdrop) else {
            return;
        };
        if self.scene.is_motion_frame(i) {
            self.score_silhouette(i, f);
            self.ious.push(iou(&matte, &tmask));
            let (got, want) = (moments(&matte), moments(&tmask));
            if got.0 > 0.0 && want.0 > 0.0 {
                self.offsets.push((got.1 - want.1).hypot(got.2 - want.2));
                self.area_ratios.push(got.0 / want.0);
            }
            let region = dilate(&union(&matte, &tmask), 3);
            let bt = self.blur.apply(&truth);
            let (se, n) = masked_se(&self.blur.apply(&rgb), &bt, &region);
            self.se += se;
            self.n += n;
            self.still_ious.push(iou(&self.still_matte, &tmask));
            let still_region = dilate(&union(&self.still_matte, &tmask), 3);
            let (se_still, n_still) = masked_se(&self.still_rgb_blurred, &bt, &still_region);
            self.se_still += se_still;
            self.n_still += n_still;
        }
        if self.sheet_at.contains(&i) {
            self.sheet.push((i, (*f.image).clone(), rgb, truth));
        }
    }

    /// The performer's silhouette against its true mask.
    fn score_silhouette(&mut self, i: u32, f: &Frame) {
        let Some(pose) = self.performer.pose_at(i) else {
            return;
        };
        let (w, h) = f.image.dimensions();
        if self.performer_mask.dimensions() != (w, h) {
            self.performer_mask = GrayImage::new(w, h);
            self.performer_rgb = RgbImage::new(w, h);
        }
        self.performer_mask.fill(0);
        let figure = &self.performer.config().figure;
        crate::scene::render_figure(
            figure,
            &pose,
            &mut self.performer_rgb,
            &mut self.performer_mask,
        );
        let got = match f.silhouette.as_deref() {
            Some(s) => iou(&s.mask, &self.performer_mask),
            None => 0.0,
        };
        self.silhouette_ious.push(got);
    }

    fn track_jitter(&mut self, i: u32, f: &Frame) {
        let Some(sp) = f.subject_pose.as_deref() else {
            self.last = None;
            return;
        };
        if self.scene.is_hold_frame(i) {
            if let Some((ids, pts)) = &self.last {
                let mut sum = 0.0;
                let mut k = 0.0;
                for (id, p) in sp.ids.iter().zip(&sp.now) {
                    if let Some(j) = ids.iter().position(|x| x == id) {
                        sum += (p - pts[j]).norm_squared();
                        k += 1.0;
                    }
                }
                if k > 0.0 {
                    self.jitter.push((sum / k).sqrt());
                }
            }
        }
        self.last = Some((sp.ids.clone(), sp.now.clone()));
    }

    fn score(&self, retarget_warp_ms: f64, dtm_ms: f64) -> SceneScore {
        let mean = |v: &[f64]| {
            if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let psnr = |se: f64, n: f64| {
            let mse = se / n.max(1.0);
            10.0 * (255.0f64 * 255.0 / mse.max(1e-12)).log10()
        };
        SceneScore {
            name: self.scene.name.into(),
            split: self.scene.split.name().into(),
            iou: mean(&self.ious),
            iou_min: self.ious.iter().copied().fold(1.0, f64::min),
            psnr_db: psnr(self.se, self.n),
            still_psnr_db: psnr(self.se_still, self.n_still),
            still_iou: mean(&self.still_ious),
            jitter_px: mean(&self.jitter),
            frames: self.ious.len() as u32,
            retarget_warp_ms,
            dtm_ms,
            silhouette_iou: mean(&self.silhouette_ious),
            centroid_offset_px: mean(&self.offsets),
            area_ratio: mean(&self.area_ratios),
        }
    }
}

struct Scoring(Arc<Mutex<Collector>>);

impl Sink<Frame> for Scoring {
    fn consume(&mut self, f: &Frame) -> Result<(), BoxError> {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).consume(f);
        Ok(())
    }
}

/// Intersection over union of two binary masks (non-zero = in); 1 when both are empty.
pub fn iou(a: &GrayImage, b: &GrayImage) -> f64 {
    let (mut inter, mut uni) = (0u64, 0u64);
    for (p, q) in a.pixels().zip(b.pixels()) {
        let (x, y) = (p.0[0] > 0, q.0[0] > 0);
        inter += u64::from(x && y);
        uni += u64::from(x || y);
    }
    if uni == 0 {
        1.0
    } else {
        inter as f64 / uni as f64
    }
}

/// A mask's area and centroid (x, y); the centroid is 0 for an empty mask.
fn moments(m: &GrayImage) -> (f64, f64, f64) {
    let (mut n, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for (x, y, p) in m.enumerate_pixels() {
        if p.0[0] >= 128 {
            n += 1.0;
            sx += f64::from(x);
            sy += f64::from(y);
        }
    }
    let d = if n > 0.0 { n } else { 1.0 };
    (n, sx / d, sy / d)
}

fn union(a: &GrayImage, b: &GrayImage) -> GrayImage {
    GrayImage::from_fn(a.width(), a.height(), |x, y| {
        image::Luma([a.get_pixel(x, y).0[0].max(b.get_pixel(x, y).0[0])])
    })
}

/// `m` dilated by a disc of radius `r` pixels.
pub fn dilate(m: &GrayImage, r: i32) -> GrayImage {
    let (w, h) = (m.width() as i32, m.height() as i32);
    let mut out = GrayImage::new(m.width(), m.height());
    for y in 0..h {
        for x in 0..w {
            if m.get_pixel(x as u32, y as u32).0[0] == 0 {
                continue;
            }
            for dy in -r..=r {
                for dx in -r..=r {
                    let (u, v) = (x + dx, y + dy);
                    if dx * dx + dy * dy <= r * r && u >= 0 && v >= 0 && u < w && v < h {
                        out.put_pixel(u as u32, v as u32, image::Luma([255]));
                    }
                }
            }
        }
    }
    out
}

/// Sum of squared differences over the three channels inside `region`, and the
/// number of values summed.
fn masked_se(a: &[f32], b: &[f32], region: &GrayImage) -> (f64, f64) {
    let mut se = 0.0;
    let mut n = 0.0;
    for (k, p) in region.pixels().enumerate() {
        if p.0[0] == 0 {
            continue;
        }
        for c in 0..3 {
            let d = f64::from(a[3 * k + c] - b[3 * k + c]);
            se += d * d;
        }
        n += 3.0;
    }
    (se, n)
}

/// A separable Gaussian blur (edges clamped).
pub struct Blur {
    kernel: Vec<f32>,
}

impl Blur {
    /// A blur of standard deviation `sigma` pixels (kernel radius 3σ).
    pub fn new(sigma: f64) -> Self {
        let r = (3.0 * sigma).ceil() as i32;
        let mut k: Vec<f32> = (-r..=r)
            .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
            .collect();
        let s: f32 = k.iter().sum();
        k.iter_mut().for_each(|v| *v /= s);
        Self { kernel: k }
    }

    /// `img` blurred, as interleaved RGB floats.
    pub fn apply(&self, img: &RgbImage) -> Vec<f32> {
        let (w, h) = (img.width() as i64, img.height() as i64);
        let r = (self.kernel.len() / 2) as i64;
        let src: Vec<f32> = img.as_raw().iter().map(|&v| f32::from(v)).collect();
        let mut tmp = vec![0f32; src.len()];
        let mut out = vec![0f32; src.len()];
        let at = |x: i64, y: i64| ((y * w + x) * 3) as usize;
        for y in 0..h {
            for x in 0..w {
                for (j, k) in self.kernel.iter().enumerate() {
                    let u = (x + j as i64 - r).clamp(0, w - 1);
                    for c in 0..3 {
                        tmp[at(x, y) + c] += k * src[at(u, y) + c];
                    }
                }
            }
        }
        for y in 0..h {
            for x in 0..w {
                for (j, k) in self.kernel.iter().enumerate() {
                    let v = (y + j as i64 - r).clamp(0, h - 1);
                    for c in 0..3 {
                        out[at(x, y) + c] += k * tmp[at(x, v) + c];
                    }
                }
            }
        }
        out
    }
}

/// A contact sheet: one row per kept frame, performer | result | truth, each scaled to
/// `row_height` pixels high.
pub fn contact_sheet(frames: &[SheetFrame], row_height: u32) -> RgbImage {
    let scale = |img: &RgbImage| {
        let w = (img.width() as f64 * row_height as f64 / img.height().max(1) as f64).round();
        image::imageops::resize(
            img,
            (w as u32).max(1),
            row_height,
            image::imageops::FilterType::Triangle,
        )
    };
    let rows: Vec<[RgbImage; 3]> = frames
        .iter()
        .map(|(_, p, r, t)| [scale(p), scale(r), scale(t)])
        .collect();
    let gap = 4;
    let width = rows
        .first()
        .map(|r| r.iter().map(|i| i.width() + gap).sum::<u32>())
        .unwrap_or(1);
    let mut sheet = RgbImage::from_pixel(
        width,
        (row_height + gap) * rows.len().max(1) as u32,
        image::Rgb([255, 255, 255]),
    );
    for (k, row) in rows.iter().enumerate() {
        let mut x = 0;
        for img in row {
            image::imageops::overlay(
                &mut sheet,
                img,
                i64::from(x),
                i64::from((row_height + gap) * k as u32),
            );
            x += img.width() + gap;
        }
    }
    sheet
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_and_dilation() {
        let mut a = GrayImage::new(20, 20);
        let mut b = GrayImage::new(20, 20);
        for x in 0..10 {
            a.put_pixel(x, 5, image::Luma([255]));
            b.put_pixel(x + 5, 5, image::Luma([255]));
        }
        assert!((iou(&a, &b) - 5.0 / 15.0).abs() < 1e-12);
        assert_eq!(iou(&GrayImage::new(3, 3), &GrayImage::new(3, 3)), 1.0);
        let mut p = GrayImage::new(11, 11);
        p.put_pixel(5, 5, image::Luma([255]));
        let d = dilate(&p, 3);
        assert_eq!(d.pixels().filter(|v| v.0[0] > 0).count(), 29);
    }

    #[test]
    fn moments_give_the_area_and_the_centroid() {
        let mut m = GrayImage::new(10, 8);
        for (x, y) in [(2, 3), (4, 3), (3, 6)] {
            m.put_pixel(x, y, image::Luma([255]));
        }
        m.put_pixel(9, 0, image::Luma([127])); // below the matte's threshold
        assert_eq!(moments(&m), (3.0, 3.0, 4.0));
        assert_eq!(moments(&GrayImage::new(4, 4)), (0.0, 0.0, 0.0));
    }

    #[test]
    fn the_blur_keeps_a_flat_image_and_its_mean() {
        let flat = RgbImage::from_pixel(9, 7, image::Rgb([10, 20, 30]));
        let b = Blur::new(2.0).apply(&flat);
        assert!(b
            .chunks(3)
            .all(|c| (c[0] - 10.0).abs() < 1e-3 && (c[2] - 30.0).abs() < 1e-3));
        let mut dot = RgbImage::new(31, 31);
        dot.put_pixel(15, 15, image::Rgb([255, 255, 255]));
        let s: f32 = Blur::new(2.0).apply(&dot).iter().step_by(3).sum();
        assert!((s - 255.0).abs() < 0.01, "{s}");
    }
}
