//! Correspondence: the performer's reference DTM carried over onto the subject's
//! silhouette by an order-preserving alignment of the two contours (see the module
//! docs of [`crate::retarget`]).

use std::collections::{BTreeMap, HashMap};

use nalgebra::Vector2;

use super::contour::Curve;
use super::{RetargetConfig, RetargetError, SizeMeasure, SubjectDtm};
use crate::dtm::DtmFrame;
use crate::geom::{cross, Point};
use crate::segment::Silhouette;

/// Builds the subject's DTM from the performer's reference DTM.
///
/// `reference` is the performer's reference DTM (its vertices lie on the contour of
/// `performer`, the silhouette it was built from); `subject` is the subject's
/// silhouette in the still (e.g. its alpha through [`Silhouette::from_mask`]). The
/// subject should stand in a similar pose; its proportions, size and position may
/// differ.
///
/// Returns the still position of every reference vertex and the reference triangles
/// (see [`SubjectDtm`]). Problems that do not prevent a result — shapes too different,
/// triangles that stay flipped or degenerate after the repair — are listed in
/// [`SubjectDtm::warnings`].
///
/// # Errors
/// [`RetargetError::EmptyDtm`], [`RetargetError::MissingVertex`],
/// [`RetargetError::NonFinite`], [`RetargetError::DegenerateSilhouette`].
pub fn correspond(
    reference: &DtmFrame,
    performer: &Silhouette,
    subject: &Silhouette,
    cfg: &RetargetConfig,
) -> Result<SubjectDtm, RetargetError> {
    Ok(correspond_full(reference, performer, subject, cfg)?.dtm)
}

/// The result of [`correspond`] plus what the retargeter needs later.
pub(crate) struct Correspondence {
    pub dtm: SubjectDtm,
    pub subject: Curve,
    pub performer_size: f64,
}

/// Checks a silhouette and builds its curve.
pub(crate) fn curve_of(s: &Silhouette, which: &'static str) -> Result<Curve, RetargetError> {
    let bad = |reason: String| RetargetError::DegenerateSilhouette { which, reason };
    if s.contour.len() < 4 {
        return Err(bad(format!(
            "its contour has {} pixel(s), at least 4 are needed",
            s.contour.len()
        )));
    }
    let c = Curve::new(&s.contour).ok_or_else(|| bad("its contour is thinner than 2 px".into()))?;
    if !(c.area >= 1.0) {
        return Err(bad(format!("it encloses no area ({} px²)", c.area)));
    }
    Ok(c)
}

/// The size used for the ratio `k`.
pub(crate) fn size_of(c: &Curve, s: &Silhouette, m: SizeMeasure) -> f64 {
    match m {
        SizeMeasure::Height => c.height,
        SizeMeasure::SqrtArea => {
            let a = if s.area > 0 { s.area as f64 } else { c.area };
            a.sqrt().max(1.0)
        }
        SizeMeasure::BelowShoulders => below_shoulders(s).unwrap_or(c.height),
        SizeMeasure::HeightHeadChecked => c.height,
    }
}

/// The two sizes (performer, subject) for the ratio `k`. Under
/// [`SizeMeasure::HeightHeadChecked`], when one silhouette's part above its shoulder
/// line is less than [`HEAD_LOST_FRAC`] of the other's (relative to their heights),
/// it has lost its head and both are measured below the shoulders.
pub(crate) fn sizes_of(
    (pc, ps): (&Curve, &Silhouette),
    (sc, ss): (&Curve, &Silhouette),
    m: SizeMeasure,
) -> (f64, f64) {
    let plain = (size_of(pc, ps, m), size_of(sc, ss, m));
    if m != SizeMeasure::HeightHeadChecked {
        return plain;
    }
    let head_frac = |c: &Curve, s: &Silhouette| {
        shoulder_row(s).map(|y| f64::from(y.saturating_sub(s.bbox[1])) / c.height.max(1.0))
    };
    let (Some(hp), Some(hs)) = (head_frac(pc, ps), head_frac(sc, ss)) else {
        return plain;
    };
    if hp < HEAD_LOST_FRAC * hs || hs < HEAD_LOST_FRAC * hp {
        if let (Some(a), Some(b)) = (below_shoulders(ps), below_shoulders(ss)) {
            return (a, b);
        }
    }
    plain
}

