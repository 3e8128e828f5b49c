//! Critical point detection (paper 2.2, after Zhu & Chirlian).
//!
//! 1. The centroid of the contour polygon, and the polar curves ρ(i), θ(i) around it
//!    (θ unwrapped: it is handled through its increments, which are periodic).
//! 2. Light Gaussian smoothing along the contour (σ = `smoothing_sigma_px`), then the
//!    local maxima and minima of ρ and θ — the zero crossings of their derivatives —
//!    are the pseudo critical points. A plateau yields its middle point.
//! 3. The critical value of a candidate is the area of the triangle it forms with its
//!    two neighbours among the remaining candidates; the smallest is removed and its
//!    neighbours recomputed (Visvalingam–Whyatt, a lazy min-heap: O(n log n)) until
//!    the smallest exceeds the threshold `critical_value_frac_area × area`.

use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;

use super::{Candidate, CriticalPoints, DtmConfig};
use crate::contour::Contour;
use crate::geom::{cross, pt, Point};

/// Reusable buffers of [`critical_points_into`].
#[derive(Debug, Default, Clone)]
pub struct CriticalScratch {
    rho: Vec<f64>,
    dtheta: Vec<f64>,
    tmp: Vec<f64>,
    kernel: Vec<f64>,
    diff: Vec<f64>,
    flag: Vec<bool>,
    pts: Vec<Point>,
    thr: Vec<f64>,
    dec: Decimator,
    ring: Vec<usize>,
    insert: Vec<usize>,
    stack: Vec<(usize, usize)>,
    merged: Vec<(Candidate, bool)>,
}

/// Critical point detection on an ordered closed contour (see the module docs).
///
/// Never panics: an empty contour gives no points; contours of fewer than three
/// points keep all of them.
pub fn critical_points(contour: &Contour, cfg: &DtmConfig) -> CriticalPoints {
    let mut scratch = CriticalScratch::default();
    let mut out = CriticalPoints::default();
    critical_points_into(contour, cfg, &mut scratch, &mut out);
    out
}

/// [`critical_points`] writing into `out` and reusing `scratch` (no allocation once
/// the buffers have grown).
pub fn critical_points_into(
    contour: &Contour,
    cfg: &DtmConfig,
    s: &mut CriticalScratch,
    out: &mut CriticalPoints,
) {
    out.pseudo.clear();
    out.critical.clear();
    let n = contour.len();
    let area = contour.area();
    out.threshold = cfg.critical_value_frac_area * area;
    if n == 0 {
        return;
    }
    let at = |i: usize| pt(contour[i][0] as f64, contour[i][1] as f64);
    if n < 4 {
        for i in 0..n {
            out.pseudo.push(Candidate {
                contour_index: i,
                pos: at(i),
                critical_value: 0.0,
            });
            out.critical.push(i);
        }
        return;
    }

    polar_decomposition(contour, s);
    pseudo_critical(contour, cfg, s, out);
    decimate(cfg, s, out);
    refine(contour, cfg, s, out);
    final_critical_values(out);
    // Step 5: positions on the silhouette's outer edge.
    if cfg.boundary_offset_px != 0.0 {
        for c in out.pseudo.iter_mut() {
            c.pos = contour.boundary_point(c.contour_index, cfg.boundary_offset_px);
        }
    }
}

/// Step 1: ρ(i) and the periodic θ(i+1) − θ(i) around the centroid, into `s`.
fn polar_decomposition(contour: &Contour, s: &mut CriticalScratch) {
    let n = contour.len();
    let g = contour.centroid();
    s.rho.clear();
    s.dtheta.clear();
    let mut prev_angle = (contour[0][1] as f64 - g.y).atan2(contour[0][0] as f64 - g.x);
    for i in 0..n {
        let (dx, dy) = (contour[i][0] as f64 - g.x, contour[i][1] as f64 - g.y);
        s.rho.push((dx * dx + dy * dy).sqrt());
        let j = (i + 1) % n;
        let next_angle = (contour[j][1] as f64 - g.y).atan2(contour[j][0] as f64 - g.x);
        let mut d = next_angle - prev_angle;
        if d > std::f64::consts::PI {
            d -= 2.0 * std::f64::consts::PI;
        } else if d < -std::f64::consts::PI {
            d += 2.0 * std::f64::consts::PI;
        }
        s.dtheta.push(d); // θ(i+1) − θ(i), periodic even though θ is unwrapped
        prev_angle = next_angle;
    }
}

