//! The subject moved as rigid body parts (`retarget.motion = "rigid_parts"`).
//!
//! At the reference pose the DTM's branches (its limbs and head, the paper's stick
//! figure) are classified by where they leave the torso: the branch holding the
//! topmost vertex is the head, which turns with the torso; those leaving below the
//! centroid and pointing down are legs (none when the silhouette is cut across the
//! trunk by the picture's bottom edge); the rest are arms. Each body — the performer at
//! the reference, the subject in the still — gets a label image of its parts: the DTM's
//! triangles of a branch belong to its limb, the others to the torso, silhouette
//! pixels outside every triangle take the nearest label; each limb then grows into the
//! thin torso pixels it touches, an arm labelled only from below its armpit goes on up
//! its axis to its shoulder (`part_labels.rs`), and each is cut across its axis at half
//! its length into a proximal and a distal part (upper arm / forearm, thigh / shin). A
//! branch shorter than it is wide (hair, the picture's edge) stays with the torso.
//!
//! Per frame, each part's rotation is first measured from the DTM: the rotation of the
//! least-squares similarity carrying its performer vertices from the reference to now
//! (a part without enough of them keeps its angle to its parent). With the performer's
//! silhouette ([`super::Retargeter::update_seen`]) the parts are then fitted to it: the
//! torso shifted and turned, then each limb's two parts searched together around their
//! last rotations and the DTM's, scored by the silhouette pixels they explain that no
//! part placed before explains. The subject's torso turns by the torso's rotation about
//! its pivot (between the hips, else the torso's centroid), moved by the performer's
//! pivot's displacement times the size ratio `k`; each limb part turns about its joint,
//! carried by its parent's motion: the subject keeps its own bone lengths and takes the
//! performer's angles, as the zoo's truth defines retargeting. The parts are drawn by
//! [`crate::warp::render_parts`].

use std::collections::VecDeque;
use std::sync::Arc;

use image::GrayImage;

use super::filter::{OneEuro, OneEuroParams};
use super::parts::Similarity;
use super::{ArmPivots, ArmTops, LegSides, LimbBases, LimbBranches, LimbJoints, LimbKinds};
use crate::dtm::{branches_into, pruned_branches_into, Branch, BranchScratch};
use crate::geom::{floor_i64 as floor, pt, round_i32, Point};
use crate::warp::{PartLayout, PartMotion, PartSpec, RigidParts, NO_PART};

use super::part_labels::{
    extend_limb, grow_limbs_by_thinness, inside_distance, limb_base, mask_window, shoulder_top,
    split_limb, trim_to_capsule,
};

/// Where a limb is cut into its proximal and distal parts, as a fraction of the
/// distance from its base (the chord's midpoint) to its tip.
const JOINT_AT: f64 = 0.5;
/// A limb whose tip lies this close to the picture's edge (pixels) is cut by it.
const EDGE_TIP_PX: f64 = 1.5;
/// A limb cut by the picture's edge takes its joint from the other body's limb; the
/// joint then lies at most this far along what is seen of it.
const MAX_JOINT_AT: f64 = 0.9;
/// The radius around a joint within which a wedge opened by bending is filled, as a
/// fraction of the limb's base width (its chord).
const JOINT_RADIUS_FRAC_WIDTH: f64 = 0.6;
/// The head's pixels while the limbs grow (so that no limb grows into the neck); they
/// are the torso's after: the head turns with the torso.
const HEAD: u8 = NO_PART - 1;
/// An upper arm turning from its shoulder's top keeps its label within this many of
/// its radii of its axis (`retarget.arm_pivots = "shoulder_top"`).
const SHOULDER_TRIM_FRAC_RADIUS: f64 = 1.5;
/// A silhouette whose bottom row holds a run of pixels this wide (as a fraction of its
/// height) is cut at the hips: it shows no legs.
const CUT_TRUNK_FRAC_HEIGHT: f64 = 0.15;
/// A branch pointing down whose tip lies this far (a fraction of the body's height)
/// below the centroid is a leg: a hand hanging down reaches about the centroid, a foot
/// half a height below it.
const LEG_TIP_BELOW_FRAC_HEIGHT: f64 = 0.25;
/// Fewest vertices from which a part's rotation is measured.
const MIN_FIT_VERTICES: usize = 3;
/// How far (pixels) a vertex looks for a labelled pixel around its position.
const LABEL_SEARCH_PX: i64 = 4;
/// The torso's fit to the silhouette: rounds, shift per round (pixels each way) and
/// rotation either side of the last (degrees).
const TORSO_ROUNDS: usize = 3;
const TORSO_SHIFT_PX: i32 = 3;
const TORSO_TURN_DEG: i32 = 8;
/// The performer's parts are matched to the silhouette by a grid of pixels, about
/// this many per body height (every 2nd pixel of a 250-pixel performer).
const TEMPLATE_ROWS_PER_HEIGHT: f64 = 125.0;
/// A limb part's rotation is searched this far either side of its last, degrees.
const SEARCH_HALF_RANGE_DEG: i32 = 48;
/// A candidate rotation's score loses this much (per template pixel) per degree away
/// from the last rotation, so that equally good rotations keep the last.
const TURN_COST_PER_DEG: f64 = 0.002;
/// A limb's two parts are searched together on a grid of this step (degrees); the
/// child within [`CHAIN_CHILD_RANGE_DEG`] of its last rotation carried by its parent's.
const CHAIN_STEP_DEG: i32 = 6;
const CHAIN_CHILD_RANGE_DEG: i32 = 48;
/// A limb is also tried at every this many degrees all round (its child straight or
/// bent by up to 60°), so that a lost limb is found again.
const GLOBAL_STEP_DEG: i32 = 10;
/// The all-round search runs when the best nearby fit scores below this (per template
/// pixel: 1 = every pixel on the silhouette and unexplained by other parts).
const GLOBAL_SEARCH_BELOW: f64 = 0.5;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Head,
    Arm,
    Leg,
}

/// One branch of the shared graph as a body part: its kind and its parts' indices
/// (`distal` = `None` for the head).
#[derive(Clone, Copy, Debug)]
struct Limb {
    branch: usize,
    kind: Kind,
    proximal: usize,
    distal: Option<usize>,
}

/// A branch's base (the chord's midpoint), tip (its farthest vertex) and base width,
/// on one body.
#[derive(Clone, Copy, Debug)]
struct Axis {
    base: Point,
    tip: Point,
    width: f64,
    /// Where the limb is cut into its two parts, as a fraction of `base → tip`.
    joint_at: f64,
    /// Where the limb turns from the torso and its own radius there, when not at
    /// `base` (`retarget.arm_pivots`).
    pivot: Option<(Point, f64)>,
}

impl Axis {
    fn of(b: &Branch, pts: &[Point]) -> Axis {
        let [ca, cb] = b.chord;
        let base = Point::from((pts[ca].coords + pts[cb].coords) * 0.5);
        let tip = b
            .verts
            .iter()
            .map(|&v| pts[v])
            .max_by(|p, q| (p - base).norm().total_cmp(&(q - base).norm()))
            .unwrap_or(base);
        Axis {
            base,
            tip,
            width: (pts[ca] - pts[cb]).norm(),
            joint_at: JOINT_AT,
            pivot: None,
        }
    }

    /// Where the limb turns from the torso.
    fn turn_point(&self) -> Point {
        self.pivot.map_or(self.base, |(p, _)| p)
    }

    /// How far from its joints the limb's parts fill the wedges a bend opens.
    fn joint_radius(&self) -> f64 {
        let width = self.pivot.map_or(self.width, |(_, r)| 2.0 * r);
        (width * JOINT_RADIUS_FRAC_WIDTH).max(2.0)
    }

    fn joint(&self) -> Point {
        self.base + (self.tip - self.base) * self.joint_at
    }

    /// The distance from the base to the joint, pixels.
    fn joint_distance(&self) -> f64 {
        (self.tip - self.base).norm() * self.joint_at
    }

    /// Moves the joint to `d` pixels from the base (at most [`MAX_JOINT_AT`] of the
    /// limb's length).
    fn set_joint_distance(&mut self, d: f64) {
        let len = (self.tip - self.base).norm();
        if len > 0.0 && d.is_finite() && d > 0.0 {
            self.joint_at = (d / len).min(MAX_JOINT_AT);
        }
    }
}

/// The rules of the limbs' parts (`retarget.limb_branches`, `limb_kinds`,
/// `limb_joints`, `limb_bases`, `arm_tops`, `leg_sides`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct LimbRules {
    pub branches: LimbBranches,
    pub kinds: LimbKinds,
    pub joints: LimbJoints,
    pub bases: LimbBases,
    pub arm_tops: ArmTops,
    pub arm_pivots: ArmPivots,
    pub leg_sides: LegSides,
}

/// The one-euro filters' parameters for what the rigid parts draw
/// (`retarget.part_smoothing`): each part's rotation (radians) and the torso's position
/// (performer heights).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PartSmoothing {
    pub angle: OneEuroParams,
    pub position: OneEuroParams,
}

/// The smoothed motion of the parts: one filter per part's rotation, two for the torso's
/// position (its parameters per pixel), and what they gave this frame.
#[derive(Clone, Debug)]
struct Smoothed {
    params: PartSmoothing,
    angle_filters: Vec<OneEuro>,
    position_filters: [OneEuro; 2],
    angles: Vec<f64>,
    pivot: Point,
}

/// Which side of the body a leg's foot is on, kept while it is fitted: its tip and the
/// point between the hips on the performer at the reference, the side (+1 right, −1
/// left of that point, across the torso) and how far across it may reach (half the
/// leg's width).
#[derive(Clone, Copy, Debug)]
struct LegSide {
    tip: Point,
    hips_mid: Point,
    side: f64,
    margin: f64,
}

/// One body's parts: its label image, its axes, the torso pivot.
#[derive(Clone, Debug)]
struct Body {
    labels: GrayImage,
    axes: Vec<Axis>,
    pivot: Point,
}

