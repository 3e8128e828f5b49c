//! The performer's silhouette (paper 2.1): a per-pixel adaptive mixture-of-Gaussians
//! background model, mask clean-up, the largest component with its holes filled, and
//! its outer contour. Plain library: no threads, no I/O.
//!
//! INTERFACE CONTRACT (used by the pipeline stage `background` and by `dtm`):
//! - [`Segmenter::new`]`(&BackgroundConfig, &SilhouetteConfig, width, height)`
//! - [`Segmenter::process`]`(&mut self, &RgbImage) -> Segmentation` (one call per frame),
//!   and the allocation-free [`Segmenter::process_into`].
//! - [`Segmenter::relearn`]`(&mut self)`: forget the background, learn it again.
//! - [`Silhouette::from_mask`]`(&GrayImage, &SilhouetteConfig) -> Option<Silhouette>`,
//!   and the allocation-free [`Silhouette::from_mask_into`] with a [`SilhouetteScratch`].
//!
//! Layout: [`background`] (the mixture model), [`shadows`] (shadow regions inside the
//! performer given back to it), [`cleanup`] (bit-packed morphology), [`label`]
//! (run-length labelling, hole filling), [`contour`] (Moore tracing).
//!
//! ```
//! use dtm_core::segment::{Silhouette, SilhouetteConfig};
//! use image::GrayImage;
//!
//! let mut mask = GrayImage::new(40, 30);
//! for y in 5..25 {
//!     for x in 10..30 {
//!         mask.put_pixel(x, y, image::Luma([255]));
//!     }
//! }
//! let s = Silhouette::from_mask(&mask, &SilhouetteConfig::default()).unwrap();
//! assert_eq!(s.area, 400);
//! assert_eq!(s.bbox, [10, 5, 29, 24]);
//! assert_eq!(s.contour[0], [10, 5]); // topmost, then leftmost
//! assert_eq!(s.contour[1], [11, 5]); // clockwise on screen: east first
//! ```

pub mod background;
pub mod cleanup;
pub mod contour;
pub mod label;
pub mod shadows;

use image::{GrayImage, RgbImage};

use crate::config::Checker;
use crate::contour::Contour;

pub use background::{BackgroundModel, BackgroundStats};
use cleanup::{BitMask, MorphScratch};
use label::FillScratch;

crate::params! {
    /// The background model (paper 2.1): a per-pixel adaptive mixture of Gaussians in
    /// RGB (OpenCV MOG2 family).
    pub struct BackgroundConfig {
        /// Frames learnt as the empty scene before anything is segmented (about one
        /// second).
        learn_frames: u32 = 30; "frames"; (range 1, 100_000);
        /// Online learning rate: the weight given to each new frame (1 / history).
        learning_rate: f64 = 0.002; "1/frames"; (range 0.0001, 0.5);
        /// Factor on learning_rate for pixels under the previous frame's silhouette, so
        /// that a performer standing still is not absorbed (0 = never learnt).
        silhouette_learning_factor: f64 = 0.05; "ratio"; (range 0.0, 1.0);
        /// Gaussian components per pixel, kept sorted by weight.
        components: u32 = 3; "components"; (range 2, background::MAX_COMPONENTS as u32);
        /// A colour is background when its squared distance to a background component
        /// is below this many variances (MOG2 varThreshold).
        var_threshold_sigma2: f64 = 16.0; "sigma²"; (range 1.0, 100.0);
        /// A colour updates a component when its squared distance is below this many
        /// variances (MOG2 varThresholdGen); otherwise it starts a new one.
        var_threshold_gen_sigma2: f64 = 9.0; "sigma²"; (range 1.0, 100.0);
        /// Cumulative weight of the heaviest components that make up the background
        /// (MOG2 backgroundRatio).
        background_ratio: f64 = 0.9; "ratio"; (range 0.5, 1.0);
        /// Variance of a new component, between var_min_levels2 and var_max_levels2.
        var_init_levels2: f64 = 15.0; "(grey levels)²"; (range 1.0, 250.0);
        /// Smallest variance of a component.
        var_min_levels2: f64 = 4.0; "(grey levels)²"; (range 0.5, 250.0);
        /// Largest variance of a component.
        var_max_levels2: f64 = 75.0; "(grey levels)²"; (range 1.0, 250.0);
        /// Shadow test: a darker copy of the background down to this brightness ratio
        /// is a shadow, not foreground (MOG2 tau); 1 disables shadow detection.
        shadow_min_brightness: f64 = 0.5; "ratio"; (range 0.05, 1.0);
        /// Shadow test: a shadow's colour may differ from a darkened copy of the
        /// background by at most this many variances (squared distance).
        shadow_distortion_sigma2: f64 = 4.0; "sigma²"; (range 0.1, 100.0);
        /// A region of shadow pixels at least this fraction of whose border is
        /// foreground is foreground: dark clothes or skin in front of a lighter wall of
        /// the same hue pass the shadow test, but lie inside the performer, while a
        /// cast shadow lies beside it. 1 = never (MOG2: every shadow pixel is
        /// background); 0 = always (as without the shadow test).
        shadow_enclosed_fraction: f64 = 0.8; "fraction of the region's border"; (range 0.0, 1.0);
        /// Largest global per-channel gain change (auto-exposure, brightness drift)
        /// compensated per frame; 1 disables gain compensation.
        gain_max_ratio: f64 = 1.5; "ratio"; (range 1.0, 4.0);
        /// Grid step of the pixels sampled to estimate the gain.
        gain_sample_step_px: u32 = 4; "pixels"; (range 1, 64);
    }
    also check_variances;
}

