//! The stick figure of 4.1: nodes at triangle centroids, edges between triangles that
//! share an edge; the root is the node of maximum degree, ties broken by the largest
//! area, with hysteresis over time.

use super::{StickFigure, Triangle, Vertex};
use crate::geom::{pt, Point};

/// Builds the stick figure of `triangles` over `vertices` into `out`.
///
/// `prev_root` is the previous root's triangle (its vertex ids): it stays the root
/// while it exists, has the maximum degree, and its area is at least
/// `(1 − margin) ×` the largest area among the maximum-degree triangles. Returns the
/// new root's triangle ids (to pass as `prev_root` next time).
pub fn stick_figure(
    vertices: &[Vertex],
    triangles: &[Triangle],
    prev_root: Option<[u32; 3]>,
    margin: f64,
    out: &mut StickFigure,
) -> Option<[u32; 3]> {
    let mut scratch = Vec::new();
    stick_figure_with(vertices, triangles, prev_root, margin, out, &mut scratch)
}

fn sorted(v: [u32; 3]) -> [u32; 3] {
    let mut s = v;
    s.sort_unstable();
    s
}

pub(crate) fn stick_figure_with(
    vertices: &[Vertex],
    triangles: &[Triangle],
    prev_root: Option<[u32; 3]>,
    margin: f64,
    out: &mut StickFigure,
    keys: &mut Vec<(u32, u32, usize)>,
) -> Option<[u32; 3]> {
    out.nodes.clear();
    out.edges.clear();
    out.root = None;
    let pos = |id: u32| {
        vertices
            .iter()
            .find(|v| v.id == id)
            .map(|v| v.pos)
            .unwrap_or(pt(0.0, 0.0))
    };
    keys.clear();
    for (k, t) in triangles.iter().enumerate() {
        let p: [Point; 3] = [pos(t.v[0]), pos(t.v[1]), pos(t.v[2])];
        out.nodes.push(pt(
            (p[0].x + p[1].x + p[2].x) / 3.0,
            (p[0].y + p[1].y + p[2].y) / 3.0,
        ));
        for e in 0..3 {
            let (a, b) = (t.v[e], t.v[(e + 1) % 3]);
            keys.push((a.min(b), a.max(b), k));
        }
    }
    keys.sort_unstable();
    let mut degree = vec![0usize; triangles.len()];
    for w in keys.windows(2) {
        if w[0].0 == w[1].0 && w[0].1 == w[1].1 && w[0].2 != w[1].2 {
            let (i, j) = (w[0].2.min(w[1].2), w[0].2.max(w[1].2));
            out.edges.push((i, j));
            degree[i] += 1;
            degree[j] += 1;
        }
    }
    out.edges.sort_unstable();
    out.edges.dedup();
    if triangles.is_empty() {
        return None;
    }
    let maxdeg = degree.iter().copied().max().unwrap_or(0);
    let mut best = None::<usize>;
    for k in 0..triangles.len() {
        if degree[k] == maxdeg && best.map_or(true, |b| triangles[k].area > triangles[b].area) {
            best = Some(k);
        }
    }
    let best = best?;
    let mut root = best;
    if let Some(pr) = prev_root {
        if let Some(k) = triangles.iter().position(|t| sorted(t.v) == pr) {
            if degree[k] == maxdeg && triangles[k].area >= (1.0 - margin) * triangles[best].area {
                root = k;
            }
        }
    }
    out.root = Some(root);
    Some(sorted(triangles[root].v))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geom::Affine;

    fn tri(v: [u32; 3], area: f64) -> Triangle {
        Triangle {
            v,
            area,
            motion_prev: Affine::identity(),
            motion_ref: Affine::identity(),
        }
    }

    /// Appends a strip of `n` triangles hanging by the edge `(a, b)`, each sharing an
    /// edge with the one before; returns the edge its last triangle leaves free for
    /// another to hang by.
    fn strip(
        tris: &mut Vec<[usize; 3]>,
        next: &mut usize,
        (a, b): (usize, usize),
        n: usize,
    ) -> (usize, usize) {
        let (mut p, mut q) = (a, b);
        for _ in 0..n {
            let v = *next;
            *next += 1;
            tris.push([p, q, v]);
            (p, q) = (q, v);
        }
        (p, q)
    }

    /// A junction with two long chains and an arm of 3 triangles, which ends in a
    /// second junction holding a hand of 2 triangles and a notch of 1: the vertices of
    /// the hand and the notch beyond the arm, and the arm's own.
    pub(crate) fn arm_with_a_notch() -> (Vec<[usize; 3]>, Vec<usize>, Vec<usize>) {
        let mut tris = vec![[0, 1, 2]];
        let mut next = 3;
        strip(&mut tris, &mut next, (0, 1), 4);
        strip(&mut tris, &mut next, (1, 2), 4);
        let arm0 = next;
        let (x, y) = strip(&mut tris, &mut next, (2, 0), 3);
        let w = next;
        next += 1;
        tris.push([x, y, w]);
        let arm: Vec<usize> = (arm0..next).collect();
        let hand0 = next;
        strip(&mut tris, &mut next, (y, w), 2);
        strip(&mut tris, &mut next, (w, x), 1);
        (tris, arm, (hand0..next).collect())
    }

    #[test]
    fn pruning_the_notches_finds_the_arm_they_hid() {
        let (tris, arm, hand) = arm_with_a_notch();
        let (mut s, mut plain, mut pruned) = (BranchScratch::default(), Vec::new(), Vec::new());
        branches_into(&tris, &mut s, &mut plain);
        // The two chains; the arm lies between two junctions, the hand and the notch
        // are too short.
        assert_eq!(plain.len(), 2);
        assert!(plain
            .iter()
            .all(|b| b.verts.iter().all(|v| !arm.contains(v))));
        pruned_branches_into(&tris, &mut s, &mut pruned);
        assert_eq!(pruned.len(), 3);
        for b in &plain {
            assert!(pruned.contains(b), "a plain branch is kept as it was");
        }
        let found = pruned.iter().find(|b| !plain.contains(b)).unwrap();
        assert_eq!(found.chord, [0, 2]);
        let mut whole: Vec<usize> = arm.iter().chain(&hand).copied().collect();
        whole.sort_unstable();
        assert_eq!(found.verts, whole, "the arm with its hand and notch");
        // Without the junction at its end the arm is a plain branch, and pruning
        // changes nothing.
        branches_into(&tris[..12], &mut s, &mut plain);
        pruned_branches_into(&tris[..12], &mut s, &mut pruned);
        assert_eq!(plain.len(), 3);
        assert_eq!(plain, pruned);
    }

    #[test]
    fn fan_root_and_hysteresis() {
        let vs: Vec<Vertex> = (0..6)
            .map(|i| Vertex {
                id: i,
                pos: pt(i as f64, (i * i) as f64),
                critical_value: 1.0,
                measured: true,
            })
            .collect();
        // Strip 0-1-2, 1-2-3, 2-3-4, 3-4-5: the two middle ones have degree 2.
        let tris = vec![
            tri([0, 1, 2], 1.0),
            tri([1, 2, 3], 5.0),
            tri([2, 3, 4], 4.5),
            tri([3, 4, 5], 9.0),
        ];
        let mut g = StickFigure::default();
        let r = stick_figure(&vs, &tris, None, 0.2, &mut g);
        assert_eq!(g.edges, vec![(0, 1), (1, 2), (2, 3)]);
        assert_eq!(g.root, Some(1));
        assert_eq!(r, Some([1, 2, 3]));
        // The previous root [2,3,4] is within 20 % of the best: kept.
        let r = stick_figure(&vs, &tris, Some([2, 3, 4]), 0.2, &mut g);
        assert_eq!(g.root, Some(2));
        assert_eq!(r, Some([2, 3, 4]));
        // Outside the margin: switch.
        stick_figure(&vs, &tris, Some([2, 3, 4]), 0.05, &mut g);
        assert_eq!(g.root, Some(1));
        stick_figure(&vs, &[], None, 0.2, &mut g);
        assert_eq!(g.root, None);
    }
}

