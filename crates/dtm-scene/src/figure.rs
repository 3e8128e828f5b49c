//! The articulated, textured human figure: proportions, clothes, joint angles, poses,
//! the skeleton, and rasterisation (colour and mask).
//!
//! # Conventions
//! - Image coordinates (x right, y down, pixel centres at integer coordinates).
//! - The figure faces the camera. **`left_*` / `right_*` name the limb on the image's
//!   left / right side** (smaller / larger x), i.e. image side, not anatomical side.
//! - Every segment direction is an angle φ measured from "straight down" on the screen,
//!   positive towards +x: direction `(sin φ, cos φ)`.
//! - All lengths in [`Proportions`] are in units of body height; a [`Pose`] scales them
//!   by [`Pose::height_px`].

use super::rng::{hash_unit, value_noise};
use dtm_core::geom::{pt, segment_distance, Point};
use image::{GrayImage, RgbImage};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// Body proportions, every value in units of body height.
///
/// The standing figure spans roughly one body height from the top of the head to the
/// soles (a few percent less for some proportions).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Proportions {
    /// Radius of the (round) head.
    pub head_radius: f64,
    /// Length of the neck, from the top of the torso to the base of the head.
    pub neck_length: f64,
    /// Radius of the neck.
    pub neck_radius: f64,
    /// Pelvis centre (the pose root) to the base of the neck.
    pub torso_length: f64,
    /// Horizontal distance from the torso axis to each shoulder joint.
    pub shoulder_half_width: f64,
    /// How far the shoulder joints sit below the base of the neck.
    pub shoulder_drop: f64,
    /// Outer half-width of the chest at shoulder height.
    pub chest_half_width: f64,
    /// Outer half-width of the torso at the waist.
    pub waist_half_width: f64,
    /// Horizontal distance from the pelvis centre to each hip joint.
    pub hip_half_width: f64,
    /// Outer half-width of the pelvis (the trousers' seat).
    pub pelvis_half_width: f64,
    /// Shoulder to elbow.
    pub upper_arm: f64,
    /// Elbow to the tip of the hand.
    pub forearm: f64,
    /// Hip to knee.
    pub thigh: f64,
    /// Knee to ankle (the sole is one `ankle_radius` further).
    pub shin: f64,
    /// Radius of the upper arm at the shoulder.
    pub upper_arm_radius: f64,
    /// Radius of the forearm at the elbow.
    pub forearm_radius: f64,
    /// Radius at the tip of the hand.
    pub wrist_radius: f64,
    /// Radius of the thigh at the hip.
    pub thigh_radius: f64,
    /// Radius at the knee.
    pub knee_radius: f64,
    /// Radius at the ankle / foot.
    pub ankle_radius: f64,
}

impl Proportions {
    /// Average adult proportions (the performer).
    pub fn average() -> Self {
        Self {
            head_radius: 0.062,
            neck_length: 0.045,
            neck_radius: 0.024,
            torso_length: 0.31,
            shoulder_half_width: 0.112,
            shoulder_drop: 0.03,
            chest_half_width: 0.122,
            waist_half_width: 0.092,
            hip_half_width: 0.066,
            pelvis_half_width: 0.108,
            upper_arm: 0.165,
            forearm: 0.16,
            thigh: 0.245,
            shin: 0.235,
            upper_arm_radius: 0.031,
            forearm_radius: 0.026,
            wrist_radius: 0.021,
            thigh_radius: 0.05,
            knee_radius: 0.037,
            ankle_radius: 0.028,
        }
    }

    /// Stocky proportions (the default subject): bigger head, wider torso, shorter
    /// legs and arms, thicker limbs.
    pub fn stocky() -> Self {
        Self {
            head_radius: 0.078,
            neck_length: 0.035,
            neck_radius: 0.03,
            torso_length: 0.34,
            shoulder_half_width: 0.135,
            shoulder_drop: 0.032,
            chest_half_width: 0.148,
            waist_half_width: 0.128,
            hip_half_width: 0.075,
            pelvis_half_width: 0.13,
            upper_arm: 0.15,
            forearm: 0.145,
            thigh: 0.2,
            shin: 0.19,
            upper_arm_radius: 0.038,
            forearm_radius: 0.032,
            wrist_radius: 0.026,
            thigh_radius: 0.06,
            knee_radius: 0.045,
            ankle_radius: 0.034,
        }
    }

    /// Slim proportions (a third preset): [`Proportions::average`] with limbs 0.8×
    /// as thick, the torso 0.88× as wide and the legs 1.06× as long (see
    /// [`Proportions::scaled`]).
    pub fn slim() -> Self {
        Self::average().scaled(0.8, 0.88, 1.0, 1.06)
    }

    /// These proportions with four groups of lengths multiplied by a factor each:
    /// - `limb_thickness`: the arm and leg radii (`upper_arm_radius`,
    ///   `forearm_radius`, `wrist_radius`, `thigh_radius`, `knee_radius`,
    ///   `ankle_radius`; not the neck);
    /// - `torso_width`: the torso half-widths (`shoulder_half_width`,
    ///   `chest_half_width`, `waist_half_width`, `hip_half_width`,
    ///   `pelvis_half_width`);
    /// - `head`: `head_radius`;
    /// - `legs`: the leg lengths (`thigh`, `shin`).
    ///
    /// Everything else is unchanged. A negative or non-finite factor is treated as 1.
    pub fn scaled(&self, limb_thickness: f64, torso_width: f64, head: f64, legs: f64) -> Self {
        let f = |k: f64| if k.is_finite() && k >= 0.0 { k } else { 1.0 };
        let (lt, tw, hd, lg) = (f(limb_thickness), f(torso_width), f(head), f(legs));
        Self {
            head_radius: self.head_radius * hd,
            shoulder_half_width: self.shoulder_half_width * tw,
            chest_half_width: self.chest_half_width * tw,
            waist_half_width: self.waist_half_width * tw,
            hip_half_width: self.hip_half_width * tw,
            pelvis_half_width: self.pelvis_half_width * tw,
            thigh: self.thigh * lg,
            shin: self.shin * lg,
            upper_arm_radius: self.upper_arm_radius * lt,
            forearm_radius: self.forearm_radius * lt,
            wrist_radius: self.wrist_radius * lt,
            thigh_radius: self.thigh_radius * lt,
            knee_radius: self.knee_radius * lt,
            ankle_radius: self.ankle_radius * lt,
            ..self.clone()
        }
    }
}

/// The pattern printed on a shirt.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ShirtPattern {
    /// One colour (plus fabric grain).
    Plain,
    /// Stripes across each segment's axis (horizontal on the torso, rings on sleeves).
    Stripes,
    /// A gingham-like check of the two colours.
    Checks,
    /// Polka dots of the secondary colour.
    Dots,
    /// Stripes along each segment's axis (vertical on the upright torso, lengthwise
    /// on sleeves).
    VerticalStripes,
    /// A plain shirt (main colour) with a chest emblem: a filled disc of radius 4.5%
    /// of the body height in the secondary colour, centred 20% of the body height
    /// above the pelvis on the torso axis, with a five-pointed star in the main colour
    /// inside it. Sleeves are plain; `pattern_scale` is not used.
    Logo,
}

