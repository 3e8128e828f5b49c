//! Keeping the subject inside its still: a whole-body translation scaled by the size
//! ratio (a small performer, a tall subject) can carry the subject out of the picture.

use nalgebra::Vector2;

use crate::geom::{finite, pt, Point};
use crate::warp::RigidParts;

/// Within this many pixels of the picture's edge, a still's subject counts as cut by
/// that edge.
const CUT_PX: f64 = 1.5;

fn bounds(points: &[Point]) -> Option<(Vector2<f64>, Vector2<f64>)> {
    let mut lo = Vector2::new(f64::INFINITY, f64::INFINITY);
    let mut hi = Vector2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
    for p in points.iter().filter(|p| finite(p)) {
        lo = lo.inf(&p.coords);
        hi = hi.sup(&p.coords);
    }
    (lo.x.is_finite() && hi.x.is_finite()).then_some((lo, hi))
}

/// The mean of `now` minus the mean of `still` over the vertices finite in both.
fn translation(now: &[Point], still: &[Point]) -> Option<Vector2<f64>> {
    let mut sum = Vector2::zeros();
    let mut n = 0.0;
    for (a, b) in now.iter().zip(still) {
        if finite(a) && finite(b) {
            sum += a - b;
            n += 1.0;
        }
    }
    (n > 0.0).then(|| sum / n)
}

/// The shift along one axis that brings `[lo, hi]` inside `[0, max]`, leaving alone
/// the sides where the still's subject is already cut (`open_lo`, `open_hi`); a box
/// larger than the picture between two closed sides is centred.
fn axis_shift(lo: f64, hi: f64, max: f64, open_lo: bool, open_hi: bool) -> f64 {
    match (open_lo, open_hi) {
        (false, false) if hi - lo > max => 0.5 * (max - lo - hi),
        (false, _) if lo < 0.0 => -lo,
        (_, false) if hi > max => max - hi,
        _ => 0.0,
    }
}

/// Limits the subject's whole-body translation so that it stays in the picture: the
/// still's bounding box of the subject (`still`, the same vertices there), moved by
/// the pose's translation (the mean of `now` − the mean of `still`), must lie inside
/// `[0, width − 1] × [0, height − 1]`; when it does not, `now` is shifted back by the
/// smallest shift that makes it. Limbs may still reach out of the picture. Sides where
/// the subject in the still is cut by the picture's edge (a webcam framing cut at the
/// hips) stay open. Returns the shift (zero when nothing had to move).
pub fn keep_in_frame(now: &mut [Point], still: &[Point], width: u32, height: u32) -> Vector2<f64> {
    let (Some((slo, shi)), Some(t)) = (bounds(still), translation(now, still)) else {
        return Vector2::zeros();
    };
    let (lo, hi) = (slo + t, shi + t);
    let (mx, my) = (
        width.saturating_sub(1) as f64,
        height.saturating_sub(1) as f64,
    );
    let d = Vector2::new(
        axis_shift(lo.x, hi.x, mx, slo.x <= CUT_PX, shi.x >= mx - CUT_PX),
        axis_shift(lo.y, hi.y, my, slo.y <= CUT_PX, shi.y >= my - CUT_PX),
    );
    if d != Vector2::zeros() {
        for p in now.iter_mut() {
            *p += d;
        }
    }
    d
}

