//! The per-pixel adaptive mixture-of-Gaussians background model (paper 2.1; the
//! Stauffer–Grimson / Zivkovic "MOG2" family), made fast and made robust to what a
//! living-room webcam sees.
//!
//! # Model
//! Each pixel holds up to `components` (≤ [`MAX_COMPONENTS`]) isotropic Gaussians in
//! RGB, sorted by weight. As in MOG2 a colour *fits* a component when its squared
//! distance `d²` to the mean is below `var_threshold_gen_sigma2 · σ²` (it then updates
//! that component), and it is *background* when it is within
//! `var_threshold_sigma2 · σ²` of one of the heaviest components whose cumulative
//! weight stays below `background_ratio`. A colour that fits nothing replaces the
//! weakest component.
//!
//! # Layout and speed
//! State is 16-bit fixed point: means and variances in 8.8, weights in 0.16. The
//! heaviest component lives in a compact "hot" array (12 bytes per pixel); the others
//! in a "cold" array that most pixels never touch. The cold components' weights are
//! stored *relative to* `1 − w₀`: when the heaviest component fits — the common case —
//! every other weight decays by `(1 − α)` exactly as `1 − w₀` does, so their stored
//! values do not change and the cold array is not even read. Updates round to nearest,
//! so a mean still converges to within half a grey level at α = 1/500.
//!
//! # Robustness
//! - **Gain.** Before each frame (learning frames included), a per-channel global gain is estimated as the median
//!   of `frame / background mean` over a sparse grid of stable background pixels
//!   outside the previous silhouette; the frame is divided by it before matching.
//!   Auto-exposure steps and slow brightness drift then leave the mask clean.
//! - **Shadows.** An unmatched colour that is a darker copy of a background component
//!   is not foreground: MOG2's test, brightness ratio `a = x·μ / μ·μ` in
//!   `[shadow_min_brightness, 1]`, but with its own, tighter colour-distortion bound
//!   `‖aμ − x‖² < shadow_distortion_sigma2 · σ²` (MOG2 uses `var_threshold_sigma2 · σ² ·
//!   a²`, which lets skin in front of a beige wall pass for a shadow; sensor noise is
//!   mostly additive, so the bound does not shrink with `a`). Even so dark clothes or
//!   skin in front of a lighter wall of the same hue pass it; a region of shadow pixels
//!   whose border is at least `shadow_enclosed_fraction` foreground lies inside the
//!   performer, not beside it, and is foreground ([`super::shadows`]).
//! - **A performer standing still.** Pixels under the previous frame's silhouette learn
//!   at `silhouette_learning_factor × learning_rate`, so a still performer takes tens of
//!   seconds instead of under two to fade into the background.
//! - **Learning.** The first `learn_frames` frames learn the empty scene with
//!   `α = 1/(t + 1)` (a running mean); nothing is reported meanwhile.

use image::{GrayImage, RgbImage};

use super::cleanup::BitMask;
use super::shadows::{reclaim_enclosed, ReclaimScratch};
use super::BackgroundConfig;

/// Most components per pixel.
pub const MAX_COMPONENTS: usize = 4;

const HIST_BINS: usize = 1024; // gain ratio × 256, up to 4.0
const MIN_GAIN_SAMPLES: u32 = 64;
/// Pixels under the previous silhouette learn on one frame in this many.
const SILHOUETTE_STRIDE: usize = 8;

/// The heaviest component of a pixel, 12 bytes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(C)]
struct Hot {
    /// Mean, 8.8 fixed point.
    m: [u16; 3],
    /// Variance, 8.8 fixed point, (levels)².
    var: u16,
    /// Weight, 0.16 fixed point.
    w: u16,
    /// Number of active components (≥ 1 once initialised).
    n: u16,
}

/// Another component, 12 bytes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(C)]
struct Cold {
    m: [u16; 3],
    var: u16,
    /// Weight relative to `1 − w₀`, 0.16 fixed point.
    r: u16,
    _pad: u16,
}

/// Per-frame statistics of the model.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BackgroundStats {
    /// Frames seen since the last (re)learn.
    pub frames: u64,
    /// Per-channel gain of the last frame relative to the model (1 = unchanged).
    pub gain: [f32; 3],
    /// Gain samples used in the last frame.
    pub gain_samples: u32,
    /// Foreground pixels in the last frame.
    pub foreground_px: u32,
    /// Pixels classified as shadow in the last frame.
    pub shadow_px: u32,
    /// Pixels the heaviest component did not fit in the last frame (the slow path).
    pub slow_px: u32,
}

/// Fixed-point parameters, derived from a [`BackgroundConfig`].
#[derive(Clone, Copy, Debug)]
struct Params {
    k: usize,
    tb_q4: u32,
    tg_q4: u32,
    ratio: f32,
    ratio_q16: u32,
    var_init_q8: u16,
    var_min_q8: i32,
    var_max_q8: i32,
    tau: f32,
    ts: f32,
    shadows: bool,
}

impl Params {
    fn new(c: &BackgroundConfig) -> Self {
        let q8 = |v: f64| (v.clamp(0.5, 250.0) * 256.0).round() as i32;
        let var_min_q8 = q8(c.var_min_levels2);
        let var_max_q8 = q8(c.var_max_levels2).max(var_min_q8);
        let var_init_q8 = q8(c.var_init_levels2).clamp(var_min_q8, var_max_q8) as u16;
        let tb = c.var_threshold_sigma2.clamp(0.0, 1000.0);
        let tg = c.var_threshold_gen_sigma2.clamp(0.0, 1000.0);
        Self {
            k: (c.components as usize).clamp(1, MAX_COMPONENTS),
            tb_q4: (tb * 16.0).round() as u32,
            tg_q4: (tg * 16.0).round() as u32,
            ratio: c.background_ratio.clamp(0.0, 1.0) as f32,
            ratio_q16: (c.background_ratio.clamp(0.0, 1.0) * 65535.0).round() as u32,
            var_init_q8,
            var_min_q8,
            var_max_q8,
            tau: c.shadow_min_brightness.clamp(0.0, 1.0) as f32,
            ts: c.shadow_distortion_sigma2.clamp(0.0, 1000.0) as f32,
            shadows: c.shadow_min_brightness < 1.0,
        }
    }
}

