//! Tests of silhouette extraction (contour convention, holes, components, edge cases).

use super::*;
use image::Luma;
use proptest::prelude::*;

fn gray(rows: &[&str]) -> GrayImage {
    let h = rows.len() as u32;
    let w = rows.first().map_or(0, |r| r.len()) as u32;
    let mut m = GrayImage::new(w, h);
    for (y, r) in rows.iter().enumerate() {
        for (x, c) in r.chars().enumerate() {
            if c == '#' {
                m.put_pixel(x as u32, y as u32, Luma([255]));
            }
        }
    }
    m
}

/// No clean-up, no minimum area, no pieces joined: the plain region logic.
fn raw() -> SilhouetteConfig {
    SilhouetteConfig {
        open_radius_px: 0,
        close_radius_px: 0,
        min_area_fraction: 0.0,
        join_gap_frac_height: 0.0,
        ..SilhouetteConfig::default()
    }
}

fn check_contour(s: &Silhouette) {
    let (w, h) = (s.mask.width() as i32, s.mask.height() as i32);
    let inside = |x: i32, y: i32| {
        x >= 0 && y >= 0 && x < w && y < h && s.mask.get_pixel(x as u32, y as u32)[0] == 255
    };
    assert!(!s.contour.is_empty());
    // Starts at the topmost, then leftmost pixel.
    let top = (0..h).find(|&y| (0..w).any(|x| inside(x, y))).unwrap();
    let left = (0..w).find(|&x| inside(x, top)).unwrap();
    assert_eq!(s.contour[0], [left, top]);
    let n = s.contour.len();
    for i in 0..n {
        let [x, y] = s.contour[i];
        assert!(inside(x, y), "contour pixel {x},{y} outside the region");
        let on_boundary = [(1, 0), (-1, 0), (0, 1), (0, -1)]
            .iter()
            .any(|&(dx, dy)| !inside(x + dx, y + dy));
        assert!(on_boundary, "contour pixel {x},{y} is not on the boundary");
        if n > 1 {
            let [nx, ny] = s.contour[(i + 1) % n];
            let (dx, dy) = ((nx - x).abs(), (ny - y).abs());
            assert!(
                dx <= 1 && dy <= 1 && (dx, dy) != (0, 0),
                "not 8-connected at {i}"
            );
        }
    }
    // Every boundary pixel (4-adjacent to background) is on the contour.
    let set: std::collections::HashSet<[i32; 2]> = s.contour.iter().copied().collect();
    for y in 0..h {
        for x in 0..w {
            if inside(x, y)
                && [(1, 0), (-1, 0), (0, 1), (0, -1)]
                    .iter()
                    .any(|&(dx, dy)| !inside(x + dx, y + dy))
            {
                assert!(set.contains(&[x, y]), "boundary pixel {x},{y} missing");
            }
        }
    }
    // Clockwise on screen (y down): positive shoelace area in screen coordinates.
    if n >= 3 {
        let a2: i64 = (0..n)
            .map(|i| {
                let [x0, y0] = s.contour[i];
                let [x1, y1] = s.contour[(i + 1) % n];
                x0 as i64 * y1 as i64 - x1 as i64 * y0 as i64
            })
            .sum();
        assert!(a2 >= 0, "contour is counter-clockwise on screen");
    }
}

#[test]
fn square_contour_convention() {
    let m = gray(&[".....", ".###.", ".###.", ".###.", "....."]);
    let s = Silhouette::from_mask(&m, &raw()).unwrap();
    assert_eq!(
        s.contour.points(),
        vec![
            [1, 1],
            [2, 1],
            [3, 1],
            [3, 2],
            [3, 3],
            [2, 3],
            [1, 3],
            [1, 2]
        ]
    );
    assert_eq!(s.area, 9);
    assert_eq!(s.bbox, [1, 1, 3, 3]);
    check_contour(&s);
}

