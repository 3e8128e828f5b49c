//! Motion retargeting (paper 4.1): the performer's DTM motion, decomposed on the
//! stick-figure graph, applied to the subject's DTM (see the module docs of
//! [`crate::retarget`]).

use std::collections::HashMap;

use nalgebra::{Cholesky, DMatrix, Dyn, Matrix2, Vector2};

use super::contour::Curve;
use super::correspond::{correspond_full, Repair};
use super::decompose::{DecomposeScratch, Decomposition};
use super::filter::{OneEuro, OneEuroParams};
use super::limbs::{place_about_hip, BodyMotion};
use super::parts::{rigid_parts, PartScratch};
use super::ring::{follow_ring, RingFrame, RingScratch};
use super::skeleton::{LimbRules, PartModel, PartSmoothing};
use super::unfold::{unfold, UnfoldScratch};
use super::{MotionModel, RetargetConfig, RetargetError, Smoothing, SubjectDtm, Transfer};
use crate::dtm::{branches_into, Branch, BranchScratch, DtmFrame};
use crate::geom::{cross, finite, pt, segment_distance, Affine, Point};
use crate::segment::Silhouette;
use crate::warp::RigidParts;

/// The subject's DTM in one frame: what the warp needs.
///
/// `now[i]` and `still[i]` are the positions of vertex `ids[i]` in the output frame and
/// in the still (same coordinates when the output has the still's size, the default);
/// `triangles` index into `ids`. Feed `now` as the warp's destination points and
/// `still` as its source points.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SubjectPose {
    /// Vertex ids, in the performer frame's vertex order (boundary order).
    pub ids: Vec<u32>,
    /// The subject's vertex positions now (output = still coordinates), pixels.
    pub now: Vec<Point>,
    /// The same vertices in the still (the subject's reference DTM), pixels.
    pub still: Vec<Point>,
    /// The frame's triangles, as indices into `ids`.
    pub triangles: Vec<[usize; 3]>,
    /// Number of triangles of `now` that are flipped or degenerate (`cross ≤ 0`): 0
    /// normally; more means the motion folds the subject's DTM (draw an overlay).
    /// Always 0 with the rigid parts (`parts` set), which fold no texture.
    pub flipped: usize,
    /// With `retarget.motion = "rigid_parts"`: the still's parts and their motions
    /// (`now` is then their image of `still`); `None` with the mesh.
    pub parts: Option<RigidParts>,
}

impl SubjectPose {
    fn clear(&mut self) {
        self.ids.clear();
        self.now.clear();
        self.still.clear();
        self.triangles.clear();
        self.flipped = 0;
        self.parts = None;
    }
}

/// The anchors of the least-squares transfer: one triangle per connected component of
/// the mesh (the root's own, else the component's largest now), sorted; and the
/// vertices in no triangle.
fn component_anchors(
    tris: &[[usize; 3]],
    pnow: &[Point],
    n: usize,
    root: Option<usize>,
) -> (Vec<usize>, Vec<usize>) {
    let area_now = |t: &[usize; 3]| cross(&pnow[t[0]], &pnow[t[1]], &pnow[t[2]]);
    let mut parent: Vec<usize> = (0..n).collect();
    let mut used = vec![false; n];
    for t in tris {
        for &v in t {
            used[v] = true;
        }
        let (a, b, c) = (
            find(&mut parent, t[0]),
            find(&mut parent, t[1]),
            find(&mut parent, t[2]),
        );
        parent[b] = a;
        let c = find(&mut parent, c);
        parent[c] = a;
    }
    let mut comp_anchor: HashMap<usize, usize> = HashMap::new();
    for (k, t) in tris.iter().enumerate() {
        let c = find(&mut parent, t[0]);
        let cur = comp_anchor.get(&c).copied();
        let better = match cur {
            None => true,
            Some(o) => Some(o) != root && (Some(k) == root || area_now(t) > area_now(&tris[o])),
        };
        if better {
            comp_anchor.insert(c, k);
        }
    }
    let mut anchor_tris: Vec<usize> = comp_anchor.values().copied().collect();
    anchor_tris.sort_unstable();
    let isolated: Vec<usize> = (0..n).filter(|&v| !used[v]).collect();
    (anchor_tris, isolated)
}

/// One frame's vertices (indices shared by all four slices) and triangles, as
/// [`Retargeter::update`] prepares them for its steps.
#[derive(Clone, Copy)]
struct FrameData<'a> {
    /// Vertex ids.
    ids: &'a [u32],
    /// Triangles, as vertex indices.
    tris: &'a [[usize; 3]],
    /// The performer's vertices in the reference frame.
    p0: &'a [Point],
    /// The performer's vertices now.
    pnow: &'a [Point],
    /// The subject's vertices in the still.
    s0: &'a [Point],
}

/// What is known of a live vertex.
#[derive(Clone, Copy, Debug)]
struct Live {
    /// Performer position in the reference frame (pulled back for born vertices).
    p0: Point,
    /// Subject position in the still.
    s0: Point,
    /// Arc length of its foot point on the subject's contour.
    arc: f64,
}

/// The reference correspondence as a piecewise-affine map from the performer's
/// reference frame to the still (the reference triangles, kept after their vertices die).
#[derive(Clone, Debug, Default)]
struct RefMap {
    perf: Vec<[Point; 3]>,
    subj: Vec<[Point; 3]>,
}

fn barycentric(t: &[Point; 3], q: &Point) -> Option<[f64; 3]> {
    let d = cross(&t[0], &t[1], &t[2]);
    if !(d.abs() > 1e-12) {
        return None;
    }
    let l0 = cross(q, &t[1], &t[2]) / d;
    let l1 = cross(&t[0], q, &t[2]) / d;
    Some([l0, l1, 1.0 - l0 - l1])
}

/// Distance from `q` to the triangle (0 inside).
fn triangle_distance(t: &[Point; 3], q: &Point) -> f64 {
    if let Some(b) = barycentric(t, q) {
        if b.iter().all(|&x| x >= -1e-12) {
            return 0.0;
        }
    }
    segment_distance(&t[0], &t[1], q)
        .min(segment_distance(&t[1], &t[2], q))
        .min(segment_distance(&t[2], &t[0], q))
}