/// A silhouette whose part above the shoulders is under this fraction of the other's
/// has lost its head.
const HEAD_LOST_FRAC: f64 = 0.5;

/// The height from the shoulder line to the silhouette's bottom.
fn below_shoulders(s: &Silhouette) -> Option<f64> {
    shoulder_row(s).map(|y| (f64::from(s.bbox[3]) - f64::from(y) + 1.0).max(1.0))
}

/// The shoulder line is the first row whose run is this fraction of the silhouette's
/// height: wider than a head with its hair (0.12–0.19 of a body's height), narrower
/// than the shoulders with the upper arms (0.24–0.30).
const SHOULDER_FRAC_HEIGHT: f64 = 0.21;

/// The silhouette's shoulder line: scanning down from its top, the first row where the
/// run of the mask nearest the body's centre line is at least [`SHOULDER_FRAC_HEIGHT`]
/// of its height. A head the background model lost leaves the top at the shoulders,
/// and the line is found there all the same. `None` without a mask, or for a
/// silhouette cut by the picture's bottom edge (no whole body to measure).
pub(crate) fn shoulder_row(s: &Silhouette) -> Option<u32> {
    let m = &s.mask;
    let [x0, y0, x1, y1] = s.bbox;
    if m.width() == 0 || x1 >= m.width() || y1 + 1 >= m.height() || y1 <= y0 {
        return None;
    }
    let (mut sx, mut n) = (0u64, 0u64);
    for y in y0..=y1 {
        for x in x0..=x1 {
            if m.get_pixel(x, y).0[0] != 0 {
                (sx, n) = (sx + u64::from(x), n + 1);
            }
        }
    }
    let cx = (sx / n.max(1)) as u32;
    let min_run = SHOULDER_FRAC_HEIGHT * f64::from(y1 - y0 + 1);
    (y0..y0 + (y1 - y0) / 2).find(|&y| f64::from(run_width_near(m, y, cx, x0, x1)) >= min_run)
}

/// The width of the run of mask pixels in row `y` nearest to column `cx`, within
/// `[x0, x1]` (0 when the row is empty).
fn run_width_near(m: &image::GrayImage, y: u32, cx: u32, x0: u32, x1: u32) -> u32 {
    let on = |x: u32| m.get_pixel(x, y).0[0] != 0;
    let Some(seed) = (0..=(x1 - x0)).find_map(|d| {
        [cx.checked_sub(d), cx.checked_add(d)]
            .into_iter()
            .flatten()
            .find(|&x| (x0..=x1).contains(&x) && on(x))
    }) else {
        return 0;
    };
    let left = (x0..seed).rev().take_while(|&x| on(x)).count() as u32;
    let right = (seed + 1..=x1).take_while(|&x| on(x)).count() as u32;
    left + 1 + right
}

/// Half-window of the local refinement of each vertex, in samples.
const REFINE_SAMPLES: f64 = 4.0;

/// Weight of the tangent term in the local refinement, relative to the alignment.
const REFINE_TANGENT: f64 = 0.25;

/// Per-sample shape features: normalised position and unit tangent.
struct Features {
    q: Vec<Vector2<f64>>,
    t: Vec<Vector2<f64>>,
    /// Arc length between samples.
    step: f64,
}

fn features(c: &Curve, n: usize, h: f64) -> Features {
    let step = c.total / n as f64;
    let mut q = Vec::with_capacity(n);
    let mut t = Vec::with_capacity(n);
    for k in 0..n {
        let s = k as f64 * step;
        q.push((c.at(s) - c.centroid) / c.height);
        t.push(c.tangent(s, h));
    }
    Features { q, t, step }
}

/// The alignment cost of two samples: squared position mismatch (body heights²) plus
/// the tangent term.
fn cost(
    qa: &Vector2<f64>,
    ta: &Vector2<f64>,
    qb: &Vector2<f64>,
    tb: &Vector2<f64>,
    wt: f64,
) -> f64 {
    (qa - qb).norm_squared() + wt * 0.5 * (1.0 - ta.dot(tb))
}

