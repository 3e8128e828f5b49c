//! Correspondence with the subject and motion retargeting (paper 4.1).
//! Plain library: no threads, no I/O, no panics on any input.
//!
//! Two steps:
//!
//! 1. **Correspondence** ([`correspond`]; the paper did it by hand). The performer's
//!    reference DTM is carried over onto the subject's silhouette in the still: both
//!    contours are resampled by arc length, normalised for position (centroid) and
//!    scale (body height), and aligned by an order-preserving dynamic-programming
//!    alignment (cyclic DTW in a Sakoe–Chiba band) over the normalised position and the
//!    tangent direction, with the cyclic start found by trying offsets around two
//!    anchors (the topmost point, and the point straight above the centroid). Each
//!    reference vertex goes to the matching point of the subject's contour (refined to
//!    sub-sample precision, with the performer's outward boundary offset); the
//!    triangles are reused as they are. Flipped or degenerate subject triangles are
//!    repaired by sliding their vertices along the contour between their neighbours;
//!    what cannot be repaired, and shapes that are too different, are reported in
//!    [`SubjectDtm::warnings`] (the result is still usable; the caller should tell the
//!    user and draw an overlay).
//!
//! 2. **Motion** ([`Retargeter::update`], once per frame). By default
//!    (`transfer = "least_squares"`, beyond the paper) the subject's vertices are the
//!    least-squares combination of all the triangles' motions: the positions whose
//!    every triangle edge best matches the performer triangle's linear motion `Aᵢ`
//!    (from its 1-ring fit) applied to the same edge in the still, with the root node
//!    held at its still position + `k·T` (`T` the root node's translation, `k` the size
//!    ratio subject height / performer height; a sparse SPD system, factorised once per
//!    triangulation). The paper's split of 4.1 — `T` from the root node, each node's
//!    rotation `θᵢ` and scale `sᵢ` from the change of its vector to the root, the
//!    remainder `Lᵢ = (sᵢR(θᵢ))⁻¹Aᵢ` as each triangle's local affine motion — is what
//!    the optional smoothing filters (one-euro on the decomposed parameters, off by
//!    default) before it is recomposed into `Aᵢ`; `transfer = "decomposition"`
//!    (`decompose.rs`) applies the split itself to the subject's triangles, as the
//!    paper does, and skips everything below but the unfolding. Both reproduce a
//!    whole-body affine motion exactly: the subject moves by the conjugated map
//!    `p ↦ c′ + kT + A(p − c′)` (`c′` = the subject's root node). Beyond the paper,
//!    the legs (the DTM's branches attached
//!    below the root) are then turned about their hips: each leg vertex follows the
//!    rotation and scale of its vector to the hip (`lower_limb_pivot`; exact for
//!    whole-body affine motions too). Last, the outline follows the performer's along
//!    the DTM's boundary ring: a vertex born during tracking moves towards the image
//!    of its performer position now under the affine map that carries its nearest
//!    reference vertices along the ring from their performer to their subject
//!    positions now (`born_vertex_blend`), and a reference vertex a little towards its
//!    ring neighbours' motion (`ring_blend`; exact for whole-body affine motions).
//!    Then the body parts (the DTM's branches, each split in two, and the torso) are
//!    pulled towards moving as similarities (`part_rigidity`, `parts.rs`, off), and
//!    last folded triangles are unfolded (`unfold_rounds`, `unfold.rs`, off).
//!
//! Vertices born during tracking get a reference position by pulling them back through
//! the nearest triangle's motion, then a still position by the same barycentric
//! coordinates in the corresponding reference triangle of the subject, snapped to the
//! subject's contour between their neighbours; vertices that die are forgotten on both
//! sides.
//!
//! # Example
//! ```
//! use dtm_core::dtm::{DtmConfig, DtmTracker};
//! use dtm_core::retarget::{RetargetConfig, Retargeter};
//! use dtm_core::segment::{Silhouette, SilhouetteConfig};
//! use image::{GrayImage, Luma};
//!
//! // A "figure": a cross (body and arms), as a mask.
//! fn cross_mask(w: u32, h: u32, cx: i64, cy: i64, s: i64) -> GrayImage {
//!     GrayImage::from_fn(w, h, |x, y| {
//!         let (dx, dy) = ((x as i64 - cx).abs(), y as i64 - cy);
//!         let body = dx <= 2 * s && (-6 * s..=6 * s).contains(&dy);
//!         let arms = dx <= 6 * s && (-4 * s..=-2 * s).contains(&dy);
//!         Luma([if body || arms { 255 } else { 0 }])
//!     })
//! }
//! let scfg = SilhouetteConfig::default();
//! let performer = Silhouette::from_mask(&cross_mask(160, 120, 60, 60, 6), &scfg).unwrap();
//! // The subject: larger and elsewhere in its own image.
//! let subject = Silhouette::from_mask(&cross_mask(200, 160, 110, 80, 8), &scfg).unwrap();
//!
//! let mut tracker = DtmTracker::new(&DtmConfig::default());
//! for _ in 0..5 {
//!     tracker.update(Some(&performer));
//! }
//! let reference = tracker.reference().expect("a reference DTM").clone();
//! let mut rt = Retargeter::new(&RetargetConfig::default(), &reference, &performer, &subject).unwrap();
//! assert!(rt.subject().warnings.is_empty(), "{:?}", rt.subject().warnings);
//! assert!((rt.subject().size_ratio - 97.0 / 73.0).abs() < 1e-9);
//!
//! // The performer does not move: the subject stays exactly where it is in the still.
//! let pose = rt.update(tracker.frame());
//! assert_eq!(pose.now, pose.still);
//! assert_eq!(pose.flipped, 0);
//! ```