impl RefMap {
    /// The still position of a performer reference-frame point: the same barycentric
    /// coordinates in the subject triangle of the reference triangle that contains it
    /// (or is nearest to it).
    fn map(&self, q: &Point) -> Option<Point> {
        let mut best: Option<(f64, usize, [f64; 3])> = None;
        for (k, t) in self.perf.iter().enumerate() {
            let Some(b) = barycentric(t, q) else { continue };
            let d = triangle_distance(t, q);
            if best.is_none_or(|(bd, _, _)| d < bd) {
                best = Some((d, k, b));
            }
        }
        let (_, k, b) = best?;
        let s = &self.subj[k];
        let p = pt(
            b[0] * s[0].x + b[1] * s[1].x + b[2] * s[2].x,
            b[0] * s[0].y + b[1] * s[1].y + b[2] * s[2].y,
        );
        finite(&p).then_some(p)
    }
}

/// Known vertices used to pull a born vertex back to the reference frame.
const PULL_BACK_NEIGHBOURS: usize = 6;

/// `p` pulled back by the affine map fitted to `(now, reference)` pairs; a translation
/// when the fit is degenerate or implausible (det outside [1/16, 16]).
fn pull_back(p: &Point, near: &[(f64, Point, Point)]) -> Option<Point> {
    if near.is_empty() {
        return None;
    }
    let now: Vec<Point> = near.iter().map(|x| x.1).collect();
    let refp: Vec<Point> = near.iter().map(|x| x.2).collect();
    if let Some(m) = Affine::fit(&now, &refp) {
        let d = m.det();
        let q = m.apply(p);
        if d.is_finite() && (1.0 / 16.0..=16.0).contains(&d) && finite(&q) {
            return Some(q);
        }
    }
    let k = near.len().min(3) as f64;
    let shift = near
        .iter()
        .take(3)
        .fold(Vector2::zeros(), |a, x| a + (x.2 - x.1))
        / k;
    let q = p + shift;
    finite(&q).then_some(q)
}

/// Each triangle's linear motion as the least-squares affine fit over its vertices and
/// those of every triangle that shares a vertex with it (its 1-ring): a vertex that
/// slid along the outline then skews a neighbourhood's motion a little instead of its
/// own triangles' a lot (docs/RETARGET.md). Exact for whole-body affine motions; a
/// triangle whose neighbourhood did not move gets the identity exactly; `None` where
/// the fit is degenerate.
fn ring_linear_parts(
    tris: &[[usize; 3]],
    p0: &[Point],
    now: &[Point],
) -> Vec<Option<Matrix2<f64>>> {
    let n = p0.len().min(now.len());
    // The triangles around each vertex, flat: `around[start[v]..start[v + 1]]`.
    let mut start = vec![0usize; n + 1];
    for t in tris {
        for &v in t {
            if v < n {
                start[v + 1] += 1;
            }
        }
    }
    for v in 0..n {
        start[v + 1] += start[v];
    }
    let mut fill = start.clone();
    let mut around = vec![0usize; start[n]];
    for (k, t) in tris.iter().enumerate() {
        for &v in t {
            if v < n {
                around[fill[v]] = k;
                fill[v] += 1;
            }
        }
    }
    let mut stamp = vec![usize::MAX; n];
    let mut ring: Vec<usize> = Vec::with_capacity(32);
    tris.iter()
        .enumerate()
        .map(|(k, t)| {
            ring.clear();
            for &v in t {
                let near = if v < n {
                    &around[start[v]..start[v + 1]]
                } else {
                    &[][..]
                };
                for &u in near {
                    for &w in &tris[u] {
                        if w < n && stamp[w] != k {
                            stamp[w] = k;
                            ring.push(w);
                        }
                    }
                }
            }
            if ring.iter().all(|&w| p0[w] == now[w]) {
                return Some(Matrix2::identity());
            }
            Affine::fit_weighted(ring.iter().map(|&w| (p0[w], now[w], 1.0))).map(|m| m.a)
        })
        .collect()
}

/// Reweighting rounds of the whole body's robust affine fit (the whole-body prior).
const WHOLE_BODY_ROUNDS: usize = 4;

/// Filters of one triangle's decomposed parameters.
#[derive(Clone, Copy, Debug, Default)]
struct TriFilter {
    theta: OneEuro,
    log_scale: OneEuro,
    local: [OneEuro; 4],
}

/// The factorised normal equations of one frame.
struct Solver {
    weight: f64,
    /// Each vertex's weight in the whole-body prior.
    prior: Vec<f64>,
    chol: Option<Cholesky<f64, Dyn>>,
}

impl Solver {
    /// `w[t]`: the weight of triangle `t`'s edges; vertex `i`'s prior weight is
    /// `prior_weight × closeness[i] ×` the mean vertex degree of the edge terms.
    #[allow(clippy::too_many_arguments)]
    fn new(
        n: usize,
        tris: &[[usize; 3]],
        w: &[f64],
        anchors: &[[usize; 3]],
        isolated: &[usize],
        prior_weight: f64,
        closeness: &[f64],
    ) -> Self {
        let mut m = DMatrix::<f64>::zeros(n, n);
        for (t, &wt) in tris.iter().zip(w) {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                m[(a, a)] += wt;
                m[(b, b)] += wt;
                m[(a, b)] -= wt;
                m[(b, a)] -= wt;
            }
        }
        let maxd = (0..n).map(|i| m[(i, i)]).fold(1.0, f64::max);
        let mean_degree = (0..n).map(|i| m[(i, i)]).sum::<f64>() / n.max(1) as f64;
        let prior: Vec<f64> = (0..n)
            .map(|i| prior_weight * mean_degree * closeness.get(i).copied().unwrap_or(0.0))
            .collect();
        for (i, &p) in prior.iter().enumerate() {
            m[(i, i)] += p;
        }
        let weight = 10.0 * maxd;
        for t in anchors {
            for &i in t {
                for &j in t {
                    m[(i, j)] += weight / 9.0;
                }
            }
        }
        for &v in isolated {
            m[(v, v)] = 1.0;
        }
        Self {
            weight,
            prior,
            chol: Cholesky::new(m),
        }
    }
}

