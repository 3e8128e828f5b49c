//! DTM-based tracking (paper 3.1), the update by critical value (3.2), the reference
//! pose and the `searching` / `tracking` / `lost` states.
//!
//! Per frame, while tracking:
//! 1. critical points of the new contour (all pseudo critical points are the
//!    measurement candidates);
//! 2. `predict`: each vertex is predicted by the mean of the last affine motions of the
//!    triangles that share it (on the first tracked frame: the silhouette's centroid
//!    shift), corrected by the centroid shift while the body moves as a whole;
//! 3. `measure_by_patches` then `measure_by_eq2` (`dtm.measurement = "eq2"`: Eq. 2
//!    alone). The measurements (beyond the paper): each vertex's contour neighbourhood in the
//!    previous frame is laid onto the new contour by ICP from the prediction, then
//!    again from the median translation of its nearest vertices; the vertices this
//!    cannot place fall back to Eq. 2: all (vertex, candidate) pairs inside the search
//!    window are ranked and assigned greedily, so that no candidate is claimed twice;
//!    a vertex without a candidate keeps its prediction moved onto the nearest contour
//!    point (`measured = false`); while the body moves as a whole, a vertex on a
//!    straight stretch takes the body's motion along the stretch (the slide
//!    correction);
//! 4. `fix_order`: the vertices' contour indices must stay in cyclic order (otherwise the polygon
//!    folds): the longest cyclically increasing subsequence is kept, the others are
//!    put back on the contour between their neighbours (or dropped if there is no room);
//!    then `snap_rigid` (beyond the paper): while the silhouette is the reference
//!    one translated (or scaled and turned, from the two outlines' moments) and the
//!    moved reference vertices lie on the new outline, every vertex takes its moved
//!    reference position and step 5 is skipped (nothing is born or dies);
//! 5. `update_by_critical_value`: the critical values are recomputed over the union of the tracked
//!    vertices and the unclaimed critical points, in contour order, and the
//!    Visvalingam–Whyatt decimation removes the insignificant ones, with hysteresis
//!    (`death_factor`, `birth_factor`); births and deaths are recorded;
//! 6. `finish_track`: the triangles are kept if the polygon is still simple and no triangle flipped;
//!    otherwise (and after births/deaths) the polygon is made simple and
//!    re-triangulated. Vertex identities persist through re-triangulation.

use super::critical::{refine_spans, Decimator};
use super::graph::{branches_into, stick_figure_with, Branch, BranchScratch};
use super::triangulate::{find_intersection, simplify_ring, triangulate_into};
use super::{
    critical_points_into, CriticalPoints, CriticalScratch, DtmConfig, DtmFrame, Measurement,
    MeasurementCounts, TrackState, Triangle, Vertex,
};
use crate::contour::{Contour, Moments};
use crate::geom::{cross, finite, pt, segment_distance, triangle_area, Affine, Point};
use crate::segment::Silhouette;

const NONE: usize = usize::MAX;

/// Contour-patch measurement (beyond the paper, see docs/DTM.md): half-length of the
/// patch around a vertex, in contour steps.
const PATCH_HALF: usize = 12;
/// Step between the patch's samples, in contour steps.
const PATCH_STRIDE: usize = 2;
/// Contour steps searched on either side of a sample's last match.
const PATCH_SEARCH: usize = 4;
/// A patch match is accepted when its RMS residual is at most this, pixels.
const PATCH_MAX_RMS_PX: f64 = 2.0;
/// Neighbours (the vertex included) whose patch translations vote for the second pass.
const CONSENSUS_NEIGHBOURS: usize = 7;

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let k = v.len() / 2;
    v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    v[k]
}

/// A patch-measured vertex keeps its sub-pixel position while within this of its
/// contour pixel's boundary point, pixels. 0 = off (snapped to the contour pixel): at
/// 0.75 the translation clip gained 0.02 IoU but Wave lost 0.01 and fewer ids survived
/// on rectilinear shapes (docs/notes/dtm-history.md).
const SUBPIXEL_MAX_PX: f64 = 0.0;

/// The centroid correction of the predictions is fully trusted while the predicted
/// motions differ from their mean by at most this (RMS, pixels per frame) ...
const GLOBAL_SPREAD_FULL_PX: f64 = 0.5;
/// ... and not at all beyond this.
const GLOBAL_SPREAD_MAX_PX: f64 = 1.5;

/// Slide correction ([`DtmTracker::correct_slides`]): a patch is straight when the
/// smaller spread of its points is below this × the larger.
const SLIDE_STRAIGHT_RATIO: f64 = 0.02;
/// Scale of the Cauchy weights of the whole-body fit and of the agreement across the
/// outline, as a fraction of the silhouette's size (√area).
const SLIDE_SCALE_FRAC_SIZE: f64 = 0.03;
/// Reweighting rounds of the whole-body fit.
const SLIDE_ROUNDS: usize = 4;
/// Corrections shorter than this are not applied, pixels.
const SLIDE_MIN_PX: f64 = 0.5;

/// Rigid snap ([`DtmTracker::snap_rigid`]): the silhouette is taken for the reference
/// one moved as a whole while the reference vertices, moved by the motion estimated
/// from the two silhouettes' moments, lie on the current outline within this RMS
/// distance, pixels (fully; contour pixels alone put an exactly moved vertex up to
/// ≈ 0.5 px off, RMS 0.3–0.47 on the translation clip) ...
const RIGID_FULL_RMS_PX: f64 = 0.5;
/// ... and not at all beyond this (linear between).
const RIGID_NONE_RMS_PX: f64 = 0.7;
/// The same for the farthest vertex: fully within this (≤ 1.02 px on the translation
/// clip) ...
const RIGID_FULL_MAX_PX: f64 = 1.1;
/// ... not at all beyond this.
const RIGID_NONE_MAX_PX: f64 = 1.3;
/// Contour steps searched on either side of a vertex's index for its moved reference
/// position.
const RIGID_SEARCH: isize = 24;
/// A fit is abandoned as soon as one vertex is farther than this from the outline,
/// pixels (well beyond [`RIGID_NONE_MAX_PX`], so that the choice between translation
/// and similarity is made on complete fits near the limit).
const RIGID_GIVE_UP_PX: f64 = 3.0;
/// A similarity (scale, rotation) is used instead of the translation only when it lays
/// the vertices closer by at least this RMS, pixels.
const RIGID_SIMILARITY_GAIN_PX: f64 = 0.05;

/// ICP iterations of the patch measurement (at most).
const PATCH_ITERATIONS: usize = 6;

/// A limb's vertex on a curved stretch is re-anchored to the reference when its
/// reference patch, moved rigidly, fits the current outline within this RMS, pixels
/// (docs/notes/dtm-history.md: 1.2 of 0.5–2 measured).
const ANCHOR_MAX_RMS_PX: f64 = 1.2;
/// Rigid ICP iterations of the re-anchoring.
const ANCHOR_ITERATIONS: usize = 8;

/// `i` modulo `n` (n > 0), without a division in the common in-range case.
#[inline(always)]
fn wrap(i: isize, n: isize) -> usize {
    if (0..n).contains(&i) {
        i as usize
    } else {
        i.rem_euclid(n) as usize
    }
}

/// The index of `cur` nearest to `p`: a coarse pass over every third point, refined
/// around the best.
fn nearest_contour_fast(cur: &Contour, p: &Point) -> usize {
    let n = cur.len();
    let d2 = |i: usize| (cur[i][0] as f64 - p.x).powi(2) + (cur[i][1] as f64 - p.y).powi(2);
    let mut best = (f64::INFINITY, 0);
    let mut i = 0;
    while i < n {
        let d = d2(i);
        if d < best.0 {
            best = (d, i);
        }
        i += 3;
    }
    let c = best.1;
    for k in 0..=6 {
        let j = (c + n + k - 3) % n;
        let d = d2(j);
        if d < best.0 {
            best = (d, j);
        }
    }
    best.1
}

