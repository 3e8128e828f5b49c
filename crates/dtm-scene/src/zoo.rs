//! The scene zoo: retargeting scenes with ground truth, declared in one table, split
//! by name into a **dev** half (tune on it) and a **test** half (only report on it).
//!
//! Each scene is a performer clip ([`SceneConfig`]), a subject still (another figure
//! over its own backdrop) and the truth: the subject's own skeleton driven by the
//! performer's joint angles, its root moved by the performer's root displacement times
//! the ratio of the two bodies' standing heights ([`truth_pose`]). Scenes are declared
//! in fractions of the frame, so one table serves any frame size.
//!
//! Every clip has the same timeline: [`EMPTY_FRAMES`] of the empty room (the
//! background model learns it), then the performer enters and stands in the reference
//! pose for [`SETTLE_FRAMES`] (the reference is captured), moves, holds still over
//! [`HOLD`] (for the jitter), and moves on to the end.

use super::figure::{
    figure_bounds, place, render_figure, retarget_pose, Clothes, FigureSpec, Pose, Proportions,
    ShirtPattern,
};
use super::{backdrop_image, subject_still_on, Backdrop, Motion, Placement, SceneConfig};
use crate::RoomStyle;
use image::{GrayImage, RgbImage, RgbaImage};

/// Frames of the empty room at the start of every zoo clip (more than the background
/// model's default `background.learn_frames`).
pub const EMPTY_FRAMES: u32 = 40;
/// Frames the performer stands in the reference pose after entering.
pub const SETTLE_FRAMES: u32 = 15;
/// Frames of every zoo clip.
pub const FRAMES: u32 = 180;
/// Frames `[start, end)` during which the performer holds still.
pub const HOLD: (u32, u32) = (120, 140);

/// Which half of the zoo a scene belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Split {
    /// Tuned on.
    Dev,
    /// Only reported on.
    Test,
}

impl Split {
    /// `dev` or `test`.
    pub fn name(self) -> &'static str {
        match self {
            Split::Dev => "dev",
            Split::Test => "test",
        }
    }
}

/// One scene of the zoo.
#[derive(Clone, Debug)]
pub struct ZooScene {
    /// Unique name.
    pub name: &'static str,
    /// Dev or test half.
    pub split: Split,
    /// The performer's clip.
    pub performer: SceneConfig,
    /// The subject's figure.
    pub subject: FigureSpec,
    /// The subject's pose in its still.
    pub subject_pose: Pose,
    /// The still's backdrop.
    pub subject_backdrop: Backdrop,
    /// The still's size (the output's size).
    pub still_size: (u32, u32),
    /// Seed of the still's backdrop and noise.
    pub still_seed: u64,
}

/// A body: proportions from a preset, then scaled.
#[derive(Clone, Copy, Debug)]
enum Body {
    Average,
    Slim,
    Stocky,
    /// Average with (limb thickness, torso width, head, legs) factors.
    Scaled(f64, f64, f64, f64),
}

impl Body {
    fn proportions(self) -> Proportions {
        match self {
            Body::Average => Proportions::average(),
            Body::Slim => Proportions::slim(),
            Body::Stocky => Proportions::stocky(),
            Body::Scaled(l, t, h, g) => Proportions::average().scaled(l, t, h, g),
        }
    }
}

/// Clothes: a pattern and one of a few palettes.
fn clothes(pattern: ShirtPattern, palette: usize, long_sleeves: bool, seed: u64) -> Clothes {
    // shirt, secondary, trousers, skin, hair, shoes
    const P: [[[u8; 3]; 6]; 6] = [
        [
            [40, 80, 170],
            [225, 228, 235],
            [50, 62, 96],
            [226, 182, 150],
            [60, 40, 28],
            [30, 28, 30],
        ],
        [
            [190, 40, 45],
            [245, 220, 120],
            [150, 130, 90],
            [150, 100, 70],
            [25, 22, 22],
            [90, 50, 30],
        ],
        [
            [30, 120, 70],
            [240, 240, 230],
            [40, 40, 45],
            [200, 150, 115],
            [120, 80, 40],
            [235, 235, 235],
        ],
        [
            [230, 200, 60],
            [40, 40, 60],
            [70, 90, 130],
            [235, 195, 170],
            [200, 170, 90],
            [60, 30, 20],
        ],
        [
            [90, 60, 140],
            [250, 160, 60],
            [30, 30, 30],
            [110, 75, 55],
            [15, 15, 15],
            [200, 30, 30],
        ],
        [
            [220, 220, 220],
            [200, 40, 40],
            [100, 70, 50],
            [180, 130, 100],
            [70, 50, 40],
            [20, 20, 20],
        ],
    ];
    let c = P[palette % P.len()];
    Clothes {
        shirt: c[0],
        shirt_secondary: c[1],
        pattern,
        pattern_scale: 0.04,
        long_sleeves,
        trousers: c[2],
        skin: c[3],
        hair: c[4],
        shoes: c[5],
        seed,
    }
}