/// The rigid-parts model of one reference pose.
#[derive(Clone, Debug)]
pub(crate) struct PartModel {
    performer: Body,
    layout: Arc<PartLayout>,
    k: f64,
    /// Each part's last measured rotation, radians.
    angles: Vec<f64>,
    /// The performer's torso pivot at the last measured frame.
    pivot_now: Point,
    /// The performer's torso pivot moved by the translation of its DTM vertices'
    /// centroid this frame.
    pivot_dtm: Point,
    /// Each part's pixels on the performer at the reference (every `step`-th, see
    /// [`TEMPLATE_ROWS_PER_HEIGHT`]), and its joint there.
    step: u32,
    templates: Vec<Vec<Point>>,
    joints_ref: Vec<Point>,
    parents: Vec<Option<usize>>,
    groups: Vec<Vec<usize>>,
    /// Pixels of the silhouette now already explained by a placed part.
    claimed: GrayImage,
    /// The pixels a candidate proximal part covers, while its child is searched.
    cover: Cover,
    /// The torso template's pixels at the rotation being shifted ([`placed_cells`]).
    cells: Placed,
    /// Per proximal part of a leg (when there are two), its foot's side.
    leg_sides: Vec<Option<LegSide>>,
    /// What is drawn, when it is smoothed (`retarget.part_smoothing`).
    smoothed: Option<Smoothed>,
    /// Tests: the limbs searched by the plain reference ([`Self::fit_chain_plain`]).
    #[cfg(test)]
    pub(crate) plain_search: bool,
}

/// The cells (squares of the templates' step) one candidate part covers, stamped with a
/// generation number so that nothing needs clearing between candidates.
#[derive(Clone, Debug, Default)]
struct Cover {
    stamps: Vec<u8>,
    generation: u8,
    /// The silhouette's size, the cell's side (pixels) and the cells per row.
    width: i64,
    height: i64,
    step: i64,
    cells_per_row: i64,
}

impl Cover {
    /// A new generation for a `width × height` silhouette and cells of `step` pixels:
    /// no cell is covered.
    fn next(&mut self, width: u32, height: u32, step: u32) -> u8 {
        let (w, h, st) = (i64::from(width), i64::from(height), i64::from(step.max(1)));
        if (self.width, self.height, self.step) != (w, h, st) {
            self.cells_per_row = w / st + 1;
            self.stamps = vec![0; (self.cells_per_row * (h / st + 1)) as usize];
            (self.width, self.height, self.step) = (w, h, st);
            self.generation = 0;
        }
        if self.generation == u8::MAX {
            self.stamps.fill(0);
            self.generation = 0;
        }
        self.generation += 1;
        self.generation
    }

    /// The cell of pixel `(x, y)` (inside the silhouette's picture).
    #[inline(always)]
    fn cell(&self, x: i64, y: i64) -> usize {
        ((y / self.step) * self.cells_per_row + x / self.step) as usize
    }

    /// Stamps the cells of `template` moved by `m` (pixels as [`score`] rounds them).
    fn mark(&mut self, template: &[Point], m: &PartMotion, generation: u8) {
        for p in template {
            let q = m.apply(p);
            let (x, y) = (floor(q.x + 0.5), floor(q.y + 0.5));
            if x >= 0 && y >= 0 && x < self.width && y < self.height {
                let c = self.cell(x, y);
                self.stamps[c] = generation;
            }
        }
    }

    /// Whether pixel `(x, y)`'s cell carries `generation`.
    #[inline(always)]
    fn covered(&self, x: i64, y: i64, generation: u8) -> bool {
        self.stamps[self.cell(x, y)] == generation
    }
}

/// The centroid and height of a mask's pixels, or `None` when empty.
fn centroid_height(mask: &GrayImage) -> Option<(Point, f64)> {
    let (mut sx, mut sy, mut n, mut y0, mut y1) = (0.0, 0.0, 0.0, f64::MAX, f64::MIN);
    for (x, y, p) in mask.enumerate_pixels() {
        if p.0[0] > 0 {
            let (x, y) = (f64::from(x), f64::from(y));
            (sx, sy, n, y0, y1) = (sx + x, sy + y, n + 1.0, y0.min(y), y1.max(y));
        }
    }
    (n > 0.0).then(|| (pt(sx / n, sy / n), y1 - y0 + 1.0))
}

/// The branches of the reference DTM `tris` that can be limbs: the plain branches,
/// and with `LimbBranches::BumpsPruned` also each branch found once the outline's bumps
/// are pruned that shares no vertex with them (an arm whose notch beside the hand
/// hides it from the plain branches).
fn limb_branches(tris: &[[usize; 3]], mode: LimbBranches) -> Vec<Branch> {
    let mut scratch = BranchScratch::default();
    let mut branches = Vec::new();
    branches_into(tris, &mut scratch, &mut branches);
    if mode == LimbBranches::BumpsPruned {
        let mut pruned = Vec::new();
        pruned_branches_into(tris, &mut scratch, &mut pruned);
        for b in pruned {
            if branches.iter().all(|o| disjoint(&b, o)) {
                branches.push(b);
            }
        }
    }
    branches
}

/// Whether no vertex beyond either branch's chord lies on the other branch (two limbs
/// may hang by chords that share a vertex).
fn disjoint(a: &Branch, b: &Branch) -> bool {
    let reaches = |x: &Branch, y: &Branch| {
        x.verts
            .iter()
            .any(|v| y.verts.binary_search(v).is_ok() || y.chord.contains(v))
    };
    !reaches(a, b) && !reaches(b, a)
}

/// The kinds of the branches, from their axes on the performer at the reference: the
/// head is the branch that holds the topmost vertex (`top`), leaving the torso above
/// the centroid; legs leave below the centroid and point down; the rest are arms. With
/// `LimbKinds::Reach` the head also points up (a silhouette whose head is lost to the
/// background keeps its arms), and a branch pointing down whose tip lies
/// [`LEG_TIP_BELOW_FRAC_HEIGHT`] of the body's `height` below the centroid is a leg
/// wherever it leaves (a hip above the centroid of a headless silhouette).
fn classify(
    branches: &[Branch],
    axes: &[Axis],
    centroid: Point,
    top: usize,
    (legs_in_view, height): (bool, f64),
    kinds: LimbKinds,
) -> Vec<Kind> {
    let by_reach = kinds == LimbKinds::Reach;
    let dir = |a: &Axis| {
        let d = a.tip - a.base;
        d / d.norm().max(1e-9)
    };
    let head_up = |a: &Axis| !by_reach || dir(a).y < -0.5;
    let foot_low = |a: &Axis| by_reach && a.tip.y > centroid.y + LEG_TIP_BELOW_FRAC_HEIGHT * height;
    branches
        .iter()
        .zip(axes)
        .map(|(b, a)| match () {
            _ if a.base.y < centroid.y && b.verts.contains(&top) && head_up(a) => Kind::Head,
            _ if legs_in_view && dir(a).y > 0.5 && (a.base.y > centroid.y || foot_low(a)) => {
                Kind::Leg
            }
            _ => Kind::Arm,
        })
        .collect()
}

/// Whether the silhouette is cut by the picture's bottom edge across the trunk (a
/// webcam framing, hips up): its widest run of pixels on the bottom row is at least
/// [`CUT_TRUNK_FRAC_HEIGHT`] of its `height` (feet standing on the edge are narrower).
fn cut_at_the_hips(mask: &GrayImage, height: f64) -> bool {
    let Some(y) = mask.height().checked_sub(1) else {
        return false;
    };
    let (mut run, mut widest) = (0u32, 0u32);
    for x in 0..mask.width() {
        run = if mask.get_pixel(x, y).0[0] > 0 {
            run + 1
        } else {
            0
        };
        widest = widest.max(run);
    }
    f64::from(widest) >= CUT_TRUNK_FRAC_HEIGHT * height
}

/// The parts (torso first) of the limbs of `kinds`.
fn limbs_of(kinds: &[Kind]) -> (Vec<Limb>, usize) {
    let mut next = 1;
    let limbs = kinds
        .iter()
        .enumerate()
        .map(|(branch, &kind)| {
            if kind == Kind::Head {
                return Limb {
                    branch,
                    kind,
                    proximal: usize::from(HEAD),
                    distal: None,
                };
            }
            next += 2;
            Limb {
                branch,
                kind,
                proximal: next - 2,
                distal: Some(next - 1),
            }
        })
        .collect();
    (limbs, next)
}

/// The branch each triangle belongs to (all its vertices on the branch or its chord,
/// one of them beyond the chord), else `None` (the torso).
fn triangle_branches(tris: &[[usize; 3]], branches: &[Branch], n: usize) -> Vec<Option<usize>> {
    let mut beyond = vec![None; n];
    for (bi, b) in branches.iter().enumerate() {
        for &v in &b.verts {
            beyond[v] = Some(bi);
        }
    }
    tris.iter()
        .map(|t| {
            let bi = t.iter().find_map(|&v| beyond[v])?;
            let on = |v: usize| beyond[v] == Some(bi) || branches[bi].chord.contains(&v);
            t.iter().all(|&v| on(v)).then_some(bi)
        })
        .collect()
}