#[test]
fn holes_are_filled() {
    let m = gray(&["######", "#....#", "#.##.#", "#....#", "######"]);
    let s = Silhouette::from_mask(&m, &raw()).unwrap();
    assert_eq!(s.area, 30);
    assert!(s.mask.pixels().all(|p| p[0] == 255));
    assert_eq!(s.contour.len(), 18);
    check_contour(&s);
}

#[test]
fn largest_component_is_chosen() {
    let m = gray(&["##....", "##....", "...###", "...###", "...###"]);
    let s = Silhouette::from_mask(&m, &raw()).unwrap();
    assert_eq!(s.area, 9);
    assert_eq!(s.bbox, [3, 2, 5, 4]);
    assert_eq!(s.mask.get_pixel(0, 0)[0], 0);
    check_contour(&s);
}

#[test]
fn diagonal_pixels_are_one_component() {
    let m = gray(&["#...", ".#..", "..##"]);
    let s = Silhouette::from_mask(&m, &raw()).unwrap();
    assert_eq!(s.area, 4);
    assert_eq!(
        s.contour.points(),
        vec![[0, 0], [1, 1], [2, 2], [3, 2], [2, 2], [1, 1]]
    );
}

#[test]
fn min_area_rejects_small_regions() {
    let m = gray(&["##........", "##........", "..........", ".........."]);
    let cfg = SilhouetteConfig {
        min_area_fraction: 0.1,
        ..raw()
    };
    assert_eq!(cfg.min_area_px(10, 4), 4);
    assert!(Silhouette::from_mask(&m, &cfg).is_some());
    let cfg = SilhouetteConfig {
        min_area_fraction: 0.11,
        ..raw()
    };
    assert!(Silhouette::from_mask(&m, &cfg).is_none());
}

#[test]
fn one_pixel_mask() {
    let m = gray(&["#"]);
    let s = Silhouette::from_mask(&m, &raw()).unwrap();
    assert_eq!(
        (s.area, s.bbox, s.contour.points()),
        (1, [0, 0, 0, 0], &[[0, 0]][..])
    );
    let m = gray(&["."]);
    assert!(Silhouette::from_mask(&m, &raw()).is_none());
    // A lone pixel does not survive the default opening.
    let m = gray(&["...", ".#.", "..."]);
    assert!(Silhouette::from_mask(
        &m,
        &SilhouetteConfig {
            min_area_fraction: 0.0,
            ..Default::default()
        }
    )
    .is_none());
}

#[test]
fn empty_and_degenerate_sizes() {
    for (w, h) in [(0, 0), (0, 3), (3, 0)] {
        assert!(
            Silhouette::from_mask(&GrayImage::new(w, h), &SilhouetteConfig::default()).is_none()
        );
    }
}

#[test]
fn full_frame_mask() {
    let (w, h) = (67, 41);
    let m = GrayImage::from_pixel(w, h, Luma([255]));
    let s = Silhouette::from_mask(&m, &SilhouetteConfig::default()).unwrap();
    assert_eq!(s.area, w * h);
    assert_eq!(s.bbox, [0, 0, w - 1, h - 1]);
    assert_eq!(s.contour.len() as u32, 2 * (w + h) - 4);
    assert_eq!(s.contour[1], [1, 0]);
    check_contour(&s);
}

#[test]
fn mask_touching_the_border() {
    let mut m = GrayImage::new(30, 20);
    for y in 0..20 {
        for x in 0..12 {
            m.put_pixel(x, y, Luma([255]));
        }
    }
    let s = Silhouette::from_mask(&m, &SilhouetteConfig::default()).unwrap();
    assert_eq!(s.area, 240);
    assert_eq!(s.bbox, [0, 0, 11, 19]);
    check_contour(&s);
}