/// The three corners of triangle `t` of `v`.
fn tri_pts(v: &[Point], t: &[usize; 3]) -> [Point; 3] {
    [v[t[0]], v[t[1]], v[t[2]]]
}

/// Each triangle's weight: its shape quality in the reference frame. Slivers have
/// unreliable motions (any weights keep whole-body affine motions exact: the residual
/// is then zero). Not its quality now: a triangle squeezed by a vertex sliding along
/// the outline is the one whose motion cancels its neighbour's stretch.
fn reference_weights(tris: &[[usize; 3]], p0: &[Point]) -> Vec<f64> {
    tris.iter()
        .map(|t| quality(&tri_pts(p0, t)).max(MIN_TRIANGLE_WEIGHT))
        .collect()
}

/// The right-hand side of the gradient terms: each triangle's edges, in the still,
/// moved by its linear motion minus the identity, weighted.
fn gradient_rhs(
    tris: &[[usize; 3]],
    lin: &[Matrix2<f64>],
    weights: &[f64],
    s0: &[Point],
) -> DMatrix<f64> {
    let mut rhs = DMatrix::<f64>::zeros(s0.len(), 2);
    for ((t, a), &wt) in tris.iter().zip(lin).zip(weights) {
        let g = (a - Matrix2::identity()) * wt;
        if g == Matrix2::zeros() {
            continue;
        }
        for e in 0..3 {
            let (i, j) = (t[e], t[(e + 1) % 3]);
            let d = g * (s0[j] - s0[i]);
            rhs[(j, 0)] += d.x;
            rhs[(j, 1)] += d.y;
            rhs[(i, 0)] -= d.x;
            rhs[(i, 1)] -= d.y;
        }
    }
    rhs
}

/// Shape quality of a triangle: `4√3 · area / Σ edge²`, 1 for an equilateral triangle,
/// → 0 for a sliver, 0 when flipped.
fn quality(p: &[Point; 3]) -> f64 {
    let e2 =
        (p[1] - p[0]).norm_squared() + (p[2] - p[1]).norm_squared() + (p[0] - p[2]).norm_squared();
    if !(e2 > 0.0) {
        return 0.0;
    }
    (2.0 * 3f64.sqrt() * cross(&p[0], &p[1], &p[2]) / e2).clamp(0.0, 1.0)
}

/// Smallest weight of a triangle in the least squares (relative to a perfect one).
const MIN_TRIANGLE_WEIGHT: f64 = 1e-3;

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

pub(super) fn centroid3(p: &[Point; 3]) -> Point {
    pt(
        (p[0].x + p[1].x + p[2].x) / 3.0,
        (p[0].y + p[1].y + p[2].y) / 3.0,
    )
}

fn rot(theta: f64) -> Matrix2<f64> {
    let (s, c) = theta.sin_cos();
    Matrix2::new(c, -s, s, c)
}

fn wrap_pi(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if w.is_finite() {
        w
    } else {
        0.0
    }
}

pub(super) fn finite_m(a: &Matrix2<f64>) -> bool {
    a.iter().all(|v| v.is_finite())
}

/// Drives the subject's DTM with the performer's motion, frame after frame (see the
/// module docs). Built once from the performer's reference DTM and the two silhouettes;
/// [`Retargeter::update`] then takes each frame of the performer's DTM.
pub struct Retargeter {
    cfg: RetargetConfig,
    subject: SubjectDtm,
    curve: Curve,
    offset: f64,
    k: f64,
    performer_size: f64,
    refmap: RefMap,
    live: HashMap<u32, Live>,
    /// The previous frame (ids, performer positions now, reference positions,
    /// triangles), for pulling back vertices born without known neighbours.
    prev: Option<(Vec<u32>, Vec<Point>, Vec<Point>, Vec<[usize; 3]>)>,
    filters: HashMap<[u32; 3], TriFilter>,
    t_filter: [OneEuro; 2],
    pose: SubjectPose,
    branch_scratch: BranchScratch,
    branches: Vec<Branch>,
    core_weight: Vec<f64>,
    core_closeness: Vec<f64>,
    is_ref: Vec<bool>,
    ring_scratch: RingScratch,
    part_scratch: PartScratch,
    unfold_scratch: UnfoldScratch,
    decompose_scratch: DecomposeScratch,
    /// The rigid parts (`retarget.motion = "rigid_parts"`).
    part_model: Option<PartModel>,
}

impl std::fmt::Debug for Retargeter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Retargeter")
            .field("size_ratio", &self.k)
            .field("live_vertices", &self.live.len())
            .field("warnings", &self.subject.warnings)
            .finish_non_exhaustive()
    }
}

/// The rigid-parts model of the reference pose: the reference vertices known on both
/// sides, in one index space, and the reference triangles over them.
fn part_model(
    reference: &DtmFrame,
    performer: &Silhouette,
    subject: &Silhouette,
    live: &HashMap<u32, Live>,
    k: f64,
    limbs: LimbRules,
    smoothing: Option<PartSmoothing>,
) -> Option<PartModel> {
    let ids: Vec<u32> = reference
        .vertices
        .iter()
        .map(|v| v.id)
        .filter(|id| live.contains_key(id))
        .collect();
    let index: HashMap<u32, usize> = ids.iter().enumerate().map(|(i, &id)| (id, i)).collect();
    let perf: Vec<Point> = ids.iter().map(|id| live[id].p0).collect();
    let subj: Vec<Point> = ids.iter().map(|id| live[id].s0).collect();
    let tris: Vec<[usize; 3]> = reference
        .triangles
        .iter()
        .filter_map(|t| {
            Some([
                *index.get(&t.v[0])?,
                *index.get(&t.v[1])?,
                *index.get(&t.v[2])?,
            ])
        })
        .collect();
    PartModel::new(
        (&performer.mask, &perf),
        (&subject.mask, &subj),
        &tris,
        k,
        limbs,
        smoothing,
    )
}