/// Measurement of a vertex by the shape of its contour neighbourhood: the patch of
/// `prev` around index `c` is moved by the translation that best lays it onto `cur`
/// (point-to-point ICP started at `shift`, nearest points searched along `cur` near
/// the patch's current match). Returns the index of `cur` nearest to the moved
/// `prev[c]` and the patch's RMS residual. On a curved patch the translation is fixed
/// in both directions; along a straight one the along-contour part stays the
/// prediction's.
fn match_patch(
    prev: &Contour,
    c: usize,
    cur: &Contour,
    shift: nalgebra::Vector2<f64>,
    hint: Option<usize>,
    scratch: &mut Vec<usize>,
) -> (usize, f64, nalgebra::Vector2<f64>) {
    let (np, nc) = (prev.len(), cur.len());
    let h = PATCH_HALF as isize;
    let at = |k: isize| prev[wrap(c as isize + k, np as isize)];
    let d2 =
        |j: usize, x: f64, y: f64| (cur[j][0] as f64 - x).powi(2) + (cur[j][1] as f64 - y).powi(2);
    let mut delta = shift;
    // Initial matches: the nearest contour point of each sample (full search for the
    // patch centre, then walking along the contour).
    scratch.clear();
    let p0 = at(0);
    let c0 = pt(p0[0] as f64 + delta.x, p0[1] as f64 + delta.y);
    let j0 = match hint {
        // A nearby match is known (the first pass): search around it only.
        Some(h) if h < nc => {
            let r = (4 * PATCH_SEARCH) as isize;
            let mut best = (f64::INFINITY, h);
            for dj in -r..=r {
                let j = wrap(h as isize + dj, nc as isize);
                let d = d2(j, c0.x, c0.y);
                if d < best.0 {
                    best = (d, j);
                }
            }
            best.1
        }
        _ => nearest_contour_fast(cur, &c0),
    };
    let mut s = -h;
    while s <= h {
        scratch.push(wrap(j0 as isize + s, nc as isize));
        s += PATCH_STRIDE as isize;
    }
    let w = PATCH_SEARCH as isize;
    let mut rms2 = f64::INFINITY;
    for _ in 0..PATCH_ITERATIONS {
        let (mut sx, mut sy, mut se) = (0.0, 0.0, 0.0);
        let mut k = 0;
        let mut s = -h;
        while s <= h {
            let q = at(s);
            let (qx, qy) = (q[0] as f64 + delta.x, q[1] as f64 + delta.y);
            let jc = scratch[k];
            let mut best = (d2(jc, qx, qy), jc);
            for dj in -w..=w {
                let j = wrap(jc as isize + dj, nc as isize);
                let d = d2(j, qx, qy);
                if d < best.0 {
                    best = (d, j);
                }
            }
            scratch[k] = best.1;
            sx += cur[best.1][0] as f64 - qx;
            sy += cur[best.1][1] as f64 - qy;
            se += best.0;
            k += 1;
            s += PATCH_STRIDE as isize;
        }
        let kf = k.max(1) as f64;
        rms2 = se / kf;
        let step = nalgebra::Vector2::new(sx / kf, sy / kf);
        delta += step;
        if step.norm_squared() < 1e-4 {
            break;
        }
    }
    let centre = pt(p0[0] as f64 + delta.x, p0[1] as f64 + delta.y);
    let jc = scratch[scratch.len() / 2];
    let mut best = (d2(jc, centre.x, centre.y), jc);
    for dj in -w..=w {
        let j = wrap(jc as isize + dj, nc as isize);
        let d = d2(j, centre.x, centre.y);
        if d < best.0 {
            best = (d, j);
        }
    }
    (best.1, rms2.sqrt(), delta)
}

/// A patch-measured vertex's motion this frame, for [`DtmTracker::correct_slides`].
#[derive(Clone, Copy, Debug)]
struct SlideObs {
    u: nalgebra::Vector2<f64>,
    /// The patch is straight: its motion along `tangent` is not observed.
    straight: bool,
    tangent: nalgebra::Vector2<f64>,
}

/// Whether the contour patch centred on `j` is straight (the smaller spread of its
/// points is below [`SLIDE_STRAIGHT_RATIO`] × the larger), and its main direction.
fn patch_direction(contour: &Contour, j: usize) -> (bool, nalgebra::Vector2<f64>) {
    let n = contour.len() as isize;
    let h = PATCH_HALF as isize;
    let at = |k: isize| {
        let q = contour[wrap(j as isize + k, n)];
        (q[0] as f64, q[1] as f64)
    };
    let (mut sx, mut sy) = (0.0, 0.0);
    for k in -h..=h {
        let (x, y) = at(k);
        sx += x;
        sy += y;
    }
    let cnt = (2 * h + 1) as f64;
    let (mx, my) = (sx / cnt, sy / cnt);
    let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
    for k in -h..=h {
        let (x, y) = at(k);
        let (dx, dy) = (x - mx, y - my);
        cxx += dx * dx;
        cxy += dx * dy;
        cyy += dy * dy;
    }
    let tr = cxx + cyy;
    let disc = (0.25 * tr * tr - (cxx * cyy - cxy * cxy)).max(0.0).sqrt();
    let (l1, l2) = (0.5 * tr + disc, 0.5 * tr - disc);
    let tangent = if cxy.abs() > 1e-12 {
        nalgebra::Vector2::new(l1 - cyy, cxy).normalize()
    } else if cxx >= cyy {
        nalgebra::Vector2::new(1.0, 0.0)
    } else {
        nalgebra::Vector2::new(0.0, 1.0)
    };
    (l1 > 0.0 && l2 < SLIDE_STRAIGHT_RATIO * l1, tangent)
}

#[derive(Clone, Copy, Debug)]
struct TVert {
    id: u32,
    pos: Point,
    /// Position in the previous frame (or pulled back for a vertex born this frame).
    prev: Point,
    /// Position in the reference frame (or pulled back).
    refp: Point,
    value: f64,
    measured: bool,
    /// Contour index in the current frame.
    cidx: usize,
    alive: bool,
    /// Scratch: prediction and claimed candidate.
    pred: Point,
    claim: usize,
}

/// Follows the performer's DTM frame after frame (see the module docs).
#[derive(Debug)]
pub struct DtmTracker {
    cfg: DtmConfig,
    state: TrackState,
    frame: DtmFrame,
    reference: Option<DtmFrame>,
    ring: Vec<TVert>,
    tris: Vec<[usize; 3]>,
    next_id: u32,
    stable: u32,
    last_bbox: Option<[u32; 4]>,
    recapture: bool,
    predict_ok: bool,
    root_key: Option<[u32; 3]>,
    /// The last contour tracked (for the patch measurement) and its centroid.
    prev_contour: Contour,
    prev_centroid: Option<Point>,
    /// The reference silhouette's moments (for the rigid snap).
    ref_moments: Option<Moments>,
    /// The reference frame's contour, and each reference vertex's index on it (by id).
    ref_contour: Contour,
    ref_cidx: Vec<(u32, usize)>,
    branch_scratch: BranchScratch,
    branches: Vec<Branch>,
    in_branch: Vec<bool>,
    anchor_src: Vec<nalgebra::Vector2<f64>>,
    anchor_dst: Vec<nalgebra::Vector2<f64>>,
    anchor_idx: Vec<isize>,
    /// Scratch of the rigid snap: each vertex's moved reference position and index.
    rigid_q: Vec<(Point, usize)>,
    rigid_qs: Vec<(Point, usize)>,
    /// Scratch: each vertex's patch match (contour index), or `NONE`.
    shape: Vec<usize>,
    patch: Vec<usize>,
    deltas: Vec<nalgebra::Vector2<f64>>,
    sub: Vec<nalgebra::Vector2<f64>>,
    hints: Vec<usize>,
    slide: Vec<Option<SlideObs>>,
    slide_src: Vec<Point>,
    slide_dst: Vec<Point>,
    slide_base: Vec<f64>,
    slide_w: Vec<f64>,
    near: Vec<(f64, usize)>,
    med: Vec<f64>,
    // Scratch.
    cs: CriticalScratch,
    cp: CriticalPoints,
    tri_motion: Vec<Affine>,
    acc: Vec<(Point, u32)>,
    pairs: Vec<(f64, usize, usize)>,
    taken: Vec<bool>,
    keys: Vec<usize>,
    tails: Vec<usize>,
    back: Vec<usize>,
    keep: Vec<bool>,
    best_keep: Vec<bool>,
    entries: Vec<(usize, usize, bool)>,
    dpts: Vec<Point>,
    dthr: Vec<f64>,
    dec: Decimator,
    new_ring: Vec<TVert>,
    remap: Vec<usize>,
    sring: Vec<usize>,
    pts: Vec<Point>,
    tri_buf: Vec<[usize; 3]>,
    graph_keys: Vec<(u32, u32, usize)>,
    spans: Vec<(usize, usize)>,
}

fn bbox_iou(a: [u32; 4], b: [u32; 4]) -> f64 {
    let ix0 = a[0].max(b[0]) as f64;
    let iy0 = a[1].max(b[1]) as f64;
    let ix1 = a[2].min(b[2]) as f64;
    let iy1 = a[3].min(b[3]) as f64;
    let area = |r: [u32; 4]| {
        (r[2] as f64 - r[0] as f64 + 1.0).max(0.0) * (r[3] as f64 - r[1] as f64 + 1.0).max(0.0)
    };
    let inter = (ix1 - ix0 + 1.0).max(0.0) * (iy1 - iy0 + 1.0).max(0.0);
    let uni = area(a) + area(b) - inter;
    if uni > 0.0 {
        inter / uni
    } else {
        0.0
    }
}

