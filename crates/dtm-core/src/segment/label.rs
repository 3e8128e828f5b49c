//! Run-length connected-component labelling on [`BitMask`]s: the largest 8-connected
//! component, and hole filling (background not 4-connected to the outside).
//!
//! Runs are extracted from the packed words with bit tricks (run starts are
//! `w & !(w << 1)`, run ends `w & !(w >> 1)`), then the runs of consecutive rows are
//! merged with a two-pointer sweep into a union-find whose roots are always the
//! smallest run index, so a single forward pass flattens it. Cost is proportional to
//! the number of words plus the number of runs, not to the number of pixels.

use super::cleanup::BitMask;

/// A horizontal run of pixels `[x0, x1)` in row `y`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Run {
    /// Row.
    pub y: u32,
    /// First pixel.
    pub x0: u32,
    /// One past the last pixel.
    pub x1: u32,
}

impl Run {
    /// Number of pixels.
    #[inline]
    pub fn len(&self) -> u32 {
        self.x1 - self.x0
    }

    /// Always false (runs are never empty).
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.x1 == self.x0
    }
}

/// Bits `lo..hi` (0 ≤ lo ≤ hi ≤ 64) of a word.
#[inline]
fn bit_range(lo: u32, hi: u32) -> u64 {
    let upper = if hi >= 64 { !0u64 } else { (1u64 << hi) - 1 };
    let lower = if lo >= 64 { !0u64 } else { (1u64 << lo) - 1 };
    upper & !lower
}

/// Appends the runs of row `row` (or of its complement when `invert`) that lie in
/// `[x0, x1)`.
pub fn extract_runs(row: &[u64], y: u32, invert: bool, x0: u32, x1: u32, out: &mut Vec<Run>) {
    if x0 >= x1 {
        return;
    }
    let inv = if invert { !0u64 } else { 0 };
    let wi0 = (x0 / 64) as usize;
    let wi1 = ((x1 - 1) / 64) as usize;
    let word = |i: usize| -> u64 {
        if i < wi0 || i > wi1 || i >= row.len() {
            return 0;
        }
        let base = i as u32 * 64;
        let lo = x0.max(base) - base;
        let hi = x1.min(base + 64) - base;
        (row[i] ^ inv) & bit_range(lo, hi)
    };
    let mut pending: Option<u32> = None;
    let mut prev = 0u64;
    let mut cur = word(wi0);
    for i in wi0..=wi1 {
        let next = word(i + 1);
        let mut starts = cur & !((cur << 1) | (prev >> 63));
        let mut ends = cur & !((cur >> 1) | (next << 63));
        let base = i as u32 * 64;
        loop {
            match pending {
                None => {
                    if starts == 0 {
                        break;
                    }
                    pending = Some(base + starts.trailing_zeros());
                    starts &= starts - 1;
                }
                Some(s) => {
                    if ends == 0 {
                        break;
                    }
                    let e = base + ends.trailing_zeros();
                    ends &= ends - 1;
                    out.push(Run {
                        y,
                        x0: s,
                        x1: e + 1,
                    });
                    pending = None;
                }
            }
        }
        prev = cur;
        cur = next;
    }
}

/// Reusable run-length labeller.
#[derive(Clone, Debug, Default)]
pub struct Labeler {
    /// The runs, row by row, left to right.
    pub runs: Vec<Run>,
    /// `runs[row_start[k]..row_start[k + 1]]` are the runs of the `k`-th labelled row.
    row_start: Vec<u32>,
    /// Union-find parents (after [`Labeler::label`]: the root of each run).
    pub parent: Vec<u32>,
    /// Per root: number of pixels.
    pub area: Vec<u32>,
}

#[inline]
fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let g = parent[parent[i as usize] as usize];
        parent[i as usize] = g;
        i = g;
    }
    i
}

#[inline]
fn union(parent: &mut [u32], a: u32, b: u32) {
    let ra = find(parent, a);
    let rb = find(parent, b);
    if ra < rb {
        parent[rb as usize] = ra;
    } else if rb < ra {
        parent[ra as usize] = rb;
    }
}