/// Index of the sample where the ray straight up from the centroid leaves the shape
/// (the farthest sample within ±10° of "up"; else the one nearest to "up").
fn up_index(f: &Features) -> usize {
    let mut best = (f64::NEG_INFINITY, 0usize);
    let mut fallback = (f64::INFINITY, 0usize);
    for (k, q) in f.q.iter().enumerate() {
        let l = q.norm();
        if l <= 1e-12 {
            continue;
        }
        let ang = (q.x).atan2(-q.y).abs(); // 0 = straight up
        if ang < 10f64.to_radians() && l > best.0 {
            best = (l, k);
        }
        if ang < fallback.0 {
            fallback = (ang, k);
        }
    }
    if best.0.is_finite() {
        best.1
    } else {
        fallback.1
    }
}

/// Band-limited cyclic DTW over a precomputed `n × n` cost matrix (row = performer
/// sample, column = subject sample), the subject shifted by `o`.
struct Dtw<'a> {
    cost: &'a [f32],
    n: usize,
    band: usize,
    /// The smallest cost, or 0 when none is negative ([`Dtw::run_below`]'s bound).
    least: f64,
}

impl Dtw<'_> {
    fn c(&self, i: usize, j: usize, o: usize) -> f64 {
        self.cost[i * self.n + (j + o) % self.n] as f64
    }

    fn range(&self, i: usize) -> (usize, usize) {
        (i.saturating_sub(self.band), (i + self.band).min(self.n - 1))
    }

    /// Total cost of the best path from (0, 0) to (n−1, n−1). With `keep_all`, `table`
    /// holds the whole accumulated table (row-major, `2·band + 1` columns, column
    /// `j − i + band`); otherwise two rolling rows.
    fn run(&self, o: usize, table: &mut Vec<f64>, keep_all: bool) -> f64 {
        self.run_below(o, table, keep_all, f64::INFINITY)
    }

    /// [`Dtw::run`], or ∞ once a row shows that the total cannot come below `limit`:
    /// every path crosses every row, and what the rows after add is at least their
    /// count times the smallest cost (a margin far beyond rounding on top).
    fn run_below(&self, o: usize, table: &mut Vec<f64>, keep_all: bool, limit: f64) -> f64 {
        let (n, b, least) = (self.n, self.band, self.least);
        let w = 2 * b + 1;
        let rows = if keep_all { n } else { 2 };
        table.clear();
        table.resize(rows * w, f64::INFINITY);
        for i in 0..n {
            let r = if keep_all { i } else { i % 2 };
            let pr = if keep_all {
                i.wrapping_sub(1)
            } else {
                (i + 1) % 2
            };
            let (lo, hi) = self.range(i);
            for col in 0..w {
                table[r * w + col] = f64::INFINITY;
            }
            for j in lo..=hi {
                let col = j + b - i;
                let c = self.c(i, j, o);
                let mut best = if i == 0 && j == 0 { 0.0 } else { f64::INFINITY };
                if j > lo {
                    best = best.min(table[r * w + col - 1]);
                }
                if i > 0 {
                    // (i−1, j): column j − (i−1) + b = col + 1; (i−1, j−1): col.
                    if col + 1 < w {
                        best = best.min(table[pr * w + col + 1]);
                    }
                    if j > 0 {
                        best = best.min(table[pr * w + col]);
                    }
                }
                table[r * w + col] = best + c;
            }
            if limit.is_finite() {
                let row_min = (lo..=hi).fold(f64::INFINITY, |m, j| m.min(table[r * w + j + b - i]));
                let slack = (n - 1 - i) as f64 * least - 1e-9 * (1.0 + limit.abs());
                if row_min + slack > limit {
                    return f64::INFINITY;
                }
            }
        }
        let r = if keep_all { n - 1 } else { (n - 1) % 2 };
        table[r * w + b]
    }

    /// The best path for offset `o`, from (0, 0) to (n−1, n−1).
    fn path(&self, o: usize) -> Vec<(usize, usize)> {
        let (n, b) = (self.n, self.band);
        let w = 2 * b + 1;
        let mut t = Vec::new();
        self.run(o, &mut t, true);
        let at = |i: usize, j: usize| -> f64 {
            if j + b < i || j > i + b {
                f64::INFINITY
            } else {
                t[i * w + j + b - i]
            }
        };
        let (mut i, mut j) = (n - 1, n - 1);
        let mut path = vec![(i, j)];
        while i > 0 || j > 0 {
            let mut best = (f64::INFINITY, i, j);
            if i > 0 && j > 0 {
                best = (at(i - 1, j - 1), i - 1, j - 1);
            }
            if i > 0 && at(i - 1, j) < best.0 {
                best = (at(i - 1, j), i - 1, j);
            }
            if j > 0 && at(i, j - 1) < best.0 {
                best = (at(i, j - 1), i, j - 1);
            }
            if !best.0.is_finite() {
                // Cannot happen inside the band; step diagonally towards the origin.
                best = (0.0, i.saturating_sub(1), j.saturating_sub(1));
            }
            i = best.1;
            j = best.2;
            path.push((i, j));
        }
        path.reverse();
        path
    }
}