impl DtmTracker {
    /// A tracker in the `searching` state.
    pub fn new(cfg: &DtmConfig) -> Self {
        Self {
            cfg: cfg.clone(),
            state: TrackState::Searching,
            frame: DtmFrame::default(),
            reference: None,
            ring: Vec::new(),
            tris: Vec::new(),
            next_id: 0,
            stable: 0,
            last_bbox: None,
            recapture: false,
            predict_ok: false,
            root_key: None,
            prev_contour: Contour::new(),
            prev_centroid: None,
            ref_moments: None,
            ref_contour: Contour::new(),
            ref_cidx: Vec::new(),
            branch_scratch: BranchScratch::default(),
            branches: Vec::new(),
            in_branch: Vec::new(),
            anchor_src: Vec::new(),
            anchor_dst: Vec::new(),
            anchor_idx: Vec::new(),
            rigid_q: Vec::new(),
            rigid_qs: Vec::new(),
            shape: Vec::new(),
            patch: Vec::new(),
            deltas: Vec::new(),
            sub: Vec::new(),
            hints: Vec::new(),
            slide: Vec::new(),
            slide_src: Vec::new(),
            slide_dst: Vec::new(),
            slide_base: Vec::new(),
            slide_w: Vec::new(),
            near: Vec::new(),
            med: Vec::new(),
            cs: CriticalScratch::default(),
            cp: CriticalPoints::default(),
            tri_motion: Vec::new(),
            acc: Vec::new(),
            pairs: Vec::new(),
            taken: Vec::new(),
            keys: Vec::new(),
            tails: Vec::new(),
            back: Vec::new(),
            keep: Vec::new(),
            best_keep: Vec::new(),
            entries: Vec::new(),
            dpts: Vec::new(),
            dthr: Vec::new(),
            dec: Decimator::default(),
            new_ring: Vec::new(),
            remap: Vec::new(),
            sring: Vec::new(),
            pts: Vec::new(),
            tri_buf: Vec::new(),
            graph_keys: Vec::new(),
            spans: Vec::new(),
        }
    }

    /// The configuration in use.
    pub fn config(&self) -> &DtmConfig {
        &self.cfg
    }

    /// Replaces the configuration; takes effect at the next frame.
    pub fn set_config(&mut self, cfg: &DtmConfig) {
        self.cfg = cfg.clone();
    }

    /// The current state.
    pub fn state(&self) -> TrackState {
        self.state
    }

    /// The last frame returned by [`update`](Self::update).
    pub fn frame(&self) -> &DtmFrame {
        &self.frame
    }

    /// The critical points of the last silhouette processed.
    pub fn critical(&self) -> &CriticalPoints {
        &self.cp
    }

    /// The reference DTM (its frame as it was when taken), once there is one.
    pub fn reference(&self) -> Option<&DtmFrame> {
        self.reference.as_ref()
    }

    /// The reference-frame position of a current vertex (for vertices born after the
    /// reference frame: pulled back through the motion of the triangle they appeared in).
    pub fn reference_position(&self, id: u32) -> Option<Point> {
        self.ring.iter().find(|v| v.id == id).map(|v| v.refp)
    }

    /// Re-takes the reference: the next tracked frame becomes the reference frame
    /// (`is_reference`), its DTM the reference DTM, and `motion_ref` restarts from the
    /// identity there.
    pub fn recapture_reference(&mut self) {
        self.recapture = true;
    }

    /// Forgets everything: back to `searching`, no reference.
    pub fn reset(&mut self) {
        let cfg = self.cfg.clone();
        let next_id = self.next_id;
        *self = Self::new(&cfg);
        self.next_id = next_id;
    }

    fn usable(&self, s: &Silhouette) -> bool {
        let frame_area = s.mask.width() as f64 * s.mask.height() as f64;
        s.contour.len() >= 4
            && s.area > 0
            && s.area as f64 >= self.cfg.min_area_frac_frame * frame_area
    }

    /// Processes one frame's silhouette (`None`: no performer) and returns its DTM.
    pub fn update(&mut self, silhouette: Option<&Silhouette>) -> &DtmFrame {
        self.frame.born.clear();
        self.frame.died.clear();
        self.frame.is_reference = false;
        self.frame.measurement = MeasurementCounts::default();
        let sil = silhouette.filter(|s| self.usable(s));
        match (self.state, sil) {
            (TrackState::Searching, None) => {
                self.stable = 0;
                self.last_bbox = None;
                self.emit_searching();
            }
            (TrackState::Searching, Some(s)) => {
                let stable = self
                    .last_bbox
                    .is_some_and(|b| bbox_iou(b, s.bbox) >= self.cfg.stable_bbox_iou);
                self.stable = if stable { self.stable + 1 } else { 1 };
                self.last_bbox = Some(s.bbox);
                if self.stable >= self.cfg.stable_frames && self.initialise(s) {
                    self.state = TrackState::Tracking;
                    self.recapture = true;
                    self.emit(TrackState::Tracking);
                } else {
                    self.emit_searching();
                }
            }
            (TrackState::Tracking, Some(s)) => self.track(s, false),
            (TrackState::Lost, Some(s)) => self.track(s, true),
            (_, None) => self.hold(),
        }
        if self.recapture && self.state == TrackState::Tracking {
            self.recapture = false;
            self.take_reference();
        }
        &self.frame
    }

    /// A limb's rounded end turns as the limb moves, and a translation-only patch
    /// match lets its vertices creep around it (≈ 0.5 px per frame on a turning
    /// forearm). Each patch-measured vertex of a branch (a limb, `dtm::graph`) on a
    /// curved stretch that was in the reference DTM is matched again from the
    /// *reference* contour: its reference patch is laid onto the current outline by a
    /// rigid ICP (rotation and translation), and where that fits within
    /// [`ANCHOR_MAX_RMS_PX`] the vertex goes to the contour point nearest its moved
    /// reference position. Anchored to the reference, the error cannot accumulate.
    fn anchor_limb_ends(&mut self, contour: &Contour) {
        let (n, m) = (contour.len(), self.ring.len());
        let h = PATCH_HALF as isize;
        if self.reference.is_none()
            || self.ref_contour.len() <= 2 * PATCH_HALF
            || n <= 2 * PATCH_HALF
        {
            return;
        }
        branches_into(&self.tris, &mut self.branch_scratch, &mut self.branches);
        self.in_branch.clear();
        self.in_branch.resize(m, false);
        for b in &self.branches {
            for &v in &b.verts {
                if v < m {
                    self.in_branch[v] = true;
                }
            }
        }
        let off = self.cfg.boundary_offset_px;
        let at = |c: &Contour, k: isize| {
            let q = c.at(k);
            nalgebra::Vector2::new(f64::from(q[0]), f64::from(q[1]))
        };
        let rot = |th: f64, d: nalgebra::Vector2<f64>| {
            let (sn, cs) = th.sin_cos();
            nalgebra::Vector2::new(cs * d.x - sn * d.y, sn * d.x + cs * d.y)
        };
        for i in 0..m {
            let j = self.shape[i];
            if j == NONE || !self.in_branch[i] || patch_direction(contour, j).0 {
                continue;
            }
            let id = self.ring[i].id;
            let Ok(k) = self.ref_cidx.binary_search_by_key(&id, |x| x.0) else {
                continue;
            };
            let rc = self.ref_cidx[k].1 as isize;
            self.anchor_src.clear();
            self.anchor_idx.clear();
            let mut s = -h;
            while s <= h {
                self.anchor_src.push(at(&self.ref_contour, rc + s));
                self.anchor_idx.push(j as isize + s);
                s += PATCH_STRIDE as isize;
            }
            let ns = self.anchor_src.len();
            let c0 = self.anchor_src[ns / 2];
            // Start: the turn between the two patches' end-to-end directions, the
            // centre on the current match.
            let u0 = self.anchor_src[ns - 1] - self.anchor_src[0];
            let u1 = at(contour, j as isize + h) - at(contour, j as isize - h);
            let mut th = (u0.x * u1.y - u0.y * u1.x).atan2(u0.dot(&u1));
            let mut t = at(contour, j as isize) - c0;
            let mut rms = f64::INFINITY;
            for _ in 0..ANCHOR_ITERATIONS {
                self.anchor_dst.clear();
                let mut se = 0.0;
                for (p, idx) in self.anchor_src.iter().zip(self.anchor_idx.iter_mut()) {
                    let x = c0 + rot(th, p - c0) + t;
                    let mut best = (f64::INFINITY, *idx);
                    for dj in -(PATCH_SEARCH as isize)..=PATCH_SEARCH as isize {
                        let d = (at(contour, *idx + dj) - x).norm_squared();
                        if d < best.0 {
                            best = (d, *idx + dj);
                        }
                    }
                    *idx = best.1;
                    se += best.0;
                    self.anchor_dst.push(at(contour, best.1));
                }
                rms = (se / ns as f64).sqrt();
                // The rigid motion that lays the reference patch on those points.
                let pm = self.anchor_src.iter().sum::<nalgebra::Vector2<f64>>() / ns as f64;
                let qm = self.anchor_dst.iter().sum::<nalgebra::Vector2<f64>>() / ns as f64;
                let (mut sc, mut ss) = (0.0, 0.0);
                for (p, q) in self.anchor_src.iter().zip(&self.anchor_dst) {
                    let (a, b) = (p - pm, q - qm);
                    sc += a.dot(&b);
                    ss += a.x * b.y - a.y * b.x;
                }
                th = ss.atan2(sc);
                t = qm - (c0 + rot(th, pm - c0));
            }
            if rms.is_nan() || rms > ANCHOR_MAX_RMS_PX {
                continue;
            }
            let q = Point::from(c0 + rot(th, self.ring[i].refp.coords - c0) + t);
            if !finite(&q) || (q - contour.boundary_point(j, off)).norm() > PATCH_HALF as f64 {
                continue;
            }
            let mut best = (f64::INFINITY, j);
            for dj in -(h + 2)..=(h + 2) {
                let jj = wrap(j as isize + dj, n as isize);
                let e = (contour.boundary_point(jj, off) - q).norm_squared();
                if e < best.0 {
                    best = (e, jj);
                }
            }
            self.shape[i] = best.1;
        }
    }