mod contour;
mod correspond;
mod decompose;
mod filter;
mod keep;
mod limbs;
mod motion;
mod part_labels;
mod parts;
mod ring;
mod skeleton;
mod unfold;

#[cfg(test)]
mod tests;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::geom::Point;
use crate::param_choices;

pub use correspond::correspond;
pub use keep::{keep_in_frame, keep_parts_in_frame};
pub use motion::{Retargeter, SubjectPose};

/// How the size ratio `k` (subject / performer), which scales the translation, is
/// measured on the two reference silhouettes.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SizeMeasure {
    /// Bounding-box height (`"height"`; the paper's).
    Height,
    /// Square root of the area (`"sqrt_area"`).
    SqrtArea,
    /// The height from the shoulder line to the silhouette's bottom
    /// (`"below_shoulders"`): hair, hats and a head the background model lost (skin in
    /// front of a beige wall) do not count. The bounding-box height when no shoulder
    /// line is found.
    BelowShoulders,
    /// The bounding-box height, unless one silhouette has lost its head (its part above
    /// the shoulder line is under half the other's, relative to their heights): then
    /// both heights below the shoulders (`"height_head_checked"`). Silhouettes cut by
    /// the picture's bottom edge are measured by their heights.
    #[default]
    HeightHeadChecked,
}

/// How the performer's motion is carried onto the subject (`retarget.transfer`).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Transfer {
    /// Beyond the paper (`"least_squares"`): every subject triangle edge follows its
    /// performer triangle's linear motion in one sparse least-squares solve, the root
    /// held at `k·T`, with the whole-body prior, the legs turned about their hips and
    /// the ring pass.
    #[default]
    LeastSquares,
    /// The paper's 4.1 as written (`"decomposition"`, `decompose.rs`): translation from
    /// the root, each node's rotation and scale about the root, each triangle's local
    /// affine, applied to the subject's triangles; shared vertices take the mean.
    Decomposition,
}