/// The rigid parts' smoothing (`retarget.part_smoothing` and its parameters).
fn part_smoothing(cfg: &RetargetConfig) -> Option<PartSmoothing> {
    let with_beta = |beta| OneEuroParams {
        min_cutoff: cfg.part_smoothing_min_cutoff_per_frame,
        beta,
        d_cutoff: cfg.part_smoothing_derivative_cutoff_per_frame,
    };
    (cfg.part_smoothing == Smoothing::OneEuro).then(|| PartSmoothing {
        angle: with_beta(cfg.part_smoothing_beta_per_rad),
        position: with_beta(cfg.part_smoothing_beta_per_height),
    })
}

impl Retargeter {
    /// Builds the subject's DTM ([`correspond`](super::correspond)) and a retargeter
    /// for it. `reference` is the performer's reference DTM
    /// ([`crate::dtm::DtmTracker::reference`]), `performer` the silhouette it was built
    /// from, `subject` the subject's silhouette in the still.
    ///
    /// # Errors
    /// As [`correspond`](super::correspond).
    pub fn new(
        cfg: &RetargetConfig,
        reference: &DtmFrame,
        performer: &Silhouette,
        subject: &Silhouette,
    ) -> Result<Self, RetargetError> {
        let c = correspond_full(reference, performer, subject, cfg)?;
        let mut live = HashMap::with_capacity(reference.vertices.len());
        for v in &reference.vertices {
            if let (Some(&s0), Some(&arc)) =
                (c.dtm.positions.get(&v.id), c.dtm.contour_arc.get(&v.id))
            {
                live.insert(v.id, Live { p0: v.pos, s0, arc });
            }
        }
        let mut refmap = RefMap::default();
        for t in &reference.triangles {
            let (Some(a), Some(b), Some(cc)) =
                (live.get(&t.v[0]), live.get(&t.v[1]), live.get(&t.v[2]))
            else {
                continue;
            };
            refmap.perf.push([a.p0, b.p0, cc.p0]);
            refmap.subj.push([a.s0, b.s0, cc.s0]);
        }
        let part_model = (cfg.motion == MotionModel::RigidParts)
            .then(|| {
                let k = c.dtm.size_ratio;
                let limbs = LimbRules {
                    branches: cfg.limb_branches,
                    kinds: cfg.limb_kinds,
                    joints: cfg.limb_joints,
                    bases: cfg.limb_bases,
                    arm_tops: cfg.arm_tops,
                    arm_pivots: cfg.arm_pivots,
                    leg_sides: cfg.leg_sides,
                };
                let smoothing = part_smoothing(cfg);
                part_model(reference, performer, subject, &live, k, limbs, smoothing)
            })
            .flatten();
        Ok(Self {
            part_model,
            cfg: cfg.clone(),
            k: c.dtm.size_ratio,
            offset: c.dtm.boundary_offset_px,
            subject: c.dtm,
            curve: c.subject,
            performer_size: c.performer_size,
            refmap,
            live,
            prev: None,
            filters: HashMap::new(),
            t_filter: [OneEuro::default(); 2],
            pose: SubjectPose::default(),
            branch_scratch: BranchScratch::default(),
            branches: Vec::new(),
            core_weight: Vec::new(),
            core_closeness: Vec::new(),
            is_ref: Vec::new(),
            ring_scratch: RingScratch::default(),
            part_scratch: PartScratch::default(),
            unfold_scratch: UnfoldScratch::default(),
            decompose_scratch: DecomposeScratch::default(),
        })
    }

    /// The subject's DTM as built by the correspondence (the reference vertices; see
    /// [`Retargeter::still_position`] for vertices born later).
    pub fn subject(&self) -> &SubjectDtm {
        &self.subject
    }

    /// The size ratio `k` (subject / performer) that scales translations.
    pub fn size_ratio(&self) -> f64 {
        self.k
    }

    /// The configuration in use.
    pub fn config(&self) -> &RetargetConfig {
        &self.cfg
    }

    /// The still position of a live vertex (reference or born), if known.
    pub fn still_position(&self, id: u32) -> Option<Point> {
        self.live.get(&id).map(|l| l.s0)
    }

    /// The pose returned by the last [`Retargeter::update`].
    pub fn pose(&self) -> &SubjectPose {
        &self.pose
    }

    /// Per frame: the performer's current DTM → the subject's vertex positions now, for
    /// the same ids and triangles as `frame` (vertices with non-finite positions and
    /// the triangles using them are left out). A frame without vertices (searching)
    /// gives an empty pose. Never panics.
    pub fn update(&mut self, frame: &DtmFrame) -> &SubjectPose {
        self.update_seen(frame, None)
    }