/// Where a figure stands in its picture.
#[derive(Clone, Copy, Debug)]
enum Framing {
    /// Full body, centred.
    Full,
    /// Full body, off centre (root at this fraction of the width).
    Off(f64),
    /// A webcam at a desk: from the hips up, cut by the bottom edge.
    Desk,
}

impl Framing {
    fn placement(self) -> Placement {
        match self {
            Framing::Full => Placement::Standing,
            Framing::Off(x) => Placement::OffCentre { x_fraction: x },
            Framing::Desk => Placement::Desk,
        }
    }
    /// Body height as a fraction of the frame height.
    fn height_fraction(self) -> f64 {
        match self {
            Framing::Desk => 1.35,
            _ => 0.62,
        }
    }
}

/// A backdrop by name: a generated room or a photograph from `photos`.
#[derive(Clone, Copy, Debug)]
enum Bg {
    Studio,
    Lounge,
    Photo(&'static str),
}

/// The photographs the zoo uses (from Debian's `opencv-doc`; `scripts/fetch-footage.sh`
/// copies them into `target/test-data/photos/`).
pub const PHOTOS: [&str; 4] = ["home.jpg", "leuvenA.jpg", "aloeL.jpg", "stuff.jpg"];

/// One row of the table.
struct Row {
    name: &'static str,
    split: Split,
    motion: Motion,
    performer: (Body, ShirtPattern, usize, bool),
    subject: (Body, ShirtPattern, usize, bool),
    /// Subject's standing height over the performer's (in their pictures).
    height_ratio: f64,
    framing: Framing,
    subject_framing: Framing,
    noise_sigma: f64,
    drift: f64,
    shadow: bool,
    bg: Bg,
    subject_bg: Bg,
}

use Body::*;
use Framing::*;
use ShirtPattern::{Checks, Dots, Logo, Plain, Stripes, VerticalStripes};
use Split::*;

#[rustfmt::skip]
fn rows() -> Vec<Row> {
    let r = |name, split, motion, performer, subject, height_ratio, framing, subject_framing,
             noise_sigma, drift, shadow, bg, subject_bg| Row {
        name, split, motion, performer, subject, height_ratio, framing, subject_framing,
        noise_sigma, drift, shadow, bg, subject_bg,
    };
    vec![
        r("wave-plain", Dev, Motion::Wave, (Average, Stripes, 0, true), (Stocky, Plain, 1, false), 1.0, Full, Full, 3.0, 0.03, true, Bg::Studio, Bg::Lounge),
        r("jacks-logo", Dev, Motion::JumpingJacks, (Slim, Plain, 2, false), (Average, Logo, 3, true), 0.9, Full, Full, 2.0, 0.0, true, Bg::Photo("home.jpg"), Bg::Lounge),
        r("squat-checks", Test, Motion::Squat, (Average, Checks, 1, true), (Scaled(1.2, 1.1, 1.0, 0.95), Logo, 0, false), 1.1, Full, Full, 4.0, 0.04, false, Bg::Lounge, Bg::Studio),
        r("sway-vstripes", Test, Motion::Sway, (Stocky, VerticalStripes, 4, true), (Slim, Stripes, 2, true), 1.2, Full, Full, 2.0, 0.02, true, Bg::Studio, Bg::Photo("leuvenA.jpg")),
        r("sidestep-logo", Dev, Motion::SideStep, (Average, Logo, 5, true), (Stocky, Checks, 1, false), 0.85, Full, Full, 3.0, 0.05, true, Bg::Photo("aloeL.jpg"), Bg::Lounge),
        r("sidestep-stripes", Test, Motion::SideStep, (Slim, Stripes, 3, false), (Average, Logo, 4, true), 1.15, Full, Full, 5.0, 0.0, false, Bg::Studio, Bg::Lounge),
        r("fastarms-dots", Dev, Motion::FastArms, (Average, Dots, 0, true), (Scaled(0.9, 0.95, 1.15, 1.0), VerticalStripes, 2, true), 1.0, Full, Full, 2.0, 0.03, true, Bg::Lounge, Bg::Studio),
        r("fastarms-plain", Test, Motion::FastArms, (Stocky, Plain, 2, false), (Slim, Checks, 5, true), 0.95, Full, Full, 6.0, 0.04, true, Bg::Photo("home.jpg"), Bg::Lounge),
        r("armsrest-stripes", Dev, Motion::ArmsRest, (Average, Stripes, 1, true), (Average, Plain, 4, true), 1.05, Full, Full, 3.0, 0.02, false, Bg::Studio, Bg::Lounge),
        r("armsrest-logo", Test, Motion::ArmsRest, (Slim, Checks, 3, true), (Stocky, Logo, 0, false), 0.9, Full, Full, 4.0, 0.03, true, Bg::Lounge, Bg::Photo("stuff.jpg")),
        r("onearm-checks", Dev, Motion::OneArm, (Stocky, Checks, 5, false), (Slim, Logo, 2, true), 1.25, Full, Full, 2.0, 0.0, true, Bg::Photo("leuvenA.jpg"), Bg::Studio),
        r("onearm-vstripes", Test, Motion::OneArm, (Average, VerticalStripes, 0, true), (Scaled(1.15, 1.05, 0.9, 1.05), Stripes, 1, false), 0.8, Full, Full, 3.0, 0.05, false, Bg::Studio, Bg::Lounge),
        r("bend-plain", Dev, Motion::Bend, (Slim, Plain, 4, true), (Stocky, Stripes, 3, true), 1.1, Full, Full, 5.0, 0.03, true, Bg::Lounge, Bg::Studio),
        r("bend-dots", Test, Motion::Bend, (Average, Dots, 2, false), (Average, VerticalStripes, 5, true), 1.3, Full, Full, 2.0, 0.02, true, Bg::Photo("aloeL.jpg"), Bg::Lounge),
        r("kick-stripes", Dev, Motion::Kick, (Average, Stripes, 3, true), (Scaled(0.85, 0.9, 1.1, 1.1), Checks, 0, false), 0.95, Full, Full, 3.0, 0.04, false, Bg::Studio, Bg::Photo("home.jpg")),
        r("kick-logo", Test, Motion::Kick, (Stocky, Logo, 1, true), (Slim, Plain, 3, true), 1.2, Full, Full, 4.0, 0.0, true, Bg::Lounge, Bg::Studio),
        r("desk-wave", Dev, Motion::Wave, (Average, Stripes, 0, true), (Stocky, VerticalStripes, 1, true), 1.0, Desk, Desk, 3.0, 0.03, false, Bg::Photo("stuff.jpg"), Bg::Lounge),
        r("desk-onearm", Test, Motion::OneArm, (Slim, Checks, 2, false), (Average, Stripes, 4, true), 0.9, Desk, Desk, 5.0, 0.04, false, Bg::Lounge, Bg::Studio),
        r("desk-fastarms", Test, Motion::FastArms, (Stocky, Plain, 5, true), (Slim, Logo, 0, true), 1.1, Desk, Desk, 2.0, 0.0, false, Bg::Photo("home.jpg"), Bg::Lounge),
        r("desk-sway", Dev, Motion::Sway, (Average, Logo, 3, true), (Average, Checks, 2, false), 0.95, Desk, Desk, 4.0, 0.05, false, Bg::Studio, Bg::Photo("leuvenA.jpg")),
        r("offcentre-jacks", Test, Motion::JumpingJacks, (Average, VerticalStripes, 4, true), (Stocky, Dots, 5, false), 1.05, Off(0.32), Off(0.62), 3.0, 0.03, true, Bg::Studio, Bg::Lounge),
        r("offcentre-dance", Dev, Motion::Dance, (Slim, Stripes, 1, true), (Scaled(1.1, 1.15, 1.05, 0.9), Logo, 3, false), 1.15, Off(0.62), Off(0.4), 2.0, 0.04, true, Bg::Photo("aloeL.jpg"), Bg::Studio),
        r("noisy-squat", Dev, Motion::Squat, (Stocky, Stripes, 2, true), (Average, Checks, 4, true), 0.85, Full, Full, 8.0, 0.05, true, Bg::Studio, Bg::Lounge),
        r("noisy-wave", Test, Motion::Wave, (Slim, Logo, 5, false), (Stocky, VerticalStripes, 0, true), 1.0, Full, Full, 7.0, 0.05, true, Bg::Photo("stuff.jpg"), Bg::Lounge),
    ]
}

fn backdrop(bg: Bg, photos: &std::path::Path) -> Backdrop {
    match bg {
        Bg::Studio => Backdrop::Studio,
        Bg::Lounge => Backdrop::Lounge,
        Bg::Photo(name) => Backdrop::Photo {
            path: photos.join(name).to_string_lossy().into_owned(),
        },
    }
}

/// Every scene of the zoo at `width × height` (the performer's frames and the still
/// alike), photographs read from the folder `photos`.
pub fn zoo(width: u32, height: u32, photos: &std::path::Path) -> Vec<ZooScene> {
    rows()
        .into_iter()
        .enumerate()
        .map(|(i, r)| scene(&r, i as u64, width, height, photos))
        .collect()
}

/// The scenes of one half (`None`: all).
pub fn split(scenes: Vec<ZooScene>, which: Option<Split>) -> Vec<ZooScene> {
    scenes
        .into_iter()
        .filter(|s| which.is_none_or(|w| s.split == w))
        .collect()
}

fn figure(b: (Body, ShirtPattern, usize, bool), seed: u64) -> FigureSpec {
    FigureSpec {
        proportions: b.0.proportions(),
        clothes: clothes(b.1, b.2, b.3, seed),
    }
}

/// A figure's standing height (top of the head to the soles) for `height_px`.
fn standing_height(spec: &FigureSpec, height_px: f64) -> f64 {
    let (lo, hi) = figure_bounds(spec, &Pose::standing(Default::default(), height_px));
    hi.y - lo.y
}

fn scene(r: &Row, i: u64, width: u32, height: u32, photos: &std::path::Path) -> ZooScene {
    let perf = figure(r.performer, 100 + i);
    let subject = figure(r.subject, 200 + i);
    let hf = r.framing.height_fraction();
    // The subject's `height_px` so that its standing height is `height_ratio` times the
    // performer's (both pictures have the same height).
    let p_stand = standing_height(&perf, hf * height as f64);
    let s_unit = standing_height(&subject, 1.0).max(1e-9);
    let s_hf = r.height_ratio * p_stand / s_unit / height as f64;
    let s_hf = s_hf * r.subject_framing.height_fraction() / hf;
    let subject_pose = place(&subject, width, height, s_hf, r.subject_framing.placement());
    let performer = SceneConfig {
        width,
        height,
        fps: 30.0,
        frames: FRAMES,
        seed: 1000 + i,
        noise_sigma: r.noise_sigma,
        drift_fraction: r.drift,
        exposure_step: None,
        shadow: r.shadow,
        empty_frames: EMPTY_FRAMES,
        still_frames: Some(HOLD),
        settle_frames: SETTLE_FRAMES,
        absent_frames: None,
        motion: r.motion,
        figure: perf,
        height_fraction: hf,
        placement: r.framing.placement(),
        backdrop: backdrop(r.bg, photos),
    };
    ZooScene {
        name: r.name,
        split: r.split,
        performer,
        subject,
        subject_pose,
        subject_backdrop: backdrop(r.subject_bg, photos),
        still_size: (width, height),
        still_seed: 2000 + i,
    }
}

/// The subject's pose now: its own skeleton driven by the performer's joint angles, the
/// root moved by the performer's displacement times the ratio of the two bodies'
/// standing heights (as the figures are seen, not their `height_px` parameters).
pub fn truth_pose(
    performer: &FigureSpec,
    perf_ref: &Pose,
    perf_now: &Pose,
    subject: &FigureSpec,
    subj_ref: &Pose,
) -> Pose {
    let ratio = standing_height(subject, subj_ref.height_px)
        / standing_height(performer, perf_ref.height_px).max(1e-9);
    let mut t = retarget_pose(perf_ref, perf_now, subj_ref);
    t.root = subj_ref.root + (perf_now.root - perf_ref.root) * ratio;
    t
}

impl ZooScene {
    /// The subject's still (alpha = its silhouette).
    pub fn still(&self) -> RgbaImage {
        let (w, h) = self.still_size;
        subject_still_on(
            &self.subject,
            &self.subject_pose,
            w,
            h,
            self.still_seed,
            &self.subject_backdrop,
        )
    }