#[test]
fn closing_bridges_gaps_and_opening_removes_specks() {
    let mut m = GrayImage::new(60, 40);
    for y in 5..35 {
        for x in 10..50 {
            if x != 30 {
                m.put_pixel(x, y, Luma([255]));
            }
        }
    }
    m.put_pixel(2, 2, Luma([255]));
    let s = Silhouette::from_mask(&m, &SilhouetteConfig::default()).unwrap();
    assert_eq!(s.area, 40 * 30);
    assert_eq!(s.mask.get_pixel(2, 2)[0], 0);
    check_contour(&s);
}

#[test]
fn scratch_reuse_gives_same_result_across_sizes() {
    let mut scratch = SilhouetteScratch::new();
    let mut out = Silhouette::default();
    let a = gray(&["....", ".##.", ".##.", "...."]);
    let b = gray(&["######", "#....#", "######"]);
    for m in [&a, &b, &a] {
        assert!(Silhouette::from_mask_into(
            m,
            &raw(),
            &mut scratch,
            &mut out
        ));
        assert_eq!(out, Silhouette::from_mask(m, &raw()).unwrap());
    }
}

fn random_mask(w: u32, h: u32, seed: u64, blobs: usize) -> GrayImage {
    let mut st = seed | 1;
    let mut next = move || {
        st ^= st << 13;
        st ^= st >> 7;
        st ^= st << 17;
        st
    };
    let mut m = GrayImage::new(w, h);
    for _ in 0..blobs {
        let cx = (next() % w as u64) as i64;
        let cy = (next() % h as u64) as i64;
        let r = (next() % 6) as i64;
        for y in cy - r..=cy + r {
            for x in cx - r..=cx + r {
                if x >= 0
                    && y >= 0
                    && x < w as i64
                    && y < h as i64
                    && (x - cx).pow(2) + (y - cy).pow(2) <= r * r
                {
                    m.put_pixel(x as u32, y as u32, Luma([255]));
                }
            }
        }
    }
    for _ in 0..(w * h / 8) {
        let i = (next() % (w as u64 * h as u64)) as u32;
        let p = m.get_pixel_mut(i % w, i / w);
        p[0] = 255 - p[0];
    }
    m
}

proptest! {
    #[test]
    fn random_masks_give_valid_contours(
        w in 1u32..60, h in 1u32..50, seed in any::<u64>(), blobs in 0usize..12,
        ro in 0u32..3, rc in 0u32..3,
    ) {
        let m = random_mask(w, h, seed, blobs);
        let cfg = SilhouetteConfig { open_radius_px: ro, close_radius_px: rc, ..raw() };
        if let Some(s) = Silhouette::from_mask(&m, &cfg) {
            check_contour(&s);
            let count = s.mask.pixels().filter(|p| p[0] == 255).count() as u32;
            prop_assert_eq!(count, s.area);
            // The filled mask is one 8-connected region whose background is all
            // 4-connected to the border: the reference finds the same region again.
            let v: Vec<bool> = s.mask.pixels().map(|p| p[0] == 255).collect();
            let again = label::reference::largest_filled(&v, w as usize, h as usize).unwrap();
            prop_assert_eq!(again, v);
        }
    }

    #[test]
    fn joined_fragments_match_a_plain_reference(
        w in 1u32..70, h in 1u32..40, seed in any::<u64>(), blobs in 0usize..14,
        frac in 0.0f64..0.2,
    ) {
        let m = random_mask(w, h, seed, blobs);
        let cfg = SilhouetteConfig { join_gap_frac_height: frac, ..raw() };
        let v: Vec<bool> = m.pixels().map(|p| p[0] != 0).collect();
        let got = Silhouette::from_mask(&m, &cfg)
            .map(|s| s.mask.pixels().map(|p| p[0] == 255).collect::<Vec<_>>());
        prop_assert_eq!(got, joined_reference(&v, w as usize, h as usize, frac));
    }

    #[test]
    fn optimised_extraction_matches_reference(w in 1u32..70, h in 1u32..40, seed in any::<u64>(), blobs in 0usize..10) {
        let m = random_mask(w, h, seed, blobs);
        let cfg = SilhouetteConfig { open_radius_px: 1, close_radius_px: 1, ..raw() };
        let v: Vec<bool> = m.pixels().map(|p| p[0] != 0).collect();
        let cleaned = cleanup::reference::open_close(&v, w as usize, h as usize, 1, 1);
        let want = label::reference::largest_filled(&cleaned, w as usize, h as usize);
        let got = Silhouette::from_mask(&m, &cfg).map(|s| s.mask.pixels().map(|p| p[0] == 255).collect::<Vec<_>>());
        prop_assert_eq!(got, want);
    }
}