    /// [`Retargeter::update`] with the performer's silhouette now, which the rigid
    /// parts (`retarget.motion = "rigid_parts"`) are fitted to; without it they follow
    /// the DTM's vertices alone.
    pub fn update_seen(
        &mut self,
        frame: &DtmFrame,
        silhouette: Option<&Silhouette>,
    ) -> &SubjectPose {
        self.pose.clear();
        let mut ids = Vec::with_capacity(frame.vertices.len());
        let mut pnow = Vec::with_capacity(frame.vertices.len());
        for v in &frame.vertices {
            if finite(&v.pos) && !ids.contains(&v.id) {
                ids.push(v.id);
                pnow.push(v.pos);
            }
        }
        let n = ids.len();
        if n == 0 {
            self.live.clear();
            self.prev = None;
            return &self.pose;
        }
        let index: HashMap<u32, usize> = ids.iter().enumerate().map(|(i, &id)| (id, i)).collect();
        let mut tris = Vec::with_capacity(frame.triangles.len());
        let mut tri_src = Vec::with_capacity(frame.triangles.len());
        for (k, t) in frame.triangles.iter().enumerate() {
            if let (Some(&a), Some(&b), Some(&c)) =
                (index.get(&t.v[0]), index.get(&t.v[1]), index.get(&t.v[2]))
            {
                if a != b && b != c && a != c {
                    tris.push([a, b, c]);
                    tri_src.push(k);
                }
            }
        }

        // 1. Vertices not seen before (born): reference position, still position. A
        //    vertex keeps the still position it got first: re-deriving it when its
        //    motion disagrees with its neighbours' walked the still positions of hands
        //    and elbows up the limbs on articulated motion (docs/RETARGET.md).
        if ids.iter().any(|id| !self.live.contains_key(id)) {
            self.add_born(&ids, &pnow, &tris);
        }
        self.live.retain(|id, _| index.contains_key(id));
        let lv: Vec<Live> = ids
            .iter()
            .zip(&pnow)
            .map(|(id, p)| {
                self.live.get(id).copied().unwrap_or(Live {
                    p0: *p,
                    s0: *p,
                    arc: 0.0,
                })
            })
            .collect();
        let p0: Vec<Point> = lv.iter().map(|l| l.p0).collect();
        let s0: Vec<Point> = lv.iter().map(|l| l.s0).collect();

        match self.part_model.as_mut() {
            // Rigid parts (skeleton.rs) instead of the mesh's transfer.
            Some(m) => {
                self.pose.now.clone_from(&s0);
                let parts = m.solve(
                    &p0,
                    &pnow,
                    &s0,
                    &mut self.pose.now,
                    silhouette.map(|s| &s.mask),
                );
                self.pose.parts = Some(parts);
            }
            None => self.transfer_mesh(frame, &ids, (&tris, &tri_src), (&p0, &pnow, &s0)),
        }
        self.pose.ids = ids;
        self.pose.still = s0;
        // The rigid parts are drawn part by part: a triangle across two of them may
        // turn over at a bent joint without folding any texture.
        self.pose.flipped = tris
            .iter()
            .filter(|_| self.part_model.is_none())
            .filter(|t| {
                !(cross(
                    &self.pose.now[t[0]],
                    &self.pose.now[t[1]],
                    &self.pose.now[t[2]],
                ) > 0.0)
            })
            .count();
        self.pose.triangles = tris.clone();
        self.prev = Some((self.pose.ids.clone(), pnow, p0, tris));
        &self.pose
    }

    /// Steps 2–9 of [`Retargeter::update`]: the mesh's transfer into `pose.now`.
    fn transfer_mesh(
        &mut self,
        frame: &DtmFrame,
        ids: &[u32],
        (tris, tri_src): (&Vec<[usize; 3]>, &Vec<usize>),
        (p0, pnow, s0): (&Vec<Point>, &Vec<Point>, &Vec<Point>),
    ) {
        // 2. Each triangle's linear motion from the reference frame: its 1-ring's fit,
        //    else its own affine map, else the tracker's.
        let ring = ring_linear_parts(&tris, &p0, &pnow);
        let mut lin: Vec<Matrix2<f64>> = Vec::with_capacity(tris.len());
        for ((t, &src), fit) in tris.iter().zip(tri_src.iter()).zip(ring) {
            let a = [p0[t[0]], p0[t[1]], p0[t[2]]];
            let b = [pnow[t[0]], pnow[t[1]], pnow[t[2]]];
            let m = match fit.or_else(|| Affine::from_triangles(&a, &b).map(|m| m.a)) {
                Some(m) if finite_m(&m) => m,
                _ => {
                    let f = frame.triangles[src].motion_ref.a;
                    if finite_m(&f) {
                        f
                    } else {
                        Matrix2::identity()
                    }
                }
            };
            lin.push(m);
        }

        // 3. The root and the whole body's translation.
        let area_now = |t: &[usize; 3]| cross(&pnow[t[0]], &pnow[t[1]], &pnow[t[2]]);
        let root = frame
            .graph
            .root
            .and_then(|r| tri_src.iter().position(|&s| s == r))
            .or_else(|| {
                (0..tris.len()).max_by(|&a, &b| area_now(&tris[a]).total_cmp(&area_now(&tris[b])))
            });
        let translation =
            |t: &[usize; 3]| centroid3(&tri_pts(&pnow, t)) - centroid3(&tri_pts(&p0, t));
        let mut tr = root
            .map(|r| translation(&tris[r]))
            .unwrap_or_else(Vector2::zeros);
        if !(tr.x.is_finite() && tr.y.is_finite()) {
            tr = Vector2::zeros();
        }

        // 4. Optional smoothing of the decomposed parameters.
        if self.cfg.smoothing == Smoothing::OneEuro {
            self.smooth(frame, &tri_src, &tris, &p0, &pnow, root, &mut lin, &mut tr);
        }
        let d = FrameData {
            ids: &ids,
            tris: &tris,
            p0: &p0,
            pnow: &pnow,
            s0: &s0,
        };
        // 4b. The paper's transfer (decompose.rs) replaces steps 5–8.
        match (self.cfg.transfer, root) {
            (Transfer::Decomposition, Some(r)) => Decomposition {
                tris: &tris,
                p0: &p0,
                pnow: &pnow,
                s0: &s0,
                fallback: &lin,
                root: r,
                k: self.k,
            }
            .apply(&mut self.pose.now, &mut self.decompose_scratch),
            _ => {
                // 5. Least squares: every edge of every triangle follows its triangle's
                //    linear motion; the root node (one anchor per connected component)
                //    follows k·T.
                self.least_squares(&d, &lin, root, tr);
                // 6. The lower limbs turn about their hips (limbs.rs).
                self.turn_legs(&d, root);
                // 7. The outline follows the performer's along the ring (ring.rs).
                self.follow_outline(&d);
                // 8. The body parts move as similarities (parts.rs).
                if self.cfg.part_rigidity > 0.0 && d.p0 != d.pnow {
                    rigid_parts(
                        d.tris,
                        d.s0,
                        &mut self.pose.now,
                        self.cfg.part_rigidity,
                        &mut self.part_scratch,
                    );
                }
            }
        }
        // 9. Folded triangles are unfolded (unfold.rs): towards the still's shape, and
        //    those improper in the still (a triangulation that the subject's positions
        //    do not embed) towards the performer's shape now.
        if self.cfg.unfold_rounds > 0 {
            for shape in [&s0, &pnow] {
                unfold(
                    &tris,
                    shape,
                    &mut self.pose.now,
                    self.cfg.unfold_rounds,
                    &mut self.unfold_scratch,
                );
            }
        }
    }