/// The monotone map from performer arc length to subject arc length given by the
/// alignment.
struct ArcMap {
    /// Mean matched (relative) subject sample of each performer sample, `n + 1`
    /// entries (the last = `n + jmean[0]`, closing the loop).
    jmean: Vec<f64>,
    offset: usize,
    step_p: f64,
    step_s: f64,
    n: usize,
}

impl ArcMap {
    fn new(path: &[(usize, usize)], n: usize, offset: usize, step_p: f64, step_s: f64) -> Self {
        let mut sum = vec![0.0; n];
        let mut cnt = vec![0usize; n];
        for &(i, j) in path {
            sum[i] += j as f64;
            cnt[i] += 1;
        }
        let mut jmean: Vec<f64> = (0..n)
            .map(|i| {
                if cnt[i] > 0 {
                    sum[i] / cnt[i] as f64
                } else {
                    i as f64
                }
            })
            .collect();
        for i in 1..n {
            if jmean[i] < jmean[i - 1] {
                jmean[i] = jmean[i - 1];
            }
        }
        jmean.push(n as f64 + jmean[0]);
        Self {
            jmean,
            offset,
            step_p,
            step_s,
            n,
        }
    }

    /// Subject arc length (unwrapped, may exceed the perimeter) for a performer arc
    /// length in `[0, perimeter)`.
    fn map(&self, s_p: f64) -> f64 {
        let u = (s_p / self.step_p).clamp(0.0, self.n as f64);
        let i0 = (u.floor() as usize).min(self.n - 1);
        let f = u - i0 as f64;
        let jr = self.jmean[i0] * (1.0 - f) + self.jmean[i0 + 1] * f;
        (jr + self.offset as f64) * self.step_s
    }
}

/// Median of a list (0 for an empty one).
fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_unstable_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// The full correspondence.
pub(crate) fn correspond_full(
    reference: &DtmFrame,
    performer: &Silhouette,
    subject: &Silhouette,
    cfg: &RetargetConfig,
) -> Result<Correspondence, RetargetError> {
    let tris = reference_triangles(reference)?;
    let pc = curve_of(performer, "performer")?;
    let sc = curve_of(subject, "subject")?;
    let (size_p, size_s) = sizes_of((&pc, performer), (&sc, subject), cfg.size_measure);
    let k = size_s / size_p;
    let al = align(&pc, &sc, cfg);
    let boundary_offset = boundary_offset_of(reference, &pc);
    let mut out_arcs = vertex_arcs(reference, &pc, &sc, &al, boundary_offset);
    let mut pos: Vec<Point> = out_arcs
        .iter()
        .map(|&a| sc.point(a, boundary_offset))
        .collect();

    // Flipped / degenerate triangles: slide vertices along the contour.
    let expected: Vec<f64> = tris
        .iter()
        .map(|t| {
            let p = t.map(|i| reference.vertices[i].pos);
            k * k * cross(&p[0], &p[1], &p[2])
        })
        .collect();
    let movable = vec![true; reference.vertices.len()];
    let rep = Repair {
        curve: &sc,
        offset: boundary_offset,
        tris: &tris,
        expected: &expected,
        min_ratio: cfg.min_area_ratio,
    };
    let bad = rep.run(&mut out_arcs, &mut pos, &movable, cfg.repair_rounds);

    let warnings = warnings_of(reference, (performer, subject), cfg, &al, &bad, k);
    let mut dtm = SubjectDtm {
        positions: BTreeMap::new(),
        triangles: reference.triangles.iter().map(|t| t.v).collect(),
        warnings,
        contour_arc: BTreeMap::new(),
        size_ratio: k,
        shape_distance: al.shape_distance,
        boundary_offset_px: boundary_offset,
        bad_triangles: bad,
    };
    for (i, v) in reference.vertices.iter().enumerate() {
        dtm.positions.insert(v.id, pos[i]);
        dtm.contour_arc.insert(v.id, sc.wrap(out_arcs[i]));
    }
    Ok(Correspondence {
        dtm,
        subject: sc,
        performer_size: size_p,
    })
}