/// Clothes and colouring of a figure (sRGB colours).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Clothes {
    /// Main shirt colour.
    pub shirt: [u8; 3],
    /// Second shirt colour, used by the pattern.
    pub shirt_secondary: [u8; 3],
    /// The shirt pattern.
    pub pattern: ShirtPattern,
    /// Pattern period in units of body height (e.g. 0.035).
    pub pattern_scale: f64,
    /// `true`: sleeves reach the wrists; `false`: short sleeves (bare forearms).
    pub long_sleeves: bool,
    /// Trousers colour.
    pub trousers: [u8; 3],
    /// Skin colour (face, neck, hands).
    pub skin: [u8; 3],
    /// Hair colour.
    pub hair: [u8; 3],
    /// Shoe colour.
    pub shoes: [u8; 3],
    /// Seed for the fabric / hair grain.
    pub seed: u64,
}

/// A figure: body proportions plus clothes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FigureSpec {
    /// Body proportions.
    pub proportions: Proportions,
    /// Clothes and colours.
    pub clothes: Clothes,
}

impl FigureSpec {
    /// The performer: average proportions, blue-and-white striped long-sleeved shirt,
    /// jeans, dark-brown hair.
    pub fn performer() -> Self {
        Self {
            proportions: Proportions::average(),
            clothes: Clothes {
                shirt: [40, 80, 170],
                shirt_secondary: [225, 228, 235],
                pattern: ShirtPattern::Stripes,
                pattern_scale: 0.032,
                long_sleeves: true,
                trousers: [50, 62, 96],
                skin: [226, 182, 150],
                hair: [60, 40, 28],
                shoes: [30, 28, 30],
                seed: 11,
            },
        }
    }

    /// The subject: clearly different from the performer — stocky proportions
    /// (bigger head, wider torso, shorter legs), a red checked short-sleeved shirt,
    /// khaki trousers, darker skin and black hair.
    pub fn subject() -> Self {
        Self {
            proportions: Proportions::stocky(),
            clothes: Clothes {
                shirt: [190, 40, 45],
                shirt_secondary: [245, 220, 120],
                pattern: ShirtPattern::Checks,
                pattern_scale: 0.045,
                long_sleeves: false,
                trousers: [150, 130, 90],
                skin: [150, 100, 70],
                hair: [25, 22, 22],
                shoes: [90, 50, 30],
                seed: 29,
            },
        }
    }
}

/// Joint angles in radians. See the module docs for the sign conventions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointAngles {
    /// Rotation of the torso about the pelvis; positive tilts the shoulders towards +x.
    pub torso_lean: f64,
    /// Rotation of neck and head relative to the torso; positive towards +x.
    pub neck: f64,
    /// Abduction of the image-left arm away from the torso (0 = hanging along the
    /// torso, π/2 = horizontal, outwards).
    pub left_shoulder: f64,
    /// Abduction of the image-right arm away from the torso.
    pub right_shoulder: f64,
    /// Image-left elbow: rotation of the forearm relative to the upper arm in the same
    /// sense as abduction (positive bends the hand outwards / upwards).
    pub left_elbow: f64,
    /// Image-right elbow, same convention.
    pub right_elbow: f64,
    /// Abduction of the image-left leg (relative to vertical; the pelvis does not tilt).
    pub left_hip: f64,
    /// Abduction of the image-right leg.
    pub right_hip: f64,
    /// Image-left knee: rotation of the shin relative to the thigh, positive outwards.
    pub left_knee: f64,
    /// Image-right knee, same convention.
    pub right_knee: f64,
}

impl JointAngles {
    fn zip(&self, o: &JointAngles, f: impl Fn(f64, f64) -> f64) -> JointAngles {
        JointAngles {
            torso_lean: f(self.torso_lean, o.torso_lean),
            neck: f(self.neck, o.neck),
            left_shoulder: f(self.left_shoulder, o.left_shoulder),
            right_shoulder: f(self.right_shoulder, o.right_shoulder),
            left_elbow: f(self.left_elbow, o.left_elbow),
            right_elbow: f(self.right_elbow, o.right_elbow),
            left_hip: f(self.left_hip, o.left_hip),
            right_hip: f(self.right_hip, o.right_hip),
            left_knee: f(self.left_knee, o.left_knee),
            right_knee: f(self.right_knee, o.right_knee),
        }
    }

    /// Component-wise sum.
    pub fn add(&self, o: &JointAngles) -> JointAngles {
        self.zip(o, |a, b| a + b)
    }

    /// Component-wise difference `self − o`.
    pub fn sub(&self, o: &JointAngles) -> JointAngles {
        self.zip(o, |a, b| a - b)
    }

    /// The angles as an array, in field order.
    pub fn to_array(&self) -> [f64; 10] {
        [
            self.torso_lean,
            self.neck,
            self.left_shoulder,
            self.right_shoulder,
            self.left_elbow,
            self.right_elbow,
            self.left_hip,
            self.right_hip,
            self.left_knee,
            self.right_knee,
        ]
    }
}

/// A pose: where the figure stands, how big it is, and its joint angles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Pelvis centre, pixels.
    pub root: Point,
    /// Body height in pixels (scales every [`Proportions`] value).
    pub height_px: f64,
    /// Joint angles.
    pub angles: JointAngles,
}

impl Pose {
    /// The reference pose: standing upright, arms abducted 30° (so arms never touch the
    /// torso), elbows slightly bent outwards (6°), legs apart (6° each).
    pub fn standing(root: Point, height_px: f64) -> Pose {
        let d = std::f64::consts::PI / 180.0;
        Pose {
            root,
            height_px,
            angles: JointAngles {
                torso_lean: 0.0,
                neck: 0.0,
                left_shoulder: 30.0 * d,
                right_shoulder: 30.0 * d,
                left_elbow: 6.0 * d,
                right_elbow: 6.0 * d,
                left_hip: 6.0 * d,
                right_hip: 6.0 * d,
                left_knee: 0.0,
                right_knee: 0.0,
            },
        }
    }
}

/// Where the reference pose stands in the frame (see [`place`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub enum Placement {
    /// Full figure, horizontally centred, soles near the bottom ([`place_standing`]).
    #[default]
    Standing,
    /// A webcam at a desk: horizontally centred, the pelvis (the root) 3% of the body
    /// height below the bottom edge of the frame, so the picture shows the figure from
    /// the hips up, cut by the bottom edge.
    Desk,
    /// Like [`Placement::Standing`] but with the root at `x = x_fraction × (width −
    /// 1)` (0 = left edge, 1 = right edge).
    OffCentre {
        /// Horizontal root position as a fraction of the frame width; a non-finite
        /// value is treated as 0.5 (centred).
        x_fraction: f64,
    },
}