/// `var_init_levels2` lies between the smallest and the largest variance.
fn check_variances(b: &BackgroundConfig, section: &str, c: &mut Checker) {
    if !(b.var_min_levels2 <= b.var_init_levels2 && b.var_init_levels2 <= b.var_max_levels2) {
        c.issue(
            &format!("{section}.var_init_levels2"),
            b.var_init_levels2,
            format!(
                "var_min_levels2 ({}) <= var_init_levels2 <= var_max_levels2 ({})",
                b.var_min_levels2, b.var_max_levels2
            ),
        );
    }
}

crate::params! {
    /// Mask clean-up and the silhouette's contour.
    pub struct SilhouetteConfig {
        /// Radius of the square opening that removes specks of noise; 0 = none.
        open_radius_px: u32 = 1; "pixels"; (range 0, 16);
        /// Radius of the square closing that bridges small gaps; 0 = none.
        close_radius_px: u32 = 2; "pixels"; (range 0, 16);
        /// Smallest silhouette; smaller regions mean "no performer". The default takes
        /// a person about a seventh of the frame high (about 0.005 of its area) with
        /// half of them missing; raise it when noise blobs are taken for a performer,
        /// lower it for people further away.
        min_area_fraction: f64 = 0.003; "fraction of the frame's area"; (range 0.0, 1.0);
        /// Follow one performer: each frame takes the component that continues the
        /// previous frame's silhouette (among those whose centroid lies within a fifth
        /// of its size of where it was or of where it was heading, the most overlap of
        /// the bounding boxes, else the nearest), not the largest one; a second person
        /// entering does not take over. When the followed person leaves,
        /// nobody is taken (state lost) for reacquire_after_frames, then the person
        /// nearest to where it left. false: the largest component every frame.
        follow: bool = true; ""; (any);
        /// Pieces of the performer that the clean-up left apart from its silhouette
        /// (an arm whose shoulder matched the wall) within this fraction of the
        /// silhouette's height of it, and at least that distance squared in area, are
        /// added to its mask: the rigid parts' fit sees them, the outline (and so the
        /// DTM) does not. 0 = none (the default: on the zoo's dev half 0.04 gained
        /// 0.001 IoU and cost one scene's hold jitter 0.02 → 0.39 px; see
        /// docs/notes/fragments.md).
        join_gap_frac_height: f64 = 0.0; "fraction of the silhouette's height"; (range 0.0, 0.2);
        /// Frames without the followed performer before anybody else may be taken.
        reacquire_after_frames: u32 = 15; "frames"; (range 0, 100_000);
        /// Whom to follow first: the person nearest to this point [x, y] of the input
        /// frame (--performer-at X,Y); [] = the largest.
        performer_at: Vec<f64> = Vec::new(); "pixels"; (any);
    }
    also check_performer_at;
}

/// `performer_at` is empty or one point inside a plausible frame.
fn check_performer_at(s: &SilhouetteConfig, section: &str, c: &mut Checker) {
    match s.performer_at[..] {
        [] => {}
        [x, y] => {
            c.range(&format!("{section}.performer_at[0]"), x, 0.0, 1e6);
            c.range(&format!("{section}.performer_at[1]"), y, 0.0, 1e6);
        }
        _ => c.issue(
            &format!("{section}.performer_at"),
            format!("{:?}", s.performer_at),
            "[] or [x, y] in pixels",
        ),
    }
}

