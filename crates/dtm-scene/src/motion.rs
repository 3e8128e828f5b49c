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
/// Apart from two deliberate exceptions, none of the built-in motions brings an arm
/// closer than 30° to the torso, a leg closer than 6° to vertical, or a hand near the
/// head (no self-occlusion). The exceptions: [`Motion::ArmsRest`] brings the arms down
/// against the torso on purpose (abduction 6°), and in [`Motion::Squat`] the shins
/// come back under the body (they cross the vertical).
///
/// "Image-right" / "image-left" name the limb on the image's right / left side (see
/// the figure module's conventions); every amplitude below is an offset from the
/// reference pose of [`super::figure::Pose::standing`] (arms abducted 30°, elbows 6°,
/// hips 6°), and positive shoulder / hip / elbow / knee offsets are outwards.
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
    /// Jumping jacks: both arms swing up from 30° to 160° abduction and both legs open
    /// from 6° to 22°, in phase, period 1.2 s; the body hops up to 3% of its height
    /// twice per cycle (period 0.6 s).
    JumpingJacks,
    /// Squats down and up, period 3 s: hips open by up to 28° (to 34°) while the knees
    /// bend inwards by up to 56° (the shins come back under the body), the root drops
    /// by up to 4.5% of the body height, and both arms rise by up to 50° (to 80°).
    Squat,
    /// Sways from side to side, period 3 s: torso lean ±10°, head compensating ∓5°,
    /// root ±3% of the body height sideways; both arms open by up to 10° (period 3 s).
    Sway,
    /// Side-steps across the room: the root moves sideways ±50% of the body height
    /// (period 8 s) while the legs open and close (hips 6°–18°) and the arms swing
    /// (30°–45°), period 0.8 s. May come close to the frame edges.
    SideStep,
    /// Fast arm swings: both arms rise from 30° to 115° abduction in the same phase,
    /// elbows bending by up to 40° (to 46°), period 0.5 s (2 Hz); nothing else moves.
    FastArms,
    /// The arms come down against the torso (abduction 30° → 6°, elbows 6° → 16°) over
    /// 1 s, stay there, and go back up from 4 s to 5 s; the cycle repeats every 6 s.
    /// Deliberately self-occluding (the arms touch the torso).
    ArmsRest,
    /// Only the image-right arm moves: abduction 30°–150° (period 2.5 s) with the
    /// elbow bending by up to 60° (period 1.25 s).
    OneArm,
    /// Bends sideways towards the image right, period 3 s: torso lean up to 22°, head
    /// compensating up to −8°, image-left arm rising by up to 40° (to 70°).
    Bend,
    /// Kicks with the image-right leg, period 1.5 s: hip abduction 6°–51°, knee bending
    /// outwards by up to 30°, torso leaning away by up to 6°, both arms rising by up to
    /// 20° (to 50°).
    Kick,
    /// Rigid translation of the whole figure, no joint motion. May leave the frame.
    Translate {
        /// Horizontal speed, pixels per second.
        dx_px_per_s: f64,
        /// Vertical speed, pixels per second.
        dy_px_per_s: f64,
    },
}