/// Learning rate in 0.16 fixed point (0 = frozen).
#[inline]
fn alpha_q16(a: f64) -> u32 {
    (a.clamp(0.0, 1.0) * 65536.0).round().min(65535.0) as u32
}

/// The heaviest component of every pixel, struct of arrays (10 bytes per pixel).
#[derive(Clone, Debug, Default)]
struct HotSoa {
    m: [Vec<u16>; 3],
    var: Vec<u16>,
    w: Vec<u16>,
    /// Number of active components (read and written by the slow path only).
    n: Vec<u8>,
}

impl HotSoa {
    fn resize(&mut self, n: usize) {
        for v in self.m.iter_mut().chain([&mut self.var, &mut self.w]) {
            v.clear();
            v.resize(n, 0);
        }
        self.n.clear();
        self.n.resize(n, 0);
    }

    #[inline]
    fn get(&self, i: usize) -> Hot {
        Hot {
            m: [self.m[0][i], self.m[1][i], self.m[2][i]],
            var: self.var[i],
            w: self.w[i],
            n: self.n[i] as u16,
        }
    }

    #[inline]
    fn set(&mut self, i: usize, h: &Hot) {
        self.m[0][i] = h.m[0];
        self.m[1][i] = h.m[1];
        self.m[2][i] = h.m[2];
        self.var[i] = h.var;
        self.w[i] = h.w;
        self.n[i] = h.n as u8;
    }
}

/// Per-row buffers of the update.
#[derive(Clone, Debug, Default)]
struct RowScratch {
    /// Gain-compensated colour, 8.8.
    x: [Vec<u16>; 3],
    /// Learning rate per pixel, 0.16.
    a: Vec<u16>,
    /// 0: fitted by the heaviest component; 1: slow path; 3: slow path, and within the
    /// background threshold of the heaviest component.
    flag: Vec<u8>,
}

impl RowScratch {
    fn resize(&mut self, w: usize) {
        for v in self.x.iter_mut().chain([&mut self.a]) {
            v.clear();
            v.resize(w, 0);
        }
        self.flag.clear();
        self.flag.resize(w, 0);
    }
}

/// The background model: see the [module documentation](self).
#[derive(Clone, Debug)]
pub struct BackgroundModel {
    cfg: BackgroundConfig,
    p: Params,
    width: u32,
    height: u32,
    hot: HotSoa,
    cold: Vec<Cold>,
    /// Cold components per pixel in `cold` (at least 1 so that chunking works).
    cold_stride: usize,
    frames: u64,
    hist: Vec<u32>,
    row: RowScratch,
    stats: BackgroundStats,
    /// The last frame's shadow pixels.
    shadow: BitMask,
    reclaim: ReclaimScratch,
}

impl BackgroundModel {
    /// A model for frames of `width × height`; it starts learning with the first frame.
    pub fn new(cfg: &BackgroundConfig, width: u32, height: u32) -> Self {
        let p = Params::new(cfg);
        let mut m = Self {
            cfg: cfg.clone(),
            p,
            width: 0,
            height: 0,
            hot: HotSoa::default(),
            cold: Vec::new(),
            cold_stride: (p.k - 1).max(1),
            frames: 0,
            hist: vec![0; 3 * HIST_BINS],
            row: RowScratch::default(),
            stats: BackgroundStats {
                gain: [1.0; 3],
                ..Default::default()
            },
            shadow: BitMask::default(),
            reclaim: ReclaimScratch::default(),
        };
        m.resize(width, height);
        m
    }

    fn resize(&mut self, width: u32, height: u32) {
        let n = width as usize * height as usize;
        self.width = width;
        self.height = height;
        self.hot.resize(n);
        self.cold.clear();
        self.cold.resize(n * self.cold_stride, Cold::default());
        self.row.resize(width as usize);
        self.frames = 0;
    }

    /// Frame size the model holds.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Whether the model is still learning the empty scene (the next frame will be
    /// learnt, not segmented).
    pub fn is_learning(&self) -> bool {
        self.frames < self.cfg.learn_frames as u64
    }

    /// Forgets everything; the next frames are learnt as the empty scene.
    pub fn relearn(&mut self) {
        self.frames = 0;
    }

    /// New parameters: kept learnt state unless the number of components changes (then
    /// the model starts learning again).
    pub fn set_config(&mut self, cfg: &BackgroundConfig) {
        if cfg.components != self.cfg.components {
            *self = Self::new(cfg, self.width, self.height);
            return;
        }
        self.cfg = cfg.clone();
        self.p = Params::new(cfg);
    }

    /// Statistics of the last frame.
    pub fn stats(&self) -> BackgroundStats {
        self.stats
    }

    /// The background as an image: each pixel's heaviest component's mean.
    #[allow(clippy::needless_range_loop)]
    pub fn background_image(&self) -> RgbImage {
        let mut img = RgbImage::new(self.width, self.height);
        for (i, px) in img.as_mut().chunks_exact_mut(3).enumerate() {
            for c in 0..3 {
                px[c] = ((self.hot.m[c][i] as u32 + 128) >> 8).min(255) as u8;
            }
        }
        img
    }