impl Labeler {
    /// Labels the set pixels (or the clear ones when `invert`) of `m` inside the box
    /// `[x0, x1) × [y0, y1)`, 8-connected when `conn8`, else 4-connected. Afterwards
    /// `parent[i]` is the root of run `i` and `area[root]` its component's size.
    #[allow(clippy::too_many_arguments)]
    pub fn label(
        &mut self,
        m: &BitMask,
        x0: u32,
        x1: u32,
        y0: u32,
        y1: u32,
        invert: bool,
        conn8: bool,
    ) {
        self.runs.clear();
        self.row_start.clear();
        let x1 = x1.min(m.width());
        let y1 = y1.min(m.height());
        for y in y0..y1.max(y0) {
            self.row_start.push(self.runs.len() as u32);
            extract_runs(m.row(y), y, invert, x0, x1, &mut self.runs);
        }
        self.row_start.push(self.runs.len() as u32);
        let n = self.runs.len();
        self.parent.clear();
        self.parent.extend(0..n as u32);
        let slack = u32::from(conn8);
        for k in 1..self.row_start.len().saturating_sub(1) {
            let (pa, pb, pe) = (
                self.row_start[k - 1],
                self.row_start[k],
                self.row_start[k + 1],
            );
            let (mut i, mut j) = (pa, pb);
            while i < pb && j < pe {
                let a = self.runs[i as usize];
                let b = self.runs[j as usize];
                if a.x0 < b.x1 + slack && b.x0 < a.x1 + slack {
                    union(&mut self.parent, i, j);
                }
                if a.x1 < b.x1 {
                    i += 1;
                } else {
                    j += 1;
                }
            }
        }
        // Roots are the smallest index of their set: one forward pass flattens.
        for i in 0..n {
            let p = self.parent[i] as usize;
            self.parent[i] = self.parent[p];
        }
        self.area.clear();
        self.area.resize(n, 0);
        for (r, &p) in self.runs.iter().zip(&self.parent) {
            self.area[p as usize] += r.len();
        }
    }

    /// The root of the largest component (the first in raster order on ties) and its
    /// area, or `None` when there are no runs.
    pub fn largest(&self) -> Option<(u32, u32)> {
        let mut best: Option<(u32, u32)> = None;
        for (i, &a) in self.area.iter().enumerate() {
            if a > 0 && best.is_none_or(|(_, ba)| a > ba) {
                best = Some((i as u32, a));
            }
        }
        best
    }
}

/// Sets the pixels of a run in a packed row.
#[inline]
pub fn fill_run(row: &mut [u64], x0: u32, x1: u32) {
    for (i, m) in run_words(x0, x1) {
        row[i] |= m;
    }
}

/// Clears the pixels of a run in a packed row.
#[inline]
pub fn clear_run(row: &mut [u64], x0: u32, x1: u32) {
    for (i, m) in run_words(x0, x1) {
        row[i] &= !m;
    }
}

/// The set pixels of a packed row in `[x0, x1)`.
#[inline]
pub fn count_run(row: &[u64], x0: u32, x1: u32) -> u32 {
    run_words(x0, x1)
        .map(|(i, m)| (row[i] & m).count_ones())
        .sum()
}

/// The words a run `[x0, x1)` covers, each with the run's bits in it.
#[inline]
fn run_words(x0: u32, x1: u32) -> impl Iterator<Item = (usize, u64)> {
    let words = if x0 < x1 {
        x0 / 64..(x1 - 1) / 64 + 1
    } else {
        0..0
    };
    words.map(move |i| {
        let base = i * 64;
        let (lo, hi) = (x0.max(base) - base, x1.min(base + 64) - base);
        (i as usize, bit_range(lo, hi))
    })
}

/// Sets `255` in a row-major byte mask `width` pixels wide over each of `runs`.
pub fn paint_runs<'a>(gray: &mut [u8], width: usize, runs: impl IntoIterator<Item = &'a Run>) {
    for r in runs {
        let s = r.y as usize * width;
        gray[s + r.x0 as usize..s + r.x1 as usize].fill(255);
    }
}

/// Result of [`largest_filled`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    /// Pixels in the filled region.
    pub area: u32,
    /// Inclusive bounding box `[x0, y0, x1, y1]`.
    pub bbox: [u32; 4],
    /// Topmost, then leftmost pixel.
    pub start: [u32; 2],
    /// The component's centroid (before its holes are filled), pixels.
    pub centroid: [f64; 2],
    /// The component's root label in the scratch's labelling ([`near_fragments`]).
    pub root: u32,
}

