//! Keeping the subject inside its still: a whole-body translation scaled by the size
//! ratio (a small performer, a tall subject) can carry the subject out of the picture.

use nalgebra::Vector2;

use crate::geom::{finite, Point};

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

/// Shifts `now` by the smallest translation that puts its bounding box inside
/// `[0, width − 1] × [0, height − 1]` — except on the sides where the subject in the
/// still (`still`, the same vertices there) is cut by the picture's edge, as a webcam
/// framing cut at the hips is: those sides stay open. On an axis closed on both sides
/// where the box is larger than the picture, it is centred. Returns the shift (zero
/// when nothing had to move).
pub fn keep_in_frame(now: &mut [Point], still: &[Point], width: u32, height: u32) -> Vector2<f64> {
    let (Some((lo, hi)), Some((slo, shi))) = (bounds(now), bounds(still)) else {
        return Vector2::zeros();
    };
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::pt;
    use proptest::prelude::*;

    #[test]
    fn inside_is_untouched_and_outside_comes_back_to_the_edge() {
        let still = [pt(20.0, 20.0), pt(60.0, 80.0)];
        let mut v = vec![pt(10.0, 10.0), pt(50.0, 80.0)];
        assert_eq!(keep_in_frame(&mut v, &still, 100, 100), Vector2::zeros());
        assert_eq!(v, vec![pt(10.0, 10.0), pt(50.0, 80.0)]);
        let mut v = vec![pt(-30.0, 10.0), pt(10.0, 105.0)];
        let d = keep_in_frame(&mut v, &still, 100, 100);
        assert_eq!(d, Vector2::new(30.0, -6.0));
        assert_eq!(v, vec![pt(0.0, 4.0), pt(40.0, 99.0)]);
    }

    #[test]
    fn a_box_larger_than_the_picture_is_centred() {
        let mut v = vec![pt(-20.0, 0.0), pt(130.0, 10.0)];
        keep_in_frame(&mut v, &[pt(30.0, 10.0), pt(60.0, 20.0)], 101, 50);
        assert!((v[0].x + 25.0).abs() < 1e-12 && (v[1].x - 125.0).abs() < 1e-12);
    }

    #[test]
    fn a_side_where_the_still_is_cut_stays_open() {
        // The still's subject is cut by the bottom edge (a webcam framing).
        let still = [pt(30.0, 40.0), pt(60.0, 99.0)];
        let mut v = vec![pt(30.0, 50.0), pt(60.0, 130.0)];
        assert_eq!(keep_in_frame(&mut v, &still, 100, 100), Vector2::zeros());
        // The top is still closed.
        let mut v = vec![pt(30.0, -10.0), pt(60.0, 90.0)];
        assert_eq!(
            keep_in_frame(&mut v, &still, 100, 100),
            Vector2::new(0.0, 10.0)
        );
    }

    proptest! {
        #[test]
        fn the_box_ends_inside_and_shapes_are_kept(
            x in -500.0f64..500.0, y in -500.0f64..500.0, w in 1.0f64..60.0, h in 1.0f64..60.0,
        ) {
            let mut v = vec![pt(x, y), pt(x + w, y + h), pt(x + 0.3 * w, y + 0.7 * h)];
            let before = v.clone();
            keep_in_frame(&mut v, &[pt(10.0, 10.0), pt(20.0, 20.0)], 64, 64);
            for p in &v {
                prop_assert!(p.x >= -1e-9 && p.x <= 63.0 + 1e-9 && p.y >= -1e-9 && p.y <= 63.0 + 1e-9);
            }
            let d = v[0] - before[0];
            for (a, b) in v.iter().zip(&before) {
                prop_assert!(((a - b) - d).norm() < 1e-9);
            }
        }
    }
}
