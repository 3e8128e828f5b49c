//! The Delaunay Triangles Model (paper 2.2, 2.3, 3 and the graph of 4.1).
//! Plain library: no threads, no I/O.
//!
//! - [`critical_points`]: Zhu & Chirlian's critical point detection on an ordered
//!   contour (pseudo critical points = extrema of the smoothed polar curves ρ(i), θ(i),
//!   then Visvalingam–Whyatt decimation by critical value).
//! - [`triangulate`]: the constrained Delaunay triangulation of a polygon (spade), only
//!   the triangles inside.
//! - [`DtmTracker`]: the DTM frame after frame — reference pose, the prediction by
//!   each triangle's affine motion (3.1), the measurement (by default contour-patch
//!   ICP with limb-end anchoring, slide correction and a rigid snap, Eq. 2 only for
//!   what the patches cannot place and to re-acquire; `measurement = "eq2"` is the
//!   paper's Eq. 2 alone), update by critical value (3.2), states
//!   `searching`/`tracking`/`lost`, and the stick-figure graph (4.1). Each frame
//!   counts which path placed its vertices ([`MeasurementCounts`]).
//!
//! Conventions: image coordinates (x right, y down). Polygons and vertex rings run in
//! the contour's order (clockwise on screen); every triangle is stored clockwise on
//! screen, i.e. with [`crate::geom::cross`] > 0.

use serde::{Deserialize, Serialize};

use crate::geom::{Affine, Point};
use crate::param_choices;

mod critical;
mod graph;
mod track;
mod triangulate;

pub use critical::{critical_points, critical_points_into, CriticalScratch};
pub use graph::stick_figure;
#[cfg(test)]
pub(crate) use graph::tests::arm_with_a_notch;
pub(crate) use graph::{branches_into, pruned_branches_into, Branch, BranchScratch};
pub use track::DtmTracker;
pub use triangulate::{is_simple, triangulate};

/// How each vertex is measured in the new frame (`dtm.measurement`).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Measurement {
    /// Beyond the paper (`"contour_patch"`): the vertex's contour neighbourhood is laid
    /// onto the new contour (ICP), limb ends are re-anchored to the reference, straight
    /// stretches take the body's motion (slide correction) and a silhouette that is the
    /// reference one moved as a whole snaps every vertex (rigid snap); Eq. 2 places
    /// what the patches cannot, and re-acquires a lost performer.
    #[default]
    ContourPatch,
    /// The paper's 3.1 as written (`"eq2"`): each predicted vertex is matched among
    /// the new frame's pseudo critical points by Eq. 2 alone.
    Eq2,
}

/// Which measurement path placed the vertices of one frame (the DTM log's
/// `measurement`; summed over a run in `--stats`).
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq, Eq)]
pub struct MeasurementCounts {
    /// Vertices placed by the contour patch (ICP), including the re-anchored limb ends.
    pub patch: u32,
    /// Vertices placed by Eq. 2 (the fallback of `contour_patch`; every measured
    /// vertex with `eq2`).
    pub eq2: u32,
    /// Vertices without a measurement: the prediction moved onto the contour.
    pub predicted: u32,
    /// Whether the rigid snap placed every vertex this frame.
    pub rigid_snap: bool,
    /// Whether this frame re-acquired a lost performer (Eq. 2 in the wider window).
    pub reacquired: bool,
}

param_choices!(Measurement { ContourPatch => "contour_patch", Eq2 => "eq2" });