    fn take_reference(&mut self) {
        for v in &mut self.ring {
            v.refp = v.pos;
        }
        self.ref_contour.copy_from(&self.prev_contour);
        self.ref_cidx.clear();
        self.ref_cidx
            .extend(self.ring.iter().map(|v| (v.id, v.cidx)));
        self.ref_cidx.sort_unstable();
        self.ref_moments = Moments::of(&self.prev_contour);
        for t in &mut self.frame.triangles {
            t.motion_ref = Affine::identity();
        }
        self.frame.is_reference = true;
        self.reference = Some(self.frame.clone());
    }

    fn emit_searching(&mut self) {
        self.frame.clear();
        self.frame.state = TrackState::Searching;
        self.ring.clear();
        self.tris.clear();
        self.root_key = None;
    }

    fn hold(&mut self) {
        self.state = TrackState::Lost;
        self.frame.state = TrackState::Lost;
        self.predict_ok = false;
        for v in &mut self.ring {
            v.prev = v.pos;
            v.measured = false;
        }
        for v in &mut self.frame.vertices {
            v.measured = false;
        }
        for t in &mut self.frame.triangles {
            t.motion_prev = Affine::identity();
        }
    }

    /// Builds a fresh DTM from the silhouette's critical points; false if it has no
    /// usable polygon.
    fn initialise(&mut self, s: &Silhouette) -> bool {
        critical_points_into(&s.contour, &self.cfg, &mut self.cs, &mut self.cp);
        self.ring.clear();
        self.tris.clear();
        self.pts.clear();
        for &k in &self.cp.critical {
            let c = self.cp.pseudo[k];
            self.pts.push(c.pos);
            self.ring.push(TVert {
                id: 0,
                pos: c.pos,
                prev: c.pos,
                refp: c.pos,
                value: c.critical_value,
                measured: true,
                cidx: c.contour_index,
                alive: true,
                pred: c.pos,
                claim: NONE,
            });
        }
        // The update's death rule applied once: the reference DTM is then what the
        // next frame's update would keep (no vertex dies just for having been born
        // under a slightly different rule).
        if self.ring.len() > 3 {
            let death = (self.cfg.death_factor * self.cp.threshold).max(1e-12);
            self.dthr.clear();
            self.dthr.resize(self.ring.len(), death);
            self.dec.concave.clear();
            self.dec.concave.resize(
                self.ring.len(),
                self.cfg.max_concave_px * self.cfg.death_factor,
            );
            self.dec.span.clear();
            self.dec.span.extend(self.ring.iter().map(|v| v.cidx));
            self.dec.set_contour(&s.contour);
            self.dec
                .run(&self.pts, &self.dthr, self.cfg.max_vertices.max(3));
            let mut k = 0;
            let alive = &self.dec.alive;
            self.ring.retain(|_| {
                k += 1;
                alive.get(k - 1).copied().unwrap_or(true)
            });
            self.pts.clear();
            self.pts.extend(self.ring.iter().map(|v| v.pos));
        }
        self.sring.clear();
        self.sring.extend(0..self.ring.len());
        let ok = simplify_ring(&self.pts, &mut self.sring, &|_| 1.0);
        if !ok {
            self.ring.clear();
            return false;
        }
        let kept: Vec<TVert> = self.sring.iter().map(|&k| self.ring[k]).collect();
        self.ring.clear();
        self.ring.extend(kept);
        self.pts.clear();
        self.pts.extend(self.ring.iter().map(|v| v.pos));
        if triangulate_into(&self.pts, &mut self.tris).is_err() || self.tris.is_empty() {
            self.ring.clear();
            self.tris.clear();
            return false;
        }
        for v in &mut self.ring {
            v.id = self.next_id;
            self.next_id = self.next_id.wrapping_add(1);
            self.frame.born.push(v.id);
        }
        self.predict_ok = false;
        self.root_key = None;
        self.remember_contour(&s.contour);
        true
    }

    /// Starts over from the current silhouette: every old vertex dies.
    fn reinitialise(&mut self, s: &Silhouette) {
        // The ids of the vertices that were alive at the start of this frame and not
        // yet reported.
        for v in &self.ring {
            if !self.frame.died.contains(&v.id) {
                self.frame.died.push(v.id);
            }
        }
        let born_before = std::mem::take(&mut self.frame.born);
        self.frame.died.retain(|id| !born_before.contains(id));
        if self.initialise(s) {
            self.state = TrackState::Tracking;
            self.emit(TrackState::Tracking);
        } else {
            self.frame.clear();
            self.state = TrackState::Searching;
            self.frame.state = TrackState::Searching;
            self.stable = 0;
            self.last_bbox = None;
        }
    }

    fn track(&mut self, s: &Silhouette, reacquire: bool) {
        let contour = &s.contour;
        critical_points_into(contour, &self.cfg, &mut self.cs, &mut self.cp);
        if self.ring.len() < 3 || self.tris.is_empty() {
            self.reinitialise(s);
            return;
        }
        let thr = self.cp.threshold.max(1e-9);
        let size = contour.area().sqrt();
        let m = self.ring.len();

        // 2. Prediction.
        self.predict(contour, size, reacquire);
        // 3. Measurements: contour patches, then Eq. 2 for the rest.
        let frac = if reacquire {
            self.cfg.reacquire_radius_frac_size
        } else {
            self.cfg.search_radius_frac_size
        };
        let radius = frac * size;
        let r2 = radius * radius;
        let patches = self.measure_by_patches(contour, size, radius, reacquire);
        let mut counts = self.measure_by_eq2(contour, thr, r2, reacquire);

        // 4. Cyclic order of the contour indices.
        self.fix_order(contour);
        // 4b. The silhouette is the reference one moved as a whole: every vertex takes
        //     its moved reference position, and no vertex is born or dies (the shape
        //     has not changed).
        let rigid = if reacquire || !patches {
            0.0
        } else {
            self.snap_rigid(contour)
        };
        counts.rigid_snap = rigid >= 1.0;
        self.frame.measurement = counts;
        if rigid >= 1.0 {
            self.new_ring.clear();
            self.new_ring.extend_from_slice(&self.ring);
            self.remap.clear();
            self.remap.extend(0..m);
            self.finish_track(s, contour, false, reacquire, size);
            return;
        }
        // 5. Update by critical value (3.2): union of tracked and unclaimed critical points.
        let changed = self.update_by_critical_value(contour, thr, reacquire);
        self.finish_track(s, contour, changed, reacquire, size);
    }