/// As [`keep_in_frame`] for the rigid parts: the still's whole subject (the union of
/// its parts' boxes), carried by the torso's motion (turn included), must lie inside
/// the picture. Returns the shift that brings it back (zero when nothing has to
/// move); the caller applies it to the parts and to the drawn vertices alike.
///
/// The vertices alone would not do: after a while the tracker's vertices that the
/// subject still has may all lie on the torso, and the legs and the head then leave
/// the picture while the vertices' box stays inside.
pub fn keep_parts_in_frame(parts: &RigidParts, width: u32, height: u32) -> Vector2<f64> {
    let Some(torso) = parts.motions.first() else {
        return Vector2::zeros();
    };
    let boxes = parts.layout.parts.iter().map(|p| p.bbox);
    let boxes = boxes.filter(|b| b[2] > b[0] || b[3] > b[1]);
    let Some(b) = boxes.reduce(|a, b| {
        [
            a[0].min(b[0]),
            a[1].min(b[1]),
            a[2].max(b[2]),
            a[3].max(b[3]),
        ]
    }) else {
        return Vector2::zeros();
    };
    let [x0, y0, x1, y1] = b.map(f64::from);
    let corners = [pt(x0, y0), pt(x1, y0), pt(x0, y1), pt(x1, y1)];
    let moved: Vec<Point> = corners.iter().map(|c| torso.apply(c)).collect();
    let (Some((lo, hi)), Some((slo, shi))) = (bounds(&moved), bounds(&corners)) else {
        return Vector2::zeros();
    };
    let (mx, my) = (
        width.saturating_sub(1) as f64,
        height.saturating_sub(1) as f64,
    );
    Vector2::new(
        axis_shift(lo.x, hi.x, mx, slo.x <= CUT_PX, shi.x >= mx - CUT_PX),
        axis_shift(lo.y, hi.y, my, slo.y <= CUT_PX, shi.y >= my - CUT_PX),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::pt;
    use proptest::prelude::*;

    /// A torso `[20, 20, 60, 80]` and an arm `[60, 30, 90, 40]` in a 100×100 still,
    /// the torso moved by `torso`.
    fn two_parts(torso: crate::warp::PartMotion) -> RigidParts {
        use crate::warp::{PartLayout, PartMotion, PartSpec};
        let spec = |parent, bbox| PartSpec {
            parent,
            joint_still: pt(40.0, 50.0),
            joint_radius_px: 2.0,
            bbox,
        };
        RigidParts {
            layout: std::sync::Arc::new(PartLayout {
                labels: image::GrayImage::new(100, 100),
                parts: vec![
                    spec(None, [20, 20, 60, 80]),
                    spec(Some(0), [60, 30, 90, 40]),
                ],
                order: vec![1, 0],
            }),
            motions: vec![torso, PartMotion::identity(pt(60.0, 35.0))],
        }
    }

    #[test]
    fn the_parts_whole_still_box_carried_by_the_torso_stays_inside() {
        use crate::warp::PartMotion;
        let shift = |dx: f64, dy: f64| PartMotion {
            angle_rad: 0.0,
            pivot_still: pt(40.0, 50.0),
            pivot_now: pt(40.0 + dx, 50.0 + dy),
        };
        assert_eq!(
            keep_parts_in_frame(&two_parts(shift(5.0, 5.0)), 100, 100),
            Vector2::zeros()
        );
        // Down by 40: the box [20, 60, 90, 120] comes back to the bottom edge (99).
        let d = keep_parts_in_frame(&two_parts(shift(0.0, 40.0)), 100, 100);
        assert!((d - Vector2::new(0.0, -21.0)).norm() < 1e-9, "{d:?}");
        // Right by 20: the arm's box counts too (90 + 20 > 99).
        let d = keep_parts_in_frame(&two_parts(shift(20.0, 0.0)), 100, 100);
        assert!((d - Vector2::new(-11.0, 0.0)).norm() < 1e-9, "{d:?}");
        // Turned a quarter about its pivot: the box [20, 20, 90, 80] becomes
        // [10, 30, 70, 100] (y 30 − 40 … 50 + 30 … ), whose bottom leaves by 1.
        let turned = PartMotion {
            angle_rad: std::f64::consts::FRAC_PI_2,
            pivot_still: pt(40.0, 50.0),
            pivot_now: pt(40.0, 50.0),
        };
        let d = keep_parts_in_frame(&two_parts(turned), 100, 100);
        assert!((d - Vector2::new(0.0, -1.0)).norm() < 1e-9, "{d:?}");
    }

    #[test]
    fn a_side_where_the_still_parts_are_cut_stays_open() {
        use crate::warp::PartMotion;
        let mut parts = two_parts(PartMotion {
            angle_rad: 0.0,
            pivot_still: pt(40.0, 50.0),
            pivot_now: pt(40.0, 90.0),
        });
        let layout = std::sync::Arc::make_mut(&mut parts.layout);
        layout.parts[0].bbox = [20, 20, 60, 99]; // cut by the bottom edge
        assert_eq!(keep_parts_in_frame(&parts, 100, 100), Vector2::zeros());
    }

    fn moved(p: &[Point], dx: f64, dy: f64) -> Vec<Point> {
        p.iter().map(|q| pt(q.x + dx, q.y + dy)).collect()
    }

    #[test]
    fn inside_is_untouched_and_a_translation_out_comes_back_to_the_edge() {
        let still = [pt(20.0, 20.0), pt(60.0, 80.0), pt(40.0, 50.0)];
        let mut v = moved(&still, -10.0, 5.0);
        assert_eq!(keep_in_frame(&mut v, &still, 100, 100), Vector2::zeros());
        let mut v = moved(&still, -50.0, 25.0);
        let d = keep_in_frame(&mut v, &still, 100, 100);
        assert_eq!(d, Vector2::new(30.0, -6.0));
        assert_eq!(v, moved(&still, -20.0, 19.0));
    }

    #[test]
    fn a_limb_may_reach_out_while_the_body_stays() {
        // One vertex (a raised hand) leaves the top; the mean barely moves.
        let still = [
            pt(20.0, 20.0),
            pt(60.0, 80.0),
            pt(40.0, 50.0),
            pt(40.0, 60.0),
        ];
        let mut v = still.to_vec();
        v[0] = pt(20.0, -15.0);
        let before = v.clone();
        assert_eq!(keep_in_frame(&mut v, &still, 100, 100), Vector2::zeros());
        assert_eq!(v, before);
    }

    #[test]
    fn a_side_where_the_still_is_cut_stays_open() {
        // The still's subject is cut by the bottom edge (a webcam framing).
        let still = [pt(30.0, 40.0), pt(60.0, 99.0)];
        let mut v = moved(&still, 0.0, 30.0);
        assert_eq!(keep_in_frame(&mut v, &still, 100, 100), Vector2::zeros());
        // The top is still closed.
        let mut v = moved(&still, 0.0, -50.0);
        assert_eq!(
            keep_in_frame(&mut v, &still, 100, 100),
            Vector2::new(0.0, 10.0)
        );
    }

    proptest! {
        #[test]
        fn the_moved_still_box_ends_inside_and_shapes_are_kept(
            x in -500.0f64..500.0, y in -500.0f64..500.0,
        ) {
            let still = [pt(10.0, 10.0), pt(30.0, 50.0), pt(20.0, 30.0)];
            let mut v = moved(&still, x, y);
            let before = v.clone();
            let d = keep_in_frame(&mut v, &still, 64, 64);
            let t = Vector2::new(x, y) + d;
            prop_assert!(10.0 + t.x >= -1e-9 && 30.0 + t.x <= 63.0 + 1e-9);
            prop_assert!(10.0 + t.y >= -1e-9 && 50.0 + t.y <= 63.0 + 1e-9);
            for (a, b) in v.iter().zip(&before) {
                prop_assert!(((a - b) - d).norm() < 1e-9);
            }
        }
    }
}