    /// Learns from `frame` and classifies it. Writes the raw foreground as bytes into
    /// `fg_gray` (255 = foreground, 0 = background or shadow) and as bits into
    /// `fg_bits`; both are resized to the frame when needed. Pixels set in `exclude` (the
    /// previous silhouette, if its size matches) learn at the reduced rate. Returns
    /// whether this frame was a learning frame (then the outputs are all clear).
    ///
    /// A frame of another size re-initialises the model (and starts learning).
    /// Allocates nothing once the sizes are settled and the shadow mask has had its most
    /// runs (the enclosed shadow regions' buffers grow with them).
    pub fn update(
        &mut self,
        frame: &RgbImage,
        exclude: Option<&BitMask>,
        fg_gray: &mut GrayImage,
        fg_bits: &mut BitMask,
    ) -> bool {
        let (w, h) = frame.dimensions();
        if (w, h) != (self.width, self.height) {
            self.resize(w, h);
        }
        fg_bits.resize(w, h);
        self.shadow.resize(w, h); // cleared
        let n = w as usize * h as usize;
        if fg_gray.dimensions() != (w, h) {
            *fg_gray = GrayImage::new(w, h);
        }
        let fg_gray: &mut [u8] = fg_gray;
        let learning = self.is_learning();
        let t = self.frames;
        self.frames += 1;
        self.stats.frames = self.frames;
        self.stats.foreground_px = 0;
        self.stats.shadow_px = 0;
        self.stats.slow_px = 0;
        if n == 0 {
            return learning;
        }
        if t == 0 {
            self.init(frame);
            fg_gray.fill(0);
            self.stats.gain = [1.0; 3];
            return true;
        }
        let exclude = exclude.filter(|e| e.width() == w && e.height() == h && !learning);
        let (a_bg, a_fg) = self.rates_q16(t, learning);
        let a_fg_strided = (a_fg * SILHOUETTE_STRIDE as u32).min(32767) as u16;
        // During learning too: the model then learns the scene at the first frame's
        // exposure, and drift during learning does not inflate the variances.
        let ginv = self.estimate_gain(frame, exclude);
        let p = self.p;
        let wpr = fg_bits.words_per_row();
        let wu = w as usize;
        let cs = self.cold_stride;
        let mut counts = [0u32; 4];
        let row = &mut self.row;
        let hot = &mut self.hot;
        let rows = frame
            .as_raw()
            .chunks_exact(wu * 3)
            .zip(self.cold.chunks_exact_mut(wu * cs))
            .zip(fg_gray.chunks_exact_mut(wu))
            .zip(fg_bits.words_mut().chunks_exact_mut(wpr))
            .zip(self.shadow.words_mut().chunks_exact_mut(wpr))
            .enumerate();
        for (y, ((((src, cold), gray), bits), shadow)) in rows {
            let base = y * wu;
            row.a.fill(a_bg as u16);
            if let Some(e) = exclude {
                let phase = (t as usize).wrapping_add(y.wrapping_mul(3));
                silhouette_rates(&mut row.a, e.row(y as u32), phase, a_fg_strided);
            }
            let hr = base..base + wu;
            {
                let [hm0, hm1, hm2] = &mut hot.m;
                fast_row(
                    &p,
                    src,
                    ginv,
                    &mut row.x,
                    &row.a,
                    &mut row.flag,
                    [
                        &mut hm0[hr.clone()],
                        &mut hm1[hr.clone()],
                        &mut hm2[hr.clone()],
                    ],
                    &mut hot.var[hr.clone()],
                    &mut hot.w[hr],
                );
            }
            gray.fill(0);
            bits.fill(0);
            let out = SlowRow {
                cold,
                cold_stride: cs,
                gray,
                bits,
                shadow,
            };
            slow_row(&p, row, hot, base, out, &mut counts);
        }
        self.finish_classes(learning, fg_bits, fg_gray, &counts);
        learning
    }

    /// After the rows: clear outputs while learning, else the enclosed shadow regions
    /// given back; the statistics.
    fn finish_classes(
        &mut self,
        learning: bool,
        fg_bits: &mut BitMask,
        fg_gray: &mut [u8],
        counts: &[u32; 4],
    ) {
        if learning {
            fg_gray.fill(0);
            fg_bits.clear();
            self.shadow.clear();
        } else {
            let given_back =
                self.shadows_enclosed(fg_bits, fg_gray, counts[Class::Shadow as usize]);
            self.stats.foreground_px = counts[Class::Foreground as usize] + given_back;
            self.stats.shadow_px = counts[Class::Shadow as usize] - given_back;
        }
        self.stats.slow_px = counts.iter().sum();
    }

    /// Gives the shadow regions inside the foreground back to it
    /// (`shadow_enclosed_fraction`, see [`super::shadows`]); returns their pixels.
    fn shadows_enclosed(
        &mut self,
        fg_bits: &mut BitMask,
        fg_gray: &mut [u8],
        shadow_px: u32,
    ) -> u32 {
        let fraction = self.cfg.shadow_enclosed_fraction;
        if shadow_px == 0 || fraction >= 1.0 {
            return 0;
        }
        let added = reclaim_enclosed(fg_bits, &mut self.shadow, fraction, &mut self.reclaim);
        super::label::paint_runs(fg_gray, self.width as usize, &self.reclaim.reclaimed);
        added
    }

    /// The last frame's shadow pixels (the shadow test's, less those given back to the
    /// foreground).
    pub fn shadow_bits(&self) -> &BitMask {
        &self.shadow
    }

    /// The learning rates (0.16) of the background and of the pixels under the
    /// silhouette at frame `t`: while learning, both 1/(t+1) but at least the learning
    /// rate. Below 0.5, which keeps the fast path's products within i32.
    fn rates_q16(&self, t: u64, learning: bool) -> (u32, u32) {
        if learning {
            let a = alpha_q16((1.0 / (t as f64 + 1.0)).max(self.cfg.learning_rate)).min(32767);
            (a, a)
        } else {
            (
                alpha_q16(self.cfg.learning_rate).min(32767),
                alpha_q16(self.cfg.learning_rate * self.cfg.silhouette_learning_factor).min(32767),
            )
        }
    }

    /// First frame: one component per pixel, the frame itself.
    fn init(&mut self, frame: &RgbImage) {
        let v = self.p.var_init_q8;
        for (i, px) in frame.as_raw().chunks_exact(3).enumerate() {
            let h = Hot {
                m: [
                    (px[0] as u16) << 8,
                    (px[1] as u16) << 8,
                    (px[2] as u16) << 8,
                ],
                var: v,
                w: 65535,
                n: 1,
            };
            self.hot.set(i, &h);
        }
        self.cold.fill(Cold::default());
    }