impl SilhouetteConfig {
    /// `performer_at` as a point, when set.
    pub fn performer_at(&self) -> Option<[f64; 2]> {
        match self.performer_at[..] {
            [x, y] => Some([x, y]),
            _ => None,
        }
    }

    /// The smallest accepted area in pixels for a frame of `width × height` (at least 1).
    pub fn min_area_px(&self, width: u32, height: u32) -> u32 {
        let a = (self.min_area_fraction.clamp(0.0, 1.0) * width as f64 * height as f64).ceil();
        (a as u32).max(1)
    }
}

/// The performer's silhouette in one frame: one simple region without holes.
#[derive(Clone, Debug, PartialEq)]
pub struct Silhouette {
    /// 255 inside the silhouette and the pieces joined to it
    /// (`silhouette.join_gap_frac_height`), 0 elsewhere; the frame's size.
    pub mask: GrayImage,
    /// The outer boundary (see [`Contour`] for its convention).
    pub contour: Contour,
    /// Number of pixels inside the outline (the joined pieces not counted).
    pub area: u32,
    /// Bounding box `[x0, y0, x1, y1]` of the outline, inclusive.
    pub bbox: [u32; 4],
}

impl Default for Silhouette {
    fn default() -> Self {
        Self {
            mask: GrayImage::new(0, 0),
            contour: Contour::new(),
            area: 0,
            bbox: [0; 4],
        }
    }
}

/// Reusable buffers for [`Silhouette::from_mask_into`]: after the first frame of a
/// given size, extraction allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct SilhouetteScratch {
    bits: BitMask,
    filled: BitMask,
    morph: MorphScratch,
    fill: FillScratch,
    /// The runs of the pieces joined to the silhouette's mask (`join_gap_frac_height`).
    fragments: Vec<label::Run>,
    follow: Follow,
    miss: Option<Miss>,
    grew: bool,
}

/// Why a frame has no silhouette.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Miss {
    /// Something is in view, but smaller than `silhouette.min_area_fraction` (at least
    /// [`TOO_SMALL_FRACTION`] of it): a distant person, or a person partly hidden.
    TooSmall,
    /// Nothing person-sized in view.
    OutOfView,
    /// Others are in view, but not the followed performer (`silhouette.follow`).
    OthersOnly,
}

/// A miss whose largest component reaches this fraction of the smallest silhouette is
/// [`Miss::TooSmall`]; below it, [`Miss::OutOfView`].
pub const TOO_SMALL_FRACTION: f64 = 0.25;

/// A followed silhouette that grows to this many times its tracked area from one frame
/// to the next has probably merged with someone else ([`Segmentation::merged`]).
pub const MERGED_GROWTH: f64 = 1.8;

/// The merge check ([`MERGED_GROWTH`]) applies once a silhouette has been followed for
/// this many frames in a row (a person entering the picture grows as fast).
const MERGED_AFTER_FRAMES: u32 = 10;

/// How far the followed silhouette's centroid may move from one frame to the next
/// (beyond its predicted position), as a fraction of the silhouette's larger side.
const MAX_JUMP_FRACTION: f64 = 0.2;

/// Whom [`SilhouetteScratch::extract`] follows from frame to frame.
#[derive(Clone, Debug, Default)]
struct Follow {
    /// The followed silhouette's last centroid, bounding box, centroid velocity
    /// (pixels per frame) and area.
    last: Option<([f64; 2], [u32; 4], [f64; 2], u32)>,
    /// Frames since it was last seen.
    lost: u32,
    /// Frames it has been seen in a row.
    streak: u32,
    /// Whom to take first (`silhouette.performer_at`).
    first: Option<[f64; 2]>,
    /// The frame size it follows in (another size starts over).
    size: (u32, u32),
}

impl Follow {
    fn choice(&self, cfg: &SilhouetteConfig) -> label::Choice {
        match self.last {
            _ if !cfg.follow => label::Choice::Largest,
            Some((c, bbox, v, area)) if self.lost < cfg.reacquire_after_frames => {
                let k = f64::from(self.lost + 1);
                let size = f64::from((bbox[2] - bbox[0]).max(bbox[3] - bbox[1]) + 1);
                label::Choice::Continue {
                    centre: [c[0] + v[0] * k, c[1] + v[1] * k],
                    last: c,
                    bbox: (self.lost == 0).then_some(bbox),
                    max_jump: MAX_JUMP_FRACTION * size + f64::from(self.lost) * 0.02 * size,
                    area,
                }
            }
            Some((c, ..)) => label::Choice::Nearest(c),
            None => self
                .first
                .map(label::Choice::Nearest)
                .unwrap_or(label::Choice::Largest),
        }
    }

