//! Shadow regions that are the performer: a piece of dark clothing or skin in front of
//! a lighter wall of the same hue passes the per-pixel shadow test, and dropping it
//! cuts an arm off at the shoulder or eats into the face. A cast shadow lies *beside*
//! the performer (it touches the body at the feet and the background everywhere
//! else); such a piece lies *inside* it (the body is around it). So each 8-connected
//! region of shadow pixels is given back to the foreground when at least a fraction of
//! its border (its 4-neighbours outside the region; the frame's edge counts as
//! neither) is foreground. A cast shadow that hugs the body along its length still
//! has its far side on the background, so the fraction is set well above a half.

use super::cleanup::BitMask;
use super::label::{clear_run, count_run, fill_run, Labeler, Run};

/// Reusable buffers for [`reclaim_enclosed`].
#[derive(Clone, Debug, Default)]
pub struct ReclaimScratch {
    labeler: Labeler,
    /// Per root: border pixels in the foreground, and in the background.
    contacts: Vec<[u32; 2]>,
    /// The runs given back by the last call.
    pub reclaimed: Vec<Run>,
}

/// One run's border: (foreground, background) pixels beside it.
fn run_contacts(fg: &BitMask, shadow: &BitMask, r: Run) -> [u32; 2] {
    let (w, h) = (fg.width(), fg.height());
    let mut c = [0u32; 2];
    for x in [r.x0.checked_sub(1), (r.x1 < w).then_some(r.x1)]
        .into_iter()
        .flatten()
    {
        // Beside a maximal run: never shadow.
        c[usize::from(!fg.get(x as i32, r.y as i32))] += 1;
    }
    for y in [r.y.checked_sub(1), (r.y + 1 < h).then_some(r.y + 1)]
        .into_iter()
        .flatten()
    {
        let f = count_run(fg.row(y), r.x0, r.x1);
        let s = count_run(shadow.row(y), r.x0, r.x1);
        c[0] += f;
        c[1] += r.len() - f - s;
    }
    c
}

/// Moves from `shadow` to `fg` (disjoint) each 8-connected region of `shadow` of which
/// at least `min_fg_fraction` of the border is in `fg` (all borders measured before
/// anything moves). A region with no border (the whole frame) stays shadow. Returns
/// the pixels moved; their runs are in `s.reclaimed`.
pub fn reclaim_enclosed(
    fg: &mut BitMask,
    shadow: &mut BitMask,
    min_fg_fraction: f64,
    s: &mut ReclaimScratch,
) -> u32 {
    let added = enclosed_runs(fg, shadow, min_fg_fraction, s);
    for r in &s.reclaimed {
        fill_run(fg.row_mut(r.y), r.x0, r.x1);
        clear_run(shadow.row_mut(r.y), r.x0, r.x1);
    }
    added
}

/// The runs of the regions of `shadow` to give back, into `s.reclaimed`; their pixels.
fn enclosed_runs(
    fg: &BitMask,
    shadow: &BitMask,
    min_fg_fraction: f64,
    s: &mut ReclaimScratch,
) -> u32 {
    let ReclaimScratch {
        labeler,
        contacts,
        reclaimed,
    } = s;
    reclaimed.clear();
    let (w, h) = (shadow.width(), shadow.height());
    labeler.label(shadow, 0, w, 0, h, false, true);
    contacts.clear();
    contacts.resize(labeler.runs.len(), [0, 0]);
    for (r, &root) in labeler.runs.iter().zip(&labeler.parent) {
        let c = run_contacts(fg, shadow, *r);
        let t = &mut contacts[root as usize];
        t[0] += c[0];
        t[1] += c[1];
    }
    let mut added = 0;
    for (r, &root) in labeler.runs.iter().zip(&labeler.parent) {
        let [f, b] = contacts[root as usize];
        if f + b > 0 && f64::from(f) >= min_fg_fraction * f64::from(f + b) {
            reclaimed.push(*r);
            added += r.len();
        }
    }
    added
}