/// Labels the mask's pixels by part: the triangles first (a branch's as its limb's
/// proximal part), then the nearest label; the limbs then grow into the thin parts of
/// the torso they touch ([`grow_limbs_by_thinness`]), and with [`ArmTops::Shoulder`]
/// each arm goes on up its axis to its shoulder ([`extend_limb`]), its base moved
/// there. The limbs are cut at their joints later ([`split_limbs`]).
fn label_image(
    mask: &GrayImage,
    (pts, tris): (&[Point], &[[usize; 3]]),
    tri_branch: &[Option<usize>],
    (limbs, arm_tops): (&[Limb], ArmTops),
    axes: &mut [Axis],
) -> GrayImage {
    let (w, h) = mask.dimensions();
    let mut labels = GrayImage::from_pixel(w, h, image::Luma([NO_PART]));
    for (t, &branch) in tris.iter().zip(tri_branch) {
        let part = branch.map_or(0, |b| limbs[b].proximal) as u8;
        let [a, b, c] = [pts[t[0]], pts[t[1]], pts[t[2]]];
        let x0 = a.x.min(b.x).min(c.x).floor().max(0.0) as u32;
        let y0 = a.y.min(b.y).min(c.y).floor().max(0.0) as u32;
        let x1 = (a.x.max(b.x).max(c.x).ceil().max(0.0) as u32).min(w.saturating_sub(1));
        let y1 = (a.y.max(b.y).max(c.y).ceil().max(0.0) as u32).min(h.saturating_sub(1));
        for y in y0..=y1 {
            for x in x0..=x1 {
                let p = pt(f64::from(x), f64::from(y));
                if mask.get_pixel(x, y).0[0] == 0
                    || labels.get_pixel(x, y).0[0] != NO_PART
                    || !in_triangle(&p, &a, &b, &c)
                {
                    continue;
                }
                labels.put_pixel(x, y, image::Luma([part]));
            }
        }
    }
    fill_nearest(mask, &mut labels);
    let grow: Vec<u8> = limbs
        .iter()
        .filter(|l| l.kind != Kind::Head)
        .map(|l| l.proximal as u8)
        .collect();
    let dist = inside_distance(mask);
    grow_limbs_by_thinness((mask, &dist), &mut labels, &grow);
    for l in labels.iter_mut().filter(|l| **l == HEAD) {
        *l = 0;
    }
    // Labels lie inside the mask, so its window holds them all.
    let win = mask_window(mask).unwrap_or([0; 4]);
    for l in limbs.iter().filter(|l| l.kind != Kind::Head) {
        let base = limb_base(&labels, l.proximal as u8, win);
        axes[l.branch].base = base.unwrap_or(axes[l.branch].base);
    }
    if arm_tops == ArmTops::Shoulder {
        for l in limbs.iter().filter(|l| l.kind == Kind::Arm) {
            let a = &mut axes[l.branch];
            if let Some(b) = extend_limb(&dist, &mut labels, l.proximal as u8, (a.base, a.tip)) {
                a.base = b;
            }
        }
    }
    labels
}

/// Whether the limb's tip lies on the picture's edge (within [`EDGE_TIP_PX`]): the
/// edge cuts it.
fn cut_by_edge(a: &Axis, (w, h): (u32, u32)) -> bool {
    let (w, h) = (f64::from(w), f64::from(h));
    let d = a
        .tip
        .x
        .min(a.tip.y)
        .min(w - 1.0 - a.tip.x)
        .min(h - 1.0 - a.tip.y);
    d <= EDGE_TIP_PX
}

/// Places each limb's joint: half its length, except on a limb the picture's edge
/// cuts on one body only, whose joint is the other body's, scaled by the size ratio
/// `k` (subject / performer): half of what is seen of a cut arm is not its elbow.
fn place_joints(limbs: &[Limb], performer: &mut Body, subject: &mut Body, k: f64) {
    for l in limbs.iter().filter(|l| l.distal.is_some()) {
        let (ap, as_) = (performer.axes[l.branch], subject.axes[l.branch]);
        let cut_p = cut_by_edge(&ap, performer.labels.dimensions());
        let cut_s = cut_by_edge(&as_, subject.labels.dimensions());
        match (cut_p, cut_s) {
            (true, false) if k > 0.0 => {
                performer.axes[l.branch].set_joint_distance(as_.joint_distance() / k)
            }
            (false, true) => subject.axes[l.branch].set_joint_distance(ap.joint_distance() * k),
            _ => {}
        }
    }
}

/// Each arm of `body` turns from the top of its shoulder ([`shoulder_top`]); its upper
/// arm is what lies within [`SHOULDER_TRIM_FRAC_RADIUS`] of its radii of the axis from
/// there to the elbow, the rest of its label (the chest up to a slanting seam) the
/// torso's.
fn place_shoulders(limbs: &[Limb], body: &mut Body, mask: &GrayImage) {
    // Labels lie inside the mask, so its window holds them all.
    let Some(win) = mask_window(mask) else {
        return;
    };
    for l in limbs.iter().filter(|l| l.kind == Kind::Arm) {
        let (a, Some(d)) = (&body.axes[l.branch], l.distal) else {
            continue;
        };
        let joint = a.joint();
        let (arm, labels) = ((l.proximal as u8, d as u8), &body.labels);
        let Some((top, radius)) = shoulder_top((mask, win), labels, arm, (a.base, joint)) else {
            continue;
        };
        let reach = radius * SHOULDER_TRIM_FRAC_RADIUS;
        trim_to_capsule(&mut body.labels, win, arm.0, (top, joint), reach);
        body.axes[l.branch].pivot = Some((top, radius));
    }
}

/// Cuts each limb of `body` at its joint into its proximal and distal parts.
fn split_limbs(limbs: &[Limb], body: &mut Body) {
    for l in limbs {
        if let Some(d) = l.distal {
            let a = &body.axes[l.branch];
            split_limb(
                &mut body.labels,
                (l.proximal as u8, d as u8),
                (a.base, a.tip),
                a.joint_at,
            );
        }
    }
}

/// The performer's limb base (its pivot): its own (where its label meets the torso) or
/// the subject's carried over by the DTM's correspondence, whichever lies farther from
/// the performer's joint. Where a limb hangs close to the body, its label stops short
/// of the shoulder on one body and not on the other (`docs/notes/desk-framing.md`).
fn farther_base(
    perf: &Axis,
    subj: &Axis,
    (perf_pts, subj_pts): (&[Point], &[Point]),
    tris: &[[usize; 3]],
) -> Point {
    let (j, base) = (perf.joint(), perf.turn_point());
    match carry(&subj.turn_point(), (subj_pts, perf_pts), tris) {
        Some(b) if (b - j).norm() > (base - j).norm() => b,
        _ => base,
    }
}

/// `p` of the body `from` carried to the body `to` (the same vertices, one index space)
/// by its barycentric coordinates in the triangle of `tris` that holds it (else in the
/// triangle whose centroid is nearest); `None` without a proper triangle.
fn carry(p: &Point, (from, to): (&[Point], &[Point]), tris: &[[usize; 3]]) -> Option<Point> {
    let bary = |t: &[usize; 3]| {
        let (a, b, c) = (from[t[0]], from[t[1]], from[t[2]]);
        let d = (b.x - a.x) * (c.y - a.y) - (c.x - a.x) * (b.y - a.y);
        if !(d.abs() > 1e-12) {
            return None;
        }
        let u = ((b.x - p.x) * (c.y - p.y) - (c.x - p.x) * (b.y - p.y)) / d;
        let v = ((c.x - p.x) * (a.y - p.y) - (a.x - p.x) * (c.y - p.y)) / d;
        Some([u, v, 1.0 - u - v])
    };
    let centre = |t: &[usize; 3]| {
        Point::from((from[t[0]].coords + from[t[1]].coords + from[t[2]].coords) / 3.0)
    };
    let t = tris
        .iter()
        .find(|t| bary(t).is_some_and(|w| w.iter().all(|&x| x >= -1e-9)))
        .or_else(|| {
            tris.iter()
                .min_by(|s, t| (centre(s) - p).norm().total_cmp(&(centre(t) - p).norm()))
        })?;
    let w = bary(t)?;
    Some(Point::from(
        to[t[0]].coords * w[0] + to[t[1]].coords * w[1] + to[t[2]].coords * w[2],
    ))
}

fn in_triangle(p: &Point, a: &Point, b: &Point, c: &Point) -> bool {
    let s = |u: &Point, v: &Point| (v.x - u.x) * (p.y - u.y) - (v.y - u.y) * (p.x - u.x);
    let (d0, d1, d2) = (s(a, b), s(b, c), s(c, a));
    (d0 >= 0.0 && d1 >= 0.0 && d2 >= 0.0) || (d0 <= 0.0 && d1 <= 0.0 && d2 <= 0.0)
}

/// Unlabelled pixels of the mask take the label of the nearest labelled one
/// (breadth-first, 4-connected, inside the mask).
fn fill_nearest(mask: &GrayImage, labels: &mut GrayImage) {
    let (w, h) = mask.dimensions();
    let mut queue: VecDeque<(u32, u32)> = labels
        .enumerate_pixels()
        .filter(|(_, _, l)| l.0[0] != NO_PART)
        .map(|(x, y, _)| (x, y))
        .collect();
    while let Some((x, y)) = queue.pop_front() {
        let l = *labels.get_pixel(x, y);
        let nb = [
            (x.wrapping_sub(1), y),
            (x + 1, y),
            (x, y.wrapping_sub(1)),
            (x, y + 1),
        ];
        for (nx, ny) in nb {
            if nx < w && ny < h && mask.get_pixel(nx, ny).0[0] > 0 {
                if labels.get_pixel(nx, ny).0[0] == NO_PART {
                    labels.put_pixel(nx, ny, l);
                    queue.push_back((nx, ny));
                }
            }
        }
    }
}

/// The label at `p`, or the nearest within [`LABEL_SEARCH_PX`]; the torso if none.
fn label_near(labels: &GrayImage, p: &Point) -> usize {
    let (w, h) = (i64::from(labels.width()), i64::from(labels.height()));
    // Far outside (or not finite): the torso.
    let far = |v: f64, max: i64| !(v > -10.0 && v < (max + 10) as f64);
    if far(p.x, w) || far(p.y, h) {
        return 0;
    }
    let (cx, cy) = (i64::from(round_i32(p.x)), i64::from(round_i32(p.y)));
    // Its own pixel, when labelled, is the nearest.
    if cx >= 0 && cy >= 0 && cx < w && cy < h {
        let l = labels.as_raw()[(cy * w + cx) as usize];
        if l != NO_PART {
            return usize::from(l);
        }
    }
    let mut best = (i64::MAX, 0usize);
    for dy in -LABEL_SEARCH_PX..=LABEL_SEARCH_PX {
        for dx in -LABEL_SEARCH_PX..=LABEL_SEARCH_PX {
            let (x, y) = (cx + dx, cy + dy);
            if x < 0 || y < 0 || x >= w || y >= h {
                continue;
            }
            let l = labels.get_pixel(x as u32, y as u32).0[0];
            let d = dx * dx + dy * dy;
            if l != NO_PART && d < best.0 {
                best = (d, usize::from(l));
            }
        }
    }
    best.1
}