    /// Step 5 of [`Retargeter::update`]: the least-squares transfer into `pose.now`.
    fn least_squares(
        &mut self,
        d: &FrameData<'_>,
        lin: &[Matrix2<f64>],
        root: Option<usize>,
        tr: Vector2<f64>,
    ) {
        let FrameData {
            tris, p0, pnow, s0, ..
        } = *d;
        let n = s0.len();
        let (anchor_tris, isolated) = component_anchors(tris, pnow, n, root);
        let anchors: Vec<[usize; 3]> = anchor_tris.iter().map(|&k| tris[k]).collect();
        let weights = reference_weights(tris, p0);
        let mut closeness = Vec::new();
        let whole = self.whole_body_motion(p0, pnow, &mut closeness);
        let solver = Solver::new(
            n,
            tris,
            &weights,
            &anchors,
            &isolated,
            self.cfg.whole_body_prior,
            &closeness,
        );
        let kt = tr * self.k;
        let mut rhs = gradient_rhs(tris, lin, &weights, s0);
        self.add_anchor_rhs(d, &anchor_tris, root, kt, solver.weight, &mut rhs);
        if let Some(whole) = whole {
            self.add_prior_rhs(d, &whole, root, &solver.prior, &mut rhs);
        }
        for &v in &isolated {
            rhs[(v, 0)] = kt.x;
            rhs[(v, 1)] = kt.y;
        }
        let disp = solver.chol.as_ref().map(|c| c.solve(&rhs));
        self.push_displaced(d, lin, root, kt, disp.as_ref());
    }

    /// The whole-body prior: each vertex also follows the body's robust affine motion
    /// plus its own deviation from it (× k), with a weight (`closeness`) that falls
    /// with that deviation (docs/RETARGET.md). `None` (and `closeness` empty) when the
    /// prior is off or the motion is the identity (whose fit is the identity only up
    /// to rounding).
    fn whole_body_motion(
        &self,
        p0: &[Point],
        pnow: &[Point],
        closeness: &mut Vec<f64>,
    ) -> Option<Affine> {
        let whole = if self.cfg.whole_body_prior > 0.0 && p0 != pnow {
            Affine::fit_robust(
                p0,
                pnow,
                &[],
                self.cfg.whole_body_prior_scale_frac_size * self.performer_size,
                WHOLE_BODY_ROUNDS,
                closeness,
            )
        } else {
            None
        };
        if whole.is_none() {
            closeness.clear();
        }
        whole
    }

    /// The anchor triangles' right-hand side: each anchor follows its performer
    /// triangle's translation (the root: the root motion `kt`), × k.
    fn add_anchor_rhs(
        &self,
        d: &FrameData<'_>,
        anchor_tris: &[usize],
        root: Option<usize>,
        kt: Vector2<f64>,
        weight: f64,
        rhs: &mut DMatrix<f64>,
    ) {
        let FrameData { tris, p0, pnow, .. } = *d;
        for &k in anchor_tris {
            let shift = if Some(k) == root {
                kt
            } else {
                (centroid3(&tri_pts(pnow, &tris[k])) - centroid3(&tri_pts(p0, &tris[k]))) * self.k
            };
            if shift == Vector2::zeros() || !(shift.x.is_finite() && shift.y.is_finite()) {
                continue;
            }
            for &v in &tris[k] {
                rhs[(v, 0)] += weight / 3.0 * shift.x;
                rhs[(v, 1)] += weight / 3.0 * shift.y;
            }
        }
    }

    /// The whole-body prior's right-hand side: the body's affine motion about the root
    /// triangle plus each vertex's own deviation from it, weighted by `prior`.
    fn add_prior_rhs(
        &self,
        d: &FrameData<'_>,
        whole: &Affine,
        root: Option<usize>,
        prior: &[f64],
        rhs: &mut DMatrix<f64>,
    ) {
        let FrameData {
            tris, p0, pnow, s0, ..
        } = *d;
        let (cp, cs) = match root {
            Some(r) => (
                centroid3(&tri_pts(p0, &tris[r])),
                centroid3(&tri_pts(s0, &tris[r])),
            ),
            None => (pt(0.0, 0.0), pt(0.0, 0.0)),
        };
        let tw = (whole.apply(&cp) - cp) * self.k;
        for i in 0..s0.len() {
            let d = tw
                + (whole.a - Matrix2::identity()) * (s0[i] - cs)
                + (pnow[i] - whole.apply(&p0[i])) * self.k;
            if d.x.is_finite() && d.y.is_finite() {
                rhs[(i, 0)] += prior[i] * d.x;
                rhs[(i, 1)] += prior[i] * d.y;
            }
        }
    }

    /// Pushes each still vertex moved by its solved displacement onto `pose.now`; where
    /// the system was singular (or a displacement is not finite), by the root
    /// triangle's affine motion.
    fn push_displaced(
        &mut self,
        d: &FrameData<'_>,
        lin: &[Matrix2<f64>],
        root: Option<usize>,
        kt: Vector2<f64>,
        disp: Option<&DMatrix<f64>>,
    ) {
        let FrameData { tris, s0, .. } = *d;
        let (a, c) = root
            .map(|r| (lin[r], centroid3(&tri_pts(s0, &tris[r]))))
            .unwrap_or((Matrix2::identity(), pt(0.0, 0.0)));
        for i in 0..s0.len() {
            let d = match disp {
                Some(d) if d[(i, 0)].is_finite() && d[(i, 1)].is_finite() => {
                    Vector2::new(d[(i, 0)], d[(i, 1)])
                }
                _ => kt + (a - Matrix2::identity()) * (s0[i] - c),
            };
            let mut q = s0[i] + d;
            if !finite(&q) {
                q = s0[i];
            }
            self.pose.now.push(q);
        }
    }