// Branches of a triangulation: the stick figure's chains hanging off the body. A
// *branch* is a connected set of triangles with at most two neighbours each (sleeves
// and ears), joined to the rest (the triangles with three neighbours, and the chains
// between them) through exactly one edge, its *chord*: legs, arms, the head. Used by
// the retargeter (legs about their hips).

/// Branches with fewer triangles are bumps of the outline, not limbs.
const MIN_BRANCH_TRIANGLES: usize = 3;

/// One branch: the chord's two vertices and the branch's other vertices (indices into
/// the frame's vertices).
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct Branch {
    /// The chord's two vertices.
    pub chord: [usize; 2],
    /// The branch's other vertices, sorted.
    pub verts: Vec<usize>,
}

/// Reusable buffers of [`branches_into`].
#[derive(Clone, Debug, Default)]
pub(crate) struct BranchScratch {
    keys: Vec<(usize, usize, usize)>,
    /// Up to three neighbours of each triangle, with the shared edge.
    adj: Vec<[(usize, usize, usize); 3]>,
    degree: Vec<usize>,
    comp: Vec<bool>,
    stack: Vec<usize>,
    members: Vec<usize>,
    /// Whether each triangle is pruned as a bump, the triangle it hung from, each
    /// triangle's degree without the pruned ones, and its branch (`NO`: none).
    pruned: Vec<bool>,
    owner: Vec<usize>,
    live: Vec<usize>,
    branch_of: Vec<usize>,
}

