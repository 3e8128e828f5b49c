//! A synthetic scene renderer with ground truth: an articulated, textured figure over a
//! textured background, with sensor noise, brightness drift and a cast shadow.
//!
//! A [`Scene`] renders frame `i` of a clip described by a [`SceneConfig`]:
//! 1. the precomputed background ([`background::backdrop_image`] of
//!    [`SceneConfig::backdrop`]; by default the [`RoomStyle::Studio`] room);
//! 2. a soft-edged cast shadow of the figure (background × 0.62 inside, fading over a
//!    penumbra of ~0.6% of the body height), cast towards the upper right onto the
//!    floor and the wall, anchored at the soles;
//! 3. the performer ([`render_figure`]) in [`Scene::pose_at`]`(i)`;
//! 4. a global gain (sinusoidal drift × optional exposure step) and per-pixel Gaussian
//!    sensor noise, applied to every pixel, figure included.
//!
//! Timeline: frames `[0, empty_frames)` show the empty room. The performer then simply
//! *appears* in the reference pose ([`Scene::reference_pose`], a [`Pose::standing`]
//! placed according to [`SceneConfig::placement`], by default centred in the frame)
//! and moves according to [`SceneConfig::motion`]. During
//! `still_frames` the pose is frozen; during `absent_frames` the room is empty again.
//! The motion clock only runs on frames where the performer is in view and not still.
//!
//! Every frame is a pure function of the configuration and the frame index (frames can
//! be rendered in any order), so the same configuration gives bit-identical frames.

pub mod background;
pub mod figure;
pub mod motion;
pub mod rng;
pub mod zoo;

pub use background::{backdrop_image, render_room, Backdrop, RoomStyle};
pub use figure::{
    bones, figure_bounds, figure_mask_into, joints, place, place_standing, render_figure,
    retarget_pose, Clothes, FigureSpec, Joint, JointAngles, Placement, Pose, Proportions,
    ShirtPattern,
};
pub use motion::Motion;

use figure::{clip_box, parts};
use image::{GrayImage, RgbImage, RgbaImage};
use rng::{mix64, SplitMix64};
use serde::{Deserialize, Serialize};

/// Multiplier applied to the background inside the shadow's umbra.
pub const SHADOW_DARKNESS: f64 = 0.62;

/// Shadow coverage above which a pixel counts as shadow in [`FrameTruth::shadow`]
/// (i.e. the background is multiplied by less than `1 − 0.05 × (1 − 0.62) ≈ 0.98`).
pub const SHADOW_MASK_THRESHOLD: f32 = 0.05;

/// Everything that defines a clip. All randomness derives from `seed`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneConfig {
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// Frames per second (motion speed); non-positive or non-finite is treated as 30.
    pub fps: f64,
    /// Nominal clip length: [`Scene::frame_count`]; also the period of the brightness drift.
    pub frames: u32,
    /// Seed for the background details and the sensor noise.
    pub seed: u64,
    /// Standard deviation of the per-pixel, per-channel Gaussian sensor noise (8-bit
    /// levels); 0 disables noise.
    pub noise_sigma: f64,
    /// Amplitude of the global brightness drift: gain `1 + drift_fraction ×
    /// sin(2π i / frames)` (0.05 = ±5% over one clip).
    pub drift_fraction: f64,
    /// From frame `.0` on, every pixel is multiplied by gain `.1` (auto-exposure jump).
    pub exposure_step: Option<(u32, f64)>,
    /// Whether the figure casts a shadow.
    pub shadow: bool,
    /// Frames `[0, empty_frames)` show the empty room (for background learning).
    pub empty_frames: u32,
    /// Frames `[start, end)` during which the performer stands motionless.
    pub still_frames: Option<(u32, u32)>,
    /// The performer stands in the reference pose for this many frames after entering
    /// (`[empty_frames, empty_frames + settle_frames)`, which should not overlap
    /// `still_frames` or `absent_frames`), so the reference is captured before it moves.
    #[serde(default)]
    pub settle_frames: u32,
    /// Frames `[start, end)` during which the performer is out of view (leaves and
    /// comes back in the pose where it left).
    pub absent_frames: Option<(u32, u32)>,
    /// What the performer does.
    pub motion: Motion,
    /// The performer's figure.
    pub figure: FigureSpec,
    /// Body height as a fraction of the frame height.
    pub height_fraction: f64,
    /// Where the reference pose stands in the frame (see [`place`]); absent in a
    /// serialised configuration means [`Placement::Standing`].
    #[serde(default)]
    pub placement: Placement,
    /// What is behind the performer (see [`backdrop_image`]; a photo that cannot be
    /// read falls back to the [`RoomStyle::Studio`] room); absent in a serialised
    /// configuration means [`Backdrop::Studio`].
    #[serde(default)]
    pub backdrop: Backdrop,
}