/// The torso's pivot: between the legs' bases, else the torso pixels' centroid.
fn torso_pivot(limbs: &[Limb], axes: &[Axis], labels: &GrayImage) -> Point {
    let legs: Vec<Point> = limbs
        .iter()
        .filter(|l| l.kind == Kind::Leg)
        .map(|l| axes[l.branch].base)
        .collect();
    if !legs.is_empty() {
        let s = legs
            .iter()
            .fold(nalgebra::Vector2::zeros(), |s, p| s + p.coords);
        return Point::from(s / legs.len() as f64);
    }
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for (x, y, l) in labels.enumerate_pixels() {
        if l.0[0] == 0 {
            (sx, sy, n) = (sx + f64::from(x), sy + f64::from(y), n + 1.0);
        }
    }
    if n > 0.0 {
        pt(sx / n, sy / n)
    } else {
        pt(0.0, 0.0)
    }
}

/// The parts' specs on the subject (joints, radii, bounding boxes) and the drawing
/// order (arms, head, torso, legs; distal before proximal).
fn layout_of(limbs: &[Limb], n_parts: usize, body: &Body) -> PartLayout {
    let mut parts = vec![
        PartSpec {
            parent: None,
            joint_still: body.pivot,
            joint_radius_px: 0.0,
            bbox: [0; 4],
        };
        n_parts
    ];
    for l in limbs.iter().filter(|l| l.kind != Kind::Head) {
        let a = &body.axes[l.branch];
        let radius = a.joint_radius();
        parts[l.proximal] = PartSpec {
            parent: Some(0),
            joint_still: a.turn_point(),
            joint_radius_px: radius,
            bbox: [0; 4],
        };
        if let Some(d) = l.distal {
            parts[d] = PartSpec {
                parent: Some(l.proximal),
                joint_still: a.joint(),
                joint_radius_px: radius,
                bbox: [0; 4],
            };
        }
    }
    set_bboxes(&body.labels, &mut parts);
    let rank = |kind: Kind| match kind {
        Kind::Arm => 0,
        Kind::Head => 1, // not drawn on its own: it is the torso's
        Kind::Leg => 3,
    };
    let mut order: Vec<(usize, usize)> = vec![(2, 0)];
    for l in limbs.iter().filter(|l| l.kind != Kind::Head) {
        order.extend(l.distal.map(|d| (rank(l.kind) * 2, d)));
        order.push((rank(l.kind) * 2 + 1, l.proximal));
    }
    order.sort_by_key(|&(r, p)| (r, p));
    PartLayout {
        labels: body.labels.clone(),
        parts,
        order: order.into_iter().map(|(_, p)| p).collect(),
    }
}

fn set_bboxes(labels: &GrayImage, parts: &mut [PartSpec]) {
    let mut b = vec![[u32::MAX, u32::MAX, 0, 0]; parts.len()];
    for (x, y, l) in labels.enumerate_pixels() {
        if let Some(bb) = b.get_mut(usize::from(l.0[0])) {
            *bb = [bb[0].min(x), bb[1].min(y), bb[2].max(x), bb[3].max(y)];
        }
    }
    for (p, bb) in parts.iter_mut().zip(b) {
        p.bbox = if bb[0] == u32::MAX { [0; 4] } else { bb };
    }
}

impl PartModel {
    /// The model of a reference pose: the performer's vertices `perf` and the
    /// subject's `subj` (the same vertices, one index space), the shared triangles
    /// `tris`, both silhouettes' masks, the size ratio `k`, the limbs' rules (`rules`)
    /// and how what is drawn is smoothed (`smoothing`, `None`: drawn as fitted). `None`
    /// when the performer's mask is empty or there are more parts than labels.
    pub(crate) fn new(
        perf: (&GrayImage, &[Point]),
        subj: (&GrayImage, &[Point]),
        tris: &[[usize; 3]],
        k: f64,
        rules: LimbRules,
        smoothing: Option<PartSmoothing>,
    ) -> Option<PartModel> {
        let mut branches = limb_branches(tris, rules.branches);
        branches.retain(|b| !b.verts.is_empty());
        let (centroid, height) = centroid_height(perf.0)?;
        let top = (0..perf.1.len()).min_by(|&a, &b| perf.1[a].y.total_cmp(&perf.1[b].y))?;
        let legs = !cut_at_the_hips(perf.0, height);
        let build = |branches: &[Branch]| {
            let perf_axes: Vec<Axis> = branches.iter().map(|b| Axis::of(b, perf.1)).collect();
            let (limbs, n_parts) = limbs_of(&classify(
                branches,
                &perf_axes,
                centroid,
                top,
                (legs, height),
                rules.kinds,
            ));
            let tri_branch = triangle_branches(tris, branches, perf.1.len());
            let body = |mask: &GrayImage, pts: &[Point]| {
                let mut axes: Vec<Axis> = branches.iter().map(|br| Axis::of(br, pts)).collect();
                let labels = label_image(
                    mask,
                    (pts, tris),
                    &tri_branch,
                    (&limbs, rules.arm_tops),
                    &mut axes,
                );
                Body {
                    labels,
                    axes,
                    pivot: Point::origin(),
                }
            };
            let (mut performer, mut subject) = (body(perf.0, perf.1), body(subj.0, subj.1));
            if rules.joints == LimbJoints::EdgeChecked {
                place_joints(&limbs, &mut performer, &mut subject, k);
            }
            for (b, mask) in [(&mut performer, perf.0), (&mut subject, subj.0)] {
                split_limbs(&limbs, b);
                b.pivot = torso_pivot(&limbs, &b.axes, &b.labels);
                if rules.arm_pivots == ArmPivots::ShoulderTop {
                    place_shoulders(&limbs, b, mask);
                }
            }
            (limbs, n_parts, performer, subject)
        };
        let (mut limbs, mut n_parts, mut performer, mut subject) = build(&branches);
        // A limb shorter (its tip from where it meets the torso) than its base is wide
        // is a bump of the outline (hair, the picture's edge across the body): it stays
        // with the torso.
        let bump = |l: &Limb| {
            let a = &performer.axes[l.branch];
            l.kind != Kind::Head && (a.tip - a.base).norm() < a.width
        };
        if limbs.iter().any(bump) {
            let keep: Vec<bool> = limbs.iter().map(|l| !bump(l)).collect();
            let mut k = keep.iter();
            branches.retain(|_| *k.next().unwrap_or(&true));
            (limbs, n_parts, performer, subject) = build(&branches);
        }
        if n_parts >= usize::from(NO_PART) {
            return None;
        }
        let step = ((height / TEMPLATE_ROWS_PER_HEIGHT).round() as u32).max(1);
        let templates = templates_of(&performer.labels, n_parts, step);
        let mut joints_ref = vec![performer.pivot; n_parts];
        let mut parents = vec![None; n_parts];
        for l in limbs.iter().filter(|l| l.kind != Kind::Head) {
            let a = &performer.axes[l.branch];
            joints_ref[l.proximal] = match rules.bases {
                LimbBases::Seam => a.turn_point(),
                LimbBases::Farther => {
                    farther_base(a, &subject.axes[l.branch], (perf.1, subj.1), tris)
                }
            };
            parents[l.proximal] = Some(0);
            if let Some(d) = l.distal {
                joints_ref[d] = a.joint();
                parents[d] = Some(l.proximal);
            }
        }
        let leg_sides = match rules.leg_sides {
            LegSides::Kept => leg_sides(&limbs, &performer, &joints_ref, n_parts),
            LegSides::Free => vec![None; n_parts],
        };
        Some(PartModel {
            leg_sides,
            smoothed: smoothing.map(|p| Smoothed::new(p, n_parts, height)),
            step,
            templates,
            joints_ref,
            parents,
            claimed: GrayImage::new(0, 0),
            cover: Cover::default(),
            cells: Placed::default(),
            pivot_now: performer.pivot,
            pivot_dtm: performer.pivot,
            layout: Arc::new(layout_of(&limbs, n_parts, &subject)),
            performer,
            k,
            angles: vec![0.0; n_parts],
            groups: vec![Vec::new(); n_parts],
            #[cfg(test)]
            plain_search: false,
        })
    }

    /// Per frame: the parts' motions from the performer's vertices at the reference
    /// (`p0`) and now (`pnow`); `now` (the subject's vertices, still positions `s0`)
    /// is set to what the parts show.
    pub(crate) fn solve(
        &mut self,
        p0: &[Point],
        pnow: &[Point],
        s0: &[Point],
        now: &mut [Point],
        silhouette: Option<&GrayImage>,
    ) -> RigidParts {
        let last = self.angles.clone();
        self.measure(p0, pnow);
        match silhouette {
            Some(mask) => self.fit_limbs(mask, &last),
            None => self.pivot_now = self.pivot_dtm,
        }
        let (angles, pivot) = match &mut self.smoothed {
            Some(sm) => {
                sm.filter(&self.angles, self.pivot_now);
                (&sm.angles, sm.pivot)
            }
            None => (&self.angles, self.pivot_now),
        };
        let lay = &self.layout;
        let mut motions: Vec<PartMotion> = Vec::with_capacity(lay.parts.len());
        let torso = lay.parts[0].joint_still;
        let shift = (pivot - self.performer.pivot) * self.k;
        motions.push(PartMotion {
            angle_rad: angles[0],
            pivot_still: torso,
            pivot_now: torso + shift,
        });
        for (spec, &angle) in lay.parts.iter().zip(angles).skip(1) {
            let parent = motions[spec.parent.unwrap_or(0)];
            motions.push(PartMotion {
                angle_rad: angle,
                pivot_still: spec.joint_still,
                pivot_now: parent.apply(&spec.joint_still),
            });
        }
        for (q, s) in now.iter_mut().zip(s0) {
            *q = motions[label_near(&lay.labels, s)].apply(s);
        }
        RigidParts {
            layout: lay.clone(),
            motions,
        }
    }

    /// Each part's rotation (and the torso pivot) from its performer vertices; a part
    /// without enough of them keeps its angle to its parent.
    fn measure(&mut self, p0: &[Point], pnow: &[Point]) {
        for g in &mut self.groups {
            g.clear();
        }
        for (i, p) in p0.iter().enumerate() {
            let part = label_near(&self.performer.labels, p);
            self.groups[part].push(i);
        }
        let last = self.angles.clone();
        for (part, g) in self.groups.iter().enumerate() {
            let fit = (g.len() >= MIN_FIT_VERTICES)
                .then(|| Similarity::fit(p0, pnow, g))
                .flatten();
            let Some(s) = fit else {
                // Unmeasured: it keeps its angle to its parent.
                if let Some(p) = self.parents[part] {
                    self.angles[part] = last[part] + (self.angles[p] - last[p]);
                }
                continue;
            };
            self.angles[part] = s.angle();
            if part == 0 {
                self.pivot_dtm =
                    self.performer.pivot + (s.apply(&s.src_centroid()) - s.src_centroid());
            }
        }
    }
}

