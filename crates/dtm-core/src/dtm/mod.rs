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

use crate::config::{Checker, Validate};
use crate::geom::{Affine, Point};

mod critical;
mod graph;
mod track;
mod triangulate;

pub use critical::{critical_points, critical_points_into, CriticalScratch};
pub use graph::stick_figure;
pub(crate) use graph::{branches_into, Branch, BranchScratch};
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

/// Parameters of the DTM stage (`[dtm]` in `config/default.toml`).
///
/// "size" below is `sqrt(silhouette area)` in pixels, so that one setting works at any
/// resolution and distance from the camera.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct DtmConfig {
    /// σ of the Gaussian smoothing of ρ(i) and θ(i) along the contour, in contour
    /// samples (≈ pixels). 0 disables smoothing.
    pub smoothing_sigma_px: f64,
    /// Critical-value threshold of the decimation, as a fraction of the silhouette's
    /// area: a candidate survives while the triangle it forms with its neighbours is
    /// larger than `critical_value_frac_area × area`.
    pub critical_value_frac_area: f64,
    /// Radius of the search window around a predicted vertex, as a fraction of size.
    pub search_radius_frac_size: f64,
    /// λ of Eq. 2. The error of a candidate is `d · (1 + λ / Ĩ)` with `d` the distance
    /// to the prediction and `Ĩ` its critical value in units of the threshold; λ = 0
    /// is plain nearest neighbour, large λ is Eq. 2 itself (`λ·d/I`).
    pub lambda: f64,
    /// An unclaimed critical point is added to the DTM (born) only if its critical
    /// value exceeds `birth_factor ×` the threshold (hysteresis against flicker).
    pub birth_factor: f64,
    /// A tracked vertex is removed (dies) when its critical value, recomputed over
    /// the tracked vertices and the new candidates, falls below `death_factor ×` the
    /// threshold.
    pub death_factor: f64,
    /// Smallest silhouette that counts as a performer, as a fraction of the frame's
    /// area.
    pub min_area_frac_frame: f64,
    /// Number of consecutive frames the silhouette must stay stable before the
    /// reference frame is taken.
    pub stable_frames: u32,
    /// Two consecutive silhouettes are "stable" when the IoU of their bounding boxes
    /// is at least this.
    pub stable_bbox_iou: f64,
    /// Search radius used when re-acquiring a lost performer, as a fraction of size.
    pub reacquire_radius_frac_size: f64,
    /// Hysteresis of the stick figure's root: the previous root is kept while it
    /// still has the maximum degree and its area is within this fraction of the
    /// largest such triangle.
    pub root_area_margin: f64,
    /// Upper bound on the number of DTM vertices (the weakest are dropped first).
    pub max_vertices: usize,
    /// Vertices are placed this far outside the boundary pixels' centres, along the
    /// contour's outward normal, in pixels: a boundary pixel's centre lies half a
    /// pixel inside the silhouette's edge.
    pub boundary_offset_px: f64,
    /// A DTM edge may cut at most this far into the background where the contour is
    /// concave; beyond it the contour's farthest point becomes a critical point
    /// (0 disables the rule). Pixels.
    pub max_concave_px: f64,
    /// How vertices are measured: `contour_patch` (the default: patch ICP with Eq. 2
    /// as fallback, limb-end anchoring, slide correction, rigid snap) or `eq2` (the
    /// paper's Eq. 2 alone).
    pub measurement: Measurement,
}

impl Default for DtmConfig {
    fn default() -> Self {
        Self {
            smoothing_sigma_px: 1.5,
            critical_value_frac_area: 0.0015,
            search_radius_frac_size: 0.12,
            lambda: 1.0,
            birth_factor: 2.0,
            death_factor: 0.5,
            min_area_frac_frame: 0.002,
            stable_frames: 3,
            stable_bbox_iou: 0.8,
            reacquire_radius_frac_size: 0.3,
            root_area_margin: 0.25,
            max_vertices: 256,
            boundary_offset_px: 0.5,
            max_concave_px: 0.0,
            measurement: Measurement::ContourPatch,
        }
    }
}

impl Validate for DtmConfig {
    fn validate(&self, section: &str, c: &mut Checker) {
        let k = |name: &str| format!("{section}.{name}");
        c.range(&k("smoothing_sigma_px"), self.smoothing_sigma_px, 0.0, 50.0);
        c.range(
            &k("critical_value_frac_area"),
            self.critical_value_frac_area,
            1e-6,
            0.25,
        );
        c.range(
            &k("search_radius_frac_size"),
            self.search_radius_frac_size,
            0.001,
            2.0,
        );
        c.range(&k("lambda"), self.lambda, 0.0, 1e6);
        c.range(&k("birth_factor"), self.birth_factor, 1.0, 100.0);
        c.range(&k("death_factor"), self.death_factor, 0.0, 1.0);
        c.range(
            &k("min_area_frac_frame"),
            self.min_area_frac_frame,
            0.0,
            1.0,
        );
        c.range(&k("stable_frames"), self.stable_frames, 1, 10_000);
        c.range(&k("stable_bbox_iou"), self.stable_bbox_iou, 0.0, 1.0);
        c.range(
            &k("reacquire_radius_frac_size"),
            self.reacquire_radius_frac_size,
            0.001,
            4.0,
        );
        c.range(&k("root_area_margin"), self.root_area_margin, 0.0, 1.0);
        c.range(&k("max_vertices"), self.max_vertices, 3, 100_000);
        c.range(&k("boundary_offset_px"), self.boundary_offset_px, -2.0, 2.0);
        c.range(&k("max_concave_px"), self.max_concave_px, 0.0, 100.0);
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