    /// The still's backdrop without the subject and without noise (the truth's).
    pub fn truth_backdrop(&self) -> RgbImage {
        let (w, h) = self.still_size;
        backdrop_image(
            &self.subject_backdrop,
            w,
            h,
            self.still_seed ^ 0x5AB7,
            RoomStyle::Lounge,
        )
    }

    /// Whether the backdrops' photographs are all there.
    pub fn photos_missing(&self) -> Vec<String> {
        [&self.performer.backdrop, &self.subject_backdrop]
            .into_iter()
            .filter_map(|b| match b {
                Backdrop::Photo { path } if !std::path::Path::new(path).is_file() => {
                    Some(path.clone())
                }
                _ => None,
            })
            .collect()
    }

    /// Whether frame `i` is scored for the matte and texture: the performer in view,
    /// past the first frames (the reference is being captured) and not holding still.
    pub fn is_motion_frame(&self, i: u32) -> bool {
        i >= EMPTY_FRAMES + SETTLE_FRAMES && !(HOLD.0..HOLD.1).contains(&i) && i < FRAMES
    }

    /// Whether frame `i` is scored for jitter: inside the hold, after its first frames.
    pub fn is_hold_frame(&self, i: u32) -> bool {
        (HOLD.0 + 3..HOLD.1).contains(&i)
    }