/// The reference DTM's triangles as vertex indices; an error for an empty DTM, a
/// non-finite vertex or a triangle naming a missing vertex.
fn reference_triangles(reference: &DtmFrame) -> Result<Vec<[usize; 3]>, RetargetError> {
    let m = reference.vertices.len();
    if m < 3 || reference.triangles.is_empty() {
        return Err(RetargetError::EmptyDtm {
            vertices: m,
            triangles: reference.triangles.len(),
        });
    }
    let mut index: HashMap<u32, usize> = HashMap::with_capacity(m);
    for (i, v) in reference.vertices.iter().enumerate() {
        if !(v.pos.x.is_finite() && v.pos.y.is_finite()) {
            return Err(RetargetError::NonFinite(v.id));
        }
        index.insert(v.id, i);
    }
    let mut tris: Vec<[usize; 3]> = Vec::with_capacity(reference.triangles.len());
    for t in &reference.triangles {
        let mut k = [0usize; 3];
        for (slot, id) in k.iter_mut().zip(t.v) {
            *slot = *index.get(&id).ok_or(RetargetError::MissingVertex(id))?;
        }
        tris.push(k);
    }
    Ok(tris)
}

/// The two contours aligned: the performer's arc → the subject's, how far apart the
/// aligned, normalised contours are, and the scales the refinement needs.
struct Alignment {
    amap: ArcMap,
    shape_distance: f64,
    /// The subject's sample spacing along its contour, pixels.
    step_s: f64,
    /// Half-windows of the tangent estimates (performer, subject), pixels.
    hp: f64,
    hs: f64,
    /// Weight of the tangent term.
    wt: f64,
}

/// The order-preserving alignment of the two contours: cyclic DTW in a band, the
/// cyclic start searched around two anchors.
fn align(pc: &Curve, sc: &Curve, cfg: &RetargetConfig) -> Alignment {
    let n = cfg
        .samples
        .clamp(32, 2048)
        .min(pc.len().max(sc.len()).max(32) * 2);
    let hp = (cfg.tangent_window_frac_height * pc.height).max(1.0);
    let hs = (cfg.tangent_window_frac_height * sc.height).max(1.0);
    let fp = features(pc, n, hp);
    let fs = features(sc, n, hs);
    let wt = cfg.tangent_equiv_frac_height * cfg.tangent_equiv_frac_height;
    let mut cost_m = vec![0f32; n * n];
    for i in 0..n {
        for j in 0..n {
            cost_m[i * n + j] = cost(&fp.q[i], &fp.t[i], &fs.q[j], &fs.t[j], wt) as f32;
        }
    }
    let band = ((cfg.band_frac * n as f64).round() as usize).clamp(1, n - 1);
    let dtw = Dtw {
        cost: &cost_m,
        n,
        band,
        least: cost_m.iter().fold(0f64, |m, &c| m.min(f64::from(c))),
    };
    let search = (cfg.start_search_frac * n as f64).round() as i64;
    let anchor_b = (up_index(&fs) + n - up_index(&fp)) % n;
    let mut offsets: Vec<usize> = Vec::new();
    for a in [0usize, anchor_b] {
        for d in -search..=search {
            offsets.push((a as i64 + d).rem_euclid(n as i64) as usize);
        }
    }
    offsets.sort_unstable();
    offsets.dedup();
    // The least total, the smallest offset among equals; tried nearest the anchors
    // first, so that a good total soon cuts the others short.
    let from_anchor = |o: usize| {
        let cyc = |a: usize| (o + n - a) % n;
        [0, anchor_b]
            .map(|a| cyc(a).min(n - cyc(a)))
            .into_iter()
            .min()
    };
    let mut order: Vec<usize> = offsets.clone();
    order.sort_by_key(|&o| (from_anchor(o), o));
    let mut best = (f64::INFINITY, usize::MAX);
    let mut rows = Vec::new();
    for &o in &order {
        let c = dtw.run_below(o, &mut rows, false, best.0);
        if c < best.0 || (c == best.0 && o < best.1) {
            best = (c, o);
        }
    }
    let offset = if best.1 == usize::MAX { 0 } else { best.1 };
    let path = dtw.path(offset);
    let shape_distance = path
        .iter()
        .map(|&(i, j)| (fp.q[i] - fs.q[(j + offset) % n]).norm())
        .sum::<f64>()
        / path.len().max(1) as f64;
    Alignment {
        amap: ArcMap::new(&path, n, offset, fp.step, fs.step),
        shape_distance,
        step_s: fs.step,
        hp,
        hs,
        wt,
    }
}