impl SceneConfig {
    /// The demo clip: 640×480, 30 fps, 240 frames (8 s), [`Motion::Dance`]; 30 empty
    /// frames, still over frames 120–149, exposure step ×1.08 at frame 160, absent over
    /// frames 200–214, noise σ = 3, drift ±5%, shadow on, body 70% of the frame height,
    /// standing centred in the Studio room.
    pub fn demo() -> Self {
        Self {
            width: 640,
            height: 480,
            fps: 30.0,
            frames: 240,
            seed: 2024,
            noise_sigma: 3.0,
            drift_fraction: 0.05,
            exposure_step: Some((160, 1.08)),
            shadow: true,
            empty_frames: 30,
            still_frames: Some((120, 150)),
            settle_frames: 0,
            absent_frames: Some((200, 215)),
            motion: Motion::Dance,
            figure: FigureSpec::performer(),
            height_fraction: 0.7,
            placement: Placement::Standing,
            backdrop: Backdrop::Studio,
        }
    }

    /// A small, quick clip: 320×240, 30 fps, 90 frames (3 s), [`Motion::Wave`]; 10
    /// empty frames, still over frames 50–59, no exposure step, nobody absent, noise
    /// σ = 2, drift ±3%, shadow on, body 70% of the frame height, standing centred in
    /// the Studio room.
    pub fn small_test() -> Self {
        Self {
            width: 320,
            height: 240,
            fps: 30.0,
            frames: 90,
            seed: 7,
            noise_sigma: 2.0,
            drift_fraction: 0.03,
            exposure_step: None,
            shadow: true,
            empty_frames: 10,
            still_frames: Some((50, 60)),
            settle_frames: 0,
            absent_frames: None,
            motion: Motion::Wave,
            figure: FigureSpec::performer(),
            height_fraction: 0.7,
            placement: Placement::Standing,
            backdrop: Backdrop::Studio,
        }
    }

    /// [`SceneConfig::small_test`] at `width`×`height` with `motion`, the performer in
    /// view in every frame (no empty, still or absent frames): for ground-truth tests
    /// that track from the first frame.
    pub fn in_view(width: u32, height: u32, motion: Motion) -> Self {
        Self {
            width,
            height,
            motion,
            empty_frames: 0,
            still_frames: None,
            absent_frames: None,
            ..Self::small_test()
        }
    }
}

/// Ground truth for one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameTruth {
    /// 255 where a pixel centre lies inside the performer, 0 elsewhere.
    pub mask: GrayImage,
    /// 255 where the cast shadow darkens the background (coverage above
    /// [`SHADOW_MASK_THRESHOLD`]) and the performer is not; never overlaps `mask`.
    pub shadow: GrayImage,
    /// The performer's pose, `None` when the performer is not in view.
    pub pose: Option<Pose>,
}

impl FrameTruth {
    /// Empty truth (all-zero masks, no pose) of the given size.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            mask: GrayImage::new(width, height),
            shadow: GrayImage::new(width, height),
            pose: None,
        }
    }
}

/// A renderer for one clip. Construction precomputes the background; rendering a
/// 640×480 frame then takes a few milliseconds in release builds.
///
/// ```
/// use dtm_scene::{Scene, SceneConfig};
///
/// let mut cfg = SceneConfig::small_test();
/// cfg.width = 160;
/// cfg.height = 120;
/// let scene = Scene::new(cfg);
/// // Empty room first, so a background model can learn.
/// let (_, truth) = scene.render(0);
/// assert!(truth.pose.is_none() && truth.mask.pixels().all(|p| p.0[0] == 0));
/// // Then the performer, starting in the reference pose.
/// let first = scene.config().empty_frames;
/// let (rgb, truth) = scene.render(first);
/// assert_eq!(rgb.dimensions(), (160, 120));
/// assert_eq!(truth.pose, Some(scene.reference_pose()));
/// assert!(truth.mask.pixels().filter(|p| p.0[0] == 255).count() > 100);
/// // Bit-identical on re-render.
/// assert_eq!(scene.render(first).0, rgb);
/// ```
#[derive(Clone, Debug)]
pub struct Scene {
    cfg: SceneConfig,
    background: RgbImage,
    reference: Pose,
    noise: Vec<f32>,
    fps: f64,
}

const NOISE_TABLE: usize = 4096;