/// The largest component filled, with every other component of at least gap² pixels
/// that has a pixel within gap (the fraction `frac` of the region's height) of one of
/// the largest's: by brute force.
fn joined_reference(v: &[bool], w: usize, h: usize, frac: f64) -> Option<Vec<bool>> {
    let filled = label::reference::largest_filled(v, w, h)?;
    let (lab, areas) = label::reference::flood_labels(v, w, h, true);
    let chosen = (0..w * h)
        .filter(|&i| filled[i] && v[i])
        .map(|i| lab[i])
        .max_by_key(|&l| areas[l as usize])?;
    let rows: Vec<usize> = (0..h)
        .filter(|&y| filled[y * w..(y + 1) * w].contains(&true))
        .collect();
    let gap = (frac * (rows[rows.len() - 1] - rows[0] + 1) as f64).round() as i64;
    let mut out = filled.clone();
    if gap == 0 {
        return Some(out);
    }
    let lab = &lab[..];
    let pixels = |l: u32| (0..w * h).filter(move |&i| lab[i] == l);
    let xy = |i: usize| ((i % w) as i64, (i / w) as i64);
    for q in 1..areas.len() as u32 {
        if q == chosen || i64::from(areas[q as usize]) < gap * gap {
            continue;
        }
        let near = pixels(q).any(|i| {
            pixels(chosen).any(|j| {
                let ((x, y), (a, b)) = (xy(i), xy(j));
                (x - a).pow(2) + (y - b).pow(2) <= gap * gap
            })
        });
        if near {
            pixels(q).for_each(|i| out[i] = true);
        }
    }
    Some(out)
}

#[test]
fn an_arm_cut_off_at_the_shoulder_is_joined_to_the_mask_not_the_outline() {
    // 60×40: a body 30 px tall and an arm 3 px from it; a speck 2 px from the body
    // (under gap² pixels); a blob 12 px away.
    let body = [5, 5, 14, 34];
    let arm = [17, 8, 40, 10];
    let frames = boxes(&[body, arm, [5, 37, 5, 38], [27, 20, 35, 30]]);
    let alone = Silhouette::from_mask(&frames, &raw()).unwrap();
    let cfg = SilhouetteConfig {
        join_gap_frac_height: 0.1,
        ..raw()
    };
    let joined = Silhouette::from_mask(&frames, &cfg).unwrap();
    let set = |s: &Silhouette, x, y| s.mask.get_pixel(x, y).0[0] == 255;
    assert!(
        !set(&alone, 30, 9) && set(&joined, 30, 9),
        "the arm is joined"
    );
    assert!(!set(&joined, 5, 37), "a speck smaller than gap² is not");
    assert!(!set(&joined, 30, 25), "a blob farther than the gap is not");
    assert_eq!(
        joined.contour, alone.contour,
        "the outline is the body's alone"
    );
    assert_eq!((joined.area, joined.bbox), (alone.area, alone.bbox));
}

/// A 60×40 mask with filled boxes `[x0, y0, x1, y1]` (inclusive).
fn boxes(b: &[[u32; 4]]) -> GrayImage {
    let mut m = GrayImage::new(60, 40);
    for r in b {
        for y in r[1]..=r[3] {
            for x in r[0]..=r[2] {
                m.put_pixel(x, y, Luma([255]));
            }
        }
    }
    m
}