/// Scratch for [`largest_filled`].
#[derive(Clone, Debug, Default)]
pub struct FillScratch {
    comp: Labeler,
    holes: Labeler,
    outside: Vec<bool>,
    /// The runs of the filled region (the component's runs, then the holes' runs).
    pub filled_runs: Vec<Run>,
    stats: Vec<CompStats>,
    /// Per row, the chosen component's runs `[first, end)` in `comp.runs` order
    /// ([`near_fragments`]).
    rows: Vec<(u32, u32)>,
}

impl FillScratch {
    /// The largest component's area in the last [`chosen_filled`] call (0 when none).
    pub fn largest_area(&self) -> u32 {
        self.stats.iter().map(|c| c.area).max().unwrap_or(0)
    }
}

/// A component this many times the followed silhouette's area, covering its last
/// box, continues it wherever its centroid is (the followed one was a fragment).
pub const GROWN_FACTOR: u32 = 3;

/// Which component [`chosen_filled`] takes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Choice {
    /// The largest.
    Largest,
    /// The one whose centroid is nearest to this point (pixels), at any distance.
    Nearest([f64; 2]),
    /// The one that continues a track: among the components of at least the minimum
    /// area whose centroid is within `max_jump` pixels of `centre` or of `last`, or
    /// whose bounding box covers at least half of `bbox` with [`GROWN_FACTOR`] times
    /// `area` or more, the one whose bounding box overlaps `bbox` most, else the
    /// nearest to `centre`; none otherwise.
    Continue {
        /// Where the tracked silhouette's centroid is expected, pixels.
        centre: [f64; 2],
        /// Where it was last seen, pixels (the expectation extrapolates a velocity,
        /// which a limb joining or leaving the silhouette makes a jump).
        last: [f64; 2],
        /// The tracked silhouette's last inclusive bounding box `[x0, y0, x1, y1]`
        /// (`None`: match by the centroid only).
        bbox: Option<[u32; 4]>,
        /// How far a centroid may be from `centre`, pixels.
        max_jump: f64,
        /// The tracked silhouette's last area, pixels.
        area: u32,
    },
}

/// A component's size, centroid and bounding box.
#[derive(Clone, Copy, Debug, Default)]
struct CompStats {
    area: u32,
    sx: f64,
    sy: f64,
    bbox: [u32; 4],
}

fn overlap(a: &[u32; 4], b: &[u32; 4]) -> u64 {
    let w = (a[2].min(b[2]) + 1).saturating_sub(a[0].max(b[0]));
    let h = (a[3].min(b[3]) + 1).saturating_sub(a[1].max(b[1]));
    u64::from(w) * u64::from(h)
}

/// Per component root: area, coordinate sums and bounding box.
fn component_stats(l: &Labeler, out: &mut Vec<CompStats>) {
    out.clear();
    out.resize(l.runs.len(), CompStats::default());
    for (r, &p) in l.runs.iter().zip(&l.parent) {
        let c = &mut out[p as usize];
        let n = r.len();
        if c.area == 0 {
            c.bbox = [r.x0, r.y, r.x1 - 1, r.y];
        }
        c.area += n;
        c.sx += f64::from(n) * (f64::from(r.x0) + f64::from(r.x1 - 1)) * 0.5;
        c.sy += f64::from(n) * f64::from(r.y);
        c.bbox = [
            c.bbox[0].min(r.x0),
            c.bbox[1].min(r.y),
            c.bbox[2].max(r.x1 - 1),
            c.bbox[3].max(r.y),
        ];
    }
}