impl Smoothed {
    /// Filters for `n_parts` parts of a performer `height` pixels tall: the position's
    /// speed coefficient per height made per pixel, so that the position is filtered in
    /// pixels and a held one passes exactly.
    fn new(params: PartSmoothing, n_parts: usize, height: f64) -> Smoothed {
        let position = OneEuroParams {
            beta: params.position.beta / height.max(1.0),
            ..params.position
        };
        Smoothed {
            params: PartSmoothing { position, ..params },
            angle_filters: vec![OneEuro::default(); n_parts],
            position_filters: [OneEuro::default(); 2],
            angles: vec![0.0; n_parts],
            pivot: Point::origin(),
        }
    }

    /// This frame's fitted rotations `angles` and torso pivot `pivot` through the
    /// filters. A rotation is filtered unwrapped, as the last output plus its wrapped
    /// difference from it.
    fn filter(&mut self, angles: &[f64], pivot: Point) {
        for ((f, out), &raw) in self
            .angle_filters
            .iter_mut()
            .zip(&mut self.angles)
            .zip(angles)
        {
            let x = if f.is_init() {
                f.value() + wrap(raw - f.value())
            } else {
                raw
            };
            *out = wrap(f.filter(x, &self.params.angle));
        }
        let p = &self.params.position;
        let [fx, fy] = &mut self.position_filters;
        self.pivot = pt(fx.filter(pivot.x, p), fy.filter(pivot.y, p));
    }
}

impl LegSide {
    /// Whether this foot, its part moved by `md`, lies farther than the margin on the
    /// other side of the point between the hips moved by `torso`, across the torso.
    fn crosses(&self, md: &PartMotion, torso: &PartMotion) -> bool {
        let d = md.apply(&self.tip) - torso.apply(&self.hips_mid);
        let (s, c) = torso.angle_rad.sin_cos();
        self.side * (c * d.x + s * d.y) < -self.margin
    }
}

/// The legs' sides ([`LegSide`]), per proximal part, when there are two legs.
fn leg_sides(
    limbs: &[Limb],
    performer: &Body,
    joints_ref: &[Point],
    n_parts: usize,
) -> Vec<Option<LegSide>> {
    let mut sides = vec![None; n_parts];
    let legs: Vec<&Limb> = limbs.iter().filter(|l| l.kind == Kind::Leg).collect();
    let [a, b] = legs[..] else {
        return sides;
    };
    let (ha, hb) = (joints_ref[a.proximal], joints_ref[b.proximal]);
    let mid = pt((ha.x + hb.x) / 2.0, (ha.y + hb.y) / 2.0);
    for l in [a, b] {
        let axis = &performer.axes[l.branch];
        let side = (axis.tip.x - mid.x).signum();
        if axis.tip.x != mid.x {
            sides[l.proximal] = Some(LegSide {
                tip: axis.tip,
                hips_mid: mid,
                side,
                margin: axis.width / 2.0,
            });
        }
    }
    sides
}

/// Every `step`-th pixel of each part's label.
fn templates_of(labels: &GrayImage, n_parts: usize, step: u32) -> Vec<Vec<Point>> {
    let mut t = vec![Vec::new(); n_parts];
    for (x, y, l) in labels.enumerate_pixels() {
        if x % step == 0 && y % step == 0 {
            if let Some(v) = t.get_mut(usize::from(l.0[0])) {
                v.push(pt(f64::from(x), f64::from(y)));
            }
        }
    }
    t
}

/// How well `template` moved by `m` explains `mask`: +1 per pixel on the silhouette
/// not yet claimed (nor in a cell `cover` stamped with its generation), −1 per pixel off
/// it, 0 on claimed or covered pixels and outside the picture (a body cut by the
/// picture's edge goes on beyond it).
fn score(
    template: &[Point],
    m: &PartMotion,
    mask: &GrayImage,
    claimed: &GrayImage,
    cover: Option<(&Cover, u8)>,
) -> f64 {
    score_unless_below(template, m, mask, claimed, cover, f64::NEG_INFINITY)
}

/// Template pixels [`score_unless_below`] scores between two checks of its bound.
const SCORE_CHUNK: usize = 64;

/// [`score`], or −∞ as soon as it is sure to stay below `need` (the pixels left could
/// add one each at most).
fn score_unless_below(
    template: &[Point],
    m: &PartMotion,
    mask: &GrayImage,
    claimed: &GrayImage,
    cover: Option<(&Cover, u8)>,
    need: f64,
) -> f64 {
    let (w, h) = (i64::from(mask.width()), i64::from(mask.height()));
    let (mask, claimed) = (mask.as_raw(), claimed.as_raw());
    if claimed.len() != mask.len() || cover.is_some_and(|(c, _)| (c.width, c.height) != (w, h)) {
        return f64::NEG_INFINITY;
    }
    // q = pivot_now + R (p − pivot_still), as one affine map, + 0.5 for rounding.
    let (s, c) = m.angle_rad.sin_cos();
    let (ps, pn) = (m.pivot_still, m.pivot_now);
    let ox = pn.x - c * ps.x + s * ps.y + 0.5;
    let oy = pn.y - s * ps.x - c * ps.y + 0.5;
    let mut sum = 0i64;
    for (k, chunk) in template.chunks(SCORE_CHUNK).enumerate() {
        let left = (template.len() - k * SCORE_CHUNK) as i64;
        if ((sum + left) as f64) < need {
            return f64::NEG_INFINITY;
        }
        for p in chunk {
            let (x, y) = (floor(ox + c * p.x - s * p.y), floor(oy + s * p.x + c * p.y));
            if x < 0 || y < 0 || x >= w || y >= h {
                continue; // outside the picture: unknown
            }
            let i = (y * w + x) as usize;
            if mask[i] == 0 {
                sum -= 1;
            } else if claimed[i] == 0 && !cover.is_some_and(|(c, g)| c.covered(x, y, g)) {
                sum += 1;
            }
        }
    }
    sum as f64
}

/// The pixels [`score`] looks up for a template moved by a motion ([`placed_cells`]),
/// their box, and their indices in a picture `width` pixels wide.
#[derive(Clone, Debug, Default)]
struct Placed {
    cells: Vec<[i64; 2]>,
    index: Vec<i64>,
    lo: [i64; 2],
    hi: [i64; 2],
    width: i64,
}

/// The pixels [`score`] looks up for `template` moved by `m`, in a picture `width`
/// pixels wide, into `out`.
fn placed_cells(template: &[Point], m: &PartMotion, width: u32, out: &mut Placed) {
    let (s, c) = m.angle_rad.sin_cos();
    let (ps, pn) = (m.pivot_still, m.pivot_now);
    let ox = pn.x - c * ps.x + s * ps.y + 0.5;
    let oy = pn.y - s * ps.x - c * ps.y + 0.5;
    out.cells.clear();
    out.cells.extend(
        template
            .iter()
            .map(|p| [floor(ox + c * p.x - s * p.y), floor(oy + s * p.x + c * p.y)]),
    );
    out.width = i64::from(width);
    (out.lo, out.hi) = ([i64::MAX; 2], [i64::MIN; 2]);
    for &[x, y] in &out.cells {
        out.lo = [out.lo[0].min(x), out.lo[1].min(y)];
        out.hi = [out.hi[0].max(x), out.hi[1].max(y)];
    }
    out.index.clear();
    let w = out.width;
    out.index.extend(
        out.cells
            .iter()
            .map(|&[x, y]| y.saturating_mul(w).saturating_add(x)),
    );
}

/// [`score`] with nothing claimed and no cover, of the cells [`placed_cells`] gave,
/// shifted by whole pixels `(dx, dy)` (a shift of the part costs no trigonometry), or
/// −∞ as soon as it is sure to stay below `need`. Cells all inside the picture are
/// looked up by their indices, without a check each.
fn score_shifted_unless_below(
    placed: &Placed,
    (dx, dy): (i64, i64),
    mask: &GrayImage,
    need: f64,
) -> f64 {
    let (w, h) = (i64::from(mask.width()), i64::from(mask.height()));
    let inside = placed.width == w
        && placed.lo[0].saturating_add(dx) >= 0
        && placed.lo[1].saturating_add(dy) >= 0
        && placed.hi[0].saturating_add(dx) < w
        && placed.hi[1].saturating_add(dy) < h;
    if !inside {
        return score_cells_unless_below(&placed.cells, (dx, dy), mask, need);
    }
    let (mask, off) = (mask.as_raw(), dy * w + dx);
    let n = placed.index.len() as i64;
    // The score is (pixels on the silhouette) − (pixels off it).
    let mut on = 0i64;
    for (k, chunk) in placed.index.chunks(SCORE_CHUNK).enumerate() {
        let done = (k * SCORE_CHUNK) as i64;
        if ((2 * on - done + (n - done)) as f64) < need {
            return f64::NEG_INFINITY;
        }
        for &i in chunk {
            on += i64::from(mask[(i + off) as usize] != 0);
        }
    }
    (2 * on - n) as f64
}

/// [`score_shifted_unless_below`] of cells each checked against the picture's edges.
fn score_cells_unless_below(
    cells: &[[i64; 2]],
    (dx, dy): (i64, i64),
    mask: &GrayImage,
    need: f64,
) -> f64 {
    let (w, h) = (i64::from(mask.width()), i64::from(mask.height()));
    let mask = mask.as_raw();
    let mut sum = 0i64;
    for (k, chunk) in cells.chunks(SCORE_CHUNK).enumerate() {
        let left = (cells.len() - k * SCORE_CHUNK) as i64;
        if ((sum + left) as f64) < need {
            return f64::NEG_INFINITY;
        }
        for &[x, y] in chunk {
            let (x, y) = (x + dx, y + dy);
            if x < 0 || y < 0 || x >= w || y >= h {
                continue;
            }
            sum += if mask[(y * w + x) as usize] == 0 {
                -1
            } else {
                1
            };
        }
    }
    sum as f64
}

