//! Tracker tests on rasterised synthetic shapes and random masks.

use std::time::Instant;

use image::{GrayImage, Luma};
use proptest::prelude::*;

use super::*;
use crate::config::Validate;
use crate::geom::{cross, pt, Point};
use crate::segment::{Silhouette, SilhouetteConfig};

/// Fills the pixels whose centre lies inside any of the polygons (even-odd per polygon).
pub(crate) fn raster(w: u32, h: u32, polys: &[Vec<Point>]) -> GrayImage {
    let mut m = GrayImage::new(w, h);
    for poly in polys {
        for y in 0..h {
            for x in 0..w {
                if triangulate::point_in_polygon(&pt(x as f64, y as f64), poly) {
                    m.put_pixel(x, y, Luma([255]));
                }
            }
        }
    }
    m
}

fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<Point> {
    vec![pt(x0, y0), pt(x1, y0), pt(x1, y1), pt(x0, y1)]
}

/// A thick segment from `a` of length `len` at angle `ang` (radians), half-width `hw`.
fn limb(a: Point, len: f64, ang: f64, hw: f64) -> (Vec<Point>, Point) {
    let d = pt(ang.cos(), ang.sin());
    let n = pt(-d.y, d.x);
    let b = pt(a.x + len * d.x, a.y + len * d.y);
    (
        vec![
            pt(a.x + hw * n.x - 2.0 * d.x, a.y + hw * n.y - 2.0 * d.y),
            pt(b.x + hw * n.x, b.y + hw * n.y),
            pt(b.x - hw * n.x, b.y - hw * n.y),
            pt(a.x - hw * n.x - 2.0 * d.x, a.y - hw * n.y - 2.0 * d.y),
        ],
        b,
    )
}

/// A crude figure: torso, head, legs, and a right arm whose shoulder angle and
/// elbow angle are given.
fn figure(w: u32, h: u32, dx: f64, shoulder: f64, elbow: f64) -> GrayImage {
    let mut polys = vec![
        rect(140.0 + dx, 90.0, 180.0 + dx, 170.0),
        rect(150.0 + dx, 60.0, 170.0 + dx, 88.0),
        rect(142.0 + dx, 168.0, 157.0 + dx, 230.0),
        rect(163.0 + dx, 168.0, 178.0 + dx, 230.0),
    ];
    let (upper, e) = limb(pt(178.0 + dx, 100.0), 40.0, shoulder, 6.0);
    let (fore, _) = limb(e, 35.0, shoulder + elbow, 5.0);
    polys.push(upper);
    polys.push(fore);
    let (left, _) = limb(pt(142.0 + dx, 100.0), 60.0, std::f64::consts::PI - 1.2, 6.0);
    polys.push(left);
    raster(w, h, &polys)
}

fn sil(m: &GrayImage) -> Option<Silhouette> {
    Silhouette::from_mask(m, &SilhouetteConfig::default())
}

/// Rasterises the DTM's triangles (closed test at pixel centres).
fn dtm_mask(f: &DtmFrame, w: u32, h: u32) -> Vec<bool> {
    let mut out = vec![false; (w * h) as usize];
    for t in &f.triangles {
        let Some(p) = f.triangle_points(t) else {
            continue;
        };
        let x0 = p
            .iter()
            .map(|q| q.x)
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as u32;
        let x1 = p
            .iter()
            .map(|q| q.x)
            .fold(f64::NEG_INFINITY, f64::max)
            .ceil()
            .min(w as f64 - 1.0) as u32;
        let y0 = p
            .iter()
            .map(|q| q.y)
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as u32;
        let y1 = p
            .iter()
            .map(|q| q.y)
            .fold(f64::NEG_INFINITY, f64::max)
            .ceil()
            .min(h as f64 - 1.0) as u32;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let q = pt(x as f64, y as f64);
                let e = -1e-9;
                if cross(&p[0], &p[1], &q) >= e
                    && cross(&p[1], &p[2], &q) >= e
                    && cross(&p[2], &p[0], &q) >= e
                {
                    out[(y * w + x) as usize] = true;
                }
            }
        }
    }
    out
}

pub(crate) fn iou(f: &DtmFrame, truth: &GrayImage) -> f64 {
    let (w, h) = truth.dimensions();
    let m = dtm_mask(f, w, h);
    let (mut i, mut u) = (0usize, 0usize);
    for (k, p) in truth.as_raw().iter().enumerate() {
        let a = *p > 0;
        let b = m[k];
        i += (a && b) as usize;
        u += (a || b) as usize;
    }
    if u == 0 {
        1.0
    } else {
        i as f64 / u as f64
    }
}

fn check_frame(f: &DtmFrame) {
    for t in &f.triangles {
        let p = f.triangle_points(t).expect("triangle vertices exist");
        assert!(cross(&p[0], &p[1], &p[2]) > 0.0, "orientation");
        assert!(t.area > 0.0);
    }
    let mut ids: Vec<u32> = f.vertices.iter().map(|v| v.id).collect();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), f.vertices.len(), "unique ids");
    if let Some(r) = f.graph.root {
        assert!(r < f.triangles.len());
    }
    assert_eq!(f.graph.nodes.len(), f.triangles.len());
}