/// What the subject's texture moves as (`retarget.motion`).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum MotionModel {
    /// One mesh (`"mesh"`, the paper's 4.1–4.2): the subject's DTM vertices move by
    /// the transfer and the warp interpolates the still between them.
    Mesh,
    /// Rigid body parts (`"rigid_parts"`, `skeleton.rs`, beyond the paper): the torso
    /// (with the head), upper and lower limbs of the still turn by the performer's
    /// parts' rotations about their joints, fitted to the performer's silhouette, and
    /// are drawn rigidly in layers; the transfer, the warp's method and its kernels are
    /// unused.
    #[default]
    RigidParts,
}

/// Where the rigid parts cut each limb into its upper and lower part
/// (`retarget.limb_joints`).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LimbJoints {
    /// At half the limb's length on each body (`"half"`).
    Half,
    /// At half the limb's length, except on a limb the picture's edge cuts on one body
    /// only (an arm below a desk-framed picture): there at the other body's joint,
    /// scaled by the size ratio (`"edge_checked"`).
    #[default]
    EdgeChecked,
}

/// Where the rigid parts' performer limbs turn from the torso (`retarget.limb_bases`).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LimbBases {
    /// Where the limb's label meets the torso's (`"seam"`).
    Seam,
    /// That, or the subject's seam carried over by the DTM's correspondence, whichever
    /// lies farther up the limb from its joint (`"farther"`): an arm hanging close to
    /// the body is labelled only from below the armpit on one body, from the shoulder
    /// on the other.
    #[default]
    Farther,
}

/// Which of the reference DTM's branches can be the rigid parts' limbs
/// (`retarget.limb_branches`).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LimbBranches {
    /// The DTM's branches as they are (`"plain"`): a limb with a notch of the
    /// outline near its end is no branch, and stays with the torso.
    Plain,
    /// Those, and each branch found once the outline's short chains (bumps) are
    /// pruned that shares no vertex with them (`"bumps_pruned"`).
    #[default]
    BumpsPruned,
}

/// How the rigid parts' branches are told apart as head, arms and legs
/// (`retarget.limb_kinds`).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LimbKinds {
    /// By where they leave the torso (`"base"`): the head holds the topmost vertex
    /// and leaves above the centroid; legs leave below it, pointing down.
    Base,
    /// That, and by where they reach (`"reach"`): the head also points up, and a
    /// branch pointing down whose tip lies a quarter of the body's height below the
    /// centroid is a leg wherever it leaves.
    #[default]
    Reach,
}

/// Where the rigid parts' arms begin on each body (`retarget.arm_tops`).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ArmTops {
    /// Where the arm's label meets the torso's (`"seam"`).
    Seam,
    /// That, or further up the arm's axis (`"shoulder"`): an arm labelled only from
    /// below its armpit (the arm and the chest one thick region there) takes the torso
    /// pixels along its axis for as long as the axis stays as near the outside as on
    /// the arm itself, up to its shoulder, and turns half its width below there.
    #[default]
    Shoulder,
}

/// Where the rigid parts' arms turn from the torso on each body (`retarget.arm_pivots`).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ArmPivots {
    /// At the arm's base: where its label meets the torso's, or its shoulder's end
    /// (`"seam"`).
    Seam,
    /// Half the arm's width inside the top of its shoulder (`"shoulder_top"`): the upper
    /// arm's own axis (its pixels beyond the first third from the base) followed back
    /// to where it leaves the silhouette. A seam slanting from the armpit up to the
    /// neck has its centre well below and inside the shoulder joint. The upper arm is
    /// then what lies within 1.5 of its radii of its axis; the rest of its label (the
    /// chest up to that seam) is the torso's.
    #[default]
    ShoulderTop,
}

/// Whether the rigid parts' legs keep their sides while fitted (`retarget.leg_sides`).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LegSides {
    /// Each leg fitted wherever the silhouette is (`"free"`).
    Free,
    /// A foot does not cross to the other leg's side of the point between the hips
    /// by more than half its leg's width (`"kept"`): legs that touch are not taken for
    /// each other.
    #[default]
    Kept,
}