/// Marks the pixels of `template` moved by `m` (and their 4-neighbours, the
/// template's gaps) as claimed.
fn claim(template: &[Point], m: &PartMotion, step: u32, claimed: &mut GrayImage) {
    let (w, h) = (i64::from(claimed.width()), i64::from(claimed.height()));
    let r = i64::from(step / 2);
    for p in template {
        let q = m.apply(p);
        if !(q.x > -10.0 && q.y > -10.0 && q.x < (w + 10) as f64 && q.y < (h + 10) as f64) {
            continue;
        }
        let (cx, cy) = (i64::from(round_i32(q.x)), i64::from(round_i32(q.y)));
        let (xa, xb) = ((cx - r).max(0), (cx + r).min(w - 1));
        if xa > xb {
            continue;
        }
        for y in (cy - r).max(0)..=(cy + r).min(h - 1) {
            claimed.as_mut()[(y * w + xa) as usize..=(y * w + xb) as usize].fill(255);
        }
    }
}

impl PartModel {
    /// Whether the leg whose proximal part is `p`, its distal part moved by `md`, has
    /// its foot farther than its margin across the point between the hips, across the
    /// torso moved by `torso`: legs that touch are not taken for each other.
    fn crosses_over(&self, p: usize, md: &PartMotion, torso: &PartMotion) -> bool {
        self.leg_sides[p].is_some_and(|leg| leg.crosses(md, torso))
    }

    /// The performer's motion of `part` by `angle`, hanging from `parent`.
    fn performer_motion(&self, part: usize, angle: f64, parent: &PartMotion) -> PartMotion {
        let j = self.joints_ref[part];
        PartMotion {
            angle_rad: angle,
            pivot_still: j,
            pivot_now: parent.apply(&j),
        }
    }

    /// Each limb part's rotation, searched around its last (`last`) and the DTM's
    /// measurement, as the one whose template best explains the silhouette `mask` not
    /// yet explained by the torso and the parts placed before it.
    fn fit_limbs(&mut self, mask: &GrayImage, last: &[f64]) {
        if self.claimed.dimensions() != mask.dimensions() {
            self.claimed = GrayImage::new(mask.width(), mask.height());
        }
        self.claimed.as_mut().fill(0);
        let torso = PartMotion {
            angle_rad: self.angles[0],
            pivot_still: self.performer.pivot,
            pivot_now: self.pivot_now,
        };
        let mut cells = std::mem::take(&mut self.cells);
        let torso = self.fit_torso(mask, torso, last[0], &mut cells);
        self.cells = cells;
        (self.angles[0], self.pivot_now) = (torso.angle_rad, torso.pivot_now);
        let mut placed = vec![torso; self.angles.len()];
        claim(&self.templates[0], &torso, self.step, &mut self.claimed);
        // The limbs' last rotations, carried by the torso's turn since.
        let turn = wrap(torso.angle_rad - last[0]);
        let last: Vec<f64> = last
            .iter()
            .enumerate()
            .map(|(i, a)| if i == 0 { *a } else { a + turn })
            .collect();
        let last = &last[..];
        // Every limb is a proximal part followed by its distal child (`limbs_of`).
        for part in (1..self.angles.len().saturating_sub(1)).step_by(2) {
            let d = part + 1;
            let parent = placed[self.parents[part].unwrap_or(0)];
            let mut cover = std::mem::take(&mut self.cover);
            #[cfg(test)]
            let (a, b) = if self.plain_search {
                self.fit_chain_plain(mask, (part, d), &parent, last, &mut cover)
            } else {
                self.fit_chain(mask, (part, d), &parent, last, &mut cover)
            };
            #[cfg(not(test))]
            let (a, b) = self.fit_chain(mask, (part, d), &parent, last, &mut cover);
            self.cover = cover;
            self.angles[part] = wrap(a);
            placed[part] = self.performer_motion(part, self.angles[part], &parent);
            self.angles[d] = wrap(b);
            placed[d] = self.performer_motion(d, self.angles[d], &placed[part]);
            for p in [part, d] {
                claim(&self.templates[p], &placed[p], self.step, &mut self.claimed);
            }
        }
    }

    /// The rotations of a proximal part and its distal child together: a coarse grid
    /// (every [`CHAIN_STEP_DEG`]) around their last rotations — the child's carried by
    /// the parent's turn — and around the DTM's measurement, then refined by single
    /// degrees around the best. The child scores only the pixels its parent does not
    /// cover, so that a child folded back onto its parent explains nothing new.
    ///
    /// The grid is tried nearest the last rotations first, so that the bounded scores
    /// give up early on what cannot win; among equal values the earliest in the grid's
    /// own order wins ([`Best`]), so the choice does not depend on that order.
    fn fit_chain(
        &self,
        mask: &GrayImage,
        (p, d): (usize, usize),
        parent: &PartMotion,
        last: &[f64],
        cover: &mut Cover,
    ) -> (f64, f64) {
        let (tp, td) = (&self.templates[p], &self.templates[d]);
        let n = (tp.len() + td.len()).max(1) as f64;
        let cost = |a: f64, b: f64| {
            TURN_COST_PER_DEG * (wrap(a - last[p]).abs() + wrap(b - last[d]).abs()).to_degrees()
        };
        // The parent part's motion and score for `a`, then the child's for each `b`
        // (with its place in the search's order).
        let mut row = |a: f64, bs: &mut dyn Iterator<Item = (u32, f64)>, best: &mut Best| {
            let mp = self.performer_motion(p, a, parent);
            // No child can lift a parent score below `need` above the best: it adds
            // one per pixel at most, and costs at least the parent's turn.
            let least = TURN_COST_PER_DEG * wrap(a - last[p]).abs().to_degrees();
            let need = (best.v + least) * n - td.len() as f64 - 1e-6;
            let sp = score_unless_below(tp, &mp, mask, &self.claimed, None, need);
            if sp == f64::NEG_INFINITY {
                return;
            }
            let g = cover.next(mask.width(), mask.height(), self.step);
            cover.mark(tp, &mp, g);
            for (key, b) in bs {
                let md = self.performer_motion(d, b, &mp);
                if self.crosses_over(p, &md, parent) {
                    continue;
                }
                // Only a child score above `need` can beat the best (less a margin
                // far beyond rounding, so that the choice is the full search's).
                let need = (best.v + cost(a, b)) * n - sp - 1e-6;
                let cov = Some((&*cover, g));
                let sd = score_unless_below(td, &md, mask, &self.claimed, cov, need);
                best.offer((sp + sd) / n - cost(a, b), a, b, key);
            }
        };
        let mut best = Best {
            v: f64::NEG_INFINITY,
            a: last[p],
            b: last[d],
            key: u32::MAX,
        };
        let step = f64::from(CHAIN_STEP_DEG).to_radians();
        let (np, nd) = (
            SEARCH_HALF_RANGE_DEG / CHAIN_STEP_DEG,
            CHAIN_CHILD_RANGE_DEG / CHAIN_STEP_DEG,
        );
        let (cp, cd) = (last[p], last[d]);
        let grid_key = |i: i32, j: i32| ((i + np) * (2 * nd + 1) + (j + nd)) as u32;
        let coarse = |i: i32| {
            let a = cp + f64::from(i) * step;
            let bs = nearest_first(nd)
                .map(move |j| (grid_key(i, j), cd + (a - cp) + f64::from(j) * step));
            (a, bs)
        };
        let (a, mut bs) = coarse(0);
        row(a, &mut bs, &mut best);
        // The DTM's measurement (after the whole grid in the search's order).
        let mut key = grid_key(np, nd) + 1;
        let (mp, md) = (self.angles[p], self.angles[d]);
        for i in -1..=1 {
            let a = mp + f64::from(i) * step;
            let k0 = key;
            row(
                a,
                &mut (-1..=1).map(|j| (k0 + (j + 1) as u32, md + f64::from(j) * step)),
                &mut best,
            );
            key += 3;
        }
        for i in nearest_first(np).filter(|&i| i != 0) {
            let (a, mut bs) = coarse(i);
            row(a, &mut bs, &mut best);
        }
        // From here on, tried in the search's order: each key is the next.
        let mut next = || {
            key += 1;
            key
        };
        // Anywhere, when nothing near fits well: a lost limb is found again.
        if best.v < GLOBAL_SEARCH_BELOW {
            for i in 0..360 / GLOBAL_STEP_DEG {
                let a = f64::from(i * GLOBAL_STEP_DEG).to_radians();
                row(
                    a,
                    &mut (-2..=2).map(|j| (next(), a + f64::from(j * 30).to_radians())),
                    &mut best,
                );
            }
        }
        // By single degrees around the best: the child, then the parent with it.
        let one = 1f64.to_radians();
        let r = CHAIN_STEP_DEG - 1;
        for _ in 0..2 {
            let (a0, b0) = (best.a, best.b);
            row(
                a0,
                &mut (-r..=r).map(|j| (next(), b0 + f64::from(j) * one)),
                &mut best,
            );
            for i in (-r..=r).filter(|&i| i != 0) {
                let a = a0 + f64::from(i) * one;
                row(
                    a,
                    &mut (-1..=1).map(|j| (next(), b0 + (a - a0) + f64::from(j) * one)),
                    &mut best,
                );
            }
        }
        (best.a, best.b)
    }