const NO: usize = usize::MAX;

/// The branches of `tris` (vertex indices). Triangles sharing an edge are neighbours;
/// an edge shared by more than two triangles (a folded DTM) links none of them.
pub(crate) fn branches_into(tris: &[[usize; 3]], s: &mut BranchScratch, out: &mut Vec<Branch>) {
    link_triangles(tris, s);
    unprune(s);
    collect_branches(tris, s, out);
}

/// [`branches_into`] after the outline's bumps are pruned: a chain of fewer than
/// [`MIN_BRANCH_TRIANGLES`] triangles hanging off a junction (a notch of a noisy
/// silhouette, a tuft of hair) is taken away, again and again, so that the junction it
/// hung from joins the chain it lies on: an arm with a notch beside its hand is still
/// a branch. Each pruned triangle's vertices go to the branch it hung from, if any.
pub(crate) fn pruned_branches_into(
    tris: &[[usize; 3]],
    s: &mut BranchScratch,
    out: &mut Vec<Branch>,
) {
    link_triangles(tris, s);
    prune_bumps(s);
    collect_branches(tris, s, out);
    give_pruned_to_branches(tris, s, out);
}

/// The neighbours of each triangle (`s.adj`, `s.degree`).
fn link_triangles(tris: &[[usize; 3]], s: &mut BranchScratch) {
    let nt = tris.len();
    s.keys.clear();
    for (k, t) in tris.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            s.keys.push((a.min(b), a.max(b), k));
        }
    }
    s.keys.sort_unstable();
    s.adj.clear();
    s.adj.resize(nt, [(NO, NO, NO); 3]);
    s.degree.clear();
    s.degree.resize(nt, 0);
    let mut i = 0;
    while i < s.keys.len() {
        let mut j = i + 1;
        while j < s.keys.len() && s.keys[j].0 == s.keys[i].0 && s.keys[j].1 == s.keys[i].1 {
            j += 1;
        }
        if j - i == 2 {
            let (a, b, t1) = s.keys[i];
            let t2 = s.keys[i + 1].2;
            for (x, y) in [(t1, t2), (t2, t1)] {
                if s.degree[x] < 3 {
                    s.adj[x][s.degree[x]] = (y, a, b);
                }
                s.degree[x] += 1;
            }
        }
        i = j;
    }
}

/// No triangle pruned: the live degrees are the degrees.
fn unprune(s: &mut BranchScratch) {
    s.pruned.clear();
    s.pruned.resize(s.degree.len(), false);
    s.live.clone_from(&s.degree);
}

/// The neighbours of triangle `k` not pruned.
fn live_neighbours(
    s: &BranchScratch,
    k: usize,
) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
    s.adj[k]
        .iter()
        .take(s.degree[k].min(3))
        .copied()
        .filter(|&(j, _, _)| !s.pruned[j])
}