    fn seen(&mut self, region: &label::Region) {
        let v = match self.last {
            Some((c, ..)) if self.lost == 0 => {
                [region.centroid[0] - c[0], region.centroid[1] - c[1]]
            }
            _ => [0.0, 0.0],
        };
        self.streak = if self.lost == 0 && self.last.is_some() {
            self.streak.saturating_add(1)
        } else {
            1
        };
        self.last = Some((region.centroid, region.bbox, v, region.area));
        self.lost = 0;
    }

    fn missed(&mut self) {
        self.lost = self.lost.saturating_add(1);
        self.streak = 0;
    }
}

impl SilhouetteScratch {
    /// Empty scratch (buffers grow on first use).
    pub fn new() -> Self {
        Self::default()
    }

    /// Why the last [`SilhouetteScratch::extract`] found no silhouette (`None` when it
    /// found one).
    pub fn miss(&self) -> Option<Miss> {
        self.miss
    }

    /// Whether the last silhouette grew to [`MERGED_GROWTH`] times the followed one's
    /// area at once (two people merging into one region).
    pub fn grew(&self) -> bool {
        self.grew
    }

    /// The last filled silhouette, bit-packed (clear when none was found).
    pub fn filled(&self) -> &BitMask {
        &self.filled
    }

    /// Forgets whom it followed; `first`: whom to take next (nearest to this point).
    pub fn restart_follow(&mut self, first: Option<[f64; 2]>) {
        self.follow = Follow {
            first,
            size: self.follow.size,
            ..Follow::default()
        };
    }

    /// The working mask, bit-packed: input of [`SilhouetteScratch::extract`].
    pub fn bits_mut(&mut self) -> &mut BitMask {
        &mut self.bits
    }

    /// Clean-up, largest component, holes, contour, from the mask in
    /// [`SilhouetteScratch::bits_mut`] (consumed). Returns whether a silhouette was
    /// found; when it was, `out` holds it.
    pub fn extract(&mut self, cfg: &SilhouetteConfig, out: &mut Silhouette) -> bool {
        let (w, h) = (self.bits.width(), self.bits.height());
        cleanup::open_close(
            &mut self.bits,
            cfg.open_radius_px,
            cfg.close_radius_px,
            &mut self.morph,
        );
        let min_area = cfg.min_area_px(w, h);
        if self.follow.size != (w, h) {
            self.restart_follow(self.follow.first);
            self.follow.size = (w, h);
        }
        let choice = self.follow.choice(cfg);
        let Some(region) = label::chosen_filled(
            &self.bits,
            min_area,
            choice,
            &mut self.filled,
            &mut self.fill,
        ) else {
            let largest = f64::from(self.fill.largest_area());
            self.miss = Some(if largest >= f64::from(min_area) {
                Miss::OthersOnly
            } else if largest >= TOO_SMALL_FRACTION * f64::from(min_area) {
                Miss::TooSmall
            } else {
                Miss::OutOfView
            });
            self.grew = false;
            self.follow.missed();
            return false;
        };
        self.miss = None;
        self.grew = match self.follow.last {
            Some((.., area)) if cfg.follow && self.follow.streak >= MERGED_AFTER_FRAMES => {
                f64::from(region.area) >= MERGED_GROWTH * f64::from(area)
            }
            _ => false,
        };
        self.follow.seen(&region);
        if out.mask.width() != w || out.mask.height() != h {
            out.mask = GrayImage::new(w, h);
        } else {
            out.mask.fill(0);
        }
        let gap = (cfg.join_gap_frac_height * f64::from(region.bbox[3] - region.bbox[1] + 1))
            .round() as u32;
        label::near_fragments(&mut self.fill, &region, gap, &mut self.fragments);
        let runs = self.fill.filled_runs.iter().chain(&self.fragments);
        label::paint_runs(&mut out.mask, w as usize, runs);
        contour::trace(
            &self.filled,
            [region.start[0] as i32, region.start[1] as i32],
            &mut out.contour,
        );
        out.area = region.area;
        out.bbox = region.bbox;
        true
    }
}