/// Causal temporal smoothing (`retarget.smoothing`: of the decomposed motion
/// parameters; `retarget.part_smoothing`: of the rigid parts' motions).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Smoothing {
    /// No smoothing (`"none"`): the performer's motion is reproduced as measured.
    #[default]
    None,
    /// One-euro filter (Casiez et al. 2012) on each parameter (`"one_euro"`): strong
    /// smoothing when still, little lag when moving fast.
    OneEuro,
}

param_choices!(SizeMeasure {
    Height => "height",
    SqrtArea => "sqrt_area",
    BelowShoulders => "below_shoulders",
    HeightHeadChecked => "height_head_checked",
});
param_choices!(Transfer { LeastSquares => "least_squares", Decomposition => "decomposition" });
param_choices!(MotionModel { Mesh => "mesh", RigidParts => "rigid_parts" });
param_choices!(Smoothing { None => "none", OneEuro => "one_euro" });
param_choices!(LimbJoints { Half => "half", EdgeChecked => "edge_checked" });
param_choices!(LimbBases { Seam => "seam", Farther => "farther" });
param_choices!(LimbBranches { Plain => "plain", BumpsPruned => "bumps_pruned" });
param_choices!(LimbKinds { Base => "base", Reach => "reach" });
param_choices!(ArmTops { Seam => "seam", Shoulder => "shoulder" });
param_choices!(LegSides { Free => "free", Kept => "kept" });
param_choices!(ArmPivots { Seam => "seam", ShoulderTop => "shoulder_top" });