/// Step 2: ρ and θ smoothed; their extrema are the pseudo critical points (three
/// evenly spaced points for a shape without enough of them, a disc).
fn pseudo_critical(
    contour: &Contour,
    cfg: &DtmConfig,
    s: &mut CriticalScratch,
    out: &mut CriticalPoints,
) {
    let n = contour.len();
    let at = |i: usize| pt(contour[i][0] as f64, contour[i][1] as f64);
    build_kernel(cfg.smoothing_sigma_px, n, &mut s.kernel);
    smooth_circular(&mut s.rho, &s.kernel, &mut s.tmp);
    smooth_circular(&mut s.dtheta, &s.kernel, &mut s.tmp);
    s.flag.clear();
    s.flag.resize(n, false);
    s.diff.clear();
    for i in 0..n {
        s.diff.push(s.rho[(i + 1) % n] - s.rho[i]);
    }
    mark_extrema(&s.diff, 1e-9, &mut s.flag);
    mark_extrema(&s.dtheta, 1e-12, &mut s.flag);
    if s.flag.iter().filter(|&&f| f).count() < 3 {
        // A shape without enough extrema (a disc): add evenly spaced points.
        for k in 0..3 {
            s.flag[k * n / 3] = true;
        }
    }
    for i in 0..n {
        if s.flag[i] {
            out.pseudo.push(Candidate {
                contour_index: i,
                pos: at(i),
                critical_value: 0.0,
            });
        }
    }
}

/// Step 3: decimation by critical value; the survivors are critical.
fn decimate(cfg: &DtmConfig, s: &mut CriticalScratch, out: &mut CriticalPoints) {
    s.pts.clear();
    s.pts.extend(out.pseudo.iter().map(|c| c.pos));
    s.thr.clear();
    s.thr.resize(s.pts.len(), out.threshold.max(1e-12));
    s.dec.concave.clear();
    s.dec.concave.resize(s.pts.len(), cfg.max_concave_px);
    s.dec.run(&s.pts, &s.thr, cfg.max_vertices.max(3));
    for (k, c) in out.pseudo.iter_mut().enumerate() {
        c.critical_value = s.dec.value[k];
        if s.dec.alive[k] {
            out.critical.push(k);
        }
    }
}

/// Step 4: a span of the contour between two consecutive critical points whose
/// farthest point forms a triangle above the threshold with them gets that point as a
/// critical point too (ρ/θ extrema miss the corners of smooth or radially monotone
/// features, e.g. a bent elbow or the top of the head).
fn refine(contour: &Contour, cfg: &DtmConfig, s: &mut CriticalScratch, out: &mut CriticalPoints) {
    let at = |i: usize| pt(contour[i][0] as f64, contour[i][1] as f64);
    s.ring.clear();
    s.ring
        .extend(out.critical.iter().map(|&k| out.pseudo[k].contour_index));
    refine_spans(
        contour,
        &s.ring,
        out.threshold.max(1e-12),
        cfg.max_concave_px,
        cfg.max_vertices.max(3),
        &mut s.insert,
        &mut s.stack,
    );
    if !s.insert.is_empty() {
        s.insert.sort_unstable();
        s.insert.dedup();
        s.merged.clear();
        let mut j = 0;
        for c in out.pseudo.iter().copied() {
            while j < s.insert.len() && s.insert[j] < c.contour_index {
                s.merged.push((
                    Candidate {
                        contour_index: s.insert[j],
                        pos: at(s.insert[j]),
                        critical_value: 0.0,
                    },
                    true,
                ));
                j += 1;
            }
            let crit = j < s.insert.len() && s.insert[j] == c.contour_index;
            if crit {
                j += 1;
            }
            s.merged.push((c, crit));
        }
        while j < s.insert.len() {
            s.merged.push((
                Candidate {
                    contour_index: s.insert[j],
                    pos: at(s.insert[j]),
                    critical_value: 0.0,
                },
                true,
            ));
            j += 1;
        }
        // Survivors of the decimation stay critical.
        let mut k = 0;
        for (c, crit) in s.merged.iter_mut() {
            while k < out.critical.len()
                && out.pseudo[out.critical[k]].contour_index < c.contour_index
            {
                k += 1;
            }
            if k < out.critical.len()
                && out.pseudo[out.critical[k]].contour_index == c.contour_index
            {
                *crit = true;
            }
        }
        out.pseudo.clear();
        out.critical.clear();
        for (i, (c, crit)) in s.merged.iter().enumerate() {
            out.pseudo.push(*c);
            if *crit {
                out.critical.push(i);
            }
        }
    }
}