    /// Per-channel inverse gains (0.16 fixed point, ×65536/g): median of frame / mean
    /// over a sparse grid of stable background pixels outside `exclude`.
    #[allow(clippy::needless_range_loop)]
    fn estimate_gain(&mut self, frame: &RgbImage, exclude: Option<&BitMask>) -> [u32; 3] {
        let gmax = self.cfg.gain_max_ratio.clamp(1.0, 4.0);
        self.stats.gain = [1.0; 3];
        self.stats.gain_samples = 0;
        if gmax <= 1.0 {
            return [65536; 3];
        }
        let (w, h) = (self.width as usize, self.height as usize);
        // At least ~1000 samples on small frames.
        let step = (self.cfg.gain_sample_step_px.max(1) as usize)
            .min(((w * h / 1024) as f64).sqrt().max(1.0) as usize);
        self.hist.fill(0);
        let src = frame.as_raw();
        let mut samples = 0u32;
        let off = step / 2;
        for y in (off.min(h - 1)..h).step_by(step) {
            let ex = exclude.map(|e| e.row(y as u32));
            for x in (off.min(w - 1)..w).step_by(step) {
                if let Some(r) = ex {
                    if (r[x >> 6] >> (x & 63)) & 1 != 0 {
                        continue;
                    }
                }
                let i = y * w + x;
                if self.hot.w[i] < 32768 {
                    continue;
                }
                let px = &src[i * 3..i * 3 + 3];
                let mut ok = true;
                let mut bins = [0usize; 3];
                for c in 0..3 {
                    let m = self.hot.m[c][i] as u32;
                    let v = px[c] as u32;
                    if !(16 * 256..=245 * 256).contains(&m) || !(4..=250).contains(&v) {
                        ok = false;
                        break;
                    }
                    // ratio × 256 = v / (m / 256) × 256
                    bins[c] = (v as f32 * 65536.0 / m as f32 + 0.5) as usize;
                    if bins[c] >= HIST_BINS {
                        ok = false;
                        break;
                    }
                }
                if ok {
                    samples += 1;
                    for c in 0..3 {
                        self.hist[c * HIST_BINS + bins[c]] += 1;
                    }
                }
            }
        }
        self.stats.gain_samples = samples;
        if samples < MIN_GAIN_SAMPLES {
            return [65536; 3];
        }
        let mut ginv = [65536u32; 3];
        for c in 0..3 {
            let hist = &self.hist[c * HIST_BINS..(c + 1) * HIST_BINS];
            let half = samples.div_ceil(2);
            let mut acc = 0u32;
            let mut g = 1.0f64;
            for (b, &cnt) in hist.iter().enumerate() {
                if acc + cnt >= half {
                    // Interpolate within the bin.
                    let frac = if cnt > 0 {
                        (half - acc) as f64 / cnt as f64
                    } else {
                        0.5
                    };
                    g = (b as f64 - 0.5 + frac) / 256.0;
                    break;
                }
                acc += cnt;
            }
            let g = g.clamp(1.0 / gmax, gmax);
            self.stats.gain[c] = g as f32;
            ginv[c] = (65536.0 / g).round() as u32;
        }
        ginv
    }
}

/// Under the silhouette (the set bits of `excluded`), each pixel learns on one frame
/// in SILHOUETTE_STRIDE at that many times the (small) rate: the same expected rate,
/// at a fraction of the slow path's cost. `phase` staggers the frames along the row.
fn silhouette_rates(a: &mut [u16], excluded: &[u64], phase: usize, a_strided: u16) {
    for (wi, &word) in excluded.iter().enumerate() {
        let mut word = word;
        while word != 0 {
            let x = wi * 64 + word.trailing_zeros() as usize;
            word &= word - 1;
            if let Some(a) = a.get_mut(x) {
                let on = (x.wrapping_add(phase) % SILHOUETTE_STRIDE) == 0;
                *a = if on { a_strided } else { 0 };
            }
        }
    }
}

/// One row's outputs of the slow path: its cold components and its foreground as
/// bytes and bits (cleared by the caller).
struct SlowRow<'a> {
    cold: &'a mut [Cold],
    cold_stride: usize,
    gray: &'a mut [u8],
    bits: &'a mut [u64],
    shadow: &'a mut [u64],
}

/// The slow path for the pixels the fast path flagged in `row` (skipping 8 at a
/// time): classifies them, marks the foreground in `out`, counts each class.
#[inline]
fn slow_row(
    p: &Params,
    row: &RowScratch,
    hot: &mut HotSoa,
    base: usize,
    out: SlowRow<'_>,
    counts: &mut [u32; 4],
) {
    let cs = out.cold_stride;
    for (ci, chunk) in row.flag.chunks(8).enumerate() {
        if chunk.iter().all(|&f| f == 0) {
            continue;
        }
        for (j, &f) in chunk.iter().enumerate() {
            if f == 0 {
                continue;
            }
            let x = ci * 8 + j;
            let i = base + x;
            let mut hp = hot.get(i);
            let xq = [row.x[0][x] as u32, row.x[1][x] as u32, row.x[2][x] as u32];
            let class = slow(
                p,
                xq,
                row.a[x] as u32,
                &mut hp,
                &mut out.cold[x * cs..(x + 1) * cs],
                f & 2 != 0,
            );
            hot.set(i, &hp);
            counts[class as usize] += 1;
            if class == Class::Foreground {
                out.gray[x] = 255;
                out.bits[x >> 6] |= 1u64 << (x & 63);
            } else if class == Class::Shadow {
                out.shadow[x >> 6] |= 1u64 << (x & 63);
            }
        }
    }
}

/// The fast path over one row: gain compensation, then, where the heaviest component
/// fits, its update; every other pixel is flagged for [`slow`]. Dispatches to an AVX2
/// build of the same code when the CPU has it.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn fast_row(
    p: &Params,
    src: &[u8],
    ginv: [u32; 3],
    x: &mut [Vec<u16>; 3],
    a: &[u16],
    flag: &mut [u8],
    m: [&mut [u16]; 3],
    var: &mut [u16],
    w: &mut [u16],
) {
    let [x0, x1, x2] = x;
    let [m0, m1, m2] = m;
    let k = Kernel {
        tg: p.tg_q4 as i32,
        tb: p.tb_q4 as i32,
        vmin: p.var_min_q8,
        vmax: p.var_max_q8,
    };
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe {
                gain_avx2(src, ginv, x0, x1, x2);
                fit_avx2(k, x0, x1, x2, a, flag, m0, m1, m2, var, w);
            }
            return;
        }
    }
    gain_impl(src, ginv, x0, x1, x2);
    fit_impl(k, x0, x1, x2, a, flag, m0, m1, m2, var, w);
}