crate::params! {
    /// Correspondence (the performer's reference DTM carried onto the subject's contour
    /// in the still) and motion retargeting (paper 4.1). "body height" = the
    /// silhouette's bounding-box height.
    pub struct RetargetConfig {
        /// How the performer's motion is carried onto the subject: "least_squares"
        /// (every subject triangle edge follows its performer triangle's linear motion
        /// in one sparse solve, the root held at k·T, with the whole-body prior, the hip
        /// pivot and the ring pass below) or "decomposition" (the paper's 4.1 alone:
        /// translation from the root, each node's rotation and scale about the root,
        /// each triangle's local affine; shared vertices take the mean; the keys of
        /// those additions are then unused). docs/PAPER.md compares them.
        transfer: Transfer = Transfer::LeastSquares; ""; (choice);
        /// What the subject's texture moves as: "rigid_parts" (the still cut into the
        /// torso with the head, upper and lower limbs; each turns rigidly about its
        /// joint by the rotation that best fits the performer's part to the performer's
        /// silhouette now, and the parts are drawn in layers; "transfer" and the [warp]
        /// method and kernel are then unused) or "mesh" (the paper's: the subject's DTM
        /// vertices move by the transfer and the warp interpolates the still between
        /// them). docs/PAPER.md and docs/RESULTS.md compare them.
        motion: MotionModel = MotionModel::RigidParts; ""; (choice);
        /// Which of the reference DTM's branches can be the rigid parts' limbs: "plain"
        /// (its branches as they are: a limb with a notch of a noisy outline beside
        /// its end is no branch and stays with the torso) or "bumps_pruned" (those, and
        /// each branch found once the outline's chains of fewer than 3 triangles are
        /// pruned, again and again, that shares no vertex with them).
        limb_branches: LimbBranches = LimbBranches::BumpsPruned; ""; (choice);
        /// How the rigid parts' branches are told apart: "base" (the head holds the
        /// topmost vertex and leaves the torso above the centroid; legs leave below it
        /// pointing down; the rest are arms) or "reach" (the same, except that the head
        /// must point up, so a silhouette that lost its head to the background keeps
        /// its arms, and a branch pointing down whose tip lies a quarter of the body's
        /// height below the centroid is a leg even where it leaves above the centroid).
        limb_kinds: LimbKinds = LimbKinds::Reach; ""; (choice);
        /// Where the rigid parts cut each limb into its upper and lower part: "half"
        /// (half its length on each body) or "edge_checked" (the same, except on a limb
        /// the picture's edge cuts on one body only, such as an arm below a
        /// desk-framed picture: there at the other body's joint, scaled by the size
        /// ratio, since half of what is seen of a cut arm is not its elbow).
        limb_joints: LimbJoints = LimbJoints::EdgeChecked; ""; (choice);
        /// Where the rigid parts' performer limbs turn from the torso: "seam" (where
        /// the limb's label meets the torso's) or "farther" (that, or the subject's seam
        /// carried over by the DTM's correspondence, whichever lies farther up the limb
        /// from its joint: an arm hanging close to the body is labelled only from below
        /// the armpit on one body, from the shoulder on the other).
        limb_bases: LimbBases = LimbBases::Farther; ""; (choice);
        /// Where the rigid parts' arms begin on each body: "seam" (where the arm's
        /// label meets the torso's) or "shoulder" (an arm labelled only from below its
        /// armpit goes on up its axis for as long as the axis stays as near the outside
        /// as on the arm itself, up to its shoulder, and turns half its width below
        /// there).
        arm_tops: ArmTops = ArmTops::Shoulder; ""; (choice);
        /// Where the rigid parts' arms turn from the torso on each body: "seam" (at
        /// the arm's base, where its label meets the torso's or its shoulder's end) or
        /// "shoulder_top" (half the arm's width inside the top of its shoulder, on the
        /// arm's own axis followed back to where it leaves the silhouette; the upper
        /// arm is then what lies within 1.5 of its radii of that axis, the chest beside
        /// it the torso's).
        arm_pivots: ArmPivots = ArmPivots::ShoulderTop; ""; (choice);
        /// Whether the rigid parts' legs keep their sides: "free" (each leg fitted
        /// wherever the silhouette is) or "kept" (a leg's foot does not cross the point
        /// between the hips, across the torso, by more than half its leg's width: where
        /// the legs touch, the first leg fitted does not take the other's pixels).
        leg_sides: LegSides = LegSides::Kept; ""; (choice);
        /// Causal temporal smoothing of what the rigid parts draw: "none" (each frame's
        /// fit as it is) or "one_euro" (each part's rotation and the torso's position
        /// through a one-euro filter, Casiez et al. 2012: while the performer holds
        /// still the parts stop trembling with the camera's noise, while moving they lag
        /// little). The fit itself goes on from the unsmoothed motions.
        part_smoothing: Smoothing = Smoothing::OneEuro; ""; (choice);
        /// The parts' one-euro minimum cut-off frequency (Nyquist = 0.5).
        part_smoothing_min_cutoff_per_frame: f64 = 0.1; "cycles/frame"; (range 0.0001, 0.5);
        /// The rise of a part's cut-off with its turning speed.
        part_smoothing_beta_per_rad: f64 = 100.0; "cycles per radian"; (range 0.0, 1e4);
        /// The rise of the torso position's cut-off with its speed.
        part_smoothing_beta_per_height: f64 = 200.0; "cycles per performer height"; (range 0.0, 1e4);
        /// The parts' one-euro cut-off of the speed estimate.
        part_smoothing_derivative_cutoff_per_frame: f64 = 0.03; "cycles/frame"; (range 0.0001, 0.5);
        /// Samples per contour for the order-preserving alignment of the two contours.
        samples: usize = 512; "samples"; (range 32, 2048);
        /// Sakoe-Chiba band of the alignment: sample i of one contour may only match
        /// samples within band_frac * samples of i.
        band_frac: f64 = 0.15; "fraction of the samples"; (range 0.01, 0.5);
        /// Cyclic start offsets tried around each anchor (topmost point; point above
        /// the centroid).
        start_search_frac: f64 = 0.04; "fraction of the samples"; (range 0.0, 0.5);
        /// Weight of the tangent direction in the alignment: reversed tangents cost as
        /// much as a position mismatch of this many body heights (0 = positions only).
        tangent_equiv_frac_height: f64 = 0.1; "body heights"; (range 0.0, 1.0);
        /// Half-window of the tangent estimate along the contour.
        tangent_window_frac_height: f64 = 0.015; "body heights"; (range 0.001, 0.2);
        /// Warn when the aligned, normalised contours differ by more than this on
        /// average (the poses are too different).
        max_shape_distance_frac_height: f64 = 0.06; "body heights"; (range 0.0, 1.0);
        /// A subject triangle is degenerate when its area is below this fraction of the
        /// performer's triangle area x (size ratio)^2; flipped ones have negative area.
        min_area_ratio: f64 = 0.1; "ratio"; (range 0.0, 1.0);
        /// Rounds of repair of flipped/degenerate subject triangles by sliding vertices
        /// along the contour; 0 = no repair.
        repair_rounds: u32 = 8; "rounds"; (range 0, 100);
        /// Size ratio subject/performer that scales the body's translation: "height"
        /// (bounding-box heights, the paper's), "sqrt_area", "below_shoulders" (from the
        /// shoulder line down: hair and a lost head do not count) or
        /// "height_head_checked" (the heights, unless one silhouette has lost its head:
        /// its part above the shoulder line is under half the other's; then both below
        /// the shoulders; a body cut by the bottom edge is measured by its height).
        size_measure: SizeMeasure = SizeMeasure::HeightHeadChecked; ""; (choice);
        /// Causal temporal smoothing of the decomposed motion parameters (translation,
        /// rotations, log scales, local affines): "none" or "one_euro" (Casiez et al.
        /// 2012).
        smoothing: Smoothing = Smoothing::None; ""; (choice);
        /// One-euro minimum cut-off frequency (Nyquist = 0.5).
        smoothing_min_cutoff_per_frame: f64 = 0.1; "cycles/frame"; (range 0.0001, 0.5);
        /// One-euro speed coefficient: the cut-off rises by this x the parameter's
        /// speed (translations in body heights/frame, angles in rad/frame, log scales
        /// per frame).
        smoothing_beta: f64 = 20.0; "cycles per unit of parameter"; (range 0.0, 1e4);
        /// One-euro cut-off of the speed estimate.
        smoothing_derivative_cutoff_per_frame: f64 = 0.1; "cycles/frame"; (range 0.0001, 0.5);
        /// Whole-body prior of the motion transfer (0 = off): besides following its
        /// triangles' local motions, each subject vertex follows the body's robust
        /// affine motion plus its own deviation from it x the size ratio, with this
        /// weight relative to its mean edge weight. It keeps limbs from shrinking when
        /// the tracker's vertices slide along straight stretches of the outline
        /// (docs/RETARGET.md).
        whole_body_prior: f64 = 0.2; "ratio"; (range 0.0, 10.0);
        /// The prior's weight of a vertex falls as 1/(1 + (r/s)^2), r = its distance
        /// from the whole-body motion, s = this x the performer's size (as size_measure
        /// measures it: the silhouette's height by default), so that limbs moving on
        /// their own follow their triangles only.
        whole_body_prior_scale_frac_size: f64 = 0.03; "performer sizes"; (range 0.001, 1.0);
        /// The lower limbs (chains of DTM triangles attached below the root node: the
        /// legs) turn about their hips: each of their vertices follows the rotation and
        /// scale of its vector to the hip (the chain's attaching edge's midpoint),
        /// blended with the least-squares transfer by this weight. 0 = off, 1 = fully.
        /// Off while smoothing is on.
        lower_limb_pivot: f64 = 1.0; "weight"; (range 0.0, 1.0);
        /// A vertex born during tracking moves towards the image of its performer
        /// position now under the affine map that carries its 8 nearest reference
        /// vertices along the DTM's boundary ring from their performer to their subject
        /// positions now, by this weight (0 = its least-squares position, 1 = fully):
        /// its least-squares position rests on a reference position pulled back through
        /// its neighbours' motion, which at a joint mixes two body parts
        /// (docs/RETARGET.md). Off while smoothing is on.
        born_vertex_blend: f64 = 0.75; "weight"; (range 0.0, 1.0);
        /// A reference vertex moves towards what its 8 nearest reference vertices along
        /// the ring say (their subject motion at its still position, plus its own
        /// deviation from their performer motion), by this weight. 0 = off. Exact for
        /// whole-body affine motions. Off while smoothing is on.
        ring_blend: f64 = 0.25; "weight"; (range 0.0, 1.0);
        /// Last, the subject's body parts move as similarities (rotation, uniform scale,
        /// translation): the DTM's branches (limbs, head) each split at half their
        /// length into two parts, the rest the torso; each vertex moves towards the mean
        /// of its parts' least-squares similarities by this weight. 0 = off, 1 = rigid
        /// parts. Exact for whole-body similarities.
        part_rigidity: f64 = 0.0; "weight"; (range 0.0, 1.0);
        /// Last of all, folded subject triangles (flipped or degenerate now, proper in
        /// the still) are unfolded: their vertices move towards the still positions
        /// carried by the similarity of their surroundings, by the smallest blend (1/4,
        /// 1/2, 3/4, 1) that unfolds them; when none does, the region grows by one ring
        /// of triangles, up to this many times (never past a quarter of the vertices).
        /// 0 = off. An unfolded mesh is left exactly as it is. Off: it removes most
        /// folds, but the dev half scores it a little worse (more jitter where a fold
        /// comes and goes).
        unfold_rounds: u32 = 0; "rounds"; (range 0, 1000);
        /// The subject is held inside its still: when its box in the still, moved by
        /// the whole-body translation (the performer's, scaled by the size ratio subject
        /// height / performer height), would leave the picture, the pose is shifted back
        /// by the smallest shift, with a warning once. Limbs may still reach out; sides
        /// where the still's subject is cut by the picture's edge (a portrait cut at the
        /// hips) are left open.
        keep_in_frame: bool = true; ""; (any);
    }
}