/// The final critical values: each critical point's triangle with its neighbouring
/// critical points.
fn final_critical_values(out: &mut CriticalPoints) {
    let m = out.critical.len();
    if m >= 3 {
        for j in 0..m {
            let a = out.pseudo[out.critical[(j + m - 1) % m]].pos;
            let b = out.pseudo[out.critical[j]].pos;
            let c = out.pseudo[out.critical[(j + 1) % m]].pos;
            out.pseudo[out.critical[j]].critical_value = 0.5 * cross(&a, &b, &c).abs();
        }
    }
}

/// For each span between consecutive contour indices of `ring` (sorted, cyclic), the
/// farthest contour point from the chord is added to `insert` while its triangle with
/// the span's ends exceeds `thr`, or the chord passes more than `max_concave_px`
/// outside the contour (recursively), up to `max_total` points in all.
pub(crate) fn refine_spans(
    contour: &Contour,
    ring: &[usize],
    thr: f64,
    max_concave_px: f64,
    max_total: usize,
    insert: &mut Vec<usize>,
    stack: &mut Vec<(usize, usize)>,
) {
    insert.clear();
    stack.clear();
    let n = contour.len();
    let m = ring.len();
    if n < 4 || m < 2 {
        return;
    }
    let at = |i: usize| pt(contour[i][0] as f64, contour[i][1] as f64);
    for j in 0..m {
        stack.push((ring[j], ring[(j + 1) % m]));
    }
    while let Some((a, b)) = stack.pop() {
        if m + insert.len() >= max_total {
            break;
        }
        let len = (b + n - a) % n;
        if len < 2 {
            continue;
        }
        let (pa, pb) = (at(a), at(b));
        let chord = (pb - pa).norm();
        let mut best = (0.0, NONE_IDX);
        for k in 1..len {
            let i = (a + k) % n;
            let c = cross(&pa, &at(i), &pb);
            // Score > 1: the triangle exceeds the threshold, or the chord cuts more than
            // `max_concave_px` into the background (the contour dips inside it).
            let mut sc = 0.5 * c.abs() / thr;
            if c < 0.0 && chord > 0.0 && max_concave_px > 0.0 {
                sc = sc.max(-c / chord / max_concave_px);
            }
            if sc > best.0 {
                best = (sc, i);
            }
        }
        if best.0 > 1.0 && best.1 != NONE_IDX {
            insert.push(best.1);
            stack.push((a, best.1));
            stack.push((best.1, b));
        }
    }
}

const NONE_IDX: usize = usize::MAX;

/// Normalised Gaussian kernel of σ (radius ⌈3σ⌉, at most half the contour).
fn build_kernel(sigma: f64, n: usize, k: &mut Vec<f64>) {
    k.clear();
    if !(sigma > 0.0) || !sigma.is_finite() {
        k.push(1.0);
        return;
    }
    let r = ((3.0 * sigma).ceil() as usize)
        .min((n.saturating_sub(1)) / 2)
        .max(0);
    let mut sum = 0.0;
    for j in 0..=2 * r {
        let x = j as f64 - r as f64;
        let w = (-0.5 * x * x / (sigma * sigma)).exp();
        k.push(w);
        sum += w;
    }
    for w in k.iter_mut() {
        *w /= sum;
    }
}

/// Circular convolution of `v` with the odd-length kernel `k`, in place.
fn smooth_circular(v: &mut [f64], k: &[f64], tmp: &mut Vec<f64>) {
    let n = v.len();
    if k.len() <= 1 || n == 0 {
        return;
    }
    let r = k.len() / 2;
    // Padded copy: tmp[j] = v[(j − r) mod n], so the inner loop needs no modulo.
    tmp.clear();
    tmp.extend((0..n + 2 * r).map(|j| v[(j + n * (r / n + 1) - r) % n]));
    for (i, out) in v.iter_mut().enumerate() {
        *out = tmp[i..i + k.len()].iter().zip(k).map(|(a, w)| a * w).sum();
    }
}