impl Silhouette {
    /// Cleans `mask` up (non-zero = foreground): opening then closing, the largest
    /// 8-connected component, its holes filled, its outer contour traced. `None` when
    /// nothing reaches `cfg.min_area_fraction` of the frame.
    pub fn from_mask(mask: &GrayImage, cfg: &SilhouetteConfig) -> Option<Silhouette> {
        let mut s = SilhouetteScratch::new();
        let mut out = Silhouette::default();
        Self::from_mask_into(mask, cfg, &mut s, &mut out).then_some(out)
    }

    /// As [`Silhouette::from_mask`], reusing `scratch` and `out`'s buffers. Returns
    /// whether a silhouette was found (then `out` holds it; otherwise `out` is stale).
    pub fn from_mask_into(
        mask: &GrayImage,
        cfg: &SilhouetteConfig,
        scratch: &mut SilhouetteScratch,
        out: &mut Silhouette,
    ) -> bool {
        scratch
            .bits
            .from_gray_into(mask.as_raw(), mask.width(), mask.height());
        scratch.extract(cfg, out)
    }
}

/// One frame's segmentation.
#[derive(Clone, Debug)]
pub struct Segmentation {
    /// The raw foreground mask (255 = foreground) before clean-up.
    pub foreground: GrayImage,
    /// The silhouette, or `None` when no performer is in view.
    pub silhouette: Option<Silhouette>,
    /// True while the model is still learning the empty scene.
    pub learning: bool,
    /// Fraction of the frame's pixels in the raw foreground mask (0 while learning).
    pub foreground_fraction: f64,
    /// Fraction of the tiles of an 8 × 6 grid over the frame in which at least 5 % of
    /// the (sampled) pixels are foreground: how far the foreground is spread.
    pub foreground_spread: f64,
    /// True when the foreground is spread over most of the frame at once (more than
    /// [`GLOBAL_CHANGE_SPREAD`] of the tiles, and more than
    /// [`GLOBAL_CHANGE_FRACTION`] of the pixels): the camera moved or shook, or the
    /// scene changed as a whole. A performer is one compact region and covers a band
    /// of tiles, not most of them. The silhouette of such a frame is not to be
    /// trusted; callers should warn.
    pub global_change: bool,
    /// Why there is no silhouette (`None` with one, and while learning).
    pub miss: Option<Miss>,
    /// The followed silhouette grew to [`MERGED_GROWTH`] times its area at once: it has
    /// probably merged with another person. Callers should warn.
    pub merged: bool,
}

/// Foreground-tile fraction above which a frame is a global change
/// ([`Segmentation::global_change`]).
pub const GLOBAL_CHANGE_SPREAD: f64 = 0.6;

/// Raw-foreground fraction that a global change must also exceed.
pub const GLOBAL_CHANGE_FRACTION: f64 = 0.1;

/// Fraction of the tiles of an 8 × 6 grid with ≥ 5 % foreground, from every 4th pixel
/// of every 4th row (≈ 1/16 of the pixels).
fn foreground_spread(fg: &GrayImage) -> f64 {
    const TX: usize = 8;
    const TY: usize = 6;
    let (w, h) = (fg.width() as usize, fg.height() as usize);
    if w == 0 || h == 0 {
        return 0.0;
    }
    let mut on = [0u32; TX * TY];
    let mut all = [0u32; TX * TY];
    let raw = fg.as_raw();
    for y in (0..h).step_by(4) {
        let ty = y * TY / h;
        let row = &raw[y * w..(y + 1) * w];
        for x in (0..w).step_by(4) {
            let t = ty * TX + x * TX / w;
            all[t] += 1;
            on[t] += u32::from(row[x] != 0);
        }
    }
    let active = on
        .iter()
        .zip(&all)
        .filter(|&(&o, &a)| a > 0 && o * 20 >= a)
        .count();
    let tiles = all.iter().filter(|&&a| a > 0).count().max(1);
    active as f64 / tiles as f64
}

impl Default for Segmentation {
    fn default() -> Self {
        Self {
            foreground: GrayImage::new(0, 0),
            silhouette: None,
            learning: true,
            foreground_fraction: 0.0,
            foreground_spread: 0.0,
            global_change: false,
            miss: None,
            merged: false,
        }
    }
}