    /// [`Self::fit_chain`]'s plain reference: the same candidates in the search's own
    /// order, every one scored in full, the first of equal values kept.
    #[cfg(test)]
    fn fit_chain_plain(
        &self,
        mask: &GrayImage,
        (p, d): (usize, usize),
        parent: &PartMotion,
        last: &[f64],
        cover: &mut Cover,
    ) -> (f64, f64) {
        let (tp, td) = (&self.templates[p], &self.templates[d]);
        let n = (tp.len() + td.len()).max(1) as f64;
        let cost = |a: f64, b: f64| {
            TURN_COST_PER_DEG * (wrap(a - last[p]).abs() + wrap(b - last[d]).abs()).to_degrees()
        };
        // The parent part's motion and score for `a`, then the child's for each `b`.
        let mut row = |a: f64, bs: &mut dyn Iterator<Item = f64>, best: &mut (f64, f64, f64)| {
            let mp = self.performer_motion(p, a, parent);
            let sp = score(tp, &mp, mask, &self.claimed, None);
            let g = cover.next(mask.width(), mask.height(), self.step);
            cover.mark(tp, &mp, g);
            for b in bs {
                let md = self.performer_motion(d, b, &mp);
                if self.crosses_over(p, &md, parent) {
                    continue;
                }
                let sd = score(td, &md, mask, &self.claimed, Some((&*cover, g)));
                let v = (sp + sd) / n - cost(a, b);
                if v > best.0 {
                    *best = (v, a, b);
                }
            }
        };
        let mut best = (f64::NEG_INFINITY, last[p], last[d]);
        let step = f64::from(CHAIN_STEP_DEG).to_radians();
        let (np, nd) = (
            SEARCH_HALF_RANGE_DEG / CHAIN_STEP_DEG,
            CHAIN_CHILD_RANGE_DEG / CHAIN_STEP_DEG,
        );
        let (cp, cd) = (last[p], last[d]);
        for i in -np..=np {
            let a = cp + f64::from(i) * step;
            row(
                a,
                &mut (-nd..=nd).map(|j| cd + (a - cp) + f64::from(j) * step),
                &mut best,
            );
        }
        // The DTM's measurement.
        let (mp, md) = (self.angles[p], self.angles[d]);
        for i in -1..=1 {
            let a = mp + f64::from(i) * step;
            row(
                a,
                &mut (-1..=1).map(|j| md + f64::from(j) * step),
                &mut best,
            );
        }
        // Anywhere, when nothing near fits well: a lost limb is found again.
        if best.0 < GLOBAL_SEARCH_BELOW {
            for i in 0..360 / GLOBAL_STEP_DEG {
                let a = f64::from(i * GLOBAL_STEP_DEG).to_radians();
                row(
                    a,
                    &mut (-2..=2).map(|j| a + f64::from(j * 30).to_radians()),
                    &mut best,
                );
            }
        }
        // By single degrees around the best: the child, then the parent with it.
        let one = 1f64.to_radians();
        let r = CHAIN_STEP_DEG - 1;
        for _ in 0..2 {
            let (_, a0, b0) = best;
            row(
                a0,
                &mut (-r..=r).map(|j| b0 + f64::from(j) * one),
                &mut best,
            );
            for i in (-r..=r).filter(|&i| i != 0) {
                let a = a0 + f64::from(i) * one;
                row(
                    a,
                    &mut (-1..=1).map(|j| b0 + (a - a0) + f64::from(j) * one),
                    &mut best,
                );
            }
        }
        (best.1, best.2)
    }
}

/// A search's best candidate so far (value, parent and child rotations) and its place
/// in the search's own order: among equal values the earliest wins, whatever order the
/// candidates are tried in.
#[derive(Clone, Copy, Debug)]
struct Best {
    v: f64,
    a: f64,
    b: f64,
    key: u32,
}

impl Best {
    /// Takes the candidate if it beats the best, or equals it and comes earlier.
    fn offer(&mut self, v: f64, a: f64, b: f64, key: u32) {
        if v > self.v || (v == self.v && v > f64::NEG_INFINITY && key < self.key) {
            *self = Best { v, a, b, key };
        }
    }
}

/// `0, −1, 1, −2, 2, …, −r, r`: a grid's steps nearest its centre first.
fn nearest_first(r: i32) -> impl Iterator<Item = i32> {
    (0..=2 * r).map(|k| if k % 2 == 1 { -(k + 1) / 2 } else { k / 2 })
}

impl PartModel {
    /// The torso's motion that best explains the silhouette: from the last pivot or
    /// the DTM's, turned to the last rotation `last`, alternately the best shift
    /// (within [`TORSO_SHIFT_PX`]) and the best rotation (within [`TORSO_TURN_DEG`]
    /// of the last).
    fn fit_torso(
        &self,
        mask: &GrayImage,
        start: PartMotion,
        last: f64,
        cells: &mut Placed,
    ) -> PartMotion {
        // Nothing is claimed yet.
        let none = &self.claimed;
        let n0 = self.templates[0].len().max(1) as f64;
        let sc = |m: &PartMotion| score(&self.templates[0], m, mask, none, None) / n0;
        // Only a score above `need` (a fraction of the template) can beat the best,
        // less a margin far beyond rounding, so that the choice is the full search's.
        let need = |v: f64| v * n0 - 1e-6;
        let from = |p: Point| PartMotion {
            angle_rad: last,
            pivot_now: p,
            ..start
        };
        let (a, b) = (from(start.pivot_now), from(self.pivot_dtm));
        let mut m = if sc(&b) > sc(&a) { b } else { a };
        for _ in 0..TORSO_ROUNDS {
            let mut best = (sc(&m), m);
            placed_cells(&self.templates[0], &m, mask.width(), cells);
            for dy in -TORSO_SHIFT_PX..=TORSO_SHIFT_PX {
                for dx in -TORSO_SHIFT_PX..=TORSO_SHIFT_PX {
                    let shift = (dx.into(), dy.into());
                    let v = score_shifted_unless_below(cells, shift, mask, need(best.0)) / n0;
                    if v > best.0 {
                        let shift = nalgebra::Vector2::new(f64::from(dx), f64::from(dy));
                        let c = PartMotion {
                            pivot_now: m.pivot_now + shift,
                            ..m
                        };
                        best = (v, c);
                    }
                }
            }
            for d in -TORSO_TURN_DEG..=TORSO_TURN_DEG {
                let c = PartMotion {
                    angle_rad: last + f64::from(d).to_radians(),
                    ..best.1
                };
                let turn = TURN_COST_PER_DEG * f64::from(d.abs());
                let t = &self.templates[0];
                let v =
                    score_unless_below(t, &c, mask, none, None, need(best.0 + turn)) / n0 - turn;
                if v > best.0 {
                    best = (v, c);
                }
            }
            if best.1 == m {
                break;
            }
            m = best.1;
        }
        m
    }
}