/// The silhouettes' centroids x of a sequence of masks through one scratch (None: none).
fn follow_xs(
    cfg: &SilhouetteConfig,
    frames: &[GrayImage],
    first: Option<[f64; 2]>,
) -> Vec<Option<f64>> {
    let mut scratch = SilhouetteScratch::new();
    scratch.restart_follow(first);
    let mut out = Silhouette::default();
    frames
        .iter()
        .map(|m| {
            Silhouette::from_mask_into(m, cfg, &mut scratch, &mut out).then(|| {
                let (x0, x1) = (out.bbox[0], out.bbox[2]);
                f64::from(x0 + x1) / 2.0
            })
        })
        .collect()
}

#[test]
fn a_larger_second_person_does_not_take_over() {
    let a = [5, 10, 12, 30]; // the performer (8×21)
    let b = [35, 5, 50, 35]; // a larger person entering (16×31)
    let mut frames = vec![boxes(&[a]), boxes(&[a])];
    frames.extend((0..3).map(|_| boxes(&[a, b])));
    let xs = follow_xs(&raw(), &frames, None);
    assert!(xs.iter().all(|x| *x == Some(8.5)), "{xs:?}");
    // Without following, the larger one is taken.
    let cfg = SilhouetteConfig {
        follow: false,
        ..raw()
    };
    assert_eq!(follow_xs(&cfg, &frames, None)[4], Some(42.5));
}

#[test]
fn when_the_followed_person_leaves_nobody_is_taken_then_the_nearest() {
    let a = [5, 10, 12, 30];
    let b = [35, 5, 50, 35];
    let c = [24, 10, 30, 30]; // nearer to where the performer was than b
    let cfg = SilhouetteConfig {
        reacquire_after_frames: 3,
        ..raw()
    };
    let mut frames = vec![boxes(&[a, b]), boxes(&[a, b])];
    frames.extend((0..3).map(|_| boxes(&[b]))); // the performer left
    frames.push(boxes(&[b, c]));
    let xs = follow_xs(&cfg, &frames, Some([8.0, 20.0]));
    assert_eq!(xs[..2], [Some(8.5), Some(8.5)]);
    assert_eq!(
        xs[2..5],
        [None, None, None],
        "lost while another person remains"
    );
    assert_eq!(
        xs[5],
        Some(27.0),
        "re-acquired: the person nearest to where it left"
    );
}

#[test]
fn performer_at_chooses_whom_to_follow() {
    let a = [5, 10, 12, 30];
    let b = [35, 5, 50, 35];
    let frames = vec![boxes(&[a, b]), boxes(&[a, b])];
    let xs = follow_xs(&raw(), &frames, Some([40.0, 20.0]));
    assert_eq!(xs, [Some(42.5), Some(42.5)]);
    let xs = follow_xs(&raw(), &frames, Some([2.0, 20.0]));
    assert_eq!(xs, [Some(8.5), Some(8.5)]);
}

#[test]
fn a_walking_performer_is_followed_past_a_standing_one() {
    // The performer walks right by 2 px a frame towards a person standing still.
    let stand = [40, 2, 55, 38];
    let frames: Vec<GrayImage> = (0..10u32)
        .map(|k| boxes(&[[4 + 2 * k, 10, 11 + 2 * k, 30], stand]))
        .collect();
    let xs = follow_xs(&raw(), &frames, Some([7.0, 20.0]));
    for (k, x) in xs.iter().enumerate() {
        assert_eq!(*x, Some(7.5 + 2.0 * k as f64), "{xs:?}");
    }
}