impl Motion {
    /// Every motion but [`Motion::Translate`] (which takes speeds), in declaration order.
    pub const SCRIPTED: [Motion; 13] = [
        Motion::Still,
        Motion::Wave,
        Motion::Dance,
        Motion::ElbowBend,
        Motion::JumpingJacks,
        Motion::Squat,
        Motion::Sway,
        Motion::SideStep,
        Motion::FastArms,
        Motion::ArmsRest,
        Motion::OneArm,
        Motion::Bend,
        Motion::Kick,
    ];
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
            Motion::Wave
            | Motion::ElbowBend
            | Motion::FastArms
            | Motion::ArmsRest
            | Motion::OneArm => self.arms(t, height_px, &mut a, &mut root),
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
            Motion::Dance
            | Motion::JumpingJacks
            | Motion::Squat
            | Motion::Sway
            | Motion::SideStep
            | Motion::Bend
            | Motion::Kick => self.whole_body(t, height_px, &mut a, &mut root),
        }
        (a, root)
    }

    /// The motions of the arms alone (a wave with a little sway).
    fn arms(&self, t: f64, height_px: f64, a: &mut JointAngles, root: &mut Vector2<f64>) {
        match *self {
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
            Motion::ElbowBend => {
                let b = rise(t, 3.0);
                a.right_shoulder = 15.0 * DEG * b;
                a.right_elbow = 110.0 * DEG * b;
            }
            Motion::FastArms => {
                let r = rise(t, 0.5);
                a.left_shoulder = 85.0 * DEG * r;
                a.right_shoulder = 85.0 * DEG * r;
                a.left_elbow = 40.0 * DEG * r;
                a.right_elbow = 40.0 * DEG * r;
            }
            Motion::ArmsRest => {
                let tc = t.rem_euclid(6.0);
                let r = ramp(tc, 1.0) - ramp(tc - 4.0, 1.0);
                a.left_shoulder = -24.0 * DEG * r;
                a.right_shoulder = -24.0 * DEG * r;
                a.left_elbow = 10.0 * DEG * r;
                a.right_elbow = 10.0 * DEG * r;
            }
            Motion::OneArm => {
                a.right_shoulder = 120.0 * DEG * rise(t, 2.5);
                a.right_elbow = 60.0 * DEG * rise(t, 1.25);
            }
            _ => {}
        }
    }

    /// The motions of the whole body: legs, torso and arms together.
    fn whole_body(&self, t: f64, height_px: f64, a: &mut JointAngles, root: &mut Vector2<f64>) {
        match *self {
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
            Motion::JumpingJacks => {
                let r = rise(t, 1.2);
                a.left_shoulder = 130.0 * DEG * r;
                a.right_shoulder = 130.0 * DEG * r;
                a.left_hip = 16.0 * DEG * r;
                a.right_hip = 16.0 * DEG * r;
                root.y = -0.03 * height_px * rise(t, 0.6);
            }
            Motion::Squat => {
                let r = rise(t, 3.0);
                a.left_hip = 28.0 * DEG * r;
                a.right_hip = 28.0 * DEG * r;
                a.left_knee = -56.0 * DEG * r;
                a.right_knee = -56.0 * DEG * r;
                a.left_shoulder = 50.0 * DEG * r;
                a.right_shoulder = 50.0 * DEG * r;
                root.y = 0.045 * height_px * r;
            }
            Motion::Sway => {
                let sway = (TAU * t / 3.0).sin();
                a.torso_lean = 10.0 * DEG * sway;
                a.neck = -5.0 * DEG * sway;
                root.x = 0.03 * height_px * sway;
                let arms = rise(t, 3.0);
                a.left_shoulder = 10.0 * DEG * arms;
                a.right_shoulder = 10.0 * DEG * arms;
            }
            Motion::SideStep => {
                root.x = 0.5 * height_px * (TAU * t / 8.0).sin();
                let r = rise(t, 0.8);
                a.left_hip = 12.0 * DEG * r;
                a.right_hip = 12.0 * DEG * r;
                a.left_shoulder = 15.0 * DEG * r;
                a.right_shoulder = 15.0 * DEG * r;
            }
            Motion::Bend => {
                let r = rise(t, 3.0);
                a.torso_lean = 22.0 * DEG * r;
                a.neck = -8.0 * DEG * r;
                a.left_shoulder = 40.0 * DEG * r;
            }
            Motion::Kick => {
                let r = rise(t, 1.5);
                a.right_hip = 45.0 * DEG * r;
                a.right_knee = 30.0 * DEG * rise(t, 0.75) * r;
                a.torso_lean = -6.0 * DEG * r;
                a.left_shoulder = 20.0 * DEG * r;
                a.right_shoulder = 20.0 * DEG * r;
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motions_start_at_reference_and_are_smooth() {
        let mut all = Motion::SCRIPTED.to_vec();
        all.push(Motion::Translate {
            dx_px_per_s: 10.0,
            dy_px_per_s: -3.0,
        });
        for m in all {
            let (a, r) = m.offset(0.0, 300.0);
            assert!(a.to_array().iter().all(|v| v.abs() < 1e-12), "{m:?}");
            assert!(r.norm() < 1e-12);
            // Smooth: small changes between frames at 30 fps (60 fps for the 2 Hz
            // FastArms, whose shoulders move up to 0.31 rad per 30 fps frame).
            let fps = if m == Motion::FastArms { 60.0 } else { 30.0 };
            for k in 0..300 {
                let t = k as f64 / fps;
                let (a0, r0) = m.offset(t, 300.0);
                let (a1, r1) = m.offset(t + 1.0 / fps, 300.0);
                for (x, y) in a0.to_array().iter().zip(a1.to_array()) {
                    assert!((x - y).abs() < 0.25, "{m:?} jumps at {t}");
                }
                assert!((r0 - r1).norm() < 10.0);
            }
        }
    }

    #[test]
    fn new_motions_are_continuous_and_bounded() {
        let new = &Motion::SCRIPTED[4..];
        let h = 300.0;
        for &m in new {
            let (a, r) = m.offset(0.0, h);
            assert!(a.to_array().iter().all(|v| *v == 0.0), "{m:?} at t = 0");
            assert!(r.norm() == 0.0, "{m:?} root at t = 0");
            // A 1 ms step changes no angle by more than 0.01 rad and the root by less
            // than 1 px, over 13 s (covers ArmsRest's 6 s wrap-around twice).
            let mut moved = false;
            for k in 0..13_000 {
                let t = k as f64 / 1000.0;
                let (a0, r0) = m.offset(t, h);
                let (a1, r1) = m.offset(t + 1e-3, h);
                for (x, y) in a0.to_array().iter().zip(a1.to_array()) {
                    assert!((x - y).abs() < 0.01, "{m:?} jumps at {t}");
                    assert!(x.abs() < 2.3, "{m:?} angle out of range at {t}");
                }
                assert!((r0 - r1).norm() < 1.0, "{m:?} root jumps at {t}");
                moved |= a0.to_array().iter().any(|v| v.abs() > 0.1);
            }
            assert!(moved, "{m:?} does not move");
        }
        // ArmsRest: down (abduction 30° − 24° = 6°) and held, back up by 5 s, repeating.
        let (a, _) = Motion::ArmsRest.offset(2.5, h);
        assert!((a.left_shoulder + 24.0 * DEG).abs() < 1e-12);
        assert!(Motion::ArmsRest.offset(5.5, h).0.left_shoulder.abs() < 1e-12);
        assert_eq!(
            Motion::ArmsRest.offset(2.5, h),
            Motion::ArmsRest.offset(8.5, h)
        );
        // OneArm moves nothing but the image-right arm.
        let (a, r) = Motion::OneArm.offset(1.1, h);
        let arr = a.to_array();
        assert!(arr[3] > 0.5 && arr[5] > 0.0 && r.norm() == 0.0);
        assert!(arr
            .iter()
            .enumerate()
            .all(|(i, v)| i == 3 || i == 5 || *v == 0.0));
    }
}