/// Thresholds of the fast path (≤ 1600 in q4, variances ≤ 64000 in q8: products fit
/// in i32).
#[derive(Clone, Copy)]
struct Kernel {
    tg: i32,
    tb: i32,
    vmin: i32,
    vmax: i32,
}

/// [`gain_impl`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn gain_avx2(src: &[u8], ginv: [u32; 3], x0: &mut [u16], x1: &mut [u16], x2: &mut [u16]) {
    gain_impl(src, ginv, x0, x1, x2);
}

/// De-interleaves a row and divides it by the gain: 8.8 fixed point.
#[inline(always)]
fn gain_impl(src: &[u8], ginv: [u32; 3], x0: &mut [u16], x1: &mut [u16], x2: &mut [u16]) {
    for (((px, r), g), b) in src
        .chunks_exact(3)
        .zip(x0.iter_mut())
        .zip(x1.iter_mut())
        .zip(x2.iter_mut())
    {
        *r = ((px[0] as u32 * ginv[0]) >> 8).min(65535) as u16;
        *g = ((px[1] as u32 * ginv[1]) >> 8).min(65535) as u16;
        *b = ((px[2] as u32 * ginv[2]) >> 8).min(65535) as u16;
    }
}

/// Eight u16 of `s` from `i`, widened to i32 lanes. Safety: `i + 8 <= s.len()`, AVX2.
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn ld(s: &[u16], i: usize) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::*;
    unsafe { _mm256_cvtepu16_epi32(_mm_loadu_si128(s.as_ptr().add(i) as *const __m128i)) }
}

/// Stores eight i32 lanes (each in [0, 65535]) as u16 into `s` from `i`. Safety:
/// `i + 8 <= s.len()`, AVX2.
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn st(s: &mut [u16], i: usize, v: std::arch::x86_64::__m256i) {
    use std::arch::x86_64::*;
    unsafe {
        // Values are in [0, 65535]: unsigned saturation is exact.
        let p = _mm256_permute4x64_epi64::<0x08>(_mm256_packus_epi32(v, v));
        _mm_storeu_si128(
            s.as_mut_ptr().add(i) as *mut __m128i,
            _mm256_castsi256_si128(p),
        );
    }
}

/// [`fit_impl`] with AVX2 intrinsics, 8 pixels per step (i32 lanes); the tail goes
/// through [`fit_impl`]. Bit-identical to it (tested).
#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx2")]
unsafe fn fit_avx2(
    k: Kernel,
    x0: &[u16],
    x1: &[u16],
    x2: &[u16],
    a: &[u16],
    flag: &mut [u8],
    m0: &mut [u16],
    m1: &mut [u16],
    m2: &mut [u16],
    var: &mut [u16],
    w: &mut [u16],
) {
    use std::arch::x86_64::*;
    let n = flag.len().min(a.len()).min(var.len()).min(w.len());
    let n = n.min(m0.len()).min(m1.len()).min(m2.len());
    let n = n.min(x0.len()).min(x1.len()).min(x2.len());
    let body = n / 8 * 8;
    // SAFETY (whole block): every load and store touches elements [i, i + 8) with
    // i + 8 <= body <= the length of each slice; unaligned accesses are used.
    unsafe {
        let tg = _mm256_set1_epi32(k.tg);
        let tb = _mm256_set1_epi32(k.tb);
        let vmin = _mm256_set1_epi32(k.vmin);
        let vmax = _mm256_set1_epi32(k.vmax);
        let half = _mm256_set1_epi32(32768);
        let r128 = _mm256_set1_epi32(128);
        let full = _mm256_set1_epi32(65535);
        let one = _mm256_set1_epi32(1);
        let two = _mm256_set1_epi32(2);
        let mut i = 0;
        while i < body {
            let (o0, o1, o2) = (ld(m0, i), ld(m1, i), ld(m2, i));
            let d0 = _mm256_sub_epi32(ld(x0, i), o0);
            let d1 = _mm256_sub_epi32(ld(x1, i), o1);
            let d2 = _mm256_sub_epi32(ld(x2, i), o2);
            let e0 = _mm256_srai_epi32::<4>(d0);
            let e1 = _mm256_srai_epi32::<4>(d1);
            let e2 = _mm256_srai_epi32::<4>(d2);
            let dist2 = _mm256_add_epi32(
                _mm256_add_epi32(_mm256_mullo_epi32(e0, e0), _mm256_mullo_epi32(e1, e1)),
                _mm256_mullo_epi32(e2, e2),
            );
            let v = ld(var, i);
            let lhs = _mm256_slli_epi32::<4>(dist2);
            let fit = _mm256_cmpgt_epi32(_mm256_mullo_epi32(tg, v), lhs);
            let bg = _mm256_cmpgt_epi32(_mm256_mullo_epi32(tb, v), lhs);
            let ai = ld(a, i);
            let upd = |o: __m256i, d: __m256i| {
                _mm256_add_epi32(
                    o,
                    _mm256_srai_epi32::<16>(_mm256_add_epi32(_mm256_mullo_epi32(d, ai), half)),
                )
            };
            let n0 = upd(o0, d0);
            let n1 = upd(o1, d1);
            let n2 = upd(o2, d2);
            let dv = _mm256_sub_epi32(_mm256_srai_epi32::<4>(dist2), _mm256_srai_epi32::<4>(v));
            let a12 = _mm256_srai_epi32::<4>(ai);
            let nv = _mm256_add_epi32(
                v,
                _mm256_srai_epi32::<8>(_mm256_add_epi32(_mm256_mullo_epi32(dv, a12), r128)),
            );
            let nv = _mm256_min_epi32(_mm256_max_epi32(nv, vmin), vmax);
            let wt = ld(w, i);
            let nw = _mm256_add_epi32(
                wt,
                _mm256_srai_epi32::<16>(_mm256_add_epi32(
                    _mm256_mullo_epi32(_mm256_sub_epi32(full, wt), ai),
                    half,
                )),
            );
            st(m0, i, _mm256_blendv_epi8(o0, n0, fit));
            st(m1, i, _mm256_blendv_epi8(o1, n1, fit));
            st(m2, i, _mm256_blendv_epi8(o2, n2, fit));
            st(var, i, _mm256_blendv_epi8(v, nv, fit));
            st(w, i, _mm256_blendv_epi8(wt, nw, fit));
            // flag = 1 where not fitted, | 2 where also within the background threshold.
            let f = _mm256_andnot_si256(fit, _mm256_or_si256(one, _mm256_and_si256(bg, two)));
            let f16 = _mm256_permute4x64_epi64::<0x08>(_mm256_packus_epi32(f, f));
            let f8 = _mm_packus_epi16(_mm256_castsi256_si128(f16), _mm256_castsi256_si128(f16));
            _mm_storel_epi64(flag.as_mut_ptr().add(i) as *mut __m128i, f8);
            i += 8;
        }
    }
    fit_impl(
        k,
        &x0[body..n],
        &x1[body..n],
        &x2[body..n],
        &a[body..n],
        &mut flag[body..n],
        &mut m0[body..n],
        &mut m1[body..n],
        &mut m2[body..n],
        &mut var[body..n],
        &mut w[body..n],
    );
}