crate::params! {
    /// Critical points, the Delaunay Triangles Model, tracking and update (paper
    /// 2.2–3.2). "size" = sqrt(silhouette area) in px, so one setting works at any
    /// resolution and distance from the camera.
    pub struct DtmConfig {
        /// Gaussian smoothing of rho(i), theta(i) along the contour; 0 = none.
        smoothing_sigma_px: f64 = 1.5; "contour samples (~px)"; (range 0.0, 50.0);
        /// Critical-value threshold of the decimation (paper 2.2 / 3.2): a candidate
        /// survives while the triangle it forms with its neighbours is larger than this
        /// × the silhouette's area.
        critical_value_frac_area: f64 = 0.0015; "fraction of area"; (range 1e-6, 0.25);
        /// Search window radius around a predicted vertex (paper 3.1).
        search_radius_frac_size: f64 = 0.12; "fraction of size"; (range 0.001, 2.0);
        /// lambda of Eq. 2: error = d * (1 + lambda / I~), d the distance to the
        /// prediction, I~ = critical value / threshold. 0 = nearest neighbour; large
        /// values are Eq. 2 itself (lambda·d/I).
        lambda: f64 = 1.0; "none"; (range 0.0, 1e6);
        /// A new critical point is born when its critical value > birth_factor *
        /// threshold (hysteresis against flicker).
        birth_factor: f64 = 2.0; "multiple of the threshold"; (range 1.0, 100.0);
        /// A tracked vertex dies when its critical value, recomputed over the tracked
        /// vertices and the new candidates, < death_factor * threshold.
        death_factor: f64 = 0.5; "multiple of the threshold"; (range 0.0, 1.0);
        /// Smallest silhouette that counts as a performer.
        min_area_frac_frame: f64 = 0.002; "fraction of the frame's area"; (range 0.0, 1.0);
        /// Frames the silhouette must stay stable before the reference is taken.
        stable_frames: u32 = 3; "frames"; (range 1, 10_000);
        /// Consecutive silhouettes are stable when their bounding boxes' IoU >= this.
        stable_bbox_iou: f64 = 0.8; "IoU"; (range 0.0, 1.0);
        /// Search window when re-acquiring a lost performer.
        reacquire_radius_frac_size: f64 = 0.3; "fraction of size"; (range 0.001, 4.0);
        /// Stick-figure root hysteresis: keep the previous root while it still has the
        /// maximum degree and its area is within this fraction of the best such
        /// triangle.
        root_area_margin: f64 = 0.25; "fraction"; (range 0.0, 1.0);
        /// Upper bound on the number of DTM vertices (the weakest are dropped first).
        max_vertices: usize = 256; "vertices"; (range 3, 100_000);
        /// Vertices sit this far outside the boundary pixels' centres, along the
        /// outward normal (a boundary pixel's centre is half a pixel inside the edge).
        boundary_offset_px: f64 = 0.5; "px"; (range -2.0, 2.0);
        /// A DTM edge may cut at most this far into the background at a concavity;
        /// beyond it the contour's farthest point becomes critical. 0 = off.
        max_concave_px: f64 = 0.0; "px"; (range 0.0, 100.0);
        /// How vertices are measured in a new frame: "contour_patch" (beyond the paper:
        /// each vertex's contour neighbourhood laid onto the new contour, limb ends
        /// re-anchored to the reference, slide correction, rigid snap; Eq. 2 for what
        /// the patches cannot place and to re-acquire) or "eq2" (the paper's 3.1: Eq. 2
        /// alone). docs/PAPER.md compares them.
        measurement: Measurement = Measurement::ContourPatch; ""; (choice);
    }
}

/// Errors of the DTM module.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DtmError {
    /// Fewer than three distinct points.
    #[error("polygon has {0} distinct point(s); at least 3 are needed")]
    TooFewPoints(usize),
    /// A coordinate is NaN or infinite.
    #[error("polygon has a non-finite coordinate")]
    NonFinite,
    /// The polygon encloses no area (all points on one line).
    #[error("polygon is degenerate (zero area)")]
    Degenerate,
    /// spade refused a point.
    #[error("triangulation failed: {0}")]
    Triangulation(String),
}

/// Tracking state of one frame.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum TrackState {
    /// No performer yet, or the performer has not been stable long enough.
    #[default]
    Searching,
    /// The DTM follows the performer.
    Tracking,
    /// The silhouette vanished: the last DTM is held until the performer returns.
    Lost,
}