/// The reference pose ([`Pose::standing`]) of body height `height_fraction × height`
/// placed in a `width × height` frame according to `placement`:
/// - [`Placement::Standing`]: exactly [`place_standing`];
/// - [`Placement::OffCentre`]: [`place_standing`] with the root moved horizontally
///   to `x_fraction × (width − 1)`;
/// - [`Placement::Desk`]: root at `x = (width − 1) / 2` and `y = height − 0.5 + 0.03 ×
///   body height`, i.e. 3% of the body height below the frame's bottom edge (the outer
///   edge of the last pixel row, pixel centres being at integer coordinates).
///
/// A non-finite `height_fraction` is treated as 0.7, a negative one as 0.
pub fn place(
    spec: &FigureSpec,
    width: u32,
    height: u32,
    height_fraction: f64,
    placement: Placement,
) -> Pose {
    let mut pose = place_standing(spec, width, height, height_fraction);
    match placement {
        Placement::Standing => {}
        Placement::OffCentre { x_fraction } => {
            let f = if x_fraction.is_finite() {
                x_fraction
            } else {
                0.5
            };
            pose.root.x = f * (width as f64 - 1.0);
        }
        Placement::Desk => {
            pose.root.y = height as f64 - 0.5 + 0.03 * pose.height_px;
        }
    }
    pose
}

/// The reference pose placed in a `width × height` frame: horizontally centred, body
/// height `height_fraction × height`, soles about 6% of the frame height above the
/// bottom edge (vertically centred instead if the figure would not fit).
pub fn place_standing(spec: &FigureSpec, width: u32, height: u32, height_fraction: f64) -> Pose {
    let hf = if height_fraction.is_finite() {
        height_fraction.max(0.0)
    } else {
        0.7
    };
    let h_px = hf * height as f64;
    let probe = Pose::standing(pt(0.0, 0.0), h_px);
    let (lo, hi) = figure_bounds(spec, &probe);
    let target_sole = height as f64 * 0.94;
    let mut root_y = target_sole - hi.y;
    if root_y + lo.y < 0.02 * height as f64 {
        // Does not fit with the feet low: centre vertically.
        root_y = 0.5 * height as f64 - 0.5 * (lo.y + hi.y);
    }
    Pose::standing(pt(0.5 * (width as f64 - 1.0), root_y), h_px)
}

/// Root displacement and joint-angle changes of the performer, applied to the subject.
///
/// The truth for motion retargeting: the subject's own skeleton driven by the
/// performer's joint angles. Returns `subject_ref` with `angles + (now − ref)` and
/// `root = subject_ref.root + (now.root − ref.root) × subject_ref.height_px /
/// performer_ref.height_px` (no scaling when the performer's height is not positive).
pub fn retarget_pose(performer_ref: &Pose, performer_now: &Pose, subject_ref: &Pose) -> Pose {
    let ratio = if performer_ref.height_px > 0.0 {
        subject_ref.height_px / performer_ref.height_px
    } else {
        1.0
    };
    let d = performer_now.root - performer_ref.root;
    Pose {
        root: subject_ref.root + d * ratio,
        height_px: subject_ref.height_px,
        angles: subject_ref
            .angles
            .add(&performer_now.angles.sub(&performer_ref.angles)),
    }
}

/// A skeleton point. `Left*` / `Right*` are image sides (see module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Joint {
    /// Pelvis centre (the pose root).
    Pelvis,
    /// Base of the neck (top of the torso axis).
    Neck,
    /// Centre of the head.
    Head,
    /// Image-left shoulder joint.
    LeftShoulder,
    /// Image-left elbow.
    LeftElbow,
    /// Tip of the image-left hand.
    LeftHand,
    /// Image-right shoulder joint.
    RightShoulder,
    /// Image-right elbow.
    RightElbow,
    /// Tip of the image-right hand.
    RightHand,
    /// Image-left hip joint.
    LeftHip,
    /// Image-left knee.
    LeftKnee,
    /// Image-left ankle (the sole is one ankle radius below).
    LeftAnkle,
    /// Image-right hip joint.
    RightHip,
    /// Image-right knee.
    RightKnee,
    /// Image-right ankle.
    RightAnkle,
}

/// All skeleton points of a figure in a pose.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Skeleton {
    pub pelvis: Point,
    pub neck_base: Point,
    pub neck_top: Point,
    pub head: Point,
    pub up: Vector2<f64>,
    pub right: Vector2<f64>,
    pub neck_up: Vector2<f64>,
    pub l_sh: Point,
    pub l_el: Point,
    pub l_hand: Point,
    pub r_sh: Point,
    pub r_el: Point,
    pub r_hand: Point,
    pub l_hip: Point,
    pub l_knee: Point,
    pub l_ankle: Point,
    pub r_hip: Point,
    pub r_knee: Point,
    pub r_ankle: Point,
}

fn dir(phi: f64) -> Vector2<f64> {
    Vector2::new(phi.sin(), phi.cos())
}

pub(crate) fn skeleton(spec: &FigureSpec, pose: &Pose) -> Skeleton {
    let p = &spec.proportions;
    let a = &pose.angles;
    let h = pose.height_px;
    let lean = a.torso_lean;
    let up = Vector2::new(lean.sin(), -lean.cos());
    let right = Vector2::new(lean.cos(), lean.sin());
    let pelvis = pose.root;
    let neck_base = pelvis + up * (p.torso_length * h);
    let na = lean + a.neck;
    let neck_up = Vector2::new(na.sin(), -na.cos());
    let neck_top = neck_base + neck_up * (p.neck_length * h);
    let head = neck_top + neck_up * (0.92 * p.head_radius * h);
    let sh_c = neck_base - up * (p.shoulder_drop * h);
    let l_sh = sh_c - right * (p.shoulder_half_width * h);
    let r_sh = sh_c + right * (p.shoulder_half_width * h);
    let phi_r = -lean + a.right_shoulder;
    let phi_l = -lean - a.left_shoulder;
    let r_el = r_sh + dir(phi_r) * (p.upper_arm * h);
    let l_el = l_sh + dir(phi_l) * (p.upper_arm * h);
    let r_hand = r_el + dir(phi_r + a.right_elbow) * (p.forearm * h);
    let l_hand = l_el + dir(phi_l - a.left_elbow) * (p.forearm * h);
    let l_hip = pelvis + Vector2::new(-p.hip_half_width * h, 0.0);
    let r_hip = pelvis + Vector2::new(p.hip_half_width * h, 0.0);
    let r_knee = r_hip + dir(a.right_hip) * (p.thigh * h);
    let l_knee = l_hip + dir(-a.left_hip) * (p.thigh * h);
    let r_ankle = r_knee + dir(a.right_hip + a.right_knee) * (p.shin * h);
    let l_ankle = l_knee + dir(-a.left_hip - a.left_knee) * (p.shin * h);
    Skeleton {
        pelvis,
        neck_base,
        neck_top,
        head,
        up,
        right,
        neck_up,
        l_sh,
        l_el,
        l_hand,
        r_sh,
        r_el,
        r_hand,
        l_hip,
        l_knee,
        l_ankle,
        r_hip,
        r_knee,
        r_ankle,
    }
}