impl Scene {
    /// Precomputes the background, the reference pose and the noise table.
    pub fn new(cfg: SceneConfig) -> Self {
        let background = backdrop_image(
            &cfg.backdrop,
            cfg.width,
            cfg.height,
            cfg.seed,
            RoomStyle::Studio,
        );
        let reference = place(
            &cfg.figure,
            cfg.width,
            cfg.height,
            cfg.height_fraction,
            cfg.placement,
        );
        let fps = if cfg.fps.is_finite() && cfg.fps > 0.0 {
            cfg.fps
        } else {
            30.0
        };
        let sigma = if cfg.noise_sigma.is_finite() {
            cfg.noise_sigma.max(0.0)
        } else {
            0.0
        };
        let mut g = SplitMix64::new(mix64(cfg.seed ^ 0x006e_6f69_7365));
        let mut raw: Vec<f64> = (0..NOISE_TABLE).map(|_| g.gauss()).collect();
        let mean = raw.iter().sum::<f64>() / NOISE_TABLE as f64;
        let var = raw.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / NOISE_TABLE as f64;
        let sd = var.sqrt().max(1e-9);
        for v in &mut raw {
            *v = (*v - mean) / sd;
        }
        let noise = raw.iter().map(|v| (v * sigma) as f32).collect();
        Self {
            cfg,
            background,
            reference,
            noise,
            fps,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &SceneConfig {
        &self.cfg
    }

    /// Number of frames in the clip (`config().frames`). Indices beyond it still
    /// render, as a continuation of the motion.
    pub fn frame_count(&self) -> u32 {
        self.cfg.frames
    }

    /// The clean background (no figure, shadow, gain or noise).
    pub fn background(&self) -> &RgbImage {
        &self.background
    }

    /// The performer's reference pose: [`Pose::standing`] placed according to
    /// [`SceneConfig::placement`] (see [`place`]; by default horizontally centred, soles
    /// near the bottom of the frame as in [`place_standing`]). Every motion starts here.
    pub fn reference_pose(&self) -> Pose {
        self.reference
    }

    /// Whether the performer is in view at frame `index`.
    pub fn present(&self, index: u32) -> bool {
        index >= self.cfg.empty_frames && !in_range(index, self.cfg.absent_frames)
    }

    /// Motion time in seconds at frame `index`: frames in view and not still since
    /// the performer entered, divided by fps.
    pub fn motion_time(&self, index: u32) -> f64 {
        let e = self.cfg.empty_frames;
        if index <= e {
            return 0.0;
        }
        let span = (e, index);
        let still = self.cfg.still_frames.map(|r| overlap(span, r)).unwrap_or(0);
        let absent = self
            .cfg
            .absent_frames
            .map(|r| overlap(span, r))
            .unwrap_or(0);
        let both = match (self.cfg.still_frames, self.cfg.absent_frames) {
            (Some(s), Some(a)) => overlap(span, (s.0.max(a.0), s.1.min(a.1))),
            _ => 0,
        };
        let settle = overlap(span, (e, e.saturating_add(self.cfg.settle_frames)));
        let active =
            (index - e) as i64 - still as i64 - absent as i64 + both as i64 - settle as i64;
        active.max(0) as f64 / self.fps
    }

    /// The performer's pose at frame `index`, `None` when not in view.
    pub fn pose_at(&self, index: u32) -> Option<Pose> {
        if !self.present(index) {
            return None;
        }
        let t = self.motion_time(index);
        let r = &self.reference;
        let (da, droot) = self.cfg.motion.offset(t, r.height_px);
        Some(Pose {
            root: r.root + droot,
            height_px: r.height_px,
            angles: r.angles.add(&da),
        })
    }

    /// Global gain at frame `index` (drift × exposure step).
    pub fn gain_at(&self, index: u32) -> f64 {
        let n = self.cfg.frames.max(1) as f64;
        let drift = if self.cfg.drift_fraction.is_finite() {
            self.cfg.drift_fraction
        } else {
            0.0
        };
        let mut g = 1.0 + drift * (std::f64::consts::TAU * index as f64 / n).sin();
        if let Some((f, k)) = self.cfg.exposure_step {
            if index >= f && k.is_finite() && k > 0.0 {
                g *= k;
            }
        }
        g.max(0.0)
    }

    /// Renders frame `index` into `rgb` and `truth`, reallocating them when their size
    /// differs from the configured frame size.
    pub fn render_into(&self, index: u32, rgb: &mut RgbImage, truth: &mut FrameTruth) {
        let (w, h) = (self.cfg.width, self.cfg.height);
        if rgb.dimensions() != (w, h) {
            *rgb = RgbImage::new(w, h);
        }
        for m in [&mut truth.mask, &mut truth.shadow] {
            if m.dimensions() != (w, h) {
                *m = GrayImage::new(w, h);
            } else {
                for v in m.pixels_mut() {
                    v.0[0] = 0;
                }
            }
        }
        {
            let dst: &mut [u8] = rgb;
            dst.copy_from_slice(self.background.as_raw());
        }
        let pose = self.pose_at(index);
        truth.pose = pose;
        if let Some(pose) = pose {
            let shadow = if self.cfg.shadow {
                shadow_coverage(&self.cfg.figure, &pose, w, h)
            } else {
                None
            };
            if let Some(sh) = &shadow {
                sh.darken(rgb);
            }
            render_figure(&self.cfg.figure, &pose, rgb, &mut truth.mask);
            if let Some(sh) = &shadow {
                sh.write_mask(&truth.mask, &mut truth.shadow);
            }
        }
        self.finish(index, rgb);
    }

    /// Renders frame `index`.
    pub fn render(&self, index: u32) -> (RgbImage, FrameTruth) {
        let mut rgb = RgbImage::new(self.cfg.width, self.cfg.height);
        let mut truth = FrameTruth::new(self.cfg.width, self.cfg.height);
        self.render_into(index, &mut rgb, &mut truth);
        (rgb, truth)
    }

    /// Gain and sensor noise over the whole frame.
    fn finish(&self, index: u32, rgb: &mut RgbImage) {
        let gain = self.gain_at(index) as f32;
        let noisy = self
            .noise
            .first()
            .is_some_and(|_| self.cfg.noise_sigma > 0.0);
        let data: &mut [u8] = rgb;
        if !noisy {
            if gain != 1.0 {
                for v in data.iter_mut() {
                    *v = (*v as f32 * gain + 0.5).clamp(0.0, 255.0) as u8;
                }
            }
            return;
        }
        let mut g = SplitMix64::new(mix64(
            self.cfg.seed ^ mix64(index as u64 ^ 0xF00D_0000_0000),
        ));
        let tab = &self.noise[..];
        let mask = (NOISE_TABLE - 1) as u64;
        for px in data.chunks_exact_mut(3) {
            let r = g.next_u64();
            let n0 = tab[(r & mask) as usize];
            let n1 = tab[((r >> 12) & mask) as usize];
            let n2 = tab[((r >> 24) & mask) as usize];
            px[0] = (px[0] as f32 * gain + n0 + 0.5).clamp(0.0, 255.0) as u8;
            px[1] = (px[1] as f32 * gain + n1 + 0.5).clamp(0.0, 255.0) as u8;
            px[2] = (px[2] as f32 * gain + n2 + 0.5).clamp(0.0, 255.0) as u8;
        }
    }
}

fn in_range(i: u32, r: Option<(u32, u32)>) -> bool {
    r.is_some_and(|(a, b)| i >= a && i < b)
}

/// Length of the intersection of `[a.0, a.1)` and `[b.0, b.1)`.
fn overlap(a: (u32, u32), b: (u32, u32)) -> u32 {
    let lo = a.0.max(b.0);
    let hi = a.1.min(b.1);
    hi.saturating_sub(lo)
}

/// Shadow coverage in [0, 1] over a pixel box.
struct ShadowBuf {
    x0: u32,
    y0: u32,
    w: u32,
    h: u32,
    cov: Vec<f32>,
}

impl ShadowBuf {
    fn darken(&self, rgb: &mut RgbImage) {
        for y in 0..self.h {
            for x in 0..self.w {
                let c = self.cov[(y * self.w + x) as usize];
                if c > 0.0 {
                    let k = 1.0 - (1.0 - SHADOW_DARKNESS as f32) * c;
                    let p = rgb.get_pixel_mut(self.x0 + x, self.y0 + y);
                    for ch in p.0.iter_mut() {
                        *ch = (*ch as f32 * k + 0.5) as u8;
                    }
                }
            }
        }
    }

    fn write_mask(&self, figure: &GrayImage, out: &mut GrayImage) {
        for y in 0..self.h {
            for x in 0..self.w {
                let c = self.cov[(y * self.w + x) as usize];
                let (gx, gy) = (self.x0 + x, self.y0 + y);
                if c > SHADOW_MASK_THRESHOLD && figure.get_pixel(gx, gy).0[0] == 0 {
                    out.put_pixel(gx, gy, image::Luma([255]));
                }
            }
        }
    }
}

/// Shear of the shadow (horizontal shift per pixel of height above the soles).
const SHADOW_SHEAR: f64 = 0.45;
/// Vertical squash of the shadow.
const SHADOW_SQUASH: f64 = 0.85;

fn shadow_coverage(spec: &FigureSpec, pose: &Pose, w: u32, h: u32) -> Option<ShadowBuf> {
    let ps = parts(spec, pose);
    let (_, hi) = figure_bounds(spec, pose);
    let ys = hi.y; // sole line
    let (k, s) = (SHADOW_SHEAR, SHADOW_SQUASH);
    let fwd = |x: f64, y: f64| (x + k * (ys - y), ys - s * (ys - y));
    let pen = (0.006 * pose.height_px).max(1.0);
    // Shadow-space boxes of the parts.
    let mut boxes = Vec::with_capacity(ps.len());
    let mut all = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for p in &ps {
        let (x0, y0, x1, y1) = p.bbox();
        let m = pen / s + 1.0;
        let (x0, y0, x1, y1) = (x0 - m, y0 - m, x1 + m, y1 + m);
        let mut bb = (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        );
        for (cx, cy) in [(x0, y0), (x1, y0), (x0, y1), (x1, y1)] {
            let (qx, qy) = fwd(cx, cy);
            bb.0 = bb.0.min(qx);
            bb.1 = bb.1.min(qy);
            bb.2 = bb.2.max(qx);
            bb.3 = bb.3.max(qy);
        }
        all.0 = all.0.min(bb.0);
        all.1 = all.1.min(bb.1);
        all.2 = all.2.max(bb.2);
        all.3 = all.3.max(bb.3);
        boxes.push(bb);
    }
    let (ax0, ay0, ax1, ay1) = clip_box(all, w, h)?;
    let (bw, bh) = (ax1 - ax0, ay1 - ay0);
    let mut cov = vec![0.0f32; (bw * bh) as usize];
    for (p, bb) in ps.iter().zip(&boxes) {
        let Some((x0, y0, x1, y1)) = clip_box(*bb, w, h) else {
            continue;
        };
        for qy in y0..y1 {
            let py = ys - (ys - qy as f64) / s;
            let shift = k * (ys - py);
            for qx in x0..x1 {
                let px = qx as f64 - shift;
                let d = p.sd(dtm_core::geom::pt(px, py)) * s;
                if d < pen {
                    let c = if d <= -pen { 1.0 } else { 0.5 - 0.5 * d / pen };
                    let c = (c * c * (3.0 - 2.0 * c)) as f32;
                    let i = ((qy - ay0) * bw + (qx - ax0)) as usize;
                    if c > cov[i] {
                        cov[i] = c;
                    }
                }
            }
        }
    }
    Some(ShadowBuf {
        x0: ax0,
        y0: ay0,
        w: bw,
        h: bh,
        cov,
    })
}

/// The subject's still photograph: `spec` in `pose` over its own room
/// ([`RoomStyle::Lounge`], different from the performer's), with mild sensor noise
/// (σ = 1.5). Alpha is 255 on the figure (exactly [`figure_mask_into`]) and 0 elsewhere.
/// Equal to [`subject_still_on`] with [`Backdrop::Lounge`].
pub fn subject_still(
    spec: &FigureSpec,
    pose: &Pose,
    width: u32,
    height: u32,
    seed: u64,
) -> RgbaImage {
    subject_still_on(spec, pose, width, height, seed, &Backdrop::Lounge)
}

/// Like [`subject_still`] but over `backdrop` ([`backdrop_image`] with the seed
/// derived from `seed`; a photo that cannot be read falls back to the
/// [`RoomStyle::Lounge`] room): [`Backdrop::Studio`] paints the Studio room,
/// [`Backdrop::Lounge`] the Lounge room, [`Backdrop::Photo`] the photograph. Mild
/// sensor noise (σ = 1.5) over the whole picture; alpha is 255 on the figure (exactly
/// [`figure_mask_into`]) and 0 elsewhere.
pub fn subject_still_on(
    spec: &FigureSpec,
    pose: &Pose,
    width: u32,
    height: u32,
    seed: u64,
    backdrop: &Backdrop,
) -> RgbaImage {
    let mut rgb = backdrop_image(backdrop, width, height, seed ^ 0x5AB7, RoomStyle::Lounge);
    let mut mask = GrayImage::new(width, height);
    render_figure(spec, pose, &mut rgb, &mut mask);
    let mut g = SplitMix64::new(mix64(seed ^ 0x57111));
    let mut out = RgbaImage::new(width, height);
    for ((o, c), m) in out.pixels_mut().zip(rgb.pixels()).zip(mask.pixels()) {
        let mut px = [0u8; 4];
        for (dst, &v) in px.iter_mut().zip(c.0.iter()) {
            *dst = (v as f64 + 1.5 * g.gauss() + 0.5).clamp(0.0, 255.0) as u8;
        }
        px[3] = m.0[0];
        *o = image::Rgba(px);
    }
    out
}

/// A warp fixture for benchmarks and peer comparisons: 60 body-like control points in a
/// `w × h` frame (a jittered 6 × 10 lattice, 90 triangles) as they are in the output
/// (bent and moved) and in the still: `(output, still, triangles)`.
pub fn warp_fixture(
    w: u32,
    h: u32,
) -> (
    Vec<dtm_core::geom::Point>,
    Vec<dtm_core::geom::Point>,
    Vec<[usize; 3]>,
) {
    let (cols, rows) = (6usize, 10usize);
    let (bw, bh) = (w as f64 * 0.19, h as f64 * 0.62);
    let (x0, y0) = (w as f64 * 0.4, h as f64 * 0.18);
    let mut src = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            let jitter = ((r * 7 + c * 13) % 5) as f64 - 2.0;
            src.push(dtm_core::geom::pt(
                x0 + bw * c as f64 / (cols - 1) as f64 + jitter,
                y0 + bh * r as f64 / (rows - 1) as f64 - jitter,
            ));
        }
    }
    let dst = src
        .iter()
        .map(|p| {
            dtm_core::geom::pt(
                p.x + 0.03 * w as f64 + 0.04 * w as f64 * (p.y / (0.12 * h as f64)).sin(),
                p.y + 0.02 * h as f64,
            )
        })
        .collect();
    let mut tris = Vec::new();
    for r in 0..rows - 1 {
        for c in 0..cols - 1 {
            let i = r * cols + c;
            tris.push([i, i + 1, i + cols]);
            tris.push([i + 1, i + cols + 1, i + cols]);
        }
    }
    (dst, src, tris)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> SceneConfig {
        let mut c = SceneConfig::small_test();
        c.width = 160;
        c.height = 120;
        c.frames = 40;
        c.empty_frames = 5;
        c.still_frames = Some((15, 20));
        c.absent_frames = Some((25, 28));
        c
    }