    /// Step 6: the lower limbs turn about their hips (limbs.rs), relative to the motion
    /// of the body without its branches (limbs and head).
    fn turn_legs(&mut self, d: &FrameData<'_>, root: Option<usize>) {
        let FrameData {
            tris, p0, pnow, s0, ..
        } = *d;
        let n = s0.len();
        let limbs = self.cfg.lower_limb_pivot > 0.0 && self.cfg.smoothing == Smoothing::None;
        if let (true, Some(r), false) = (limbs, root, p0 == pnow) {
            branches_into(&tris, &mut self.branch_scratch, &mut self.branches);
            self.core_weight.clear();
            self.core_weight.resize(n, 1.0);
            for b in &self.branches {
                for &v in &b.verts {
                    self.core_weight[v] = 0.0;
                }
            }
            let core = Affine::fit_robust(
                &p0,
                &pnow,
                &self.core_weight,
                self.cfg.whole_body_prior_scale_frac_size * self.performer_size,
                WHOLE_BODY_ROUNDS,
                &mut self.core_closeness,
            );
            let (cp, cs) = (
                centroid3(&tri_pts(&p0, &tris[r])),
                centroid3(&tri_pts(&s0, &tris[r])),
            );
            if let Some(core) = core {
                let body = BodyMotion {
                    a: core.a,
                    t: core.t,
                    tw: (core.apply(&cp) - cp) * self.k,
                    cs,
                };
                for b in &self.branches {
                    let [ca, cb] = b.chord;
                    if 0.5 * (p0[ca].y + p0[cb].y) > cp.y {
                        place_about_hip(
                            b,
                            &p0,
                            &pnow,
                            &s0,
                            &body,
                            self.k,
                            self.cfg.lower_limb_pivot,
                            &mut self.pose.now,
                        );
                    }
                }
            }
        }
    }

    /// Step 7: the outline follows the performer's along the ring (ring.rs): born
    /// vertices from the performer's outline now, reference vertices a little towards
    /// their ring neighbours' motion.
    fn follow_outline(&mut self, d: &FrameData<'_>) {
        let FrameData {
            ids, p0, pnow, s0, ..
        } = *d;
        let ring = (self.cfg.born_vertex_blend > 0.0 || self.cfg.ring_blend > 0.0)
            && self.cfg.smoothing == Smoothing::None
            && p0 != pnow;
        if ring {
            self.is_ref.clear();
            self.is_ref
                .extend(ids.iter().map(|id| self.subject.positions.contains_key(id)));
            let frame = RingFrame::new(&self.is_ref, &p0, &pnow, &s0);
            follow_ring(
                &frame,
                self.cfg.born_vertex_blend,
                self.cfg.ring_blend,
                &mut self.pose.now,
                &mut self.ring_scratch,
            );
        }
    }

    /// Decomposes each triangle's motion (4.1), filters the parameters, recomposes.
    #[allow(clippy::too_many_arguments)]
    fn smooth(
        &mut self,
        frame: &DtmFrame,
        tri_src: &[usize],
        tris: &[[usize; 3]],
        p0: &[Point],
        pnow: &[Point],
        root: Option<usize>,
        lin: &mut [Matrix2<f64>],
        tr: &mut Vector2<f64>,
    ) {
        let p = OneEuroParams {
            min_cutoff: self.cfg.smoothing_min_cutoff_per_frame,
            beta: self.cfg.smoothing_beta,
            d_cutoff: self.cfg.smoothing_derivative_cutoff_per_frame,
        };
        let size = self.performer_size.max(1.0);
        let tx = self.t_filter[0].filter(tr.x / size, &p) * size;
        let ty = self.t_filter[1].filter(tr.y / size, &p) * size;
        *tr = Vector2::new(tx, ty);
        let c = |v: &[Point], t: &[usize; 3]| centroid3(&[v[t[0]], v[t[1]], v[t[2]]]);
        let (r0, rn) = match root {
            Some(r) => (c(p0, &tris[r]), c(pnow, &tris[r])),
            None => (pt(0.0, 0.0), pt(0.0, 0.0)),
        };
        let eps = 1e-6 * size;
        let mut seen: Vec<[u32; 3]> = Vec::with_capacity(tris.len());
        for (k, t) in tris.iter().enumerate() {
            let a = lin[k];
            let v0 = c(p0, t) - r0;
            let v1 = c(pnow, t) - rn;
            let (theta, scale) = if Some(k) != root && v0.norm() > eps && v1.norm() > eps {
                (
                    (v0.x * v1.y - v0.y * v1.x).atan2(v0.dot(&v1)),
                    v1.norm() / v0.norm(),
                )
            } else {
                let s = a.determinant().abs().sqrt();
                (
                    (a[(1, 0)] - a[(0, 1)]).atan2(a[(0, 0)] + a[(1, 1)]),
                    if s > 1e-9 { s } else { 1.0 },
                )
            };
            let local = rot(-theta) * a / scale;
            let key = frame.triangles[tri_src[k]].v;
            seen.push(key);
            let f = self.filters.entry(key).or_default();
            let prev_theta = f.theta.value();
            let theta_in = if !f.theta.is_init() {
                theta
            } else {
                prev_theta + wrap_pi(theta - prev_theta)
            };
            let th = f.theta.filter(theta_in, &p);
            let ls = f.log_scale.filter(scale.ln(), &p);
            let mut l = Matrix2::zeros();
            for (i, fl) in f.local.iter_mut().enumerate() {
                l[(i / 2, i % 2)] = fl.filter(local[(i / 2, i % 2)], &p);
            }
            let rec = rot(th) * l * ls.exp();
            if finite_m(&rec) {
                lin[k] = rec;
            }
        }
        self.filters.retain(|key, _| seen.contains(key));
    }