/// Prunes the short chains hanging off junctions until none is left; `s.owner` holds
/// the triangle each pruned one hung from, `s.live` the degrees without them.
fn prune_bumps(s: &mut BranchScratch) {
    let nt = s.degree.len();
    unprune(s);
    s.owner.clear();
    s.owner.extend(0..nt);
    let mut changed = true;
    while changed {
        changed = false;
        for start in 0..nt {
            if s.pruned[start] || s.live[start] != 1 {
                continue;
            }
            let Some(junction) = short_chain(s, start) else {
                continue;
            };
            for &t in &s.members {
                s.pruned[t] = true;
                s.owner[t] = junction;
            }
            s.live[junction] -= 1;
            changed = true;
        }
    }
    for t in 0..nt {
        let mut o = s.owner[t];
        while s.pruned[o] && s.owner[o] != o {
            o = s.owner[o];
        }
        s.owner[t] = o;
    }
}

/// The chain from the end triangle `start` into `s.members`; the junction it hangs
/// from when it has fewer than [`MIN_BRANCH_TRIANGLES`] triangles.
fn short_chain(s: &mut BranchScratch, start: usize) -> Option<usize> {
    s.members.clear();
    let (mut prev, mut k) = (NO, start);
    loop {
        s.members.push(k);
        if s.members.len() >= MIN_BRANCH_TRIANGLES {
            return None;
        }
        let next = live_neighbours(s, k).map(|e| e.0).find(|&j| j != prev)?;
        if s.live[next] >= 3 {
            return Some(next);
        }
        (prev, k) = (k, next);
    }
}

/// The branches of the triangles not pruned, by their degrees `s.live`.
fn collect_branches(tris: &[[usize; 3]], s: &mut BranchScratch, out: &mut Vec<Branch>) {
    // `out`'s entries (and their vertex lists) are reused frame after frame.
    let mut found = 0;
    let nt = tris.len();
    s.comp.clear();
    s.comp.resize(nt, false);
    s.branch_of.clear();
    s.branch_of.resize(nt, NO);
    for start in 0..nt {
        if s.live[start] >= 3 || s.comp[start] || s.pruned[start] {
            continue;
        }
        s.stack.clear();
        s.stack.push(start);
        s.comp[start] = true;
        s.members.clear();
        let mut chord = None;
        let mut chords = 0;
        while let Some(k) = s.stack.pop() {
            s.members.push(k);
            let row = s.adj[k];
            for &(j, a, b) in row.iter().take(s.degree[k].min(3)) {
                if s.pruned[j] {
                    continue;
                }
                if s.live[j] >= 3 {
                    chords += 1;
                    chord = Some([a, b]);
                } else if !s.comp[j] {
                    s.comp[j] = true;
                    s.stack.push(j);
                }
            }
        }
        let Some(chord) = chord else { continue };
        if chords != 1 || s.members.len() < MIN_BRANCH_TRIANGLES {
            continue;
        }
        if found == out.len() {
            out.push(Branch::default());
        }
        for &k in &s.members {
            s.branch_of[k] = found;
        }
        let b = &mut out[found];
        found += 1;
        b.chord = chord;
        b.verts.clear();
        b.verts.extend(
            s.members
                .iter()
                .flat_map(|&k| tris[k])
                .filter(|v| !chord.contains(v)),
        );
        b.verts.sort_unstable();
        b.verts.dedup();
    }
    out.truncate(found);
}

/// Adds each pruned triangle's vertices to the branch of the triangle it hung from.
fn give_pruned_to_branches(tris: &[[usize; 3]], s: &BranchScratch, out: &mut [Branch]) {
    let mut grown = false;
    for t in (0..tris.len()).filter(|&t| s.pruned[t]) {
        let b = s.branch_of[s.owner[t]];
        if let Some(br) = out.get_mut(b) {
            let chord = br.chord;
            br.verts
                .extend(tris[t].iter().filter(|v| !chord.contains(v)));
            grown = true;
        }
    }
    if grown {
        for br in out.iter_mut() {
            br.verts.sort_unstable();
            br.verts.dedup();
        }
    }
}