    fn count(m: &GrayImage) -> usize {
        m.pixels().filter(|p| p.0[0] == 255).count()
    }

    fn bbox(m: &GrayImage) -> Option<(u32, u32, u32, u32)> {
        let mut b: Option<(u32, u32, u32, u32)> = None;
        for (x, y, p) in m.enumerate_pixels() {
            if p.0[0] == 255 {
                b = Some(match b {
                    None => (x, y, x, y),
                    Some((a, c, d, e)) => (a.min(x), c.min(y), d.max(x), e.max(y)),
                });
            }
        }
        b
    }

    #[test]
    fn deterministic_and_seeded() {
        let a = Scene::new(tiny());
        let b = Scene::new(tiny());
        for i in [0, 6, 12, 30] {
            assert_eq!(a.render(i), b.render(i));
        }
        let mut c2 = tiny();
        c2.seed += 1;
        let c = Scene::new(c2);
        let (ra, ta) = a.render(12);
        let (rc, tc) = c.render(12);
        assert_ne!(ra, rc, "different seed must give different noise");
        assert_eq!(ta.mask, tc.mask);
        // Render order does not matter; render_into reuses buffers.
        let mut rgb = RgbImage::new(1, 1);
        let mut t = FrameTruth::new(3, 3);
        a.render_into(30, &mut rgb, &mut t);
        a.render_into(12, &mut rgb, &mut t);
        assert_eq!((rgb, t), (ra, ta));
    }