/// `a` wrapped into (−π, π].
fn wrap(a: f64) -> f64 {
    if a > -std::f64::consts::PI && a <= std::f64::consts::PI {
        return a;
    }
    let t = std::f64::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f64::consts::PI {
        r - t
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn smoothed(n: usize, beta: f64) -> Smoothed {
        let p = OneEuroParams {
            min_cutoff: 0.1,
            beta,
            d_cutoff: 0.03,
        };
        // A performer 300 px tall.
        Smoothed::new(
            PartSmoothing {
                angle: p,
                position: p,
            },
            n,
            300.0,
        )
    }

    #[test]
    fn smoothing_keeps_a_held_pose_and_damps_a_trembling_one() {
        // Without the speed term: a low-pass at 0.1 cycles/frame, which passes a
        // frame-to-frame alternation at 0.39 / (2 - 0.39) of its amplitude.
        let mut s = smoothed(2, 0.0);
        let held = [0.3, -1.2];
        for _ in 0..5 {
            s.filter(&held, pt(100.0, 50.0));
            assert_eq!(s.angles, held);
            assert_eq!(s.pivot, pt(100.0, 50.0));
        }
        // One degree and one pixel back and forth, as a fit on a noisy silhouette.
        // The raw values spread over 2 px and 2 degrees; what is drawn, under half that.
        let (mut px, mut deg) = ([f64::MAX, f64::MIN], [f64::MAX, f64::MIN]);
        for i in 0..40 {
            let e = if i % 2 == 0 { 1.0 } else { -1.0 };
            let angles = [0.3 + e * 1f64.to_radians(), -1.2];
            s.filter(&angles, pt(100.0 + e, 50.0));
            if i >= 20 {
                px = [px[0].min(s.pivot.x), px[1].max(s.pivot.x)];
                let d = s.angles[0].to_degrees();
                deg = [deg[0].min(d), deg[1].max(d)];
            }
        }
        assert!(px[1] - px[0] < 1.0, "{px:?}");
        assert!(deg[1] - deg[0] < 1.0, "{deg:?}");
        assert!((s.pivot.y - 50.0).abs() < 1e-9 && s.angles[1] == -1.2);
    }

    #[test]
    fn smoothing_follows_a_turn_across_a_half_turn_the_short_way() {
        let mut s = smoothed(1, 100.0);
        let mut a = 170f64.to_radians();
        for _ in 0..30 {
            s.filter(&[wrap(a)], Point::origin());
            // Never the long way round through 0.
            assert!(s.angles[0].abs() > 160f64.to_radians(), "{}", s.angles[0]);
            a += 1f64.to_radians();
        }
        // 200 degrees is -160; a turn this slow is followed to within a few degrees.
        let lag = wrap(a - 1f64.to_radians() - s.angles[0]).to_degrees();
        assert!((0.0..5.0).contains(&lag), "{lag}");
    }

    fn axis(base: Point, tip: Point) -> Axis {
        Axis {
            base,
            tip,
            width: 10.0,
            joint_at: JOINT_AT,
            pivot: None,
        }
    }

    #[test]
    fn kinds_by_reach_keep_a_headless_bodys_arm_and_find_a_high_hip() {
        let branch = |v: usize| Branch {
            chord: [100, 101],
            verts: vec![v],
        };
        let branches = [branch(0), branch(1), branch(2)];
        // A body 200 px tall, its centroid at y = 100, no head in view: the topmost
        // vertex (0) is on an arm hanging down to the left; a leg leaves just above
        // the centroid and reaches the feet; an arm hangs down to the centroid.
        let axes = [
            axis(pt(80.0, 40.0), pt(40.0, 100.0)),
            axis(pt(90.0, 95.0), pt(85.0, 195.0)),
            axis(pt(120.0, 40.0), pt(135.0, 100.0)),
        ];
        let kinds = |k| classify(&branches, &axes, pt(100.0, 100.0), 0, (true, 200.0), k);
        use Kind::{Arm, Head, Leg};
        assert_eq!(kinds(LimbKinds::Base), vec![Head, Arm, Arm]);
        assert_eq!(kinds(LimbKinds::Reach), vec![Arm, Leg, Arm]);
        // An upright head is the head either way; legs need the legs in view.
        let axes = [axis(pt(100.0, 30.0), pt(100.0, 2.0)), axes[1], axes[2]];
        let kinds = |legs| {
            classify(
                &branches,
                &axes,
                pt(100.0, 100.0),
                0,
                (legs, 200.0),
                LimbKinds::Reach,
            )
        };
        assert_eq!(kinds(true), vec![Head, Leg, Arm]);
        assert_eq!(kinds(false), vec![Head, Arm, Arm]);
    }

    #[test]
    fn bumps_pruned_adds_only_limbs_the_plain_branches_miss() {
        let (tris, arm, _) = crate::dtm::arm_with_a_notch();
        let plain = limb_branches(&tris, LimbBranches::Plain);
        let pruned = limb_branches(&tris, LimbBranches::BumpsPruned);
        assert_eq!(plain.len(), 2);
        assert_eq!(pruned.len(), 3);
        assert_eq!(pruned[..2], plain[..]);
        assert_eq!(pruned[2].chord, [0, 2]);
        assert!(arm.iter().all(|v| pruned[2].verts.contains(v)));
    }

    fn body(axes: Vec<Axis>, w: u32, h: u32) -> Body {
        Body {
            labels: GrayImage::new(w, h),
            axes,
            pivot: pt(0.0, 0.0),
        }
    }

    /// A point carried between two bodies keeps its barycentric coordinates: inside a
    /// triangle exactly, outside by the nearest one's (an affine map per triangle).
    #[test]
    fn carrying_a_point_keeps_its_barycentric_coordinates() {
        let from = [pt(0.0, 0.0), pt(10.0, 0.0), pt(0.0, 10.0), pt(10.0, 10.0)];
        // The second body: the first scaled by 2 and shifted by (5, 1).
        let to: Vec<Point> = from
            .iter()
            .map(|p| pt(2.0 * p.x + 5.0, 2.0 * p.y + 1.0))
            .collect();
        let tris = [[0, 1, 2], [1, 3, 2]];
        for p in [pt(2.0, 3.0), pt(7.5, 6.0), pt(12.0, 4.0)] {
            let q = carry(&p, (&from, &to), &tris).expect("a triangle");
            assert!(
                (q - pt(2.0 * p.x + 5.0, 2.0 * p.y + 1.0)).norm() < 1e-9,
                "{p:?} → {q:?}"
            );
        }
        assert_eq!(carry(&pt(1.0, 1.0), (&from, &to), &[]), None);
    }

    /// The torso's shift search against the plain score of each shifted motion.
    #[test]
    fn a_foot_may_not_cross_the_hips_by_more_than_its_margin() {
        // The right leg: hip (110, 100), foot (115, 200); the hips' midpoint (100, 100).
        let (mid, hip) = (pt(100.0, 100.0), pt(110.0, 100.0));
        let leg = LegSide {
            tip: pt(115.0, 200.0),
            hips_mid: mid,
            side: 1.0,
            margin: 6.0,
        };
        let still = PartMotion {
            angle_rad: 0.0,
            pivot_still: mid,
            pivot_now: mid,
        };
        let swung = |deg: f64| PartMotion {
            angle_rad: deg.to_radians(),
            pivot_still: hip,
            pivot_now: hip,
        };
        // Swung outward, or inward to touch the other leg (a positive angle turns x
        // towards y, the picture's down: the foot inward): allowed.
        assert!(!leg.crosses(&swung(-30.0), &still));
        assert!(!leg.crosses(&swung(5.0), &still));
        // Swung across, past the other leg.
        assert!(leg.crosses(&swung(15.0), &still));
        // The body lying on its side (turned 90°) with the leg where it was on the body:
        // what counts is across the torso, not across the picture.
        let turned = PartMotion {
            angle_rad: 90f64.to_radians(),
            ..still
        };
        let on_body = |deg: f64| PartMotion {
            angle_rad: (90.0 + deg).to_radians(),
            pivot_still: hip,
            pivot_now: turned.apply(&hip),
        };
        assert!(!leg.crosses(&on_body(5.0), &turned));
        assert!(leg.crosses(&on_body(15.0), &turned));
    }

    /// [`score_shifted_unless_below`] in full, each cell checked against the edges
    /// (the plain reference of its lookups by index).
    fn score_shifted(cells: &Placed, shift: (i64, i64), mask: &GrayImage) -> f64 {
        score_cells_unless_below(&cells.cells, shift, mask, f64::NEG_INFINITY)
    }

    #[test]
    fn shifting_placed_cells_scores_as_the_shifted_motion() {
        let mask = GrayImage::from_fn(40, 30, |x, y| {
            image::Luma([if (x * 7 + y * 3) % 5 < 3 && x > 4 {
                255
            } else {
                0
            }])
        });
        let template: Vec<Point> = (0..60)
            .map(|i| {
                pt(
                    10.0 + f64::from(i % 10) * 1.3,
                    8.0 + f64::from(i / 10) * 1.7,
                )
            })
            .collect();
        let none = GrayImage::new(40, 30);
        let mut cells = Placed::default();
        for (angle, pivot) in [
            (0.0, pt(15.0, 12.0)),
            (0.4, pt(3.3, 27.6)),
            (-2.1, pt(30.2, 9.9)),
        ] {
            let m = PartMotion {
                angle_rad: angle,
                pivot_still: pt(14.0, 11.0),
                pivot_now: pivot,
            };
            placed_cells(&template, &m, 40, &mut cells);
            for (dx, dy) in [(0, 0), (3, -2), (-3, 3), (1, 1)] {
                let shifted = PartMotion {
                    pivot_now: m.pivot_now + nalgebra::Vector2::new(f64::from(dx), f64::from(dy)),
                    ..m
                };
                let shift = (dx.into(), dy.into());
                let want = score(&template, &shifted, &mask, &none, None);
                assert_eq!(
                    score_shifted(&cells, shift, &mask),
                    want,
                    "angle {angle}, shift ({dx}, {dy})"
                );
                let fast = score_shifted_unless_below(&cells, shift, &mask, f64::NEG_INFINITY);
                assert_eq!(fast, want, "angle {angle}, shift ({dx}, {dy})");
            }
        }
    }

    proptest::proptest! {
        /// The bounded score is the full score whenever that reaches `need`, and gives
        /// up (−∞) only when it does not: claimed pixels and the picture's edge
        /// included, over templates longer than one chunk.
        #[test]
        fn the_bounded_score_gives_up_only_below_its_need(
            angle in -3.2f64..3.2, nx in -20.0f64..60.0, ny in -20.0f64..50.0,
            n in 1usize..300, need in -320.0f64..320.0, seed in 0u32..1000,
        ) {
            let hash = |x: u32, y: u32| (x * 7 + y * 13 + seed) % 11;
            let mask = GrayImage::from_fn(40, 30, |x, y| image::Luma([255 * u8::from(hash(x, y) < 7)]));
            let claimed = GrayImage::from_fn(40, 30, |x, y| image::Luma([255 * u8::from(hash(y, x) < 2)]));
            let template: Vec<Point> = (0..n)
                .map(|i| pt(f64::from((i % 17) as u32) * 1.5, f64::from((i / 17) as u32) * 1.5))
                .collect();
            let m = PartMotion { angle_rad: angle, pivot_still: pt(12.0, 12.0), pivot_now: pt(nx, ny) };
            let full = score(&template, &m, &mask, &claimed, None);
            let bounded = score_unless_below(&template, &m, &mask, &claimed, None, need);
            if full >= need {
                proptest::prop_assert_eq!(bounded, full);
            } else {
                proptest::prop_assert!(bounded == full || bounded == f64::NEG_INFINITY);
            }
            // The same for whole-pixel shifts of the placed cells.
            let mut cells = Placed::default();
            placed_cells(&template, &m, 40, &mut cells);
            let shift = ((seed % 7) as i64 - 3, (seed % 5) as i64 - 2);
            let full = score_shifted(&cells, shift, &mask);
            let bounded = score_shifted_unless_below(&cells, shift, &mask, need);
            if full >= need {
                proptest::prop_assert_eq!(bounded, full);
            } else {
                proptest::prop_assert!(bounded == full || bounded == f64::NEG_INFINITY);
            }
        }
    }

    /// A limb whose tip is on the picture's bottom edge on the performer only takes its
    /// joint from the subject's whole limb, scaled by the size ratio; a limb seen whole
    /// on both bodies, or cut on both, keeps half its length.
    #[test]
    fn a_limb_cut_by_the_edge_takes_the_other_bodys_joint() {
        let limbs = [
            Limb {
                branch: 0,
                kind: Kind::Arm,
                proximal: 1,
                distal: Some(2),
            },
            Limb {
                branch: 1,
                kind: Kind::Arm,
                proximal: 3,
                distal: Some(4),
            },
        ];
        // Performer 100×80: arm 0 runs to the bottom edge (y = 79), arm 1 ends inside.
        let mut perf = body(
            vec![
                axis(pt(20.0, 40.0), pt(20.0, 79.0)),
                axis(pt(60.0, 40.0), pt(60.0, 70.0)),
            ],
            100,
            80,
        );
        // Subject 200×160, twice as big (k = 2): both arms whole, 100 px long.
        let mut subj = body(
            vec![
                axis(pt(40.0, 20.0), pt(40.0, 120.0)),
                axis(pt(120.0, 20.0), pt(120.0, 120.0)),
            ],
            200,
            160,
        );
        place_joints(&limbs, &mut perf, &mut subj, 2.0);
        // The subject's elbow at 50 px is the performer's at 25 px of its 39 seen.
        assert!((perf.axes[0].joint_distance() - 25.0).abs() < 1e-9);
        assert_eq!(perf.axes[1].joint_at, JOINT_AT);
        assert_eq!(subj.axes[0].joint_at, JOINT_AT);
        assert_eq!(subj.axes[1].joint_at, JOINT_AT);
        // Cut on the subject only: the performer's joint, scaled up, at most 0.9 of it.
        let mut perf = body(vec![axis(pt(20.0, 10.0), pt(20.0, 70.0))], 100, 80);
        let mut subj = body(vec![axis(pt(40.0, 100.0), pt(40.0, 159.0))], 200, 160);
        place_joints(&limbs[..1], &mut perf, &mut subj, 2.0);
        assert!((subj.axes[0].joint_distance() - 0.9 * 59.0).abs() < 1e-9);
        assert_eq!(perf.axes[0].joint_at, JOINT_AT);
    }
}