/// Errors of correspondence. Bad input gives an error, never a panic.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RetargetError {
    /// The reference DTM has fewer than three vertices or no triangle.
    #[error("the performer's reference DTM is empty ({vertices} vertices, {triangles} triangles)")]
    EmptyDtm {
        /// Vertices in the DTM.
        vertices: usize,
        /// Triangles in the DTM.
        triangles: usize,
    },
    /// A triangle refers to a vertex id that the DTM does not have.
    #[error("a reference triangle refers to vertex {0}, which the DTM does not have")]
    MissingVertex(u32),
    /// A vertex position is NaN or infinite.
    #[error("the reference DTM has a non-finite vertex position (vertex {0})")]
    NonFinite(u32),
    /// A silhouette has no usable contour.
    #[error("the {which} silhouette is degenerate: {reason}")]
    DegenerateSilhouette {
        /// `"performer"` or `"subject"`.
        which: &'static str,
        /// What is wrong with it.
        reason: String,
    },
}

/// The subject's DTM in the still: the performer's reference DTM carried over by
/// [`correspond`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SubjectDtm {
    /// Still position of each reference vertex (by vertex id), pixels of the still.
    pub positions: BTreeMap<u32, Point>,
    /// The reference triangles (vertex ids, the same orientation as the performer's:
    /// clockwise on screen, [`crate::geom::cross`] > 0 when not flipped).
    pub triangles: Vec<[u32; 3]>,
    /// Human-readable problems (shapes too different, triangles that stay flipped or
    /// degenerate after repair, extreme size ratio, …). Empty when all is well.
    pub warnings: Vec<String>,
    /// Arc length along the subject's contour (from its first pixel, pixels) of each
    /// vertex's foot point.
    pub contour_arc: BTreeMap<u32, f64>,
    /// The size ratio `k` (subject / performer) that scales translations.
    pub size_ratio: f64,
    /// Mean distance between the aligned, normalised contours, in body heights.
    pub shape_distance: f64,
    /// Outward offset of the vertices from the contour pixels' centres, measured on the
    /// performer's DTM and applied to the subject's, pixels.
    pub boundary_offset_px: f64,
    /// Subject triangles (indices into `triangles`) still flipped or degenerate.
    pub bad_triangles: Vec<usize>,
}