/// The skeleton's ten bones as segments `(from, to)`: torso (pelvis → neck), neck →
/// head, then each arm (shoulder → elbow, elbow → hand) and each leg (hip → knee, knee →
/// ankle), image-left before image-right. For ground truth that moves a point rigidly
/// with its nearest bone.
pub fn bones(spec: &FigureSpec, pose: &Pose) -> [(Point, Point); 10] {
    let s = skeleton(spec, pose);
    [
        (s.pelvis, s.neck_base),
        (s.neck_base, s.head),
        (s.l_sh, s.l_el),
        (s.l_el, s.l_hand),
        (s.r_sh, s.r_el),
        (s.r_el, s.r_hand),
        (s.l_hip, s.l_knee),
        (s.l_knee, s.l_ankle),
        (s.r_hip, s.r_knee),
        (s.r_knee, s.r_ankle),
    ]
}

/// The skeleton points of `spec` in `pose`, in [`Joint`] declaration order.
pub fn joints(spec: &FigureSpec, pose: &Pose) -> Vec<(Joint, Point)> {
    let s = skeleton(spec, pose);
    vec![
        (Joint::Pelvis, s.pelvis),
        (Joint::Neck, s.neck_base),
        (Joint::Head, s.head),
        (Joint::LeftShoulder, s.l_sh),
        (Joint::LeftElbow, s.l_el),
        (Joint::LeftHand, s.l_hand),
        (Joint::RightShoulder, s.r_sh),
        (Joint::RightElbow, s.r_el),
        (Joint::RightHand, s.r_hand),
        (Joint::LeftHip, s.l_hip),
        (Joint::LeftKnee, s.l_knee),
        (Joint::LeftAnkle, s.l_ankle),
        (Joint::RightHip, s.r_hip),
        (Joint::RightKnee, s.r_knee),
        (Joint::RightAnkle, s.r_ankle),
    ]
}

// ---------------------------------------------------------------------------------
// Parts: the figure as a union of simple shapes with materials.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Mat {
    Shirt,
    /// The shirt's chest part: rendered like `Shirt`, plus the emblem of
    /// [`ShirtPattern::Logo`].
    Chest,
    Trousers,
    Skin,
    Hair,
    Shoes,
    Head,
}

#[derive(Clone, Copy, Debug)]
pub(crate) enum Shape {
    /// A tapered capsule: segment `a b`, radius `ra` at `a` linearly to `rb` at `b`.
    Capsule {
        a: Point,
        b: Point,
        ra: f64,
        rb: f64,
    },
    /// A convex quadrilateral dilated by `round`.
    Quad { v: [Point; 4], round: f64 },
}

/// One body part: a shape, its material(s) and a texture frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Part {
    pub shape: Shape,
    /// Material where the axis parameter `t < split`.
    pub mat: Mat,
    /// Material where `t >= split`.
    pub mat2: Mat,
    pub split: f64,
    /// Texture frame origin, across and along unit vectors.
    pub o: Point,
    pub fu: Vector2<f64>,
    pub fv: Vector2<f64>,
    /// Half-width used to shade quads as cylinders.
    pub half_w: f64,
}

/// Result of evaluating a part at a point.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Hit {
    /// Approximate signed distance in pixels (negative inside).
    pub sd: f64,
    /// Axis parameter in [0, 1] (capsules; 0 for quads).
    pub t: f64,
    /// Screen-space surface normal xy (|n| ≤ 1).
    pub n: Vector2<f64>,
}