    /// Step 1 of [`track`](Self::track): each vertex's `pred`, from the triangles'
    /// last affine motions (on re-acquisition: the silhouette's centroid and size; on
    /// the first tracked frame: the centroid's shift).
    fn predict(&mut self, contour: &Contour, size: f64, reacquire: bool) {
        let m = self.ring.len();
        if reacquire {
            let (gh, ah) = ring_centroid_area(&self.ring);
            let gn = contour.centroid();
            let an = contour.area();
            let k = if ah > 1.0 {
                (an / ah).sqrt().clamp(0.25, 4.0)
            } else {
                1.0
            };
            for v in &mut self.ring {
                v.pred = pt(gn.x + k * (v.pos.x - gh.x), gn.y + k * (v.pos.y - gh.y));
            }
        } else if self.predict_ok && self.tri_motion.len() == self.tris.len() {
            self.acc.clear();
            self.acc.resize(m, (pt(0.0, 0.0), 0));
            for (t, a) in self.tris.iter().zip(&self.tri_motion) {
                for &i in t {
                    let q = a.apply(&self.ring[i].pos);
                    self.acc[i].0.x += q.x;
                    self.acc[i].0.y += q.y;
                    self.acc[i].1 += 1;
                }
            }
            let lim = self.cfg.search_radius_frac_size * size;
            for (v, (sum, cnt)) in self.ring.iter_mut().zip(&self.acc) {
                let mut p = if *cnt > 0 {
                    pt(sum.x / *cnt as f64, sum.y / *cnt as f64)
                } else {
                    v.pos
                };
                // A wild extrapolation (a degenerate triangle) falls back to the last position.
                if !finite(&p) || (p - v.pos).norm() > lim {
                    p = v.pos;
                }
                v.pred = p;
            }
        } else {
            // No motion known yet (the first tracked frame): the silhouette's centroid
            // shift.
            let shift = match self.prev_centroid {
                Some(g) if self.prev_contour.len() >= 3 => {
                    let d = contour.centroid() - g;
                    if finite(&pt(d.x, d.y)) && d.norm() <= self.cfg.search_radius_frac_size * size
                    {
                        d
                    } else {
                        nalgebra::Vector2::zeros()
                    }
                }
                _ => nalgebra::Vector2::zeros(),
            };
            for v in &mut self.ring {
                v.pred = v.pos + shift;
            }
        }
        for v in &mut self.ring {
            v.prev = v.pos;
            v.claim = NONE;
            v.alive = true;
        }
    }

    /// Step 2a: the contour-patch measurement (beyond the paper; `dtm.measurement =
    /// "contour_patch"`): `shape[i]` the contour index that vertex `i` is placed at
    /// (`NONE` for the vertices left to Eq. 2), `sub[i]` its sub-pixel offset.
    fn measure_by_patches(
        &mut self,
        contour: &Contour,
        size: f64,
        radius: f64,
        reacquire: bool,
    ) -> bool {
        let (n, m) = (contour.len(), self.ring.len());
        // The contour-patch measurement (beyond the paper): the vertex's contour
        //     neighbourhood in the previous frame, moved by the prediction, is found
        //     again on the new contour. Vertices it cannot place fall back to Eq. 2.
        self.shape.clear();
        self.shape.resize(m, NONE);
        let np = self.prev_contour.len();
        let patches = self.cfg.measurement == Measurement::ContourPatch;
        if patches && !reacquire && np > 2 * PATCH_HALF && n > 2 * PATCH_HALF {
            // Pass 1 from the prediction; pass 2 from the median of the pass-1
            // translations of the vertex's nearest neighbours (itself included), so
            // that a patch on a straight stretch (whose along-contour translation the
            // patch cannot tell) moves with the curved ones around it.
            let (global, trust) = self.global_shift(contour, radius);
            self.patches_from_prediction(contour, global);
            self.patches_by_consensus(contour);
            self.anchor_limb_ends(contour);
            self.correct_slides(contour, size, trust);
        }
        patches
    }

    /// The silhouette's centroid moves by sub-pixel amounts even when few contour
    /// pixels change: it replaces the predictions' mean translation (whatever the
    /// patches cannot observe, e.g. the along-edge motion of straight stretches, then
    /// follows the whole body). Trusted only while the body moves (nearly) as a whole:
    /// with articulated motion the centroid also follows the limbs. The shift to add to
    /// every prediction, and the trust (0–1).
    fn global_shift(&self, contour: &Contour, radius: f64) -> (nalgebra::Vector2<f64>, f64) {
        let m = self.ring.len();
        let zero = nalgebra::Vector2::zeros();
        let mean_pred = self.ring.iter().fold(zero, |a, v| a + (v.pred - v.pos)) / m as f64;
        let global = match self.prev_centroid {
            Some(g) => {
                let d = contour.centroid() - g;
                if d.x.is_finite() && d.y.is_finite() && d.norm() <= radius {
                    d - mean_pred
                } else {
                    zero
                }
            }
            None => zero,
        };
        let spread = (self
            .ring
            .iter()
            .map(|v| (v.pred - v.pos - mean_pred).norm_squared())
            .sum::<f64>()
            / m as f64)
            .sqrt();
        let trust = ((GLOBAL_SPREAD_MAX_PX - spread)
            / (GLOBAL_SPREAD_MAX_PX - GLOBAL_SPREAD_FULL_PX))
            .clamp(0.0, 1.0);
        let global = global * trust;
        if global.x.is_finite() && global.y.is_finite() {
            (global, trust)
        } else {
            (zero, trust)
        }
    }

    /// Pass 1: each vertex's patch found again from its prediction moved by `global`;
    /// its translation (`deltas`) and contour index (`hints`).
    fn patches_from_prediction(&mut self, contour: &Contour, global: nalgebra::Vector2<f64>) {
        let np = self.prev_contour.len();
        self.deltas.clear();
        self.hints.clear();
        self.sub.clear();
        self.sub.resize(self.ring.len(), nalgebra::Vector2::zeros());
        for v in &self.ring {
            let shift = v.pred - v.pos + global;
            let ok = v.cidx < np && shift.x.is_finite() && shift.y.is_finite();
            let (j, d) = if ok {
                let (j, _, d) = match_patch(
                    &self.prev_contour,
                    v.cidx,
                    contour,
                    shift,
                    None,
                    &mut self.patch,
                );
                (j, d)
            } else {
                (NONE, shift)
            };
            self.hints.push(j);
            self.deltas.push(if finite(&pt(d.x, d.y)) {
                d
            } else {
                nalgebra::Vector2::zeros()
            });
        }
    }

    /// Pass 2: each vertex's patch found again from the median pass-1 translation of
    /// its nearest neighbours; a patch that fits places the vertex (`shape`, `sub`).
    fn patches_by_consensus(&mut self, contour: &Contour) {
        let (m, np) = (self.ring.len(), self.prev_contour.len());
        let max_ms = PATCH_MAX_RMS_PX * PATCH_MAX_RMS_PX;
        for i in 0..m {
            let p = self.ring[i].pos;
            self.near.clear();
            self.near
                .extend((0..m).map(|j| ((self.ring[j].pos - p).norm_squared(), j)));
            let k = CONSENSUS_NEIGHBOURS.min(m);
            self.near
                .select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
            self.near.truncate(k);
            self.med.clear();
            self.med
                .extend(self.near.iter().map(|&(_, j)| self.deltas[j].x));
            let mx = median(&mut self.med);
            self.med.clear();
            self.med
                .extend(self.near.iter().map(|&(_, j)| self.deltas[j].y));
            let my = median(&mut self.med);
            let v = &self.ring[i];
            if v.cidx >= np {
                continue;
            }
            let (j, rms, d) = match_patch(
                &self.prev_contour,
                v.cidx,
                contour,
                nalgebra::Vector2::new(mx, my),
                (self.hints[i] != NONE).then_some(self.hints[i]),
                &mut self.patch,
            );
            if rms * rms <= max_ms {
                let q = v.pos + d;
                self.place_by_patch(i, q, j, contour);
            }
        }
    }

    /// Vertex `i` moved to `q` by its patch's translation (sub-pixel: snapping to
    /// contour pixels every frame would lose slow motions); its contour index is the
    /// nearest boundary point's within 3 of the patch's `j`.
    fn place_by_patch(&mut self, i: usize, q: Point, j: usize, contour: &Contour) {
        let n = contour.len();
        let off = self.cfg.boundary_offset_px;
        let mut best = (f64::INFINITY, j);
        if finite(&q) {
            for dj in 0..=6 {
                let jj = (j + n + dj - 3) % n;
                let e = (contour.boundary_point(jj, off) - q).norm_squared();
                if e < best.0 {
                    best = (e, jj);
                }
            }
        }
        let j = best.1;
        self.shape[i] = j;
        let b = contour.boundary_point(j, off);
        self.sub[i] = if finite(&q) && (q - b).norm() <= SUBPIXEL_MAX_PX {
            q - b
        } else {
            nalgebra::Vector2::zeros()
        };
    }