/// Plain per-pixel reference of [`reclaim_enclosed`] (flood fill), for tests.
#[cfg(test)]
pub(crate) fn reclaim_enclosed_plain(
    fg: &[bool],
    shadow: &[bool],
    w: usize,
    h: usize,
    min_fg_fraction: f64,
) -> Vec<bool> {
    let mut out = fg.to_vec();
    let mut seen = vec![false; w * h];
    for start in 0..w * h {
        if !shadow[start] || seen[start] {
            continue;
        }
        let (mut region, mut stack) = (Vec::new(), vec![start]);
        seen[start] = true;
        let (mut f, mut b) = (0u32, 0u32);
        while let Some(i) = stack.pop() {
            region.push(i);
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for dy in -1..=1i64 {
                for dx in -1..=1i64 {
                    let (nx, ny) = (x + dx, y + dy);
                    if (dx, dy) == (0, 0) || nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let j = ny as usize * w + nx as usize;
                    if shadow[j] {
                        if !seen[j] {
                            seen[j] = true;
                            stack.push(j);
                        }
                    } else if dx == 0 || dy == 0 {
                        if fg[j] {
                            f += 1;
                        } else {
                            b += 1;
                        }
                    }
                }
            }
        }
        if f + b > 0 && f64::from(f) >= min_fg_fraction * f64::from(f + b) {
            for i in region {
                out[i] = true;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn bits(v: &[bool], w: u32, h: u32) -> BitMask {
        let mut m = BitMask::new(w, h);
        for (i, &b) in v.iter().enumerate() {
            m.set(i as u32 % w, i as u32 / w, b);
        }
        m
    }

    fn unpack(m: &BitMask) -> Vec<bool> {
        let (w, h) = (m.width() as i32, m.height() as i32);
        (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| m.get(x, y))
            .collect()
    }

    /// A body (a rectangle) with a dark stripe across it that reads as shadow, and a
    /// cast shadow beside its foot.
    #[test]
    fn a_stripe_inside_the_body_is_given_back_and_a_cast_shadow_is_not() {
        let (w, h) = (70u32, 50u32);
        let (mut fg, mut sh) = (BitMask::new(w, h), BitMask::new(w, h));
        for y in 5..45 {
            for x in 20..40 {
                if (20..23).contains(&y) {
                    sh.set(x, y, true); // the stripe, reaching the body's edges
                } else {
                    fg.set(x, y, true);
                }
            }
        }
        for y in 38..45 {
            for x in 40..65 {
                sh.set(x, y, true); // cast on the floor, touching the foot
            }
        }
        let (fg0, sh0) = (fg.clone(), sh.clone());
        let mut s = ReclaimScratch::default();
        // The stripe: 40 of its 46 border pixels are the body; the cast shadow: 7 of 64.
        let added = reclaim_enclosed(&mut fg, &mut sh, 0.8, &mut s);
        assert_eq!(added, 3 * 20);
        assert!(fg.get(25, 21) && fg.get(20, 20) && fg.get(39, 22));
        assert!(!sh.get(25, 21) && sh.get(41, 40));
        assert!(!fg.get(41, 40) && !fg.get(64, 44));
        // Neither region has a border all foreground.
        let (mut fg1, mut sh1) = (fg0, sh0);
        assert_eq!(reclaim_enclosed(&mut fg1, &mut sh1, 1.0, &mut s), 0);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(96))]
        /// The run-based version gives what the per-pixel flood fill gives, on random
        /// masks with blobs of both classes (widths across word boundaries).
        #[test]
        fn matches_the_plain_flood_fill(
            w in 1u32..140,
            h in 1u32..24,
            seed in any::<u64>(),
            frac in 0.0f64..1.0,
            p_fg in 0.1f64..0.6,
            p_sh in 0.1f64..0.5,
        ) {
            let mut state = seed | 1;
            let mut next = || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 53) as f64
            };
            let n = (w * h) as usize;
            let (mut f, mut s) = (vec![false; n], vec![false; n]);
            for i in 0..n {
                let r = next();
                if r < p_fg {
                    f[i] = true;
                } else if r < p_fg + p_sh {
                    s[i] = true;
                }
            }
            let want = reclaim_enclosed_plain(&f, &s, w as usize, h as usize, frac);
            let (mut fg, mut sh) = (bits(&f, w, h), bits(&s, w, h));
            let mut scratch = ReclaimScratch::default();
            let added = reclaim_enclosed(&mut fg, &mut sh, frac, &mut scratch);
            let got = unpack(&fg);
            prop_assert_eq!(&got, &want);
            let extra = want.iter().zip(&f).filter(|(a, b)| **a && !**b).count();
            prop_assert_eq!(added as usize, extra);
            let left: Vec<bool> = s.iter().zip(&want).map(|(s, g)| *s && !*g).collect();
            prop_assert_eq!(unpack(&sh), left);
        }
    }
}