/// One DTM vertex: a critical point of the silhouette's boundary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vertex {
    /// Stable identity: kept while the vertex is tracked; never reused.
    pub id: u32,
    /// Position in the current frame (pixels).
    pub pos: Point,
    /// Its critical value (area of the triangle with its two neighbours on the DTM's
    /// boundary), pixels².
    pub critical_value: f64,
    /// True when this frame's position is a measurement (by the contour patch, or a
    /// pseudo critical point chosen by Eq. 2); false when it is the prediction moved
    /// onto the contour.
    pub measured: bool,
}

/// One Delaunay triangle of the DTM.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    /// Vertex ids, clockwise on screen (`cross > 0`), the same orientation for all.
    pub v: [u32; 3],
    /// Area, pixels².
    pub area: f64,
    /// Affine motion from the previous frame to this one (identity on the first
    /// frame of a triangle whose vertices have no previous position).
    pub motion_prev: Affine,
    /// Affine motion from the reference frame to this one. Vertices born after the
    /// reference frame are given reference positions by pulling them back through the
    /// motion of the triangle they appeared in.
    pub motion_ref: Affine,
}

/// The stick figure of 4.1: one node per triangle (its centroid), edges between
/// triangles that share an edge.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StickFigure {
    /// Triangle centroids; `nodes[i]` belongs to `triangles[i]`.
    pub nodes: Vec<Point>,
    /// Pairs of node indices `(i, j)` with `i < j`, sorted.
    pub edges: Vec<(usize, usize)>,
    /// The root node (index into the triangles): maximum degree, ties by largest
    /// area, kept stable over time with hysteresis. `None` without triangles.
    pub root: Option<usize>,
}

/// The DTM of one frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DtmFrame {
    /// Tracking state.
    pub state: TrackState,
    /// The vertices in boundary order (the silhouette's contour order, clockwise on
    /// screen). Empty while searching.
    pub vertices: Vec<Vertex>,
    /// The triangles; they tile the polygon of `vertices` exactly.
    pub triangles: Vec<Triangle>,
    /// The stick-figure graph over `triangles`.
    pub graph: StickFigure,
    /// Ids of vertices that appeared this frame.
    pub born: Vec<u32>,
    /// Ids of vertices that disappeared this frame.
    pub died: Vec<u32>,
    /// True on the reference frame (the first frame of the reference DTM, or the
    /// frame after [`DtmTracker::recapture_reference`]).
    pub is_reference: bool,
    /// How this frame's vertices were measured (zero unless tracking).
    pub measurement: MeasurementCounts,
}

impl DtmFrame {
    /// The vertex with this id, if present (linear search; DTMs have tens of vertices).
    pub fn vertex(&self, id: u32) -> Option<&Vertex> {
        self.vertices.iter().find(|v| v.id == id)
    }

    /// The positions of a triangle's vertices, if all are present.
    pub fn triangle_points(&self, t: &Triangle) -> Option<[Point; 3]> {
        Some([
            self.vertex(t.v[0])?.pos,
            self.vertex(t.v[1])?.pos,
            self.vertex(t.v[2])?.pos,
        ])
    }

    fn clear(&mut self) {
        self.vertices.clear();
        self.triangles.clear();
        self.graph.nodes.clear();
        self.graph.edges.clear();
        self.graph.root = None;
        self.born.clear();
        self.died.clear();
        self.is_reference = false;
        self.measurement = MeasurementCounts::default();
    }
}

/// One pseudo critical point of a contour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Index into the contour.
    pub contour_index: usize,
    /// Position (the contour pixel), pixels.
    pub pos: Point,
    /// Critical value, pixels²: for a point removed by the decimation, the area of its
    /// triangle at the moment it was removed (≤ the threshold); for a critical point,
    /// the area of its triangle with its neighbours among the critical points.
    pub critical_value: f64,
}

/// The result of critical point detection.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CriticalPoints {
    /// Every pseudo critical point, in contour order, with its critical value.
    pub pseudo: Vec<Candidate>,
    /// The critical points (survivors of the decimation): indices into `pseudo`, in
    /// contour order.
    pub critical: Vec<usize>,
    /// The threshold used, pixels².
    pub threshold: f64,
}

#[cfg(test)]
mod tests;