    /// Step 2b: Eq. 2 for the vertices the patches did not place (all of them with
    /// `"eq2"`), assigned greedily without double claims; then every vertex's position
    /// this frame. Returns the frame's counts by path.
    fn measure_by_eq2(
        &mut self,
        contour: &Contour,
        thr: f64,
        r2: f64,
        reacquire: bool,
    ) -> MeasurementCounts {
        let n = contour.len();
        self.pairs.clear();
        for (i, v) in self.ring.iter().enumerate() {
            if self.shape[i] != NONE {
                continue;
            }
            for (k, c) in self.cp.pseudo.iter().enumerate() {
                let d2 = (c.pos - v.pred).norm_squared();
                if d2 <= r2 {
                    let rel = (c.critical_value / thr).max(1e-6);
                    let e = d2.sqrt() * (1.0 + self.cfg.lambda / rel);
                    self.pairs.push((e, i, k));
                }
            }
        }
        self.pairs
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        self.taken.clear();
        self.taken.resize(self.cp.pseudo.len(), false);
        // Where a vertex without a measurement goes: the contour point nearest its
        // prediction (its index in `acc[i].0.y`).
        self.acc.clear();
        for v in &self.ring {
            let ci = if reacquire {
                0
            } else {
                contour.nearest(&v.pred)
            };
            self.acc.push((pt(0.0, ci as f64), 0));
        }
        for &(_, i, k) in &self.pairs {
            if self.ring[i].claim == NONE && !self.taken[k] {
                self.ring[i].claim = k;
                self.taken[k] = true;
            }
        }
        // Candidates next to a patch-measured vertex are that vertex's feature: they are
        // not new features.
        for (k, c) in self.cp.pseudo.iter().enumerate() {
            if self.taken[k] {
                continue;
            }
            let ci = c.contour_index;
            self.taken[k] = self.shape.iter().any(|&j| {
                j != NONE && {
                    let d = (ci + n - j) % n;
                    d.min(n - d) <= PATCH_HALF
                }
            });
        }
        let mut counts = MeasurementCounts {
            reacquired: reacquire,
            ..MeasurementCounts::default()
        };
        for (i, v) in self.ring.iter_mut().enumerate() {
            if self.shape[i] != NONE {
                counts.patch += 1;
            } else if v.claim != NONE {
                counts.eq2 += 1;
            } else if !reacquire {
                counts.predicted += 1;
            }
            if self.shape[i] != NONE {
                v.cidx = self.shape[i];
                v.pos = contour.boundary_point(v.cidx, self.cfg.boundary_offset_px) + self.sub[i];
                v.measured = true;
            } else if v.claim != NONE {
                let c = self.cp.pseudo[v.claim];
                v.pos = c.pos;
                v.cidx = c.contour_index;
                v.measured = true;
            } else if reacquire {
                v.alive = false;
            } else {
                v.cidx = self.acc[i].0.y as usize;
                v.pos = contour.boundary_point(v.cidx, self.cfg.boundary_offset_px);
                v.measured = false;
            }
        }
        counts
    }

    /// Step 4: the update by critical value (3.2) over the union of the tracked
    /// vertices and the unclaimed critical points, into `new_ring` and `remap`; true
    /// when a vertex was born or died.
    fn update_by_critical_value(&mut self, contour: &Contour, thr: f64, reacquire: bool) -> bool {
        self.decimate_with_candidates(contour, thr);
        let changed = self.survivors_and_births(reacquire);
        self.birth_missed_features(contour, thr, reacquire) || changed
    }

    /// The tracked vertices and the unclaimed critical points, in contour order, through
    /// one decimation: first only the new candidates can go (a candidate next to a
    /// tracked vertex is the same feature, not a new one), then everything, with
    /// hysteresis (births above `birth_factor × thr`, deaths below `death_factor × thr`).
    fn decimate_with_candidates(&mut self, contour: &Contour, thr: f64) {
        self.entries.clear();
        for (i, v) in self.ring.iter().enumerate() {
            if v.alive {
                self.entries.push((v.cidx, i, true));
            }
        }
        for &k in &self.cp.critical {
            if !self.taken[k] {
                self.entries
                    .push((self.cp.pseudo[k].contour_index, k, false));
            }
        }
        self.entries
            .sort_unstable_by(|a, b| a.0.cmp(&b.0).then(b.2.cmp(&a.2)));
        self.dpts.clear();
        self.dthr.clear();
        for &(_, k, old) in &self.entries {
            if old {
                self.dpts.push(self.ring[k].pos);
                self.dthr.push((self.cfg.death_factor * thr).max(1e-12));
            } else {
                self.dpts.push(self.cp.pseudo[k].pos);
                self.dthr.push(self.cfg.birth_factor * thr);
            }
        }
        let death = (self.cfg.death_factor * thr).max(1e-12);
        for (t, e) in self.dthr.iter_mut().zip(&self.entries) {
            if e.2 {
                *t = 0.0;
            }
        }
        self.dec.concave.clear();
        self.dec
            .concave
            .extend(self.entries.iter().map(|_| self.cfg.max_concave_px));
        // Removals priced by the refinement's span measure (`Decimator::span`), so that
        // births and deaths use one criterion.
        self.dec.span.clear();
        self.dec.span.extend(self.entries.iter().map(|e| e.0));
        self.dec.set_contour(contour);
        self.dec.run(&self.dpts, &self.dthr, usize::MAX);
        for ((t, e), c) in self
            .dthr
            .iter_mut()
            .zip(&self.entries)
            .zip(self.dec.concave.iter_mut())
        {
            if e.2 {
                *t = death;
                *c = self.cfg.max_concave_px * self.cfg.death_factor;
            }
        }
        self.dec
            .resume(&self.dpts, &self.dthr, self.cfg.max_vertices.max(3));
    }

    /// `new_ring` (and `remap`) from the decimation's survivors: tracked vertices that
    /// stay, candidates that are born; the others die. Whether anything was born or died.
    fn survivors_and_births(&mut self, reacquire: bool) -> bool {
        let mut changed = false;
        self.remap.clear();
        self.remap.resize(self.ring.len(), NONE);
        self.new_ring.clear();
        for e in 0..self.entries.len() {
            let (cidx, k, old) = self.entries[e];
            let alive = self.dec.alive.get(e).copied().unwrap_or(true);
            if old {
                if alive {
                    self.remap[k] = self.new_ring.len();
                    let mut v = self.ring[k];
                    v.value = self.dec.value.get(e).copied().unwrap_or(v.value);
                    self.new_ring.push(v);
                }
            } else if alive {
                let c = self.cp.pseudo[k];
                let value = self.dec.value.get(e).copied().unwrap_or(c.critical_value);
                let v = self.born(c.pos, cidx, (k, value), reacquire);
                self.new_ring.push(v);
                changed = true;
            }
        }
        for (i, v) in self.ring.iter().enumerate() {
            if self.remap[i] == NONE {
                self.frame.died.push(v.id);
                changed = true;
            }
        }
        changed
    }

    /// Features the pseudo critical points missed: the farthest contour point of a DTM
    /// edge's span whose triangle exceeds the birth threshold is born too (the ring's
    /// critical values then recomputed). Whether any was.
    fn birth_missed_features(&mut self, contour: &Contour, thr: f64, reacquire: bool) -> bool {
        self.keys.clear();
        self.keys.extend(self.new_ring.iter().map(|v| v.cidx));
        refine_spans(
            contour,
            &self.keys,
            self.cfg.birth_factor * thr,
            self.cfg.max_concave_px,
            self.cfg.max_vertices.max(3),
            &mut self.tails,
            &mut self.spans,
        );
        if self.tails.is_empty() {
            return false;
        }
        for j in 0..self.tails.len() {
            let cidx = self.tails[j];
            let pos = contour.boundary_point(cidx, self.cfg.boundary_offset_px);
            let v = self.born(pos, cidx, (NONE, 0.0), reacquire);
            self.new_ring.push(v);
        }
        self.new_ring.sort_by_key(|v| v.cidx);
        let k = self.new_ring.len();
        for j in 0..k {
            let a = self.new_ring[(j + k - 1) % k].pos;
            let c = self.new_ring[(j + 1) % k].pos;
            let b = &mut self.new_ring[j];
            b.value = 0.5 * cross(&a, &b.pos, &c).abs();
        }
        true
    }

    /// A vertex born at `pos` (contour index `cidx`), claiming candidate `claim` with
    /// critical value `value`: a new id, recorded in the frame's births, its reference
    /// position pulled back through its neighbours' motion.
    fn born(
        &mut self,
        pos: Point,
        cidx: usize,
        (claim, value): (usize, f64),
        reacquire: bool,
    ) -> TVert {
        let (prev, refp) = self.pull_back(&pos);
        let id = self.next_id;
        self.next_id = self.next_id.wrapping_add(1);
        self.frame.born.push(id);
        TVert {
            id,
            pos,
            prev: if reacquire { pos } else { prev },
            refp,
            value,
            measured: true,
            cidx,
            alive: true,
            pred: pos,
            claim,
        }
    }