/// The median outward offset of the performer's vertices from its contour pixels,
/// within ±2 px.
fn boundary_offset_of(reference: &DtmFrame, pc: &Curve) -> f64 {
    let mut offs: Vec<f64> = reference
        .vertices
        .iter()
        .map(|v| {
            let i = pc.nearest_pixel(&v.pos);
            (v.pos - pc.pts[i]).dot(&pc.normals[i])
        })
        .filter(|o| o.is_finite())
        .collect();
    median(&mut offs).clamp(-2.0, 2.0)
}

/// Each vertex's arc on the subject's contour: its performer arc carried by the
/// alignment, refined locally, then made strictly increasing along the ring
/// (cyclically, from vertex 0).
fn vertex_arcs(
    reference: &DtmFrame,
    pc: &Curve,
    sc: &Curve,
    al: &Alignment,
    boundary_offset: f64,
) -> Vec<f64> {
    let m = reference.vertices.len();
    let mut dp_arcs = Vec::with_capacity(m);
    let mut arcs = Vec::with_capacity(m);
    for v in &reference.vertices {
        let mut bi = (f64::INFINITY, 0usize);
        for (i, (p, nrm)) in pc.pts.iter().zip(&pc.normals).enumerate() {
            let d = (p + nrm * boundary_offset - v.pos).norm_squared();
            if d < bi.0 {
                bi = (d, i);
            }
        }
        let sp = pc.cum[bi.1];
        let qv = (pc.pts[bi.1] - pc.centroid) / pc.height;
        let tv = pc.tangent(sp, al.hp);
        let guess = al.amap.map(sp);
        dp_arcs.push(guess);
        // Local refinement within a few sample spacings.
        let w = REFINE_SAMPLES * al.step_s;
        let steps = ((2.0 * w / 0.25).ceil() as usize).clamp(4, 4096);
        let mut br = (f64::INFINITY, guess);
        for s in 0..=steps {
            let a = guess - w + 2.0 * w * s as f64 / steps as f64;
            let q = (sc.at(a) - sc.centroid) / sc.height;
            let c = cost(&qv, &tv, &q, &sc.tangent(a, al.hs), REFINE_TANGENT * al.wt)
                + 1e-9 * (a - guess).abs();
            if c < br.0 {
                br = (c, a);
            }
        }
        arcs.push(br.1);
    }
    let total = sc.total;
    let gap = (0.25f64).min(total / (4.0 * m as f64));
    let a0 = sc.wrap(arcs[0]);
    let unwrap = |a: f64| a0 + sc.wrap(a - a0);
    let mut out_arcs = vec![a0; m];
    for i in 1..m {
        let mut a = unwrap(arcs[i]);
        if a <= out_arcs[i - 1] + gap * 0.5 || a >= a0 + total - gap * 0.5 {
            a = unwrap(dp_arcs[i]);
        }
        if a <= out_arcs[i - 1] + gap * 0.5 || a >= a0 + total - gap * 0.5 {
            a = out_arcs[i - 1] + gap;
        }
        out_arcs[i] = a;
    }
    out_arcs
}