    #[test]
    fn empty_and_absent_frames_are_empty() {
        let s = Scene::new(tiny());
        for i in (0..5).chain(25..28) {
            let (_, t) = s.render(i);
            assert!(t.pose.is_none(), "frame {i}");
            assert_eq!(count(&t.mask), 0);
            assert_eq!(count(&t.shadow), 0);
        }
        assert!(s.pose_at(5).is_some() && s.pose_at(28).is_some());
        assert_eq!(s.pose_at(5), Some(s.reference_pose()));
    }

    #[test]
    fn still_frames_hold_the_pose() {
        let s = Scene::new(tiny());
        let p = s.pose_at(15).unwrap();
        for i in 16..20 {
            assert_eq!(s.pose_at(i).unwrap(), p);
        }
        assert_ne!(s.pose_at(21).unwrap(), p);
        // Absent frames pause the clock: the performer comes back where it left.
        assert!((s.motion_time(28) - s.motion_time(25)).abs() < 1e-12);
    }

    #[test]
    fn mask_is_the_figure() {
        let s = Scene::new(SceneConfig::small_test());
        let (rgb, t) = s.render(s.config().empty_frames + 3);
        let n = count(&t.mask);
        let h = s.reference_pose().height_px;
        assert!(n as f64 > 0.05 * h * h && (n as f64) < 0.3 * h * h, "{n}");
        let (x0, y0, x1, y1) = bbox(&t.mask).unwrap();
        let (bw, bh) = ((x1 - x0 + 1) as f64, (y1 - y0 + 1) as f64);
        assert!(bh > 0.9 * h && bh < 1.1 * h, "{bh} vs {h}");
        assert!(bw > 0.25 * h && bw < 0.9 * h, "{bw}");
        assert!(x0 > 0 && y0 > 0 && x1 < 319 && y1 < 239);
        // Figure pixels differ from the background.
        let bg = s.background();
        let mut diff = 0.0;
        for (x, y, p) in t.mask.enumerate_pixels() {
            if p.0[0] == 255 {
                let a = rgb.get_pixel(x, y).0;
                let b = bg.get_pixel(x, y).0;
                diff += (0..3)
                    .map(|c| (a[c] as f64 - b[c] as f64).abs())
                    .sum::<f64>();
            }
        }
        assert!(diff / n as f64 > 30.0, "figure too similar to background");
    }