    /// Gives every vertex of the frame not seen before a reference position (pulled
    /// back through the nearest known triangle's motion), a still position (the same
    /// barycentric coordinates in the subject's reference triangle, snapped to the
    /// subject's contour between its neighbours) and repairs its triangles.
    fn add_born(&mut self, ids: &[u32], pnow: &[Point], tris: &[[usize; 3]]) {
        let known: Vec<bool> = ids.iter().map(|id| self.live.contains_key(id)).collect();
        let (p0s, est) = self.born_estimates(ids, pnow, &known);
        let mut arcs = self.born_arcs(ids, &known, &est);
        let mut pos: Vec<Point> = (0..ids.len())
            .map(|i| {
                if known[i] {
                    self.live[&ids[i]].s0
                } else {
                    self.curve.point(arcs[i], self.offset)
                }
            })
            .collect();
        self.repair_born(ids, &known, &p0s, tris, &mut arcs, &mut pos);
        for u in (0..ids.len()).filter(|&u| !known[u]) {
            self.live.insert(
                ids[u],
                Live {
                    p0: p0s[u],
                    s0: pos[u],
                    arc: arcs[u],
                },
            );
        }
    }

    /// Each born vertex's reference position, pulled back through the local affine
    /// motion of the nearest known vertices (a least-squares fit, robust to slivers;
    /// else the previous frame's), and its estimated still position.
    fn born_estimates(
        &self,
        ids: &[u32],
        pnow: &[Point],
        known: &[bool],
    ) -> (Vec<Point>, Vec<Point>) {
        let n = ids.len();
        let mut p0s = vec![pt(0.0, 0.0); n];
        let mut est = vec![pt(0.0, 0.0); n];
        for u in (0..n).filter(|&u| !known[u]) {
            let p = pnow[u];
            let mut near: Vec<(f64, Point, Point)> = (0..n)
                .filter(|&i| known[i])
                .map(|i| ((pnow[i] - p).norm_squared(), pnow[i], self.live[&ids[i]].p0))
                .collect();
            if near.len() < 3 {
                if let Some((_, pn, pp0, _)) = &self.prev {
                    near = pn
                        .iter()
                        .zip(pp0)
                        .map(|(a, b)| ((a - p).norm_squared(), *a, *b))
                        .collect();
                }
            }
            near.sort_by(|a, b| a.0.total_cmp(&b.0));
            near.truncate(PULL_BACK_NEIGHBOURS);
            let q = pull_back(&p, &near).unwrap_or(p);
            p0s[u] = q;
            est[u] = self.refmap.map(&q).unwrap_or_else(|| {
                let c = self.curve.centroid;
                pt(c.x + self.k * (q.x - c.x), c.y + self.k * (q.y - c.y))
            });
        }
        (p0s, est)
    }

    /// The born vertices' arcs on the subject's contour: each snapped near its
    /// estimate, in ring order between its known neighbours (the known keep theirs).
    fn born_arcs(&self, ids: &[u32], known: &[bool], est: &[Point]) -> Vec<f64> {
        let n = ids.len();
        let total = self.curve.total;
        let mut arcs: Vec<f64> = (0..n)
            .map(|i| {
                if known[i] {
                    self.live[&ids[i]].arc
                } else {
                    0.0
                }
            })
            .collect();
        let first_known = (0..n).find(|&i| known[i]);
        match first_known {
            None => {
                for u in 0..n {
                    arcs[u] = self.curve.nearest(&est[u]).0;
                }
            }
            Some(f) => {
                let mut i = f;
                loop {
                    // Run of unknown vertices after known vertex i.
                    let mut run = Vec::new();
                    let mut j = (i + 1) % n;
                    while !known[j] {
                        run.push(j);
                        j = (j + 1) % n;
                    }
                    if !run.is_empty() {
                        let lo = arcs[i];
                        let mut hi = lo + self.curve.wrap(arcs[j] - lo);
                        if hi <= lo {
                            hi = lo + total;
                        }
                        let gap = (0.25f64).min((hi - lo) / (2.0 * (run.len() + 1) as f64));
                        let mut cur = lo;
                        for (r, &u) in run.iter().enumerate() {
                            let left = run.len() - r;
                            let (a, b) = (cur + gap, hi - gap * left as f64);
                            let s = if b > a {
                                self.curve.nearest_in(&est[u], a, b, self.offset)
                            } else {
                                0.5 * (cur + hi)
                            };
                            arcs[u] = self.curve.wrap(s);
                            cur = s;
                        }
                    }
                    i = j;
                    if i == f {
                        break;
                    }
                }
            }
        }
        arcs
    }

    /// The triangles of the born vertices repaired by sliding those vertices along the
    /// contour (unwrapped arcs along the ring), when any is flipped or degenerate.
    fn repair_born(
        &self,
        ids: &[u32],
        known: &[bool],
        p0s: &[Point],
        tris: &[[usize; 3]],
        arcs: &mut [f64],
        pos: &mut [Point],
    ) {
        let n = ids.len();
        let a0 = arcs[0];
        let mut un: Vec<f64> = arcs.iter().map(|&a| a0 + self.curve.wrap(a - a0)).collect();
        if un.windows(2).all(|w| w[0] <= w[1]) && self.cfg.repair_rounds > 0 {
            let movable: Vec<bool> = known.iter().map(|k| !k).collect();
            let k2 = self.k * self.k;
            let expected: Vec<f64> = tris
                .iter()
                .map(|t| {
                    let r = |i: usize| {
                        if known[i] {
                            self.live[&ids[i]].p0
                        } else {
                            p0s[i]
                        }
                    };
                    k2 * cross(&r(t[0]), &r(t[1]), &r(t[2]))
                })
                .collect();
            let rep = Repair {
                curve: &self.curve,
                offset: self.offset,
                tris,
                expected: &expected,
                min_ratio: self.cfg.min_area_ratio,
            };
            let touches = |t: &[usize; 3]| t.iter().any(|&v| !known[v]);
            let before: Vec<usize> = rep
                .bad(&pos)
                .into_iter()
                .filter(|&t| touches(&tris[t]))
                .collect();
            if !before.is_empty() {
                rep.run(&mut un, pos, &movable, self.cfg.repair_rounds);
                for i in 0..n {
                    arcs[i] = self.curve.wrap(un[i]);
                }
            }
        }
    }
}

#[cfg(test)]
impl Retargeter {
    /// Tests: the rigid parts' limbs searched by their plain reference (every candidate
    /// scored in full, in the search's own order).
    pub(crate) fn search_limbs_plainly(&mut self) {
        if let Some(m) = &mut self.part_model {
            m.plain_search = true;
        }
    }
}