#[test]
fn states_reference_and_tracking_on_a_waving_figure() {
    let (w, h) = (320, 240);
    let cfg = DtmConfig::default();
    let mut tr = DtmTracker::new(&cfg);
    // Two empty frames: searching.
    for _ in 0..2 {
        assert_eq!(tr.update(None).state, TrackState::Searching);
    }
    let first_ids: Vec<u32>;
    let f0 = figure(w, h, 0.0, -0.3, 0.0);
    let s0 = sil(&f0).expect("figure found");
    assert_eq!(tr.update(Some(&s0)).state, TrackState::Searching);
    assert_eq!(tr.update(Some(&s0)).state, TrackState::Searching);
    let f = tr.update(Some(&s0));
    assert_eq!(f.state, TrackState::Tracking);
    assert!(f.is_reference);
    assert!(f.vertices.len() >= 6, "{}", f.vertices.len());
    first_ids = f.vertices.iter().map(|v| v.id).collect();
    assert!(tr.reference().is_some());
    let mut min_iou: f64 = 1.0;
    let mut last = tr.frame().clone();
    for k in 0..40 {
        let a = -0.3 - 0.6 * (k as f64 * 0.25).sin();
        let m = figure(w, h, 0.0, a, 0.0);
        let s = sil(&m).unwrap();
        let f = tr.update(Some(&s));
        assert_eq!(f.state, TrackState::Tracking);
        check_frame(f);
        let q = iou(f, &m);
        eprintln!(
            "wave {k}: {} vertices ({} measured), {} tris, born {:?} died {:?}, IoU {q:.3}",
            f.vertices.len(),
            f.vertices.iter().filter(|v| v.measured).count(),
            f.triangles.len(),
            f.born,
            f.died
        );
        min_iou = min_iou.min(q);
        for d in &f.died {
            let v = last.vertex(*d).unwrap();
            eprintln!(
                "   died {d}: measured {} value {:.1} pos {:?}",
                v.measured, v.critical_value, v.pos
            );
        }
        for b in &f.born {
            let v = f.vertex(*b).unwrap();
            eprintln!("   born {b}: value {:.1} pos {:?}", v.critical_value, v.pos);
        }
        last = f.clone();
    }
    let f = tr.frame();
    let survived = first_ids
        .iter()
        .filter(|id| f.vertex(**id).is_some())
        .count();
    assert!(
        survived * 2 >= first_ids.len(),
        "{survived} of {} ids survive",
        first_ids.len()
    );
    assert!(min_iou > 0.85, "IoU {min_iou}");
    // The performer leaves and comes back.
    assert_eq!(tr.update(None).state, TrackState::Lost);
    assert_eq!(tr.update(None).state, TrackState::Lost);
    let held: Vec<u32> = tr.frame().vertices.iter().map(|v| v.id).collect();
    let m = figure(w, h, 6.0, -0.3, 0.0);
    let s = sil(&m).unwrap();
    let f = tr.update(Some(&s));
    assert_eq!(f.state, TrackState::Tracking);
    check_frame(f);
    let kept = held.iter().filter(|id| f.vertex(**id).is_some()).count();
    assert!(
        kept * 2 >= held.len(),
        "{kept} of {} ids kept on re-acquisition",
        held.len()
    );
    tr.recapture_reference();
    let f = tr.update(Some(&s));
    assert!(f.is_reference);
    for t in &f.triangles {
        assert!((t.motion_ref.a - nalgebra::Matrix2::identity()).norm() < 1e-9);
    }
}

#[test]
fn elbow_bend_births_and_straightening_deaths() {
    let (w, h) = (320, 240);
    let cfg = DtmConfig {
        stable_frames: 1,
        ..DtmConfig::default()
    };
    let mut tr = DtmTracker::new(&cfg);
    let mut born = 0;
    let mut died = 0;
    let steps = 12;
    for k in 0..=steps {
        let m = figure(w, h, 0.0, 0.0, 1.4 * k as f64 / steps as f64);
        let f = tr.update(sil(&m).as_ref());
        if k > 0 {
            born += f.born.len();
        }
        eprintln!(
            "bend {k}: {} v, born {:?} died {:?}",
            f.vertices.len(),
            f.born,
            f.died
        );
        check_frame(f);
    }
    for k in (0..steps).rev() {
        let m = figure(w, h, 0.0, 0.0, 1.4 * k as f64 / steps as f64);
        let f = tr.update(sil(&m).as_ref());
        died += f.died.len();
        eprintln!(
            "straighten {k}: {} v, born {:?} died {:?}",
            f.vertices.len(),
            f.born,
            f.died
        );
        check_frame(f);
    }
    assert!(born > 0, "a bending elbow adds a vertex");
    assert!(died > 0, "a straightening elbow removes a vertex");
}