/// The root chosen by `choice` among the labelled components.
fn choose(l: &Labeler, stats: &[CompStats], min_area: u32, choice: Choice) -> Option<u32> {
    let dist = |c: &CompStats, q: [f64; 2]| {
        let a = f64::from(c.area);
        ((c.sx / a - q[0]).powi(2) + (c.sy / a - q[1]).powi(2)).sqrt()
    };
    let candidates = || {
        stats
            .iter()
            .enumerate()
            .filter(move |(_, c)| c.area > 0 && c.area >= min_area)
    };
    match choice {
        Choice::Largest => l.largest().map(|(r, _)| r),
        Choice::Nearest(q) => candidates()
            .min_by(|a, b| dist(a.1, q).total_cmp(&dist(b.1, q)))
            .map(|(i, _)| i as u32),
        Choice::Continue {
            centre,
            last,
            bbox,
            max_jump,
            area,
        } => {
            // Near the prediction or the last place (a limb joining or leaving the
            // silhouette moves its centroid at once, and the velocity extrapolates that
            // jump), or covering most of the last box while several times its area:
            // the followed silhouette was a fragment of a person and is now whole.
            // (Two people of like size merging move the centroid by half their
            // distance and must pass the prediction test.)
            let covers = move |c: &CompStats| {
                bbox.is_some_and(|b| 2 * overlap(&c.bbox, &b) >= overlap(&b, &b))
                    && u64::from(c.area) >= u64::from(GROWN_FACTOR) * u64::from(area)
            };
            let near = || {
                candidates().filter(move |(_, c)| {
                    dist(c, centre) <= max_jump || dist(c, last) <= max_jump || covers(c)
                })
            };
            let best = near()
                .map(|(i, c)| (i, bbox.map_or(0, |b| overlap(&c.bbox, &b))))
                .filter(|&(_, o)| o > 0)
                .max_by_key(|&(_, o)| o);
            match best {
                Some((i, _)) => Some(i as u32),
                None => near()
                    .map(|(i, c)| (i, dist(c, centre)))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(i, _)| i as u32),
            }
        }
    }
}

/// Finds the largest 8-connected component of `m`, fills its holes, and writes the
/// filled region into `out` (resized to `m`'s size). Returns `None` (and leaves `out`
/// clear) when `m` is empty or the filled region has fewer than `min_area` pixels.
pub fn largest_filled(
    m: &BitMask,
    min_area: u32,
    out: &mut BitMask,
    s: &mut FillScratch,
) -> Option<Region> {
    chosen_filled(m, min_area, Choice::Largest, out, s)
}

/// As [`largest_filled`], with the component chosen by `choice`; also returns the
/// component's centroid.
pub fn chosen_filled(
    m: &BitMask,
    min_area: u32,
    choice: Choice,
    out: &mut BitMask,
    s: &mut FillScratch,
) -> Option<Region> {
    out.resize(m.width(), m.height());
    s.filled_runs.clear();
    s.comp.label(m, 0, m.width(), 0, m.height(), false, true);
    component_stats(&s.comp, &mut s.stats);
    let root = choose(&s.comp, &s.stats, min_area, choice)?;
    let comp_area = s.stats[root as usize].area;
    let (mut bx0, mut by0, mut bx1, mut by1) = (u32::MAX, u32::MAX, 0u32, 0u32);
    for (r, &p) in s.comp.runs.iter().zip(&s.comp.parent) {
        if p == root {
            bx0 = bx0.min(r.x0);
            bx1 = bx1.max(r.x1 - 1);
            by0 = by0.min(r.y);
            by1 = by1.max(r.y);
            fill_run(out.row_mut(r.y), r.x0, r.x1);
            s.filled_runs.push(*r);
        }
    }
    let start = {
        let r = s.filled_runs[0];
        [r.x0, r.y]
    };
    // Holes: clear pixels inside the box not 4-connected to the box's border.
    s.holes.label(out, bx0, bx1 + 1, by0, by1 + 1, true, false);
    s.outside.clear();
    s.outside.resize(s.holes.runs.len(), false);
    for (r, &p) in s.holes.runs.iter().zip(&s.holes.parent) {
        if r.y == by0 || r.y == by1 || r.x0 == bx0 || r.x1 == bx1 + 1 {
            s.outside[p as usize] = true;
        }
    }
    let mut area = comp_area;
    for (r, &p) in s.holes.runs.iter().zip(&s.holes.parent) {
        if !s.outside[p as usize] {
            fill_run(out.row_mut(r.y), r.x0, r.x1);
            s.filled_runs.push(*r);
            area += r.len();
        }
    }
    if area < min_area.max(1) {
        out.clear();
        s.filled_runs.clear();
        return None;
    }
    let c = &s.stats[root as usize];
    Some(Region {
        area,
        bbox: [bx0, by0, bx1, by1],
        start,
        centroid: [c.sx / f64::from(c.area), c.sy / f64::from(c.area)],
        root,
    })
}