    /// The performer's true mask at frame `i` into `mask` (the performer's frame size;
    /// 255 = performer); false (and an empty mask) when the performer is not in view.
    pub fn performer_mask_into(&self, scene: &super::Scene, i: u32, mask: &mut GrayImage) -> bool {
        mask.fill(0);
        match scene.pose_at(i) {
            Some(pose) => {
                super::figure_mask_into(&self.performer.figure, &pose, mask);
                true
            }
            None => false,
        }
    }

    /// The true result at frame `i`: the subject in its true pose over the clean
    /// backdrop, and its matte; `None` when the performer is not in view.
    pub fn truth(
        &self,
        scene: &super::Scene,
        i: u32,
        backdrop: &RgbImage,
    ) -> Option<(RgbImage, GrayImage)> {
        let now = scene.pose_at(i)?;
        let pose = truth_pose(
            &self.performer.figure,
            &scene.reference_pose(),
            &now,
            &self.subject,
            &self.subject_pose,
        );
        let mut rgb = backdrop.clone();
        let (w, h) = self.still_size;
        let mut mask = GrayImage::new(w, h);
        render_figure(&self.subject, &pose, &mut rgb, &mut mask);
        Some((rgb, mask))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_zoo_has_at_least_24_uniquely_named_scenes_in_two_halves() {
        let z = zoo(320, 240, std::path::Path::new("/nonexistent"));
        assert!(z.len() >= 24);
        let mut names: Vec<_> = z.iter().map(|s| s.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), z.len());
        let dev = z.iter().filter(|s| s.split == Split::Dev).count();
        assert_eq!(dev * 2, z.len());
    }

    #[test]
    fn the_truth_at_the_reference_is_the_still() {
        let z = zoo(160, 120, std::path::Path::new("/nonexistent"));
        for s in z.iter().take(4) {
            let scene = super::super::Scene::new(s.performer.clone());
            let bg = s.truth_backdrop();
            let (_, mask) = s.truth(&scene, EMPTY_FRAMES, &bg).unwrap();
            let still = s.still();
            let same = mask
                .pixels()
                .zip(still.pixels())
                .filter(|(m, p)| (m.0[0] > 0) == (p.0[3] > 0))
                .count();
            assert_eq!(same, mask.len(), "{}", s.name);
        }
    }
}