#[test]
fn an_arm_that_joins_and_leaves_the_silhouette_does_not_lose_the_performer() {
    // A tall body with an arm held out; frame by frame the background model loses
    // the shoulder and finds it again, so the arm joins the body's component and
    // leaves it. Each time the centroid moves 4 px at once (a jump may be 7.2 px, a
    // fifth of the 36 px box), and the velocity taken from one such move predicts
    // the next 8 px away on the wrong side.
    let body = [5, 2, 14, 37];
    let joined = boxes(&[body, [15, 2, 40, 5]]);
    let split = boxes(&[body, [16, 2, 40, 5]]);
    let frames = [&joined, &joined, &split, &joined, &split, &joined].map(|m| m.clone());
    let xs = follow_xs(&raw(), &frames, None);
    let (j, s) = (Some(22.5), Some(9.5));
    assert_eq!(xs, [j, j, s, j, s, j]);
}

#[test]
fn a_performer_hidden_for_a_few_frames_is_found_where_it_was() {
    // One step of 3 px right gives a velocity that, extrapolated over the hidden
    // frames, ends far from where the performer reappears: back where it stood.
    let at = |x: u32| boxes(&[[x, 10, x + 7, 30], [45, 5, 58, 35]]);
    let other = || boxes(&[[45, 5, 58, 35]]);
    let frames = vec![at(5), at(5), at(8), other(), other(), other(), at(5)];
    let xs = follow_xs(&raw(), &frames, Some([8.0, 20.0]));
    assert_eq!(
        xs,
        [
            Some(8.5),
            Some(8.5),
            Some(11.5),
            None,
            None,
            None,
            Some(8.5)
        ]
    );
}

/// Each frame's miss reason and merge flag through one scratch.
fn misses(cfg: &SilhouetteConfig, frames: &[GrayImage]) -> Vec<(Option<Miss>, bool)> {
    let mut scratch = SilhouetteScratch::new();
    let mut out = Silhouette::default();
    frames
        .iter()
        .map(|m| {
            Silhouette::from_mask_into(m, cfg, &mut scratch, &mut out);
            (scratch.miss(), scratch.grew())
        })
        .collect()
}

#[test]
fn a_missing_silhouette_says_why() {
    // 60×40 = 2400 px; the smallest silhouette 100 px.
    let cfg = SilhouetteConfig {
        min_area_fraction: 100.0 / 2400.0,
        reacquire_after_frames: 100,
        ..raw()
    };
    let person = [5, 10, 12, 30]; // 168 px
    let small = [40, 10, 44, 19]; // 50 px: at least a quarter of 100
    let speck = [40, 10, 43, 14]; // 20 px
    let other = [35, 5, 50, 35];
    let frames = [
        boxes(&[person]),
        boxes(&[]),
        boxes(&[speck]),
        boxes(&[small]),
        boxes(&[other]), // the followed person left; another is far away
    ];
    let got: Vec<Option<Miss>> = misses(&cfg, &frames).into_iter().map(|m| m.0).collect();
    assert_eq!(
        got,
        [
            None,
            Some(Miss::OutOfView),
            Some(Miss::OutOfView),
            Some(Miss::TooSmall),
            Some(Miss::OthersOnly)
        ]
    );
}

#[test]
fn a_followed_silhouette_that_doubles_at_once_is_flagged_as_merged() {
    let a = [5, 10, 12, 30];
    let joined = [1, 10, 16, 30]; // two people side by side, one region
    let mut frames: Vec<GrayImage> = (0..12).map(|_| boxes(&[a])).collect();
    frames.push(boxes(&[joined]));
    frames.push(boxes(&[joined]));
    let got: Vec<bool> = misses(&raw(), &frames).into_iter().map(|m| m.1).collect();
    assert!(got[..12].iter().all(|g| !g), "{got:?}");
    assert_eq!(got[12..], [true, false], "flagged once, when it grows");
    // A person entering the picture grows as fast: not flagged in the first frames.
    let entering = [boxes(&[[5, 10, 8, 30]]), boxes(&[a])];
    assert!(misses(&raw(), &entering).iter().all(|m| !m.1));
}