/// Fit test against the heaviest component and its update, branch-free so that it
/// vectorises. Products that overflow only occur in lanes whose result is discarded
/// (hence the wrapping operations).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn fit_impl(
    k: Kernel,
    x0: &[u16],
    x1: &[u16],
    x2: &[u16],
    a: &[u16],
    flag: &mut [u8],
    m0: &mut [u16],
    m1: &mut [u16],
    m2: &mut [u16],
    var: &mut [u16],
    w: &mut [u16],
) {
    let n = flag
        .len()
        .min(a.len())
        .min(var.len())
        .min(w.len())
        .min(m0.len())
        .min(m1.len())
        .min(m2.len());
    let n = n.min(x0.len()).min(x1.len()).min(x2.len());
    let (x0, x1, x2, a) = (&x0[..n], &x1[..n], &x2[..n], &a[..n]);
    let (m0, m1, m2) = (&mut m0[..n], &mut m1[..n], &mut m2[..n]);
    let (var, w, flag) = (&mut var[..n], &mut w[..n], &mut flag[..n]);
    for i in 0..n {
        let (o0, o1, o2) = (m0[i] as i32, m1[i] as i32, m2[i] as i32);
        let d0 = x0[i] as i32 - o0;
        let d1 = x1[i] as i32 - o1;
        let d2 = x2[i] as i32 - o2;
        let (e0, e1, e2) = (d0 >> 4, d1 >> 4, d2 >> 4);
        let dist2 = e0 * e0 + e1 * e1 + e2 * e2; // q8, < 2^26
        let v = var[i] as i32;
        let lhs = dist2 * 16;
        let fit = lhs < k.tg * v;
        let bg = lhs < k.tb * v;
        let ai = a[i] as i32;
        let n0 = o0 + (d0.wrapping_mul(ai).wrapping_add(32768) >> 16);
        let n1 = o1 + (d1.wrapping_mul(ai).wrapping_add(32768) >> 16);
        let n2 = o2 + (d2.wrapping_mul(ai).wrapping_add(32768) >> 16);
        let dv = (dist2 >> 4) - (v >> 4); // q4
        let nv = (v + (dv.wrapping_mul(ai >> 4).wrapping_add(128) >> 8)).clamp(k.vmin, k.vmax);
        let wt = w[i] as i32;
        let nw = wt + ((65535 - wt).wrapping_mul(ai).wrapping_add(32768) >> 16);
        // Unconditional stores of selects (no branches in the loop).
        m0[i] = if fit { n0 } else { o0 } as u16;
        m1[i] = if fit { n1 } else { o1 } as u16;
        m2[i] = if fit { n2 } else { o2 } as u16;
        var[i] = if fit { nv } else { v } as u16;
        w[i] = if fit { nw } else { wt } as u16;
        flag[i] = (!fit) as u8 | (((bg && !fit) as u8) << 1);
    }
}

/// Outcome of one pixel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
enum Class {
    /// Foreground.
    Foreground = 1,
    /// A shadow of the background.
    Shadow = 2,
    /// Background, found by the slow path.
    Slow = 3,
}

/// Squared distance in 8.8 units² / 256 (q8), as on the fast path.
#[inline(always)]
fn dist2_q8(x: [u32; 3], m: [u16; 3]) -> u32 {
    let e = [
        (x[0] as i32 - m[0] as i32) >> 4,
        (x[1] as i32 - m[1] as i32) >> 4,
        (x[2] as i32 - m[2] as i32) >> 4,
    ];
    (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]) as u32
}