/// The runs, into `out`, of the other components of the last [`chosen_filled`] call
/// that come within `gap` pixels of `region` (some pixel of theirs within that distance
/// of one of its own) and have at least `gap`² pixels: the parts of the chosen person
/// the clean-up left apart from it, such as an arm whose shoulder matched the
/// background. Nothing for `gap` 0.
pub fn near_fragments(s: &mut FillScratch, region: &Region, gap: u32, out: &mut Vec<Run>) {
    out.clear();
    if gap == 0 {
        return;
    }
    let root = region.root;
    let [bx0, by0, bx1, by1] = region.bbox;
    s.rows.clear();
    s.rows.resize(by1 as usize + 1, (0, 0));
    for (i, (r, &p)) in s.comp.runs.iter().zip(&s.comp.parent).enumerate() {
        if p == root {
            let e = &mut s.rows[r.y as usize];
            *e = if e.1 == 0 {
                (i as u32, i as u32 + 1)
            } else {
                (e.0, i as u32 + 1)
            };
        }
    }
    let g = i64::from(gap);
    let near_run = |r: &Run| {
        let y0 = (i64::from(r.y) - g).max(i64::from(by0));
        let y1 = (i64::from(r.y) + g).min(i64::from(by1));
        (y0..=y1).any(|y| {
            let (a, b) = s.rows[y as usize];
            let dy = y - i64::from(r.y);
            s.comp.runs[a as usize..b as usize]
                .iter()
                .zip(&s.comp.parent[a as usize..b as usize])
                .any(|(c, &p)| {
                    let dx = (i64::from(c.x0) - i64::from(r.x1) + 1)
                        .max(i64::from(r.x0) - i64::from(c.x1) + 1)
                        .max(0);
                    p == root && dx * dx + dy * dy <= g * g
                })
        })
    };
    let min_area = gap * gap;
    let reach = |c: &CompStats| {
        c.bbox[0] <= bx1 + gap
            && c.bbox[2] + gap >= bx0
            && c.bbox[1] <= by1 + gap
            && c.bbox[3] + gap >= by0
    };
    for (q, c) in s.stats.iter().enumerate() {
        let q = q as u32;
        if q == root || c.area < min_area || !reach(c) {
            continue;
        }
        let runs = || {
            s.comp
                .runs
                .iter()
                .zip(&s.comp.parent)
                .filter(|(_, &p)| p == q)
        };
        if runs().any(|(r, _)| near_run(r)) {
            out.extend(runs().map(|(r, _)| *r));
        }
    }
}

/// Plain reference implementations (flood fill), for tests.
#[cfg(test)]
pub(crate) mod reference {
    /// Labels 8- or 4-connected components of `v` with a flood fill; 0 = not set.
    pub fn flood_labels(v: &[bool], w: usize, h: usize, conn8: bool) -> (Vec<u32>, Vec<u32>) {
        let mut lab = vec![0u32; w * h];
        let mut areas = vec![0u32];
        let mut stack = Vec::new();
        for start in 0..w * h {
            if !v[start] || lab[start] != 0 {
                continue;
            }
            let id = areas.len() as u32;
            areas.push(0);
            lab[start] = id;
            stack.push(start);
            while let Some(p) = stack.pop() {
                areas[id as usize] += 1;
                let (x, y) = ((p % w) as isize, (p / w) as isize);
                for dy in -1isize..=1 {
                    for dx in -1isize..=1 {
                        if (dx == 0 && dy == 0) || (!conn8 && dx != 0 && dy != 0) {
                            continue;
                        }
                        let (xx, yy) = (x + dx, y + dy);
                        if xx < 0 || yy < 0 || xx >= w as isize || yy >= h as isize {
                            continue;
                        }
                        let q = yy as usize * w + xx as usize;
                        if v[q] && lab[q] == 0 {
                            lab[q] = id;
                            stack.push(q);
                        }
                    }
                }
            }
        }
        (lab, areas)
    }

