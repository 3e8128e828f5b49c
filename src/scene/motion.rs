//! Scripted performer motions: smooth joint-angle and root trajectories that start
//! exactly at the reference pose (every offset is 0 at motion time 0).

use super::figure::JointAngles;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

const DEG: f64 = PI / 180.0;

/// What the performer does once in view. Motion time `t` (seconds) starts at 0 when
/// the performer first appears and only advances on frames where the performer is in
/// view and not in the still period, so every motion starts from the reference pose
/// and resumes where it stopped.
///
/// None of the built-in motions brings an arm closer than 30° to the torso, a leg
/// closer than 6° to vertical, or a hand near the head (no self-occlusion).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Motion {
    /// Stands in the reference pose.
    Still,
    /// The image-right arm rises over 1 s from 30° to 125° abduction and waves
    /// (elbow oscillating between about 16° and 76° at 1 Hz); the other arm swings
    /// gently (30°–45°, period 2.5 s); the body sways (lean ±4°, root ±2% of the
    /// body height sideways, period 3 s).
    Wave,
    /// Both arms swing (image-right 30°–100°, period 2 s; image-left 30°–80°, period
    /// 1.33 s) with elbows bending up to 45°/30°; legs open (hips 6°–16°, knees up to
    /// 12°); torso leans ±8° (period 2 s) with the head compensating; the root moves
    /// sideways ±15% of the body height (period 4 s) and bobs down up to 1%.
    Dance,
    /// The image-right arm goes from straight (elbow 6°, abduction 30°) to a sharply
    /// bent elbow (116°, abduction 45°) and back, period 3 s; nothing else moves.
    ElbowBend,
    /// Rigid translation of the whole figure, no joint motion. May leave the frame.
    Translate {
        /// Horizontal speed, pixels per second.
        dx_px_per_s: f64,
        /// Vertical speed, pixels per second.
        dy_px_per_s: f64,
    },
}

/// `(1 − cos(2π t / period)) / 2`: 0 at t = 0, 1 at half a period.
fn rise(t: f64, period: f64) -> f64 {
    0.5 * (1.0 - (TAU * t / period).cos())
}

/// Smooth ramp from 0 (t ≤ 0) to 1 (t ≥ dur).
fn ramp(t: f64, dur: f64) -> f64 {
    if t <= 0.0 {
        0.0
    } else if t >= dur {
        1.0
    } else {
        0.5 * (1.0 - (PI * t / dur).cos())
    }
}

impl Motion {
    /// Joint-angle offsets (added to the reference pose) and root displacement in
    /// pixels at motion time `t` seconds, for a body `height_px` tall. Both are zero
    /// at `t = 0`.
    pub fn offset(&self, t: f64, height_px: f64) -> (JointAngles, Vector2<f64>) {
        let t = if t.is_finite() { t.max(0.0) } else { 0.0 };
        let mut a = JointAngles::default();
        let mut root = Vector2::zeros();
        match *self {
            Motion::Still => {}
            Motion::Wave => {
                let r = ramp(t, 1.0);
                a.right_shoulder = 95.0 * DEG * r;
                a.right_elbow = r * (40.0 * DEG + 30.0 * DEG * (TAU * t).sin());
                a.left_shoulder = 15.0 * DEG * rise(t, 2.5);
                let sway = (TAU * t / 3.0).sin();
                a.torso_lean = 4.0 * DEG * sway;
                a.neck = -3.0 * DEG * sway;
                root.x = 0.02 * height_px * sway;
            }
            Motion::Dance => {
                a.right_shoulder = 70.0 * DEG * rise(t, 2.0);
                a.left_shoulder = 50.0 * DEG * rise(t, 4.0 / 3.0);
                a.right_elbow = 39.0 * DEG * rise(t, 4.0 / 3.0);
                a.left_elbow = 24.0 * DEG * rise(t, 2.0);
                let legs = rise(t, 2.0);
                a.right_hip = 10.0 * DEG * legs;
                a.left_hip = 10.0 * DEG * legs;
                let knees = rise(t, 1.0);
                a.right_knee = 12.0 * DEG * knees;
                a.left_knee = 12.0 * DEG * knees;
                let lean = (TAU * t / 2.0).sin();
                a.torso_lean = 8.0 * DEG * lean;
                a.neck = -4.0 * DEG * lean;
                root.x = 0.15 * height_px * (TAU * t / 4.0).sin();
                root.y = 0.01 * height_px * knees;
            }
            Motion::ElbowBend => {
                let b = rise(t, 3.0);
                a.right_shoulder = 15.0 * DEG * b;
                a.right_elbow = 110.0 * DEG * b;
            }
            Motion::Translate {
                dx_px_per_s,
                dy_px_per_s,
            } => {
                let dx = if dx_px_per_s.is_finite() {
                    dx_px_per_s
                } else {
                    0.0
                };
                let dy = if dy_px_per_s.is_finite() {
                    dy_px_per_s
                } else {
                    0.0
                };
                root = Vector2::new(dx * t, dy * t);
            }
        }
        (a, root)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motions_start_at_reference_and_are_smooth() {
        let all = [
            Motion::Still,
            Motion::Wave,
            Motion::Dance,
            Motion::ElbowBend,
            Motion::Translate {
                dx_px_per_s: 10.0,
                dy_px_per_s: -3.0,
            },
        ];
        for m in all {
            let (a, r) = m.offset(0.0, 300.0);
            assert!(a.to_array().iter().all(|v| v.abs() < 1e-12), "{m:?}");
            assert!(r.norm() < 1e-12);
            // Smooth: small changes between frames at 30 fps.
            for k in 0..300 {
                let t = k as f64 / 30.0;
                let (a0, r0) = m.offset(t, 300.0);
                let (a1, r1) = m.offset(t + 1.0 / 30.0, 300.0);
                for (x, y) in a0.to_array().iter().zip(a1.to_array()) {
                    assert!((x - y).abs() < 0.25, "{m:?} jumps at {t}");
                }
                assert!((r0 - r1).norm() < 10.0);
            }
        }
    }
}