    #[test]
    fn shadow_is_disjoint_and_darker() {
        let mut cfg = SceneConfig::small_test();
        cfg.drift_fraction = 0.0;
        let s = Scene::new(cfg.clone());
        let i = s.config().empty_frames + 20;
        let (rgb, t) = s.render(i);
        let ns = count(&t.shadow);
        assert!(ns > 500, "shadow too small: {ns}");
        let bg = s.background();
        let (mut sum_s, mut sum_b) = (0.0, 0.0);
        for (x, y, p) in t.shadow.enumerate_pixels() {
            if p.0[0] == 255 {
                assert_eq!(t.mask.get_pixel(x, y).0[0], 0);
                sum_s += rgb.get_pixel(x, y).0.iter().map(|&v| v as f64).sum::<f64>();
                sum_b += bg.get_pixel(x, y).0.iter().map(|&v| v as f64).sum::<f64>();
            }
        }
        assert!(sum_s < 0.8 * sum_b, "{sum_s} vs {sum_b}");
        // Without noise every shadow pixel is strictly darker (or black already).
        cfg.noise_sigma = 0.0;
        let s = Scene::new(cfg);
        let (rgb, t) = s.render(i);
        for (x, y, p) in t.shadow.enumerate_pixels() {
            if p.0[0] == 255 {
                let a: u32 = rgb.get_pixel(x, y).0.iter().map(|&v| v as u32).sum();
                let b: u32 = bg.get_pixel(x, y).0.iter().map(|&v| v as u32).sum();
                assert!(a < b || b == 0, "({x},{y}) {a} !< {b}");
            }
        }
        // Shadow off: no shadow mask, background untouched outside the figure.
        let mut c3 = SceneConfig::small_test();
        c3.shadow = false;
        let (_, t) = Scene::new(c3).render(i);
        assert_eq!(count(&t.shadow), 0);
    }

    #[test]
    fn noise_has_the_configured_sigma() {
        let mut cfg = tiny();
        cfg.noise_sigma = 3.0;
        let s = Scene::new(cfg);
        let (a, _) = s.render(0); // gain is exactly 1 at frame 0
        let bg = s.background();
        let (mut n, mut s1, mut s2) = (0.0, 0.0, 0.0);
        for (p, q) in a.as_raw().iter().zip(bg.as_raw()) {
            if (8..248).contains(q) {
                let d = *p as f64 - *q as f64;
                n += 1.0;
                s1 += d;
                s2 += d * d;
            }
        }
        let mean = s1 / n;
        let sd = (s2 / n - mean * mean).sqrt();
        assert!(
            mean.abs() < 0.2 && (sd - 3.0).abs() < 0.3,
            "mean {mean} sd {sd}"
        );
        assert_ne!(s.render(0).0, s.render(1).0, "noise differs between frames");
    }