    /// Largest 8-connected component (first in raster order on ties), holes filled.
    pub fn largest_filled(v: &[bool], w: usize, h: usize) -> Option<Vec<bool>> {
        let (lab, areas) = flood_labels(v, w, h, true);
        let mut best = 0usize;
        for (i, &a) in areas.iter().enumerate().skip(1) {
            if best == 0 || a > areas[best] {
                best = i;
            }
        }
        if best == 0 {
            return None;
        }
        let comp: Vec<bool> = lab.iter().map(|&l| l == best as u32).collect();
        // Background 4-connected to the frame's border is outside; the rest are holes.
        let bg: Vec<bool> = comp.iter().map(|&c| !c).collect();
        let (bl, _) = flood_labels(&bg, w, h, false);
        let mut outside = std::collections::HashSet::new();
        for y in 0..h {
            for x in 0..w {
                if (x == 0 || y == 0 || x == w - 1 || y == h - 1) && bg[y * w + x] {
                    outside.insert(bl[y * w + x]);
                }
            }
        }
        Some(
            (0..w * h)
                .map(|i| comp[i] || !outside.contains(&bl[i]))
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn bits(v: &[bool], w: u32, h: u32) -> BitMask {
        let g: Vec<u8> = v.iter().map(|&b| u8::from(b) * 255).collect();
        let mut m = BitMask::default();
        m.from_gray_into(&g, w, h);
        m
    }

    fn bools(m: &BitMask) -> Vec<bool> {
        (0..m.height() as i32)
            .flat_map(|y| (0..m.width() as i32).map(move |x| (x, y)))
            .map(|(x, y)| m.get(x, y))
            .collect()
    }

    #[test]
    fn runs_across_word_boundaries() {
        let mut m = BitMask::new(200, 1);
        fill_run(m.row_mut(0), 60, 130);
        fill_run(m.row_mut(0), 131, 132);
        fill_run(m.row_mut(0), 199, 200);
        let mut runs = Vec::new();
        extract_runs(m.row(0), 0, false, 0, 200, &mut runs);
        let got: Vec<(u32, u32)> = runs.iter().map(|r| (r.x0, r.x1)).collect();
        assert_eq!(got, vec![(60, 130), (131, 132), (199, 200)]);
        runs.clear();
        extract_runs(m.row(0), 0, true, 50, 140, &mut runs);
        let got: Vec<(u32, u32)> = runs.iter().map(|r| (r.x0, r.x1)).collect();
        assert_eq!(got, vec![(50, 60), (130, 131), (132, 140)]);
    }

    #[test]
    fn hole_is_filled_and_largest_chosen() {
        #[rustfmt::skip]
        let v = [
            1,1,1,1,1,0,0,
            1,0,0,0,1,0,1,
            1,0,1,0,1,0,0,
            1,0,0,0,1,0,0,
            1,1,1,1,1,0,0,
        ];
        let v: Vec<bool> = v.iter().map(|&b| b == 1).collect();
        let m = bits(&v, 7, 5);
        let mut out = BitMask::default();
        let mut s = FillScratch::default();
        let r = largest_filled(&m, 1, &mut out, &mut s).unwrap();
        assert_eq!(r.area, 25);
        assert_eq!(r.bbox, [0, 0, 4, 4]);
        assert_eq!(r.start, [0, 0]);
        assert!(!out.get(6, 1));
        assert!(out.get(2, 2) && out.get(1, 1));
        assert!(largest_filled(&m, 26, &mut out, &mut s).is_none());
        assert_eq!(out.count_ones(), 0);
    }

    proptest! {
        #[test]
        fn labelling_matches_flood_fill(w in 1usize..150, h in 1usize..20, seed in any::<u64>(), dens in 1u64..9) {
            let mut st = seed | 1;
            let v: Vec<bool> = (0..w * h).map(|_| {
                st ^= st << 13; st ^= st >> 7; st ^= st << 17;
                st % 10 < dens
            }).collect();
            let m = bits(&v, w as u32, h as u32);
            for conn8 in [false, true] {
                let mut l = Labeler::default();
                l.label(&m, 0, w as u32, 0, h as u32, false, conn8);
                let (lab, areas) = reference::flood_labels(&v, w, h, conn8);
                // Same partition: each run's pixels share one reference label, and the
                // map root -> reference label is a bijection with equal areas.
                let mut map = std::collections::HashMap::new();
                for (r, &p) in l.runs.iter().zip(&l.parent) {
                    for x in r.x0..r.x1 {
                        let rl = lab[r.y as usize * w + x as usize];
                        let e = map.entry(p).or_insert(rl);
                        prop_assert_eq!(*e, rl);
                    }
                }
                let mut seen = std::collections::HashSet::new();
                for (&root, &rl) in &map {
                    prop_assert!(seen.insert(rl));
                    prop_assert_eq!(l.area[root as usize], areas[rl as usize]);
                }
                prop_assert_eq!(map.len(), areas.len() - 1);
            }
            let mut out = BitMask::default();
            let mut s = FillScratch::default();
            let got = largest_filled(&m, 0, &mut out, &mut s).map(|_| bools(&out));
            prop_assert_eq!(got, reference::largest_filled(&v, w, h));
        }
    }
}