/// `d[i]` is the increment from point `i` to point `i + 1` (cyclic). Marks the
/// points where the increment changes sign (local extrema); on a plateau between two
/// increments of opposite signs, its middle point.
fn mark_extrema(d: &[f64], eps: f64, flag: &mut [bool]) {
    let n = d.len();
    let sign = |x: f64| {
        if x > eps {
            1i8
        } else if x < -eps {
            -1
        } else {
            0
        }
    };
    let Some(first) = (0..n).find(|&i| sign(d[i]) != 0) else {
        return;
    };
    let mut ia = first;
    let mut sa = sign(d[ia]);
    // Walk once around, starting after `first`, ending back at it.
    for step in 1..=n {
        let ib = (first + step) % n;
        let sb = sign(d[ib]);
        if sb == 0 {
            continue;
        }
        if sb != sa {
            // Points ia+1 ..= ib (cyclic) are between the two increments.
            let gap = (ib + n - ia) % n; // ≥ 1
            let gap = if gap == 0 { n } else { gap };
            let mid = (ia + 1 + (gap - 1) / 2) % n;
            flag[mid] = true;
        }
        ia = ib;
        sa = sb;
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Key(f64);
impl Eq for Key {}
impl PartialOrd for Key {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Key {
    fn cmp(&self, o: &Self) -> Ordering {
        self.0.total_cmp(&o.0)
    }
}

/// Visvalingam–Whyatt decimation of a closed ring of points with per-point
/// thresholds: repeatedly removes the point whose triangle area with its two
/// remaining neighbours, divided by its threshold, is smallest, while that ratio is
/// ≤ 1 (or more than `max_keep` points remain); never below three points.
#[derive(Debug, Default, Clone)]
pub(crate) struct Decimator {
    /// Per point: true if it survived.
    pub alive: Vec<bool>,
    /// Per point: its critical value (at removal, or final for survivors).
    pub value: Vec<f64>,
    prev: Vec<usize>,
    next: Vec<usize>,
    version: Vec<u32>,
    heap: BinaryHeap<Reverse<(Key, usize, u32)>>,
    /// Per point: concavity limit in pixels (see `score_of`); empty = no limit.
    pub concave: Vec<f64>,
    /// Per point: its contour index. When set (with the contour passed to `run` /
    /// `resume`), removing a point costs the worst deviation from the new chord over
    /// the whole contour span between its neighbours, the measure `refine_spans` adds
    /// points by: a point is then only removed when the refinement would not put it
    /// (or one like it) back.
    pub span: Vec<usize>,
    /// The contour the span cost reads (copied in by `set_contour`).
    contour: Contour,
}

impl Decimator {
    /// Removal score of point `i` (≤ 1: removable): its triangle over its threshold,
    /// or, at a concave vertex with a limit in `concave`, its depth below the chord of
    /// its neighbours over that limit.
    fn score_of(&self, pts: &[Point], i: usize, thr: f64, a: f64) -> f64 {
        if let Some(c) = self.contour_span(i) {
            return self.span_score(c, i, thr);
        }
        let mut sc = score(a, thr);
        if let Some(&lim) = self.concave.get(i) {
            if lim > 0.0 && sc.is_finite() {
                let (p, q) = (&pts[self.prev[i]], &pts[self.next[i]]);
                let c = cross(p, &pts[i], q);
                let l = (q - p).norm();
                if c < 0.0 && l > 0.0 {
                    sc = sc.max(-c / l / lim);
                }
            }
        }
        sc
    }

    /// The contour for the span cost of point `i`, when that cost is in use.
    fn contour_span(&self, i: usize) -> Option<&Contour> {
        (self.span.len() > i && !self.contour.is_empty()).then_some(&self.contour)
    }

    /// Span cost of removing `i`: over the contour points strictly between its two
    /// neighbours, the largest of (triangle with the neighbours) / `thr` and (depth
    /// inside the chord at a concavity) / its concavity limit.
    fn span_score(&self, contour: &Contour, i: usize, thr: f64) -> f64 {
        let lim = self.concave.get(i).copied().unwrap_or(0.0);
        if thr <= 0.0 {
            return f64::INFINITY;
        }
        let n = contour.len();
        let (a, b) = (self.span[self.prev[i]] % n, self.span[self.next[i]] % n);
        let at = |k: usize| pt(contour[k][0] as f64, contour[k][1] as f64);
        let (pa, pb) = (at(a), at(b));
        let chord = (pb - pa).norm();
        let len = (b + n - a) % n;
        let mut best = 0.0f64;
        for k in 1..len {
            let c = cross(&pa, &at((a + k) % n), &pb);
            let mut sc = 0.5 * c.abs() / thr;
            if c < 0.0 && chord > 0.0 && lim > 0.0 {
                sc = sc.max(-c / chord / lim);
            }
            best = best.max(sc);
        }
        best
    }

    fn area(&self, pts: &[Point], i: usize) -> f64 {
        0.5 * cross(&pts[self.prev[i]], &pts[i], &pts[self.next[i]]).abs()
    }

    /// Sets (or, with an empty slice, clears) the contour of the span cost.
    pub fn set_contour(&mut self, contour: &Contour) {
        self.contour.copy_from(contour);
    }

    pub fn run(&mut self, pts: &[Point], thr: &[f64], max_keep: usize) {
        let n = pts.len();
        self.alive.clear();
        self.alive.resize(n, true);
        self.value.clear();
        self.value.resize(n, 0.0);
        self.prev.clear();
        self.next.clear();
        self.version.clear();
        self.version.resize(n, 0);
        self.heap.clear();
        if n < 3 {
            return;
        }
        for i in 0..n {
            self.prev.push((i + n - 1) % n);
            self.next.push((i + 1) % n);
        }
        for i in 0..n {
            let a = self.area(pts, i);
            self.value[i] = a;
            self.heap
                .push(Reverse((Key(self.score_of(pts, i, thr[i], a)), i, 0)));
        }
        self.decimate(pts, thr, max_keep);
    }

    /// Continues the decimation of the surviving points with new thresholds.
    pub fn resume(&mut self, pts: &[Point], thr: &[f64], max_keep: usize) {
        let n = pts.len();
        if n < 3 || self.alive.len() != n {
            return;
        }
        self.heap.clear();
        for i in 0..n {
            if self.alive[i] {
                let a = self.area(pts, i);
                self.value[i] = a;
                self.version[i] = self.version[i].wrapping_add(1);
                self.heap.push(Reverse((
                    Key(self.score_of(pts, i, thr[i], a)),
                    i,
                    self.version[i],
                )));
            }
        }
        self.decimate(pts, thr, max_keep);
    }

    fn decimate(&mut self, pts: &[Point], thr: &[f64], max_keep: usize) {
        let mut remaining = self.alive.iter().filter(|&&a| a).count();
        while remaining > 3 {
            let Some(Reverse((Key(sc), i, ver))) = self.heap.pop() else {
                break;
            };
            if !self.alive[i] || ver != self.version[i] {
                continue;
            }
            if sc > 1.0 && remaining <= max_keep {
                self.heap.push(Reverse((Key(sc), i, ver)));
                break;
            }
            self.alive[i] = false;
            remaining -= 1;
            let (p, q) = (self.prev[i], self.next[i]);
            self.next[p] = q;
            self.prev[q] = p;
            for j in [p, q] {
                let a = self.area(pts, j);
                self.value[j] = a;
                self.version[j] = self.version[j].wrapping_add(1);
                self.heap.push(Reverse((
                    Key(self.score_of(pts, j, thr[j], a)),
                    j,
                    self.version[j],
                )));
            }
        }
    }
}

/// Decimation score: area over threshold; a zero threshold means "never remove".
fn score(a: f64, thr: f64) -> f64 {
    if thr > 0.0 {
        a / thr
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(sigma: f64, frac: f64) -> DtmConfig {
        DtmConfig {
            smoothing_sigma_px: sigma,
            critical_value_frac_area: frac,
            boundary_offset_px: 0.0,
            ..DtmConfig::default()
        }
    }

    /// The boundary of an axis-aligned rectangle of pixels, clockwise on screen from
    /// the top-left corner.
    fn rect_contour(x0: i32, y0: i32, x1: i32, y1: i32) -> Contour {
        let mut c = Vec::new();
        for x in x0..x1 {
            c.push([x, y0]);
        }
        for y in y0..y1 {
            c.push([x1, y]);
        }
        for x in (x0 + 1..=x1).rev() {
            c.push([x, y1]);
        }
        for y in (y0 + 1..=y1).rev() {
            c.push([x0, y]);
        }
        Contour::from(c)
    }

    /// Golden test, checked by hand.
    ///
    /// Contour: the boundary of the 9×5 pixel rectangle x∈[0,8], y∈[0,4], 24 points,
    /// clockwise on screen from (0,0): top row (0,0)…(7,0) = indices 0..7, right
    /// column (8,0)…(8,3) = 8..11, bottom row (8,4)…(1,4) = 12..19, left column
    /// (0,4)…(0,1) = 20..23.
    ///
    /// Centroid of the polygon through the pixel centres: (4, 2).
    ///
    /// No smoothing (σ = 0). ρ(i) = |p_i − (4,2)|: along the top row ρ² = (x−4)² + 4
    /// falls from 20 at x=0 to 4 at x=4 and rises to 20 at x=8: minimum at (4,0)
    /// (index 4), maxima at the corners. Along the right column ρ² = 16 + (y−2)²:
    /// minimum at (8,2) (index 10). Bottom: minimum at (4,4) (index 16); left:
    /// minimum at (0,2) (index 22). Maxima at the four corners: indices 0, 8, 12, 20.
    /// θ(i) increases monotonically (the rectangle is star-shaped around its centre)
    /// so it adds no extrema. Pseudo critical points, in contour order:
    /// 0 (0,0), 4 (4,0), 8 (8,0), 10 (8,2), 12 (8,4), 16 (4,4), 20 (0,4), 22 (0,2).
    ///
    /// Initial critical values (triangle with the neighbouring candidates): every
    /// edge midpoint lies on the line through its two neighbouring corners: 0. Every
    /// corner: e.g. (0,0) with (0,2) and (4,0): ½·2·4 = 4; (8,0) with (4,0),(8,2): 4;
    /// likewise 4 for the other two. Contour area estimate: polygon 8·4 = 32 plus
    /// half the 24 boundary pixels, plus 1: 45. With `critical_value_frac_area` =
    /// 0.05 the threshold is 2.25: the four midpoints (value 0) are removed; a corner
    /// then has the triangle with its two neighbouring corners, e.g. (0,0),(8,0),(0,4)
    /// → ½·8·4 = 16 > 2.25: the four corners survive with critical value 16.
    #[test]
    fn golden_rectangle() {
        let c = rect_contour(0, 0, 8, 4);
        assert_eq!(c.len(), 24);
        let cp = critical_points(&c, &cfg(0.0, 0.05));
        let idx: Vec<usize> = cp.pseudo.iter().map(|p| p.contour_index).collect();
        assert_eq!(idx, vec![0, 4, 8, 10, 12, 16, 20, 22]);
        assert!((cp.threshold - 2.25).abs() < 1e-12);
        let crit: Vec<usize> = cp
            .critical
            .iter()
            .map(|&k| cp.pseudo[k].contour_index)
            .collect();
        assert_eq!(crit, vec![0, 8, 12, 20]);
        for &k in &cp.critical {
            assert!((cp.pseudo[k].critical_value - 16.0).abs() < 1e-9);
        }
        for k in [1, 3, 5, 7] {
            assert!(cp.pseudo[k].critical_value.abs() < 1e-9);
        }
    }

    #[test]
    fn tiny_and_degenerate_contours_do_not_panic() {
        let c = DtmConfig::default();
        assert!(critical_points(&Contour::new(), &c).pseudo.is_empty());
        assert_eq!(
            critical_points(&Contour::from(vec![[3, 3]]), &c)
                .critical
                .len(),
            1
        );
        assert_eq!(
            critical_points(&Contour::from(vec![[3, 3], [4, 3]]), &c)
                .critical
                .len(),
            2
        );
        // A one-pixel line traced out and back, and a repeated point.
        let line = Contour::from(
            (0..10)
                .map(|x| [x, 0])
                .chain((1..9).rev().map(|x| [x, 0]))
                .collect::<Vec<_>>(),
        );
        let cp = critical_points(&line, &c);
        assert!(cp.critical.len() >= 3);
        let same = Contour::from(vec![[5, 5]; 12]);
        let cp = critical_points(&same, &c);
        assert!(cp.critical.len() >= 3);
    }

    #[test]
    fn decimation_keeps_max_and_three() {
        let c = rect_contour(0, 0, 40, 30);
        let mut k = cfg(1.0, 1e-6);
        k.max_vertices = 5;
        let cp = critical_points(&c, &k);
        assert!(cp.critical.len() <= 5 && cp.critical.len() >= 3);
    }

    #[test]
    fn plateau_extremum_is_its_middle() {
        let d = [1.0, 0.0, 0.0, -1.0, -1.0, 1.0];
        let mut f = [false; 6];
        mark_extrema(&d, 1e-9, &mut f);
        // Increments +,0,0,−: points 1,2,3 form the plateau top → middle 2. Then −→+ at 5.
        assert_eq!(f, [false, false, true, false, false, true]);
    }
}