    /// Step 5 of [`track`](Self::track): `new_ring` (with `remap` from the old ring)
    /// becomes the ring; the triangles are kept if still valid, else re-triangulated.
    fn finish_track(
        &mut self,
        s: &Silhouette,
        contour: &Contour,
        changed: bool,
        reacquire: bool,
        size: f64,
    ) {
        // 6. Keep the triangles if still valid, else re-triangulate.
        if !changed {
            for t in &mut self.tris {
                for i in t.iter_mut() {
                    *i = self.remap[*i];
                }
            }
        }
        std::mem::swap(&mut self.ring, &mut self.new_ring);
        self.pts.clear();
        self.pts.extend(self.ring.iter().map(|v| v.pos));
        self.sring.clear();
        self.sring.extend(0..self.ring.len());
        let mut valid =
            !changed && !reacquire && find_intersection(&self.pts, &self.sring).is_none();
        if valid {
            let tiny = 1e-9 * size * size;
            valid = self
                .tris
                .iter()
                .all(|t| cross(&self.pts[t[0]], &self.pts[t[1]], &self.pts[t[2]]) > tiny);
        }
        if !valid && !self.retriangulate() {
            self.reinitialise(s);
            return;
        }
        if reacquire {
            self.state = TrackState::Tracking;
        }
        self.emit(TrackState::Tracking);
        self.predict_ok = !reacquire;
        self.remember_contour(contour);
    }

    /// Vertices on straight stretches of the outline cannot see their motion along it;
    /// left alone they slide (the prediction carries one frame's slide into the next).
    /// While the body moves as a whole (`trust`, the centroid correction's), a straight
    /// vertex whose motion across the outline agrees with the whole body's (a robust
    /// affine fit of the other vertices' measured motions) takes the body's motion
    /// along the outline too (docs/DTM.md).
    fn correct_slides(&mut self, contour: &Contour, size: f64, trust: f64) {
        let (n, m) = (contour.len(), self.ring.len());
        if !(trust > 0.0) || n < 2 * PATCH_HALF + 1 {
            return;
        }
        let off = self.cfg.boundary_offset_px;
        let sigma = SLIDE_SCALE_FRAC_SIZE * size;
        // Each patch-measured vertex's motion, and whether its patch is straight.
        self.slide.clear();
        for i in 0..m {
            let j = self.shape[i];
            if j == NONE {
                self.slide.push(None);
                continue;
            }
            let u = contour.boundary_point(j, off) + self.sub[i] - self.ring[i].prev;
            let (straight, tangent) = patch_direction(contour, j);
            self.slide.push(Some(SlideObs {
                u,
                straight,
                tangent,
            }));
        }
        // The whole body's motion, from the vertices that see both directions.
        self.slide_src.clear();
        self.slide_dst.clear();
        self.slide_base.clear();
        for (v, o) in self.ring.iter().zip(&self.slide) {
            let (u, corner) = match o {
                Some(o) => (o.u, !o.straight),
                None => (nalgebra::Vector2::zeros(), false),
            };
            self.slide_src.push(v.prev);
            self.slide_dst.push(v.prev + u);
            self.slide_base.push(if corner { 1.0 } else { 0.0 });
        }
        let Some(g) = Affine::fit_robust(
            &self.slide_src,
            &self.slide_dst,
            &self.slide_base,
            sigma,
            SLIDE_ROUNDS,
            &mut self.slide_w,
        ) else {
            return;
        };
        for i in 0..m {
            let Some(o) = self.slide[i].filter(|o| o.straight) else {
                continue;
            };
            let p = self.ring[i].prev;
            let gu = g.apply(&p) - p;
            let normal = nalgebra::Vector2::new(-o.tangent.y, o.tangent.x);
            let r = normal.dot(&(o.u - gu)) / sigma;
            let c = trust / (1.0 + r * r);
            let corr = o.tangent * (c * o.tangent.dot(&(gu - o.u)));
            if !(corr.x.is_finite() && corr.y.is_finite()) || corr.norm() < SLIDE_MIN_PX {
                continue;
            }
            let q = p + o.u + corr;
            let j = self.shape[i];
            let reach = corr.norm().ceil() as isize + 3;
            let mut best = (f64::INFINITY, j);
            for dj in -reach..=reach {
                let jj = wrap(j as isize + dj, n as isize);
                let e = (contour.boundary_point(jj, off) - q).norm_squared();
                if e < best.0 {
                    best = (e, jj);
                }
            }
            self.shape[i] = best.1;
            self.sub[i] = nalgebra::Vector2::zeros();
        }
    }

    /// While the silhouette is the reference one moved as a whole (translated, or
    /// scaled and rotated: estimated from the two outlines' moments, checked by how
    /// close the moved reference vertices lie to the current outline), every vertex
    /// takes its moved reference position: sub-pixel, and exact along straight
    /// stretches where contour pixels cannot see the motion (docs/DTM.md).
    /// Returns the weight given to the moved reference positions (0 = none, 1 =
    /// fully rigid).
    fn snap_rigid(&mut self, contour: &Contour) -> f64 {
        let n = contour.len();
        if n < 8 || self.ring.len() < 3 || self.reference.is_none() {
            return 0.0;
        }
        let (Some(r), Some(c)) = (self.ref_moments, Moments::of(contour)) else {
            return 0.0;
        };
        let off = self.cfg.boundary_offset_px;
        let shift = c.centre - r.centre;
        let translation = Affine {
            a: nalgebra::Matrix2::identity(),
            t: shift,
        };
        let similarity = {
            let s = (c.area / r.area).sqrt();
            let th = match (r.orientation(), c.orientation()) {
                (Some(a), Some(b)) => {
                    let d = b - a;
                    // Axis angles are defined modulo π.
                    d - std::f64::consts::PI * (d / std::f64::consts::PI).round()
                }
                _ => 0.0,
            };
            let (sn, cs) = th.sin_cos();
            let a = nalgebra::Matrix2::new(cs, -sn, sn, cs) * s;
            Affine {
                a,
                t: c.centre.coords - a * r.centre.coords,
            }
        };
        // RMS and max distance of the moved reference vertices from the outline (the
        // contour searched within RIGID_SEARCH steps of each vertex's index: a vertex
        // that slid farther makes the snap fail, conservatively); (∞, ∞) as soon as
        // one vertex is farther than RIGID_GIVE_UP_PX (a moving limb: the common case,
        // kept cheap).
        let fit = |m: &Affine, q: &mut Vec<(Point, usize)>| {
            q.clear();
            let (mut ss, mut mx) = (0.0f64, 0.0f64);
            for v in &self.ring {
                let p = m.apply(&v.refp);
                let mut best = (f64::INFINITY, v.cidx);
                for dj in -RIGID_SEARCH..=RIGID_SEARCH {
                    let j = wrap(v.cidx as isize + dj, n as isize);
                    let e =
                        (contour[j][0] as f64 - p.x).powi(2) + (contour[j][1] as f64 - p.y).powi(2);
                    if e < best.0 {
                        best = (e, j);
                    }
                }
                let j = best.1;
                let mut d = f64::INFINITY;
                for k in 0..4 {
                    let a = contour.boundary_point((j + n + k - 2) % n, off);
                    let b = contour.boundary_point((j + n + k - 1) % n, off);
                    d = d.min(segment_distance(&a, &b, &p));
                }
                if !(d <= RIGID_GIVE_UP_PX) {
                    return (f64::INFINITY, f64::INFINITY);
                }
                ss += d * d;
                mx = mx.max(d);
                q.push((p, j));
            }
            ((ss / self.ring.len() as f64).sqrt(), mx)
        };
        let mut q = std::mem::take(&mut self.rigid_q);
        let mut qs = std::mem::take(&mut self.rigid_qs);
        let (rt, mt) = fit(&translation, &mut q);
        // The similarity only when it differs from the translation.
        let (rs, ms) = if (similarity.a - nalgebra::Matrix2::identity()).abs().max() > 1e-4 {
            fit(&similarity, &mut qs)
        } else {
            (f64::INFINITY, f64::INFINITY)
        };
        let (rms, max) = if rs + RIGID_SIMILARITY_GAIN_PX < rt {
            std::mem::swap(&mut q, &mut qs);
            (rs, ms)
        } else {
            (rt, mt)
        };
        let ramp = |x: f64, full: f64, none: f64| ((none - x) / (none - full)).clamp(0.0, 1.0);
        let w = ramp(rms, RIGID_FULL_RMS_PX, RIGID_NONE_RMS_PX).min(ramp(
            max,
            RIGID_FULL_MAX_PX,
            RIGID_NONE_MAX_PX,
        ));
        if w > 0.0 {
            for (v, &(p, j)) in self.ring.iter_mut().zip(&q) {
                v.pos = pt(v.pos.x + w * (p.x - v.pos.x), v.pos.y + w * (p.y - v.pos.y));
                if w >= 0.5 {
                    v.cidx = j;
                }
            }
        }
        self.rigid_q = q;
        self.rigid_qs = qs;
        w
    }

