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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::pt;
    use proptest::prelude::*;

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
