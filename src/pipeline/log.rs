//! The DTM log (`--dtm-log FILE.jsonl`): one JSON object per input frame.
//!
//! `{"frame", "pts" (seconds), "state", "vertices": [{"id", "x", "y", "critical_value",
//! "measured"}], "triangles": [[id, id, id], …], "root": index into triangles or null,
//! "born": [ids], "died": [ids], "measurement": {"patch", "eq2", "predicted" (vertex
//! counts by the path that placed them), "rigid_snap", "reacquired"}}` — image pixel
//! coordinates, x right, y down, origin at the top-left pixel's centre.

use serde::Serialize;

use super::Frame;
use crate::dtm::{MeasurementCounts, TrackState};

#[derive(Serialize)]
struct V {
    id: u32,
    x: f64,
    y: f64,
    critical_value: f64,
    measured: bool,
}

#[derive(Serialize)]
struct Line<'a> {
    frame: u64,
    pts: f64,
    state: TrackState,
    vertices: Vec<V>,
    triangles: Vec<[u32; 3]>,
    root: Option<usize>,
    born: &'a [u32],
    died: &'a [u32],
    measurement: MeasurementCounts,
    #[serde(skip_serializing_if = "Option::is_none")]
    subject_vertices: Option<Vec<SV>>,
}

#[derive(Serialize)]
struct SV {
    id: u32,
    x: f64,
    y: f64,
}

/// Appends the frame's log line (without the newline) to `out`.
pub fn dtm_line(f: &Frame, out: &mut String) {
    let empty = crate::dtm::DtmFrame::default();
    let d = f.dtm.as_deref().unwrap_or(&empty);
    let line = Line {
        frame: f.timing.index,
        pts: f.timing.seconds(),
        state: d.state,
        vertices: d
            .vertices
            .iter()
            .map(|v| V {
                id: v.id,
                x: v.pos.x,
                y: v.pos.y,
                critical_value: v.critical_value,
                measured: v.measured,
            })
            .collect(),
        triangles: d.triangles.iter().map(|t| t.v).collect(),
        root: d.graph.root,
        born: &d.born,
        died: &d.died,
        measurement: d.measurement,
        // Present in transcode runs: the subject's vertices now (empty before the reference frame).
        subject_vertices: f.output.as_ref().map(|_| {
            f.subject_pose
                .as_deref()
                .map(|p| {
                    p.ids
                        .iter()
                        .zip(&p.now)
                        .map(|(&id, q)| SV { id, x: q.x, y: q.y })
                        .collect()
                })
                .unwrap_or_default()
        }),
    };
    out.push_str(&serde_json::to_string(&line).expect("plain data serialises"));
}