    fn remember_contour(&mut self, contour: &Contour) {
        self.prev_contour.copy_from(contour);
        self.prev_centroid = (contour.len() >= 3).then(|| contour.centroid());
    }

    /// Makes the ring simple (dropping vertices: deaths) and re-triangulates it.
    fn retriangulate(&mut self) -> bool {
        self.sring.clear();
        self.sring.extend(0..self.ring.len());
        let weights: Vec<f64> = self
            .ring
            .iter()
            .map(|v| if v.measured { 1.0 } else { 0.5 })
            .collect();
        if !simplify_ring(&self.pts, &mut self.sring, &|k| weights[k]) {
            return false;
        }
        if self.sring.len() != self.ring.len() {
            self.keep.clear();
            self.keep.resize(self.ring.len(), false);
            for &k in &self.sring {
                self.keep[k] = true;
            }
            for (k, v) in self.ring.iter().enumerate() {
                if !self.keep[k] {
                    if let Some(pos) = self.frame.born.iter().position(|&b| b == v.id) {
                        self.frame.born.remove(pos);
                    } else {
                        self.frame.died.push(v.id);
                    }
                }
            }
            let mut j = 0;
            let keep = &self.keep;
            self.ring.retain(|_| {
                j += 1;
                keep[j - 1]
            });
            self.pts.clear();
            self.pts.extend(self.ring.iter().map(|v| v.pos));
        }
        if triangulate_into(&self.pts, &mut self.tri_buf).is_err() || self.tri_buf.is_empty() {
            return false;
        }
        std::mem::swap(&mut self.tris, &mut self.tri_buf);
        true
    }

    /// Positions of a vertex born at `p` in the previous and the reference frame, by
    /// pulling it back through the motions of the (old) triangle nearest to it.
    fn pull_back(&self, p: &Point) -> (Point, Point) {
        let mut best = (f64::INFINITY, NONE);
        for (k, t) in self.tris.iter().enumerate() {
            let [a, b, c] = [
                self.ring[t[0]].pos,
                self.ring[t[1]].pos,
                self.ring[t[2]].pos,
            ];
            let g = pt((a.x + b.x + c.x) / 3.0, (a.y + b.y + c.y) / 3.0);
            let d = (g - p).norm_squared();
            if d < best.0 {
                best = (d, k);
            }
        }
        if best.1 == NONE {
            return (*p, *p);
        }
        let t = self.tris[best.1];
        let cur = [
            self.ring[t[0]].pos,
            self.ring[t[1]].pos,
            self.ring[t[2]].pos,
        ];
        let prev = [
            self.ring[t[0]].prev,
            self.ring[t[1]].prev,
            self.ring[t[2]].prev,
        ];
        let refp = [
            self.ring[t[0]].refp,
            self.ring[t[1]].refp,
            self.ring[t[2]].refp,
        ];
        let back = |src: &[Point; 3]| {
            Affine::from_triangles(&cur, src)
                .map(|m| m.apply(p))
                .filter(finite)
                .unwrap_or(*p)
        };
        (back(&prev), back(&refp))
    }

    /// Keeps the longest cyclically increasing run of contour indices (over three
    /// anchors); the other live vertices are moved onto the contour between their
    /// kept neighbours, or dropped when there is no room.
    fn fix_order(&mut self, contour: &Contour) {
        let n = contour.len();
        let m = self.ring.len();
        let mut best_len = 0;
        self.best_keep.clear();
        self.best_keep.resize(m, false);
        let live: Vec<usize> = (0..m).filter(|&i| self.ring[i].alive).collect();
        let l = live.len();
        if l == 0 {
            return;
        }
        let mut anchors = [0, l / 3, 2 * l / 3];
        anchors.sort_unstable();
        for (ai, &a) in anchors.iter().enumerate() {
            if ai > 0 && anchors[ai - 1] == a {
                continue;
            }
            let c0 = self.ring[live[a]].cidx;
            self.keys.clear();
            for k in 0..l {
                let c = self.ring[live[(a + k) % l]].cidx;
                self.keys.push((c + n - c0 % n) % n);
            }
            // Longest strictly increasing subsequence (patience), starting at key 0.
            self.tails.clear();
            self.back.clear();
            self.back.resize(l, NONE);
            for k in 0..l {
                let key = self.keys[k];
                if k > 0 && key == 0 {
                    continue;
                }
                let pos = self.tails.partition_point(|&t| self.keys[t] < key);
                if pos > 0 {
                    self.back[k] = self.tails[pos - 1];
                }
                if pos == self.tails.len() {
                    self.tails.push(k);
                } else {
                    self.tails[pos] = k;
                }
            }
            if self.tails.len() > best_len {
                best_len = self.tails.len();
                self.keep.clear();
                self.keep.resize(m, false);
                let mut k = *self.tails.last().unwrap_or(&0);
                loop {
                    self.keep[live[(a + k) % l]] = true;
                    if self.back[k] == NONE {
                        break;
                    }
                    k = self.back[k];
                }
                std::mem::swap(&mut self.keep, &mut self.best_keep);
            }
        }
        if best_len == l {
            return;
        }
        // Re-place the others between their kept neighbours.
        for i in 0..m {
            if !self.ring[i].alive || self.best_keep[i] {
                continue;
            }
            let mut p = (i + m - 1) % m;
            while !self.best_keep[p] && p != i {
                p = (p + m - 1) % m;
            }
            let mut q = (i + 1) % m;
            while !self.best_keep[q] && q != i {
                q = (q + 1) % m;
            }
            if p == i || q == i {
                self.ring[i].alive = false;
                continue;
            }
            let (cp, cq) = (self.ring[p].cidx, self.ring[q].cidx);
            let gap = (cq + n - cp) % n;
            if gap >= 2 {
                let mid = (cp + gap / 2) % n;
                let v = &mut self.ring[i];
                if v.claim != NONE {
                    self.taken[v.claim] = false;
                    v.claim = NONE;
                }
                v.cidx = mid;
                v.pos = contour.boundary_point(mid, self.cfg.boundary_offset_px);
                v.measured = false;
                self.best_keep[i] = true;
            } else {
                let v = &mut self.ring[i];
                if v.claim != NONE {
                    self.taken[v.claim] = false;
                    v.claim = NONE;
                }
                v.alive = false;
            }
        }
    }

    /// Writes the output frame from the ring and the triangles.
    fn emit(&mut self, state: TrackState) {
        self.state = state;
        let f = &mut self.frame;
        f.state = state;
        f.vertices.clear();
        f.vertices.extend(self.ring.iter().map(|v| Vertex {
            id: v.id,
            pos: v.pos,
            critical_value: v.value,
            measured: v.measured,
        }));
        f.triangles.clear();
        self.tri_motion.clear();
        for t in &self.tris {
            let cur = [
                self.ring[t[0]].pos,
                self.ring[t[1]].pos,
                self.ring[t[2]].pos,
            ];
            let prev = [
                self.ring[t[0]].prev,
                self.ring[t[1]].prev,
                self.ring[t[2]].prev,
            ];
            let refp = [
                self.ring[t[0]].refp,
                self.ring[t[1]].refp,
                self.ring[t[2]].refp,
            ];
            let mp = Affine::from_triangles(&prev, &cur).unwrap_or_default();
            let mr = Affine::from_triangles(&refp, &cur).unwrap_or_default();
            self.tri_motion.push(mp);
            f.triangles.push(Triangle {
                v: [self.ring[t[0]].id, self.ring[t[1]].id, self.ring[t[2]].id],
                area: triangle_area(&cur[0], &cur[1], &cur[2]),
                motion_prev: mp,
                motion_ref: mr,
            });
        }
        self.root_key = stick_figure_with(
            &f.vertices,
            &f.triangles,
            self.root_key,
            self.cfg.root_area_margin,
            &mut f.graph,
            &mut self.graph_keys,
        );
    }
}

fn ring_centroid_area(ring: &[TVert]) -> (Point, f64) {
    let m = ring.len();
    let (mut a2, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for i in 0..m {
        let (p, q) = (ring[i].pos, ring[(i + 1) % m].pos);
        let c = p.x * q.y - q.x * p.y;
        a2 += c;
        cx += (p.x + q.x) * c;
        cy += (p.y + q.y) * c;
    }
    if a2.abs() > 1e-9 {
        (pt(cx / (3.0 * a2), cy / (3.0 * a2)), 0.5 * a2.abs())
    } else {
        let n = m.max(1) as f64;
        let (sx, sy) = ring
            .iter()
            .fold((0.0, 0.0), |a, v| (a.0 + v.pos.x, a.1 + v.pos.y));
        (pt(sx / n, sy / n), 0.0)
    }
}