    #[test]
    fn gain_drift_and_exposure() {
        let mut cfg = tiny();
        cfg.noise_sigma = 0.0;
        cfg.exposure_step = Some((20, 1.1));
        let s = Scene::new(cfg);
        assert_eq!(s.gain_at(0), 1.0);
        assert!((s.gain_at(10) - 1.03).abs() < 1e-9); // quarter of 40 frames
        assert!((s.gain_at(20) - 1.1).abs() < 1e-9);
        let (a, _) = s.render(0);
        assert_eq!(&a, s.background());
    }

    #[test]
    fn default_motions_stay_in_frame() {
        for motion in Motion::SCRIPTED {
            // ArmsRest brings the arms down to 6° on purpose.
            let min_abduction = if motion == Motion::ArmsRest { 0.1 } else { 0.5 };
            for base in [SceneConfig::demo(), SceneConfig::small_test()] {
                let mut cfg = base;
                cfg.motion = motion;
                let s = Scene::new(cfg);
                let (w, h) = (s.config().width as f64, s.config().height as f64);
                for i in (0..s.frame_count()).step_by(3) {
                    if let Some(p) = s.pose_at(i) {
                        let (lo, hi) = figure_bounds(&s.config().figure, &p);
                        assert!(
                            lo.x > 0.0 && lo.y > 0.0 && hi.x < w - 1.0 && hi.y < h - 1.0,
                            "{motion:?} {i}"
                        );
                        // Arms stay abducted from the torso.
                        assert!(
                            p.angles.left_shoulder >= min_abduction
                                && p.angles.right_shoulder >= min_abduction,
                            "{motion:?} {i}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn translate_moves_rigidly_and_odd_configs_do_not_panic() {
        let mut cfg = tiny();
        cfg.motion = Motion::Translate {
            dx_px_per_s: 60.0,
            dy_px_per_s: 0.0,
        };
        let s = Scene::new(cfg.clone());
        let a = s.pose_at(5).unwrap();
        let b = s.pose_at(11).unwrap();
        assert!((b.root.x - a.root.x - 12.0).abs() < 1e-9);
        assert_eq!(a.angles, b.angles);
        // Leaves the frame without panicking.
        let _ = s.render(500);
        for (w, h) in [(0, 0), (1, 1), (3, 200), (200, 3)] {
            let mut c = cfg.clone();
            c.width = w;
            c.height = h;
            c.fps = 0.0;
            c.frames = 0;
            c.height_fraction = 3.0;
            c.noise_sigma = f64::NAN;
            let s = Scene::new(c);
            let (rgb, t) = s.render(7);
            assert_eq!(rgb.dimensions(), (w, h));
            assert_eq!(t.mask.dimensions(), (w, h));
        }
    }

    #[test]
    fn subject_still_alpha_is_the_figure() {
        let spec = FigureSpec::subject();
        let pose = place_standing(&spec, 200, 240, 0.75);
        let img = subject_still(&spec, &pose, 200, 240, 5);
        let mut m = GrayImage::new(200, 240);
        figure_mask_into(&spec, &pose, &mut m);
        assert!(img.pixels().zip(m.pixels()).all(|(a, b)| a.0[3] == b.0[0]));
        assert!(count(&m) > 2000);
        assert_eq!(img, subject_still(&spec, &pose, 200, 240, 5));
    }

    #[test]
    fn new_fields_default_to_todays_scene() {
        for cfg in [SceneConfig::demo(), SceneConfig::small_test()] {
            assert_eq!(cfg.placement, Placement::Standing);
            assert_eq!(cfg.backdrop, Backdrop::Studio);
        }
        let c = tiny();
        let s = Scene::new(c.clone());
        assert_eq!(
            s.background(),
            &render_room(c.width, c.height, c.seed, RoomStyle::Studio)
        );
        assert_eq!(
            s.reference_pose(),
            place_standing(&c.figure, c.width, c.height, c.height_fraction)
        );
    }

    #[test]
    fn desk_placement_cuts_the_figure_at_the_bottom_edge() {
        let mut cfg = SceneConfig::in_view(320, 240, Motion::Still);
        cfg.placement = Placement::Desk;
        cfg.height_fraction = 1.4;
        let s = Scene::new(cfg);
        let r = s.reference_pose();
        assert!(r.root.y > 240.0, "root {:?} inside the frame", r.root);
        assert!((r.root.x - 159.5).abs() < 1e-12);
        let (lo, _) = figure_bounds(&s.config().figure, &r);
        assert!(lo.y > 0.0 && lo.y < 120.0, "top {}", lo.y);
        let (_, t) = s.render(0);
        let (x0, y0, x1, y1) = bbox(&t.mask).unwrap();
        assert_eq!(y1, 239, "cut by the bottom edge");
        assert!(y0 > 0 && x0 > 0 && x1 < 319);
        // Off-centre placement moves the root horizontally only.
        let mut cfg = SceneConfig::in_view(320, 240, Motion::Still);
        cfg.placement = Placement::OffCentre { x_fraction: 0.3 };
        let p = Scene::new(cfg.clone()).reference_pose();
        cfg.placement = Placement::Standing;
        let q = Scene::new(cfg).reference_pose();
        assert!((p.root.x - 0.3 * 319.0).abs() < 1e-12 && p.root.y == q.root.y);
    }

    #[test]
    fn photo_backdrops() {
        // Missing file: the Studio room.
        let mut cfg = tiny();
        cfg.backdrop = Backdrop::Photo {
            path: "/nonexistent/dtm-scene-photo.png".into(),
        };
        let s = Scene::new(cfg.clone());
        assert_eq!(s.background(), Scene::new(tiny()).background());
        // A small generated photo covers the whole frame.
        let photo = RgbImage::from_fn(30, 30, |x, y| {
            image::Rgb([(20 + 6 * x) as u8, 30, (20 + 6 * y) as u8])
        });
        let path =
            std::env::temp_dir().join(format!("dtm-scene-photo-test-{}.png", std::process::id()));
        photo.save(&path).unwrap();
        cfg.backdrop = Backdrop::Photo {
            path: path.to_string_lossy().into_owned(),
        };
        let s = Scene::new(cfg.clone());
        let still = subject_still_on(
            &FigureSpec::subject(),
            &s.reference_pose(),
            160,
            120,
            5,
            &cfg.backdrop,
        );
        let _ = std::fs::remove_file(&path);
        let bg = s.background();
        assert_eq!(bg.dimensions(), (160, 120));
        assert!(
            bg.pixels().all(|p| (28..=32).contains(&p.0[1])),
            "not the photo"
        );
        // Cover: 30 × 30 scaled to 160 × 160 and cropped vertically, so the full
        // red range spans the width and the middle of the blue range the height.
        let (l, r) = (bg.get_pixel(0, 60).0[0], bg.get_pixel(159, 60).0[0]);
        assert!(l < 30 && r > 180, "{l} {r}");
        let (t, b) = (bg.get_pixel(80, 0).0[2], bg.get_pixel(80, 119).0[2]);
        assert!(t > 35 && t < 70 && b > 140 && b < 175, "{t} {b}");
        // The still over the photo: figure where alpha is set, photo elsewhere.
        let mut m = GrayImage::new(160, 120);
        figure_mask_into(&FigureSpec::subject(), &s.reference_pose(), &mut m);
        assert!(still
            .pixels()
            .zip(m.pixels())
            .all(|(a, b)| a.0[3] == b.0[0]));
        let g: Vec<u8> = still
            .pixels()
            .filter(|p| p.0[3] == 0)
            .map(|p| p.0[1])
            .collect();
        let mean = g.iter().map(|&v| v as f64).sum::<f64>() / g.len() as f64;
        assert!((mean - 30.0).abs() < 1.0, "{mean}");
    }

    #[test]
    fn subject_still_on_matches_subject_still() {
        let spec = FigureSpec::subject();
        let pose = place_standing(&spec, 120, 160, 0.75);
        assert_eq!(
            subject_still(&spec, &pose, 120, 160, 9),
            subject_still_on(&spec, &pose, 120, 160, 9, &Backdrop::Lounge)
        );
        assert_ne!(
            subject_still(&spec, &pose, 120, 160, 9),
            subject_still_on(&spec, &pose, 120, 160, 9, &Backdrop::Studio)
        );
    }

    /// Writes a demo frame and the subject still to /tmp for visual inspection.
    #[test]
    #[ignore]
    fn write_preview_pngs() {
        let s = Scene::new(SceneConfig::demo());
        for i in [0u32, 30, 60, 95, 180] {
            let (rgb, t) = s.render(i);
            rgb.save(format!("/tmp/scene_demo_{i}.png")).unwrap();
            t.mask.save(format!("/tmp/scene_mask_{i}.png")).unwrap();
            t.shadow.save(format!("/tmp/scene_shadow_{i}.png")).unwrap();
        }
        for (name, motion, t) in [
            ("wave", Motion::Wave, 1.25),
            ("elbow", Motion::ElbowBend, 1.5),
        ] {
            let mut cfg = SceneConfig::demo();
            cfg.motion = motion;
            cfg.still_frames = None;
            let s = Scene::new(cfg);
            let i = s.config().empty_frames + (t * 30.0) as u32;
            s.render(i)
                .0
                .save(format!("/tmp/scene_{name}.png"))
                .unwrap();
        }
        let spec = FigureSpec::subject();
        let pose = place_standing(&spec, 480, 640, 0.75);
        let still = subject_still(&spec, &pose, 480, 640, 3);
        still.save("/tmp/scene_subject.png").unwrap();
        image::DynamicImage::ImageRgba8(still)
            .to_rgb8()
            .save("/tmp/scene_subject_rgb.png")
            .unwrap();
    }

    /// Times frame rendering (run with `--release --ignored --nocapture`).
    #[test]
    #[ignore]
    fn time_render() {
        let s = Scene::new(SceneConfig::demo());
        let mut rgb = RgbImage::new(1, 1);
        let mut t = FrameTruth::new(1, 1);
        let start = std::time::Instant::now();
        for i in 30..130 {
            s.render_into(i, &mut rgb, &mut t);
        }
        println!("{:.2} ms/frame", start.elapsed().as_secs_f64() * 10.0);
    }
}