/// The slow path: the other components, the shadow test, and the update with
/// replacement and re-sorting. Components stay in their 16-bit form; only weights are
/// decoded.
#[cold]
#[inline(never)]
fn slow(p: &Params, x: [u32; 3], a: u32, hot: &mut Hot, cold: &mut [Cold], bg0: bool) -> Class {
    let mut n = (hot.n as usize).clamp(1, p.k);
    let w0 = hot.w as u32;
    let rest = 65535 - w0;
    let mut bg = bg0;
    let mut total = w0;
    let mut fit = 0usize;
    for k in 1..n {
        let q = &cold[k - 1];
        let lhs = dist2_q8(x, q.m) * 16;
        let var = q.var as u32;
        if !bg && total < p.ratio_q16 && lhs < p.tb_q4 * var {
            bg = true;
        }
        if lhs < p.tg_q4 * var {
            fit = k;
            break;
        }
        total += (q.r as u32 * rest) >> 16;
    }
    let class = if bg {
        Class::Slow
    } else if p.shadows && is_shadow(p, x, hot, &cold[..n - 1]) {
        Class::Shadow
    } else {
        Class::Foreground
    };
    if a == 0 {
        return class;
    }
    // Decode: raw components [m0, m1, m2, var] and f32 weights.
    let alpha = a as f32 / 65536.0;
    let mut raw = [[0u16; 4]; MAX_COMPONENTS];
    let mut wt = [0f32; MAX_COMPONENTS];
    raw[0] = [hot.m[0], hot.m[1], hot.m[2], hot.var];
    wt[0] = w0 as f32 / 65535.0;
    let restf = rest as f32 / 65535.0;
    for k in 1..n {
        let q = &cold[k - 1];
        raw[k] = [q.m[0], q.m[1], q.m[2], q.var];
        wt[k] = q.r as f32 / 65535.0 * restf;
    }
    let decay = 1.0 - alpha;
    for v in wt.iter_mut().take(n) {
        *v *= decay;
    }
    let moved = if fit > 0 {
        wt[fit] += alpha;
        let rho = (alpha / wt[fit].max(1e-6)).min(1.0);
        let r = &mut raw[fit];
        let d2 = dist2_q8(x, [r[0], r[1], r[2]]) as f32;
        for c in 0..3 {
            let m = r[c] as f32;
            r[c] = (m + rho * (x[c] as f32 - m)).round().clamp(0.0, 65535.0) as u16;
        }
        let v = r[3] as f32;
        r[3] = (v + rho * (d2 - v))
            .round()
            .clamp(p.var_min_q8 as f32, p.var_max_q8 as f32) as u16;
        fit
    } else {
        // Replace the weakest (or add one), weight α; the others share 1 − α.
        let slot = if n < p.k { n } else { n - 1 };
        if slot == n {
            n += 1;
        }
        wt[slot] = 0.0;
        let others: f32 = wt[..n].iter().sum();
        let scale = if others > 1e-9 {
            (1.0 - alpha) / others
        } else {
            0.0
        };
        for v in wt.iter_mut().take(n) {
            *v *= scale;
        }
        wt[slot] = if others > 1e-9 { alpha } else { 1.0 };
        let xm = |c: usize| x[c].min(65535) as u16;
        raw[slot] = [xm(0), xm(1), xm(2), p.var_init_q8];
        slot
    };
    // Keep sorted by weight: only the changed component can move up.
    let mut k = moved;
    while k > 0 && wt[k] > wt[k - 1] {
        wt.swap(k, k - 1);
        raw.swap(k, k - 1);
        k -= 1;
    }
    // Encode.
    let w0q = (wt[0].clamp(0.0, 1.0) * 65535.0).round() as u16;
    *hot = Hot {
        m: [raw[0][0], raw[0][1], raw[0][2]],
        var: raw[0][3],
        w: w0q,
        n: n as u16,
    };
    let rest = 1.0 - w0q as f32 / 65535.0;
    let inv = if rest > 1e-6 { 65535.0 / rest } else { 0.0 };
    for k in 1..n {
        let r = (wt[k] * inv).round().clamp(0.0, 65535.0) as u16;
        cold[k - 1] = Cold {
            m: [raw[k][0], raw[k][1], raw[k][2]],
            var: raw[k][3],
            r,
            _pad: 0,
        };
    }
    class
}