/// The correspondence's warnings: shapes too different, triangles left bad, an extreme
/// size ratio `k`, a silhouette touching its image's border.
fn warnings_of(
    reference: &DtmFrame,
    (performer, subject): (&Silhouette, &Silhouette),
    cfg: &RetargetConfig,
    al: &Alignment,
    bad: &[usize],
    k: f64,
) -> Vec<String> {
    let mut warnings = Vec::new();
    if al.shape_distance > cfg.max_shape_distance_frac_height {
        warnings.push(format!(
            "correspondence: the subject's outline differs from the performer's by {:.3} body heights on average \
             (limit retarget.max_shape_distance_frac_height = {:.3}); the two poses may be too different",
            al.shape_distance, cfg.max_shape_distance_frac_height
        ));
    }
    if !bad.is_empty() {
        let list: Vec<String> = bad
            .iter()
            .take(8)
            .map(|&t| format!("{:?}", reference.triangles[t].v))
            .collect();
        warnings.push(format!(
            "correspondence: {} of {} subject triangle(s) stay flipped or degenerate after repair (vertex ids {}{}); \
             the shapes are too different there",
            bad.len(),
            reference.triangles.len(),
            list.join(", "),
            if bad.len() > 8 { ", …" } else { "" }
        ));
    }
    if !(0.1..=10.0).contains(&k) {
        warnings.push(format!(
            "correspondence: extreme size ratio subject/performer = {k:.3}"
        ));
    }
    for (which, s) in [("performer", performer), ("subject", subject)] {
        let (w, h) = s.mask.dimensions();
        if w > 0
            && h > 0
            && (s.bbox[0] == 0 || s.bbox[1] == 0 || s.bbox[2] + 1 >= w || s.bbox[3] + 1 >= h)
        {
            warnings.push(format!(
                "correspondence: the {which} silhouette touches its image's border (cut off?)"
            ));
        }
    }
    warnings
}

/// Repair of flipped / degenerate triangles whose vertices lie on a contour, in ring
/// order: each vertex of a bad triangle may slide along the contour strictly between
/// its ring neighbours, to the place that maximises the smallest area ratio of its
/// triangles.
pub(crate) struct Repair<'a> {
    pub curve: &'a Curve,
    pub offset: f64,
    /// Triangles, indices into the ring.
    pub tris: &'a [[usize; 3]],
    /// Expected [`cross`] of each triangle (k² × the performer's).
    pub expected: &'a [f64],
    pub min_ratio: f64,
}