/// Background model + silhouette extraction, frame after frame.
///
/// ```
/// use dtm_core::segment::{BackgroundConfig, Segmentation, Segmenter, SilhouetteConfig};
/// use image::{Rgb, RgbImage};
///
/// let bg = BackgroundConfig { learn_frames: 3, ..Default::default() };
/// let mut seg = Segmenter::new(&bg, &SilhouetteConfig::default(), 64, 48);
/// let empty = RgbImage::from_fn(64, 48, |x, y| Rgb([(x * 3) as u8, (y * 4) as u8, 90]));
/// let mut out = Segmentation::default();
/// for _ in 0..3 {
///     seg.process_into(&empty, &mut out);
///     assert!(out.learning && out.silhouette.is_none());
/// }
/// let mut frame = empty.clone();
/// for y in 10..40 {
///     for x in 20..35 {
///         frame.put_pixel(x, y, Rgb([250, 30, 200]));
///     }
/// }
/// seg.process_into(&frame, &mut out);
/// let s = out.silhouette.as_ref().expect("the performer is found");
/// assert_eq!((s.area, s.bbox), (15 * 30, [20, 10, 34, 39]));
/// ```
#[derive(Clone, Debug)]
pub struct Segmenter {
    sil: SilhouetteConfig,
    model: BackgroundModel,
    scratch: SilhouetteScratch,
    /// A silhouette buffer kept for reuse while none is reported.
    spare: Option<Silhouette>,
}

impl Segmenter {
    /// A segmenter for frames of `width × height`. Frames of another size are accepted
    /// too: the model is then re-initialised and learns again.
    pub fn new(bg: &BackgroundConfig, sil: &SilhouetteConfig, width: u32, height: u32) -> Self {
        Self {
            sil: sil.clone(),
            model: BackgroundModel::new(bg, width, height),
            scratch: {
                let mut s = SilhouetteScratch::new();
                s.restart_follow(sil.performer_at());
                s
            },
            spare: None,
        }
    }

    /// Frame size this segmenter expects.
    pub fn size(&self) -> (u32, u32) {
        self.model.size()
    }

    /// The background model (statistics, the learnt background image).
    pub fn model(&self) -> &BackgroundModel {
        &self.model
    }

    /// Processes one frame into a new [`Segmentation`] (allocates its buffers; use
    /// [`Segmenter::process_into`] on the per-frame path).
    pub fn process(&mut self, frame: &RgbImage) -> Segmentation {
        let mut out = Segmentation::default();
        self.process_into(frame, &mut out);
        out
    }

    /// Processes one frame, reusing `out`'s buffers: after the first frame of a given
    /// size nothing is allocated. Pixels under the previous silhouette learn slowly,
    /// so a performer who stands still is not absorbed into the background.
    pub fn process_into(&mut self, frame: &RgbImage, out: &mut Segmentation) {
        let prev = &self.scratch.filled;
        let exclude =
            (prev.width() == frame.width() && prev.height() == frame.height()).then_some(prev);
        let learning =
            self.model
                .update(frame, exclude, &mut out.foreground, &mut self.scratch.bits);
        out.learning = learning;
        let n = u64::from(frame.width()) * u64::from(frame.height());
        out.foreground_fraction = if learning || n == 0 {
            0.0
        } else {
            self.scratch.bits.count_ones() as f64 / n as f64
        };
        out.foreground_spread = if learning {
            0.0
        } else {
            foreground_spread(&out.foreground)
        };
        out.global_change = out.foreground_fraction > GLOBAL_CHANGE_FRACTION
            && out.foreground_spread > GLOBAL_CHANGE_SPREAD;
        let mut sil = out
            .silhouette
            .take()
            .or_else(|| self.spare.take())
            .unwrap_or_default();
        let found = !learning && self.scratch.extract(&self.sil, &mut sil);
        out.miss = if learning { None } else { self.scratch.miss() };
        out.merged = found && self.scratch.grew();
        if found {
            out.silhouette = Some(sil);
        } else {
            self.scratch.filled.resize(frame.width(), frame.height());
            self.spare = Some(sil);
        }
    }

    /// New parameters for the running model (live tuning): the learnt background is
    /// kept unless the number of components changes.
    pub fn set_config(&mut self, bg: &BackgroundConfig, sil: &SilhouetteConfig) {
        self.sil = sil.clone();
        self.model.set_config(bg);
    }

    /// Forgets the background and learns it again from the next frames.
    pub fn relearn(&mut self) {
        self.model.relearn();
        self.scratch.filled.clear();
        self.scratch.restart_follow(self.sil.performer_at());
    }
}

#[cfg(test)]
mod tests;