fn perp(v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

fn unit_or(v: Vector2<f64>, fallback: Vector2<f64>) -> Vector2<f64> {
    let n = v.norm();
    if n > 1e-12 {
        v / n
    } else {
        fallback
    }
}

impl Part {
    fn capsule(a: Point, b: Point, ra: f64, rb: f64, mat: Mat, mat2: Mat, split: f64) -> Part {
        let fv = unit_or(b - a, Vector2::new(0.0, 1.0));
        Part {
            shape: Shape::Capsule { a, b, ra, rb },
            mat,
            mat2,
            split,
            o: a,
            fu: perp(fv),
            fv,
            half_w: ra.max(rb),
        }
    }

    /// Axis-aligned bounding box `(x0, y0, x1, y1)` in pixels.
    pub fn bbox(&self) -> (f64, f64, f64, f64) {
        match self.shape {
            Shape::Capsule { a, b, ra, rb } => {
                let r = ra.max(rb);
                (
                    a.x.min(b.x) - r,
                    a.y.min(b.y) - r,
                    a.x.max(b.x) + r,
                    a.y.max(b.y) + r,
                )
            }
            Shape::Quad { v, round } => {
                let mut bb = (
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::NEG_INFINITY,
                );
                for q in v {
                    bb.0 = bb.0.min(q.x);
                    bb.1 = bb.1.min(q.y);
                    bb.2 = bb.2.max(q.x);
                    bb.3 = bb.3.max(q.y);
                }
                (bb.0 - round, bb.1 - round, bb.2 + round, bb.3 + round)
            }
        }
    }

    /// Signed distance only (cheaper than [`Part::eval`]).
    #[inline]
    pub fn sd(&self, p: Point) -> f64 {
        match self.shape {
            Shape::Capsule { a, b, ra, rb } => {
                let ab = b - a;
                let l2 = ab.norm_squared();
                let t = if l2 > 0.0 {
                    ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (p - (a + ab * t)).norm() - (ra + (rb - ra) * t)
            }
            Shape::Quad { v, round } => quad_sd(&v, p) - round,
        }
    }

    /// Signed distance, axis parameter and shading normal.
    #[inline]
    pub fn eval(&self, p: Point) -> Hit {
        match self.shape {
            Shape::Capsule { a, b, ra, rb } => {
                let ab = b - a;
                let l2 = ab.norm_squared();
                let t = if l2 > 0.0 {
                    ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let e = p - (a + ab * t);
                let r = ra + (rb - ra) * t;
                let d = e.norm();
                let n = if r > 0.0 { e / r } else { Vector2::zeros() };
                Hit { sd: d - r, t, n }
            }
            Shape::Quad { v, round } => {
                let sd = quad_sd(&v, p) - round;
                let u = (p - self.o).dot(&self.fu);
                let nu = if self.half_w > 0.0 {
                    (u / self.half_w).clamp(-0.97, 0.97)
                } else {
                    0.0
                };
                Hit {
                    sd,
                    t: 0.0,
                    n: self.fu * nu,
                }
            }
        }
    }
}

fn quad_sd(v: &[Point; 4], p: Point) -> f64 {
    // Orientation of the polygon.
    let mut area = 0.0;
    for i in 0..4 {
        let a = v[i];
        let b = v[(i + 1) % 4];
        area += a.x * b.y - b.x * a.y;
    }
    let s = if area >= 0.0 { 1.0 } else { -1.0 };
    let mut inside = true;
    let mut max_hp = f64::NEG_INFINITY;
    for i in 0..4 {
        let a = v[i];
        let b = v[(i + 1) % 4];
        let e = b - a;
        let len = e.norm();
        if len <= 1e-12 {
            continue;
        }
        // Outward normal: for a counter-clockwise polygon in a y-down frame with
        // positive shoelace area, (e.y, -e.x) points outwards.
        let n = Vector2::new(e.y, -e.x) * (s / len);
        let hp = (p - a).dot(&n);
        if hp > 0.0 {
            inside = false;
        }
        max_hp = max_hp.max(hp);
    }
    if inside {
        max_hp
    } else {
        let mut d = f64::INFINITY;
        for i in 0..4 {
            d = d.min(segment_distance(&v[i], &v[(i + 1) % 4], &p));
        }
        d
    }
}

/// The figure's parts, back to front.
pub(crate) fn parts(spec: &FigureSpec, pose: &Pose) -> Vec<Part> {
    let h = pose.height_px.max(0.0);
    let s = skeleton(spec, pose);
    let mut out = Vec::with_capacity(12);
    push_legs(spec, &s, h, &mut out);
    push_torso(spec, &s, h, &mut out);
    push_head(spec, &s, h, &mut out);
    push_arms(spec, &s, h, &mut out);
    out
}

/// Thighs and shins (trousers, shoes at the bottom).
fn push_legs(spec: &FigureSpec, s: &Skeleton, h: f64, out: &mut Vec<Part>) {
    let p = &spec.proportions;
    let shoe_split = 1.0 - (p.ankle_radius * 1.6 / p.shin.max(1e-6)).min(0.5);
    for (hip, knee, ankle) in [
        (s.l_hip, s.l_knee, s.l_ankle),
        (s.r_hip, s.r_knee, s.r_ankle),
    ] {
        out.push(Part::capsule(
            hip,
            knee,
            p.thigh_radius * h,
            p.knee_radius * h,
            Mat::Trousers,
            Mat::Trousers,
            2.0,
        ));
        out.push(Part::capsule(
            knee,
            ankle,
            p.knee_radius * h,
            p.ankle_radius * h,
            Mat::Trousers,
            Mat::Shoes,
            shoe_split,
        ));
    }
}

/// The pelvis block (trousers) and the chest (shirt).
fn push_torso(spec: &FigureSpec, s: &Skeleton, h: f64, out: &mut Vec<Part>) {
    let p = &spec.proportions;
    // Pelvis block: top in the torso frame, bottom in the (upright) pelvis frame.
    let pr = 0.025 * h;
    let waist = s.pelvis + s.up * (0.07 * h);
    let ww = (p.waist_half_width * h - pr).max(0.0);
    let pw = (p.pelvis_half_width * h - pr).max(0.0);
    let bottom = s.pelvis + Vector2::new(0.0, 0.035 * h);
    let pelvis_quad = [
        waist - s.right * ww,
        waist + s.right * ww,
        bottom + Vector2::new(pw, 0.0),
        bottom - Vector2::new(pw, 0.0),
    ];
    out.push(Part {
        shape: Shape::Quad {
            v: pelvis_quad,
            round: pr,
        },
        mat: Mat::Trousers,
        mat2: Mat::Trousers,
        split: 2.0,
        o: s.pelvis,
        fu: s.right,
        fv: s.up,
        half_w: p.pelvis_half_width * h,
    });
    // Chest (shirt).
    let cr = 0.03 * h;
    let cw = (p.chest_half_width * h - cr).max(0.0);
    let wb = s.pelvis + s.up * (0.05 * h);
    let top = s.neck_base - s.up * (cr + 0.004 * h);
    let chest_quad = [
        wb - s.right * ww,
        wb + s.right * ww,
        top + s.right * cw,
        top - s.right * cw,
    ];
    out.push(Part {
        shape: Shape::Quad {
            v: chest_quad,
            round: cr,
        },
        mat: Mat::Chest,
        mat2: Mat::Chest,
        split: 2.0,
        o: s.pelvis,
        fu: s.right,
        fv: s.up,
        half_w: p.chest_half_width * h,
    });
}

/// The neck and the head.
fn push_head(spec: &FigureSpec, s: &Skeleton, h: f64, out: &mut Vec<Part>) {
    let p = &spec.proportions;
    out.push(Part::capsule(
        s.neck_base - s.up * (0.03 * h),
        s.neck_top + s.neck_up * (0.01 * h),
        p.neck_radius * h,
        p.neck_radius * h,
        Mat::Skin,
        Mat::Skin,
        2.0,
    ));
    let hr = p.head_radius * h;
    let mut head = Part::capsule(
        s.head - s.neck_up * (0.12 * hr),
        s.head + s.neck_up * (0.12 * hr),
        hr,
        hr,
        Mat::Head,
        Mat::Head,
        2.0,
    );
    head.o = s.head;
    head.fv = s.neck_up;
    head.fu = perp(s.neck_up);
    head.half_w = hr;
    out.push(head);
}

/// The arms, in front of the torso (short sleeves show the forearms' skin).
fn push_arms(spec: &FigureSpec, s: &Skeleton, h: f64, out: &mut Vec<Part>) {
    let p = &spec.proportions;
    let hand_split = 1.0 - (p.wrist_radius * 2.8 / p.forearm.max(1e-6)).min(0.6);
    let fore_mat = if spec.clothes.long_sleeves {
        Mat::Shirt
    } else {
        Mat::Skin
    };
    for (sh, el, hand) in [(s.l_sh, s.l_el, s.l_hand), (s.r_sh, s.r_el, s.r_hand)] {
        out.push(Part::capsule(
            sh,
            el,
            p.upper_arm_radius * h,
            p.forearm_radius * h,
            Mat::Shirt,
            Mat::Shirt,
            2.0,
        ));
        out.push(Part::capsule(
            el,
            hand,
            p.forearm_radius * h,
            p.wrist_radius * h,
            fore_mat,
            Mat::Skin,
            hand_split,
        ));
    }
}

/// Axis-aligned bounds `(min, max)` of the figure in pixels (not clipped to any image).
pub fn figure_bounds(spec: &FigureSpec, pose: &Pose) -> (Point, Point) {
    let mut lo = pt(f64::INFINITY, f64::INFINITY);
    let mut hi = pt(f64::NEG_INFINITY, f64::NEG_INFINITY);
    for part in parts(spec, pose) {
        let (x0, y0, x1, y1) = part.bbox();
        lo.x = lo.x.min(x0);
        lo.y = lo.y.min(y0);
        hi.x = hi.x.max(x1);
        hi.y = hi.y.max(y1);
    }
    (lo, hi)
}

/// Pixel range `[x0, x1) × [y0, y1)` of a float box clipped to a `w × h` image, or
/// `None` when empty. Pixel centres are at integer coordinates.
pub(crate) fn clip_box(bb: (f64, f64, f64, f64), w: u32, h: u32) -> Option<(u32, u32, u32, u32)> {
    let (x0, y0, x1, y1) = bb;
    if !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite()) {
        return None;
    }
    let cx0 = x0.ceil().max(0.0);
    let cy0 = y0.ceil().max(0.0);
    let cx1 = (x1.floor() + 1.0).min(w as f64);
    let cy1 = (y1.floor() + 1.0).min(h as f64);
    if cx0 >= cx1 || cy0 >= cy1 {
        return None;
    }
    Some((cx0 as u32, cy0 as u32, cx1 as u32, cy1 as u32))
}

// ---------------------------------------------------------------------------------
// Shading and textures.

const LIGHT: [f64; 3] = [-0.45, -0.40, 0.80];

fn brightness(n: Vector2<f64>) -> f64 {
    let l = (LIGHT[0] * LIGHT[0] + LIGHT[1] * LIGHT[1] + LIGHT[2] * LIGHT[2]).sqrt();
    let nz = (1.0 - n.norm_squared()).max(0.0).sqrt();
    let lam = ((n.x * LIGHT[0] + n.y * LIGHT[1] + nz * LIGHT[2]) / l).max(0.0);
    0.32 + 0.78 * lam
}

fn mix(a: [u8; 3], b: [u8; 3], t: f64) -> [f64; 3] {
    [
        a[0] as f64 + (b[0] as f64 - a[0] as f64) * t,
        a[1] as f64 + (b[1] as f64 - a[1] as f64) * t,
        a[2] as f64 + (b[2] as f64 - a[2] as f64) * t,
    ]
}

fn scale(c: [f64; 3], k: f64) -> [f64; 3] {
    [c[0] * k, c[1] * k, c[2] * k]
}

/// Base colour (before lighting) of a material at texture coordinates `(u, v)`
/// (pixels in the part frame).
fn material_color(cl: &Clothes, part: &Part, mat: Mat, u: f64, v: f64, h: f64) -> [f64; 3] {
    let inv_h = if h > 0.0 { 1.0 / h } else { 0.0 };
    let grain =
        0.93 + 0.07 * hash_unit(cl.seed, (u * 0.7).floor() as i64, (v * 0.7).floor() as i64);
    match mat {
        Mat::Shirt => {
            let p = cl.pattern_scale.max(1e-3);
            let su = u * inv_h / p;
            let sv = v * inv_h / p;
            let c = match cl.pattern {
                ShirtPattern::Plain => mix(cl.shirt, cl.shirt, 0.0),
                ShirtPattern::Stripes => {
                    if (sv.floor() as i64).rem_euclid(2) == 0 {
                        mix(cl.shirt, cl.shirt, 0.0)
                    } else {
                        mix(cl.shirt_secondary, cl.shirt_secondary, 0.0)
                    }
                }
                ShirtPattern::Checks => {
                    let a = (su.floor() as i64).rem_euclid(2);
                    let b = (sv.floor() as i64).rem_euclid(2);
                    mix(cl.shirt, cl.shirt_secondary, (a + b) as f64 * 0.5)
                }
                ShirtPattern::Dots => {
                    let fu = su - su.floor() - 0.5;
                    let fv = sv - sv.floor() - 0.5;
                    if fu * fu + fv * fv < 0.09 {
                        mix(cl.shirt_secondary, cl.shirt_secondary, 0.0)
                    } else {
                        mix(cl.shirt, cl.shirt, 0.0)
                    }
                }
                ShirtPattern::VerticalStripes => {
                    if (su.floor() as i64).rem_euclid(2) == 0 {
                        mix(cl.shirt, cl.shirt, 0.0)
                    } else {
                        mix(cl.shirt_secondary, cl.shirt_secondary, 0.0)
                    }
                }
                ShirtPattern::Logo => mix(cl.shirt, cl.shirt, 0.0),
            };
            scale(c, grain)
        }
        Mat::Chest => {
            if cl.pattern == ShirtPattern::Logo {
                if let Some(c) = emblem_color(cl, u * inv_h, v * inv_h) {
                    return scale(c, grain);
                }
            }
            material_color(cl, part, Mat::Shirt, u, v, h)
        }
        Mat::Trousers => {
            let fade = value_noise(cl.seed ^ 0x7a, u * inv_h * 25.0, v * inv_h * 5.0);
            scale(
                mix(cl.trousers, cl.trousers, 0.0),
                (0.82 + 0.3 * fade) * grain,
            )
        }
        Mat::Skin => {
            let k = 0.96 + 0.04 * value_noise(cl.seed ^ 0x51, u * inv_h * 40.0, v * inv_h * 40.0);
            scale(mix(cl.skin, cl.skin, 0.0), k)
        }
        Mat::Hair => {
            let k = 0.75 + 0.35 * value_noise(cl.seed ^ 0x4a, u * inv_h * 120.0, v * inv_h * 10.0);
            scale(mix(cl.hair, cl.hair, 0.0), k)
        }
        Mat::Shoes => scale(mix(cl.shoes, cl.shoes, 0.0), grain),
        Mat::Head => {
            // Head frame: u to the figure's image-right, v upwards, in head radii.
            let r = part.half_w.max(1e-9);
            let hu = u / r;
            let hv = v / r;
            let hair = hv > 0.3 - 0.15 * hu * hu || (hu.abs() > 0.8 && hv > -0.4);
            if hair {
                material_color(cl, part, Mat::Hair, u, v, h)
            } else {
                let eye = (hu.abs() - 0.36).powi(2) + (hv - 0.08).powi(2) < 0.011;
                let brow = (hu.abs() - 0.36).abs() < 0.16 && (hv - 0.25).abs() < 0.035;
                let mouth = hu.abs() < 0.26 && (hv + 0.48).abs() < 0.05;
                if eye {
                    [35.0, 28.0, 30.0]
                } else if brow {
                    scale(mix(cl.hair, cl.hair, 0.0), 0.9)
                } else if mouth {
                    scale(mix(cl.skin, [150, 60, 60], 0.6), 0.9)
                } else {
                    let nose = if hu.abs() < 0.08 && hv < 0.0 && hv > -0.3 {
                        0.9
                    } else {
                        1.0
                    };
                    scale(material_color(cl, part, Mat::Skin, u, v, h), nose)
                }
            }
        }
    }
}

/// Centre of the [`ShirtPattern::Logo`] emblem above the pelvis, body heights.
const EMBLEM_HEIGHT: f64 = 0.2;
/// Radius of the emblem's disc, body heights.
const EMBLEM_RADIUS: f64 = 0.045;

/// Colour of the [`ShirtPattern::Logo`] emblem at chest-frame coordinates `(u, v)` in
/// body heights (u across, v up from the pelvis), `None` outside the disc.
fn emblem_color(cl: &Clothes, u: f64, v: f64) -> Option<[f64; 3]> {
    let (du, dv) = (u, v - EMBLEM_HEIGHT);
    let r = (du * du + dv * dv).sqrt();
    if r > EMBLEM_RADIUS {
        return None;
    }
    // Five-pointed star, one point up: the boundary radius goes linearly in angle
    // from the outer radius at each point to the inner radius between points.
    let theta = du.atan2(dv); // 0 = straight up the torso axis
    let k = (theta * 5.0 / std::f64::consts::TAU).rem_euclid(1.0);
    let tri = (1.0 - 2.0 * k).abs(); // 1 at a point, 0 between two points
    let (outer, inner) = (0.7 * EMBLEM_RADIUS, 0.3 * EMBLEM_RADIUS);
    Some(if r < inner + (outer - inner) * tri {
        mix(cl.shirt, cl.shirt, 0.0)
    } else {
        mix(cl.shirt_secondary, cl.shirt_secondary, 0.0)
    })
}

#[inline]
fn to_u8(x: f64) -> u8 {
    (x + 0.5).clamp(0.0, 255.0) as u8
}

fn shade_pixel(cl: &Clothes, part: &Part, hit: &Hit, p: Point, h: f64) -> [u8; 3] {
    let mat = if hit.t >= part.split {
        part.mat2
    } else {
        part.mat
    };
    let d = p - part.o;
    let u = d.dot(&part.fu);
    let v = d.dot(&part.fv);
    let c = material_color(cl, part, mat, u, v, h);
    let b = brightness(hit.n);
    [to_u8(c[0] * b), to_u8(c[1] * b), to_u8(c[2] * b)]
}

/// Draws the figure over `rgb` (hard edges) and sets `mask` to 255 wherever a pixel
/// centre lies inside the figure. `mask` is not cleared; it may have other
/// dimensions than `rgb` (pixels outside it are skipped).
pub fn render_figure(spec: &FigureSpec, pose: &Pose, rgb: &mut RgbImage, mask: &mut GrayImage) {
    let (w, hgt) = rgb.dimensions();
    let (mw, mh) = mask.dimensions();
    let h = pose.height_px;
    for part in parts(spec, pose) {
        let Some((x0, y0, x1, y1)) = clip_box(part.bbox(), w, hgt) else {
            continue;
        };
        for y in y0..y1 {
            for x in x0..x1 {
                let p = pt(x as f64, y as f64);
                let hit = part.eval(p);
                if hit.sd <= 0.0 {
                    let c = shade_pixel(&spec.clothes, &part, &hit, p, h);
                    rgb.put_pixel(x, y, image::Rgb(c));
                    if x < mw && y < mh {
                        mask.put_pixel(x, y, image::Luma([255]));
                    }
                }
            }
        }
    }
}

/// Clears `mask` to 0 and sets it to 255 wherever a pixel centre lies inside the
/// figure (exactly the pixels [`render_figure`] draws).
pub fn figure_mask_into(spec: &FigureSpec, pose: &Pose, mask: &mut GrayImage) {
    let (w, h) = mask.dimensions();
    for v in mask.pixels_mut() {
        v.0[0] = 0;
    }
    for part in parts(spec, pose) {
        let Some((x0, y0, x1, y1)) = clip_box(part.bbox(), w, h) else {
            continue;
        };
        for y in y0..y1 {
            for x in x0..x1 {
                if part.sd(pt(x as f64, y as f64)) <= 0.0 {
                    mask.put_pixel(x, y, image::Luma([255]));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quad_sd_inside_outside() {
        let v = [pt(0.0, 0.0), pt(10.0, 0.0), pt(10.0, 10.0), pt(0.0, 10.0)];
        assert!((quad_sd(&v, pt(5.0, 5.0)) + 5.0).abs() < 1e-9);
        assert!((quad_sd(&v, pt(13.0, 5.0)) - 3.0).abs() < 1e-9);
        let r = [v[3], v[2], v[1], v[0]];
        assert!((quad_sd(&r, pt(5.0, 5.0)) + 5.0).abs() < 1e-9);
        assert!((quad_sd(&r, pt(-2.0, 5.0)) - 2.0).abs() < 1e-9);
    }

    #[test]
    fn standing_figure_is_upright_and_about_one_height_tall() {
        let spec = FigureSpec::performer();
        let pose = Pose::standing(pt(100.0, 200.0), 300.0);
        let (lo, hi) = figure_bounds(&spec, &pose);
        let tall = hi.y - lo.y;
        assert!(tall > 0.9 * 300.0 && tall < 1.05 * 300.0, "{tall}");
        let j = joints(&spec, &pose);
        let get = |k: Joint| j.iter().find(|(q, _)| *q == k).unwrap().1;
        assert!(get(Joint::Head).y < get(Joint::Neck).y);
        assert!(get(Joint::LeftHand).x < get(Joint::LeftShoulder).x);
        assert!(get(Joint::RightHand).x > get(Joint::RightShoulder).x);
        assert!(get(Joint::LeftAnkle).y > get(Joint::LeftKnee).y);
    }

    #[test]
    fn retarget_of_reference_is_subject_reference() {
        let pr = Pose::standing(pt(320.0, 250.0), 330.0);
        let sr = Pose::standing(pt(100.0, 120.0), 200.0);
        let out = retarget_pose(&pr, &pr, &sr);
        assert!((out.root - sr.root).norm() < 1e-12);
        assert_eq!(out.height_px, sr.height_px);
        for (a, b) in out.angles.to_array().iter().zip(sr.angles.to_array()) {
            assert!((a - b).abs() < 1e-12);
        }
        // Root displacement scales with the height ratio; angle changes carry over.
        let mut now = pr;
        now.root.x += 33.0;
        now.angles.right_elbow += 0.5;
        let out = retarget_pose(&pr, &now, &sr);
        assert!((out.root.x - (100.0 + 20.0)).abs() < 1e-9);
        assert!((out.angles.right_elbow - (sr.angles.right_elbow + 0.5)).abs() < 1e-12);
    }

    #[test]
    fn bones_join_the_joints() {
        let spec = FigureSpec::performer();
        let pose = place_standing(&spec, 320, 240, 0.7);
        let j = joints(&spec, &pose);
        let at = |k: Joint| j.iter().find(|(q, _)| *q == k).expect("joint").1;
        let want = [
            (Joint::Pelvis, Joint::Neck),
            (Joint::Neck, Joint::Head),
            (Joint::LeftShoulder, Joint::LeftElbow),
            (Joint::LeftElbow, Joint::LeftHand),
            (Joint::RightShoulder, Joint::RightElbow),
            (Joint::RightElbow, Joint::RightHand),
            (Joint::LeftHip, Joint::LeftKnee),
            (Joint::LeftKnee, Joint::LeftAnkle),
            (Joint::RightHip, Joint::RightKnee),
            (Joint::RightKnee, Joint::RightAnkle),
        ];
        for ((a, b), (ja, jb)) in bones(&spec, &pose).iter().zip(want) {
            assert_eq!((*a, *b), (at(ja), at(jb)));
        }
    }

    #[test]
    fn subject_differs_from_performer() {
        let a = FigureSpec::performer();
        let b = FigureSpec::subject();
        assert_ne!(a.proportions, b.proportions);
        assert_ne!(a.clothes, b.clothes);
        let pa = &a.proportions;
        let pb = &b.proportions;
        assert!(pb.head_radius > pa.head_radius * 1.15);
        assert!(pb.thigh + pb.shin < 0.9 * (pa.thigh + pa.shin));
        assert!(pb.chest_half_width > pa.chest_half_width * 1.1);
    }

    #[test]
    fn mask_matches_render() {
        let spec = FigureSpec::subject();
        let pose = Pose::standing(pt(80.0, 110.0), 180.0);
        let mut rgb = RgbImage::new(160, 220);
        let mut m1 = GrayImage::new(160, 220);
        let mut m2 = GrayImage::new(160, 220);
        render_figure(&spec, &pose, &mut rgb, &mut m1);
        figure_mask_into(&spec, &pose, &mut m2);
        assert_eq!(m1, m2);
        assert!(m1.pixels().filter(|p| p.0[0] == 255).count() > 3000);
        // Arms do not touch the torso at mid-upper-arm height.
        let s = skeleton(&spec, &pose);
        let mid = s.r_sh + (s.r_el - s.r_sh) * 0.8;
        let y = mid.y.round() as u32;
        let xs: Vec<u32> = (0..160)
            .filter(|&x| m1.get_pixel(x, y).0[0] == 255)
            .collect();
        let runs = xs.windows(2).filter(|w| w[1] != w[0] + 1).count() + 1;
        assert!(
            runs >= 3,
            "arms should be separate from the torso: {runs} runs"
        );
    }

    #[test]
    fn scaled_and_slim_proportions() {
        let a = Proportions::average();
        assert_eq!(a.scaled(1.0, 1.0, 1.0, 1.0), a);
        let b = a.scaled(0.5, 2.0, 1.5, 1.25);
        assert!((b.forearm_radius - 0.5 * a.forearm_radius).abs() < 1e-15);
        assert!((b.ankle_radius - 0.5 * a.ankle_radius).abs() < 1e-15);
        assert!((b.pelvis_half_width - 2.0 * a.pelvis_half_width).abs() < 1e-15);
        assert!((b.shoulder_half_width - 2.0 * a.shoulder_half_width).abs() < 1e-15);
        assert!((b.head_radius - 1.5 * a.head_radius).abs() < 1e-15);
        assert!((b.thigh + b.shin - 1.25 * (a.thigh + a.shin)).abs() < 1e-15);
        assert_eq!(
            (b.neck_radius, b.torso_length, b.upper_arm),
            (a.neck_radius, a.torso_length, a.upper_arm)
        );
        assert_eq!(a.scaled(f64::NAN, -1.0, 1.0, 1.0), a);
        let s = Proportions::slim();
        assert!(s.thigh_radius < a.thigh_radius && s.chest_half_width < a.chest_half_width);
        assert!(s.shin > a.shin && s.head_radius == a.head_radius);
    }

    #[test]
    fn placements() {
        let spec = FigureSpec::performer();
        let st = place_standing(&spec, 320, 240, 0.7);
        assert_eq!(place(&spec, 320, 240, 0.7, Placement::Standing), st);
        let off = place(
            &spec,
            320,
            240,
            0.7,
            Placement::OffCentre { x_fraction: 0.25 },
        );
        assert!((off.root.x - 0.25 * 319.0).abs() < 1e-12);
        assert_eq!((off.root.y, off.angles), (st.root.y, st.angles));
        // Desk: the pelvis below the frame, the head and shoulders inside it.
        let desk = place(&spec, 320, 240, 0.9, Placement::Desk);
        assert!((desk.root.x - st.root.x).abs() < 1e-12);
        assert!((desk.root.y - (239.5 + 0.03 * 216.0)).abs() < 1e-9);
        let (lo, hi) = figure_bounds(&spec, &desk);
        assert!(lo.y > 0.0 && lo.y < 240.0 && hi.y > 240.0, "{lo:?} {hi:?}");
        let j = joints(&spec, &desk);
        let at = |k: Joint| j.iter().find(|(q, _)| *q == k).unwrap().1;
        assert!(at(Joint::Pelvis).y > 240.0 && at(Joint::Neck).y < 239.0);
        assert!(at(Joint::Head).y > 0.0);
    }

    /// Counts (main, secondary) shirt-coloured pixels on the chest, away from the arms:
    /// main is red, secondary blue.
    fn chest_colours(pattern: ShirtPattern) -> (RgbImage, Pose, usize, usize) {
        let mut spec = FigureSpec::performer();
        spec.clothes.shirt = [200, 30, 30];
        spec.clothes.shirt_secondary = [30, 30, 200];
        spec.clothes.pattern = pattern;
        let pose = Pose::standing(pt(100.0, 150.0), 240.0);
        let mut rgb = RgbImage::new(200, 300);
        let mut m = GrayImage::new(200, 300);
        render_figure(&spec, &pose, &mut rgb, &mut m);
        let (mut red, mut blue) = (0, 0);
        for y in (150 - 67)..(150 - 24) {
            for x in (100 - 16)..=(100 + 16) {
                let c = rgb.get_pixel(x, y).0;
                let (r, b) = (c[0] as u32, c[2] as u32);
                if r > 2 * b {
                    red += 1;
                } else if b > 2 * r {
                    blue += 1;
                }
            }
        }
        (rgb, pose, red, blue)
    }

    #[test]
    fn vertical_stripes_and_logo_show_both_colours_on_the_torso() {
        let (rgb, _, red, blue) = chest_colours(ShirtPattern::VerticalStripes);
        assert!(red > 200 && blue > 200, "{red} {blue}");
        // Vertical: every pixel column of the chest is one colour.
        for x in (100 - 16)..=(100 + 16) {
            let classes: Vec<bool> = ((150 - 67)..(150 - 24))
                .map(|y| rgb.get_pixel(x, y).0.map(u32::from))
                .filter(|c| c[0] > 2 * c[2] || c[2] > 2 * c[0])
                .map(|c| c[0] > c[2])
                .collect();
            assert!(classes.windows(2).all(|w| w[0] == w[1]), "column {x}");
        }
        assert_ne!(rgb, chest_colours(ShirtPattern::Stripes).0);
        let (rgb, pose, red, blue) = chest_colours(ShirtPattern::Logo);
        assert!(red > 300 && blue > 100, "{red} {blue}");
        // The disc (blue) around a red star, centred 0.2 h = 48 px above the pelvis.
        let cy = (pose.root.y - 48.0) as u32;
        let is_blue = |x: u32, y: u32| {
            let c = rgb.get_pixel(x, y).0.map(u32::from);
            c[2] > 2 * c[0]
        };
        assert!(!is_blue(100, cy) && is_blue(110, cy) && is_blue(90, cy));
        assert!(!is_blue(100, cy + 20) && !is_blue(100, cy - 20));
        // Only on the chest: no blue anywhere else on the figure.
        let blue_total = (0..300)
            .flat_map(|y| (0..200).map(move |x| (x, y)))
            .filter(|&(x, y)| is_blue(x, y))
            .count();
        assert_eq!(blue_total, blue);
    }
}