fn random_mask(seed: u64, w: u32, h: u32) -> GrayImage {
    // xorshift
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    let mut m = GrayImage::new(w, h);
    match rnd() % 6 {
        0 => {
            for p in m.pixels_mut() {
                if rnd() % 3 == 0 {
                    *p = Luma([255]);
                }
            }
        }
        1 => {
            for p in m.pixels_mut() {
                *p = Luma([255]);
            }
        }
        2 => {
            m.put_pixel(
                (rnd() % w as u64) as u32,
                (rnd() % h as u64) as u32,
                Luma([255]),
            );
        }
        _ => {
            let blobs = 1 + rnd() % 5;
            for _ in 0..blobs {
                let cx = (rnd() % (w as u64 + 20)) as i64 - 10;
                let cy = (rnd() % (h as u64 + 20)) as i64 - 10;
                let r = 1 + (rnd() % 40) as i64;
                let hole = rnd() % 2 == 0;
                for y in (cy - r).max(0)..(cy + r).min(h as i64) {
                    for x in (cx - r).max(0)..(cx + r).min(w as i64) {
                        let d2 = (x - cx).pow(2) + (y - cy).pow(2);
                        if d2 <= r * r && !(hole && d2 < r * r / 4) {
                            m.put_pixel(x as u32, y as u32, Luma([255]));
                        }
                    }
                }
            }
        }
    }
    m
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    #[test]
    fn random_mask_sequences_never_panic(seeds in proptest::collection::vec(any::<u64>(), 1..12)) {
        let (w, h) = (96, 72);
        let cfg = DtmConfig { stable_frames: 1, min_area_frac_frame: 0.0, ..DtmConfig::default() };
        let scfg = SilhouetteConfig { min_area_fraction: 0.0, open_radius_px: 0, close_radius_px: 0, ..SilhouetteConfig::default() };
        let mut tr = DtmTracker::new(&cfg);
        for s in seeds {
            let m = random_mask(s, w, h);
            let sil = Silhouette::from_mask(&m, &scfg);
            let t = Instant::now();
            let f = tr.update(if s % 7 == 0 { None } else { sil.as_ref() });
            check_frame(f);
            let dt = t.elapsed().as_secs_f64();
            prop_assert!(dt < 0.05, "frame took {dt} s");
            if let Some(sil) = &sil {
                let _ = critical_points(&sil.contour, &cfg);
            }
        }
    }
}

#[test]
fn config_defaults_validate() {
    let mut c = crate::config::Checker::new();
    DtmConfig::default().validate("dtm", &mut c);
    assert!(c.issues().is_empty(), "{:?}", c.issues());
    let bad = DtmConfig {
        lambda: -1.0,
        stable_frames: 0,
        death_factor: 2.0,
        ..DtmConfig::default()
    };
    let mut c = crate::config::Checker::new();
    bad.validate("dtm", &mut c);
    assert_eq!(c.issues().len(), 3);
}

/// `dtm.measurement = "eq2"`: every measured vertex sits on one of the new frame's
/// pseudo critical points (Eq. 2 picks among them and nothing else), and the frame's
/// counters say so; the default measures most vertices by the contour patch.
#[test]
fn eq2_measures_only_among_pseudo_critical_points() {
    let (w, h) = (320, 260);
    let cfg = DtmConfig {
        measurement: Measurement::Eq2,
        ..DtmConfig::default()
    };
    let mut tr = DtmTracker::new(&cfg);
    let mut default = DtmTracker::new(&DtmConfig::default());
    let (mut measured, mut by_patch) = (0, 0);
    for i in 0..30 {
        let a = -0.6 + 0.05 * f64::from(i);
        let s = sil(&figure(w, h, f64::from(i) * 0.7, a, 0.4)).expect("a silhouette");
        let f = tr.update(Some(&s)).clone();
        by_patch += default.update(Some(&s)).measurement.patch;
        if f.state != TrackState::Tracking || i < 4 {
            continue;
        }
        assert_eq!(f.measurement.patch, 0, "frame {i}: no contour patch");
        assert!(!f.measurement.rigid_snap, "frame {i}: no rigid snap");
        let pseudo: Vec<Point> = tr.critical().pseudo.iter().map(|c| c.pos).collect();
        for v in f.vertices.iter().filter(|v| v.measured) {
            measured += 1;
            assert!(
                pseudo.iter().any(|p| (p - v.pos).norm() < 1e-9),
                "frame {i}: vertex {} at {:?} is not a pseudo critical point",
                v.id,
                v.pos
            );
        }
        assert!(f.measurement.eq2 > 0, "frame {i}: Eq. 2 ran");
    }
    assert!(measured > 100, "{measured} measured vertices");
    assert!(by_patch > 100, "the default's patch placed {by_patch}");
}