/// MOG2's shadow test against the background components (heaviest first, while the
/// cumulative weight stays within `background_ratio`), with its own distortion bound.
#[inline]
fn is_shadow(p: &Params, x: [u32; 3], hot: &Hot, cold: &[Cold]) -> bool {
    let xf = [x[0] as f32, x[1] as f32, x[2] as f32];
    let test = |m: [u16; 3], var: u16| {
        let m = [m[0] as f32, m[1] as f32, m[2] as f32];
        let mm = m[0] * m[0] + m[1] * m[1] + m[2] * m[2];
        if mm < 65536.0 {
            return false;
        }
        let a = (xf[0] * m[0] + xf[1] * m[1] + xf[2] * m[2]) / mm;
        if !(a >= p.tau && a <= 1.0) {
            return false;
        }
        let d = [a * m[0] - xf[0], a * m[1] - xf[1], a * m[2] - xf[2]];
        // 8.8 units: squared distance / 65536 is in levels², var / 256 too.
        let d2 = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) / 65536.0;
        d2 < p.ts * (var as f32 / 256.0)
    };
    if test(hot.m, hot.var) {
        return true;
    }
    let rest = (65535 - hot.w as u32) as f32 / 65535.0;
    let mut total = hot.w as f32 / 65535.0;
    for q in cold {
        if total >= p.ratio {
            break;
        }
        if test(q.m, q.var) {
            return true;
        }
        total += q.r as f32 / 65535.0 * rest;
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(w: u32, h: u32, rgb: [u8; 3]) -> RgbImage {
        RgbImage::from_pixel(w, h, image::Rgb(rgb))
    }

    fn run(m: &mut BackgroundModel, f: &RgbImage) -> (bool, Vec<u8>) {
        let mut g = GrayImage::new(0, 0);
        let mut b = BitMask::default();
        let l = m.update(f, None, &mut g, &mut b);
        assert_eq!(
            b.count_ones(),
            g.iter().filter(|&&v| v == 255).count() as u64
        );
        (l, g.into_raw())
    }

    #[test]
    fn learns_then_detects_and_sees_shadows() {
        let cfg = BackgroundConfig {
            learn_frames: 5,
            ..Default::default()
        };
        let mut m = BackgroundModel::new(&cfg, 70, 3);
        let bg = flat(70, 3, [120, 140, 160]);
        for _ in 0..5 {
            assert!(run(&mut m, &bg).0);
        }
        assert!(!m.is_learning());
        let (l, g) = run(&mut m, &bg);
        assert!(!l && g.iter().all(|&v| v == 0));
        let mut f = bg.clone();
        for x in 10..20 {
            f.put_pixel(x, 1, image::Rgb([20, 200, 40])); // foreground
        }
        for x in 30..40 {
            f.put_pixel(x, 1, image::Rgb([72, 84, 96])); // 60% shadow
        }
        let (_, g) = run(&mut m, &f);
        for x in 0..70usize {
            assert_eq!(g[70 + x] == 255, (10..20).contains(&x), "x = {x}");
        }
        assert_eq!(m.stats().shadow_px, 10);
    }

    /// A dark stripe across the performer that passes the shadow test is given back to
    /// the foreground (its border is the body), a cast shadow beside it is not; with
    /// `shadow_enclosed_fraction = 1` (MOG2's rule) both stay shadow.
    #[test]
    fn a_shadow_like_stripe_inside_the_performer_is_foreground() {
        let wall = [120, 140, 160];
        let bg = flat(60, 40, wall);
        let mut f = bg.clone();
        for y in 5..35 {
            for x in 10..30 {
                let stripe = (18..21).contains(&y);
                f.put_pixel(
                    x,
                    y,
                    image::Rgb(if stripe { [72, 84, 96] } else { [20, 200, 40] }),
                );
            }
        }
        for y in 28..35 {
            for x in 30..55 {
                f.put_pixel(x, y, image::Rgb([72, 84, 96])); // cast on the floor
            }
        }
        for (fraction, stripe_fg) in [(0.8, true), (1.0, false)] {
            let cfg = BackgroundConfig {
                learn_frames: 3,
                shadow_enclosed_fraction: fraction,
                ..Default::default()
            };
            let mut m = BackgroundModel::new(&cfg, 60, 40);
            for _ in 0..3 {
                run(&mut m, &bg);
            }
            let (_, g) = run(&mut m, &f);
            let at = |x: usize, y: usize| g[y * 60 + x] == 255;
            assert_eq!(at(15, 19) && at(29, 20), stripe_fg, "fraction {fraction}");
            assert!(
                at(15, 10) && !at(40, 30) && !at(54, 34),
                "fraction {fraction}"
            );
            let stripe_px = if stripe_fg { 0 } else { 60 };
            assert_eq!(
                m.stats().shadow_px,
                7 * 25 + stripe_px,
                "fraction {fraction}"
            );
            assert_eq!(m.shadow_bits().count_ones(), 7 * 25 + stripe_px as u64);
        }
    }

    #[test]
    fn global_gain_is_compensated() {
        let cfg = BackgroundConfig {
            learn_frames: 3,
            ..Default::default()
        };
        let (w, h) = (64, 48);
        let tex = RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([(40 + x * 2) as u8, (60 + y * 3) as u8, 150])
        });
        let mut m = BackgroundModel::new(&cfg, w, h);
        for _ in 0..3 {
            run(&mut m, &tex);
        }
        let bright = RgbImage::from_fn(w, h, |x, y| {
            let p = tex.get_pixel(x, y).0;
            image::Rgb(p.map(|v| (v as f32 * 1.3).round().min(255.0) as u8))
        });
        let (_, g) = run(&mut m, &bright);
        assert!(
            g.iter().all(|&v| v == 0),
            "{} fg",
            g.iter().filter(|&&v| v != 0).count()
        );
        assert!(
            (m.stats().gain[0] - 1.3).abs() < 0.02,
            "{:?}",
            m.stats().gain
        );
    }

    #[test]
    fn simd_fast_path_matches_scalar() {
        #[cfg(target_arch = "x86_64")]
        {
            if !std::arch::is_x86_feature_detected!("avx2") {
                return;
            }
            let mut st = 0x9E37_79B9_7F4A_7C15u64;
            let mut rnd = move |m: u64| {
                st ^= st << 13;
                st ^= st >> 7;
                st ^= st << 17;
                st % m
            };
            let k = Kernel {
                tg: 9 * 16,
                tb: 16 * 16,
                vmin: 4 * 256,
                vmax: 75 * 256,
            };
            for n in [0usize, 1, 7, 8, 9, 63, 64, 77, 640] {
                let gen = |r: &mut dyn FnMut(u64) -> u64, lo: u64, hi: u64| -> Vec<u16> {
                    (0..n).map(|_| (lo + r(hi - lo)) as u16).collect()
                };
                let base: Vec<u16> = gen(&mut rnd, 0, 65536);
                // Colours near the means (to fit) or anywhere.
                let mut xs = Vec::new();
                for _ in 0..3 {
                    xs.push(
                        base.iter()
                            .map(|&m| {
                                if rnd(2) == 0 {
                                    (m as i64 + rnd(4096) as i64 - 2048).clamp(0, 65535) as u16
                                } else {
                                    rnd(65536) as u16
                                }
                            })
                            .collect::<Vec<u16>>(),
                    );
                }
                let a = gen(&mut rnd, 0, 32768);
                let var0 = gen(&mut rnd, 4 * 256, 75 * 256 + 1);
                let w0 = gen(&mut rnd, 0, 65536);
                let m = [base.clone(), gen(&mut rnd, 0, 65536), base.clone()];
                let run = |simd: bool| {
                    let (mut m0, mut m1, mut m2) = (m[0].clone(), m[1].clone(), m[2].clone());
                    let (mut v, mut w, mut f) = (var0.clone(), w0.clone(), vec![9u8; n]);
                    if simd {
                        // SAFETY: AVX2 checked above.
                        unsafe {
                            fit_avx2(
                                k, &xs[0], &xs[1], &xs[2], &a, &mut f, &mut m0, &mut m1, &mut m2,
                                &mut v, &mut w,
                            )
                        };
                    } else {
                        fit_impl(
                            k, &xs[0], &xs[1], &xs[2], &a, &mut f, &mut m0, &mut m1, &mut m2,
                            &mut v, &mut w,
                        );
                    }
                    (m0, m1, m2, v, w, f)
                };
                assert_eq!(run(true), run(false), "n = {n}");
            }
        }
    }

    #[test]
    fn degenerate_sizes_and_size_changes() {
        let cfg = BackgroundConfig {
            learn_frames: 1,
            ..Default::default()
        };
        let mut m = BackgroundModel::new(&cfg, 0, 0);
        for (w, h) in [(0, 0), (1, 1), (1, 1), (0, 5), (3, 2), (3, 2)] {
            let (l, g) = run(&mut m, &flat(w, h, [1, 2, 3]));
            assert_eq!(g.len(), (w * h) as usize);
            let _ = l;
        }
        assert_eq!(m.size(), (3, 2));
    }

    #[test]
    fn one_component_does_not_panic() {
        let cfg = BackgroundConfig {
            learn_frames: 2,
            components: 1,
            ..Default::default()
        };
        let mut m = BackgroundModel::new(&cfg, 5, 5);
        let bg = flat(5, 5, [100, 100, 100]);
        run(&mut m, &bg);
        run(&mut m, &bg);
        let (_, g) = run(&mut m, &flat(5, 5, [10, 250, 10]));
        assert!(g.iter().all(|&v| v == 255));
        // With a single component the foreground replaced the background (why
        // `components` must be at least 2).
        run(&mut m, &bg);
    }
}