impl Repair<'_> {
    fn score(&self, t: usize, pos: &[Point]) -> f64 {
        let [a, b, c] = self.tris[t];
        let x = cross(&pos[a], &pos[b], &pos[c]);
        let e = self.expected.get(t).copied().unwrap_or(0.0);
        if e > 1e-12 && e.is_finite() {
            x / e
        } else if x > 0.0 {
            f64::MAX
        } else {
            -1.0
        }
    }

    /// Flipped, or degenerate: area ratio below `min_ratio` and thinner than a pixel
    /// (a triangle that is nearly flat in the performer's DTM too may stay so).
    fn is_bad(&self, t: usize, pos: &[Point]) -> bool {
        let [a, b, c] = self.tris[t];
        let x = cross(&pos[a], &pos[b], &pos[c]);
        if !(x > 0.0) {
            return true;
        }
        if self.score(t, pos) >= self.min_ratio {
            return false;
        }
        let longest = (pos[a] - pos[b])
            .norm()
            .max((pos[b] - pos[c]).norm())
            .max((pos[c] - pos[a]).norm());
        x / longest.max(1e-12) < 1.0
    }

    /// The bad triangles (indices).
    pub fn bad(&self, pos: &[Point]) -> Vec<usize> {
        (0..self.tris.len())
            .filter(|&t| self.is_bad(t, pos))
            .collect()
    }

    /// Repairs in place (`arcs` unwrapped and increasing along the ring, `pos` their
    /// points); returns the triangles that stay bad.
    ///
    /// Each bad triangle in turn gets the smallest move of one of its movable vertices
    /// (along the contour strictly between the vertex's ring neighbours, and up to
    /// half a pixel outwards or 1.5 px inwards off it) that makes all of that vertex's triangles good; when there is
    /// none, the move that most improves the worst area ratio around it.
    pub fn run(
        &self,
        arcs: &mut [f64],
        pos: &mut [Point],
        movable: &[bool],
        rounds: u32,
    ) -> Vec<usize> {
        let m = arcs.len();
        if m < 3 || pos.len() != m {
            return self.bad(pos);
        }
        let mut incident: Vec<Vec<usize>> = vec![Vec::new(); m];
        for (k, t) in self.tris.iter().enumerate() {
            for &v in t {
                if v < m && !incident[v].contains(&k) {
                    incident[v].push(k);
                }
            }
        }
        let total = self.curve.total;
        const CANDIDATES: usize = 48;
        const NUDGES: [f64; 7] = [0.0, -0.25, 0.25, -0.5, 0.5, -1.0, -1.5];
        for _ in 0..rounds {
            let bad = self.bad(pos);
            if bad.is_empty() {
                return bad;
            }
            let mut changed = false;
            for t in bad {
                if !self.is_bad(t, pos) {
                    continue;
                }
                // (displacement, vertex, arc, point) of the nearest full fix, and
                // (gain, vertex, arc, point) of the best improvement.
                let mut fix: Option<(f64, usize, f64, Point)> = None;
                let mut gain: Option<(f64, usize, f64, Point)> = None;
                for v in self.tris[t] {
                    if v >= m || !movable.get(v).copied().unwrap_or(false) {
                        continue;
                    }
                    let lo = if v == 0 {
                        arcs[m - 1] - total
                    } else {
                        arcs[v - 1]
                    };
                    let hi = if v + 1 == m {
                        arcs[0] + total
                    } else {
                        arcs[v + 1]
                    };
                    let span = hi - lo;
                    if !(span > 0.0) {
                        continue;
                    }
                    let margin = (0.5f64).min(span / 4.0);
                    let worst = |pos: &[Point]| {
                        incident[v]
                            .iter()
                            .map(|&k| self.score(k, pos))
                            .fold(f64::INFINITY, f64::min)
                    };
                    let (old_a, old_p) = (arcs[v], pos[v]);
                    let cur = worst(pos);
                    for c in 0..=CANDIDATES + 1 {
                        let a = if c > CANDIDATES {
                            old_a
                        } else {
                            lo + margin + (span - 2.0 * margin) * c as f64 / CANDIDATES as f64
                        };
                        for nudge in NUDGES {
                            let p = self.curve.point(a, self.offset + nudge);
                            pos[v] = p;
                            let d = (p - old_p).norm();
                            if incident[v].iter().all(|&k| !self.is_bad(k, pos))
                                && fix.is_none_or(|f| d < f.0)
                            {
                                fix = Some((d, v, a, p));
                            }
                            let g = worst(pos) - cur;
                            if g > 1e-9 && gain.is_none_or(|b| g > b.0) {
                                gain = Some((g, v, a, p));
                            }
                        }
                    }
                    pos[v] = old_p;
                }
                if let Some((_, v, a, p)) = fix.or(gain) {
                    arcs[v] = a;
                    pos[v] = p;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        self.bad(pos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The bounded DTW gives the full total whenever that is below its limit, and
        /// gives up (∞) only when it is not — costs a hair below zero included.
        #[test]
        fn the_bounded_dtw_gives_up_only_when_it_cannot_win(
            n in 2usize..24, band_frac in 0.05f64..1.0, o in 0usize..24,
            // From integers: proptest's f32 sampler can fail its own assertion on a
            // range whose low end is this small.
            costs in proptest::collection::vec(
                (0u32..40_000_001).prop_map(|k| k as f32 * 1e-7 - 1e-7),
                24 * 24,
            ),
            limit_frac in 0.0f64..1.5,
        ) {
            let cost: Vec<f32> = costs[..n * n].to_vec();
            let band = ((band_frac * n as f64).round() as usize).clamp(1, n - 1);
            let least = cost.iter().fold(0f64, |m, &c| m.min(f64::from(c)));
            let dtw = Dtw { cost: &cost, n, band, least };
            let mut rows = Vec::new();
            let full = dtw.run(o % n, &mut rows, false);
            let limit = full * limit_frac;
            let bounded = dtw.run_below(o % n, &mut rows, false, limit);
            if full < limit {
                prop_assert_eq!(bounded, full);
            } else {
                prop_assert!(bounded == full || bounded == f64::INFINITY);
            }
            prop_assert_eq!(dtw.run_below(o % n, &mut rows, false, f64::INFINITY), full);
        }
    }
}
