//! Per-stage metrics and the run report (`--stats`, `--stats-json`).

use serde::Serialize;

/// Summary statistics of a list of durations or latencies, in milliseconds.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct Summary {
    /// Mean.
    pub mean: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Maximum.
    pub max: f64,
}

impl Summary {
    /// Summarises `values` (in any order). All zero when empty.
    pub fn of(values: &[f64]) -> Summary {
        if values.is_empty() {
            return Summary::default();
        }
        let mut v = values.to_vec();
        v.sort_by(|a, b| a.total_cmp(b));
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        Summary {
            mean: v.iter().sum::<f64>() / v.len() as f64,
            p50: q(0.5),
            p95: q(0.95),
            max: v[v.len() - 1],
        }
    }
}

/// One stage's figures.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct StageStats {
    /// Stage name.
    pub stage: String,
    /// Items received.
    pub frames_in: u64,
    /// Items emitted (for sinks: items written).
    pub frames_out: u64,
    /// Items dropped by the stage's input link.
    pub dropped: u64,
    /// Mean processing time per item (time spent waiting for room downstream excluded).
    pub mean_ms: f64,
    /// Median processing time per item.
    pub p50_ms: f64,
    /// 95th-percentile processing time per item.
    pub p95_ms: f64,
    /// Longest processing time of an item.
    pub max_ms: f64,
    /// Mean CPU time of the stage's own thread per item (not counting threads it
    /// starts elsewhere, such as an encoder's), ms.
    pub cpu_mean_ms: f64,
    /// 95th-percentile CPU time per item, ms.
    pub cpu_p95_ms: f64,
    /// Highest occupancy of the stage's input link.
    pub queue_high_water: usize,
    /// Why items were dropped, with counts (absent when none were).
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub drop_reasons: std::collections::BTreeMap<String, u64>,
}

/// Latency from entering the pipeline to leaving the last sink, in milliseconds.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct Latency {
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Maximum.
    pub max: f64,
}

/// The whole run's figures; serialises to the `--stats-json` format.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct RunReport {
    /// Per stage, source first, sinks last.
    pub stages: Vec<StageStats>,
    /// Items that left the source.
    pub frames: u64,
    /// Wall-clock time of the run, seconds.
    pub wall_s: f64,
    /// `frames / wall_s`.
    pub fps: f64,
    /// Latency through the pipeline.
    pub latency_ms: Latency,
}

impl RunReport {
    /// The figures of the stage called `name`.
    pub fn stage(&self, name: &str) -> Option<&StageStats> {
        self.stages.iter().find(|s| s.stage == name)
    }

    /// A human-readable table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<16} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} {:>6}\n",
            "stage",
            "in",
            "out",
            "dropped",
            "mean ms",
            "p50 ms",
            "p95 ms",
            "max ms",
            "cpu ms",
            "cpu p95",
            "queue"
        );
        for st in &self.stages {
            s += &format!(
                "{:<16} {:>8} {:>8} {:>8} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>8.2} {:>8.2} {:>6}\n",
                st.stage,
                st.frames_in,
                st.frames_out,
                st.dropped,
                st.mean_ms,
                st.p50_ms,
                st.p95_ms,
                st.max_ms,
                st.cpu_mean_ms,
                st.cpu_p95_ms,
                st.queue_high_water
            );
        }
        s += &format!(
            "{} frames in {:.2} s ({:.1} fps); latency p50 {:.1} ms, p95 {:.1} ms, max {:.1} ms\n",
            self.frames,
            self.wall_s,
            self.fps,
            self.latency_ms.p50,
            self.latency_ms.p95,
            self.latency_ms.max
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_quantiles() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        let s = Summary::of(&v);
        assert_eq!(s.max, 100.0);
        assert!((s.mean - 50.5).abs() < 1e-9);
        assert!((s.p50 - 50.0).abs() <= 1.0);
        assert!((s.p95 - 95.0).abs() <= 1.0);
        assert_eq!(Summary::of(&[]), Summary::default());
    }
}
