//! Unit tests and property tests of correspondence and retargeting.

use image::{GrayImage, Luma};
use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;

use super::*;
use crate::config::Checker;
use crate::config::Validate;
use crate::dtm::{DtmConfig, DtmFrame, DtmTracker, TrackState, Vertex};
use crate::geom::{cross, pt, Affine};
use crate::segment::{Silhouette, SilhouetteConfig};
use dtm_scene::{figure_mask_into, place_standing, FigureSpec, Motion, Pose, Scene, SceneConfig};

/// A simple figure: body, arms and head (rectangles and a disc), centre `(cx, cy)`,
/// unit `s` px.
fn cross_mask(w: u32, h: u32, cx: f64, cy: f64, s: f64) -> GrayImage {
    GrayImage::from_fn(w, h, |x, y| {
        let (dx, dy) = ((x as f64 - cx), (y as f64 - cy));
        let body = dx.abs() <= 2.0 * s && (-5.0 * s..=6.0 * s).contains(&dy);
        let arms = dx.abs() <= 6.5 * s && (-4.0 * s..=-2.5 * s).contains(&dy);
        let head = dx * dx + (dy + 6.5 * s).powi(2) <= (1.8 * s).powi(2);
        let legs = (dx.abs() - 1.7 * s).abs() <= 0.9 * s && (6.0 * s..=11.0 * s).contains(&dy);
        Luma([if body || arms || head || legs { 255 } else { 0 }])
    })
}

/// The mesh's transfer (`retarget.motion = "mesh"`), whose properties these tests
/// check; the rigid parts have their own below.
fn mesh() -> RetargetConfig {
    RetargetConfig {
        motion: MotionModel::Mesh,
        ..RetargetConfig::default()
    }
}

fn sil(m: &GrayImage) -> Silhouette {
    Silhouette::from_mask(m, &SilhouetteConfig::default()).expect("a silhouette")
}

fn reference_of(s: &Silhouette) -> (DtmTracker, DtmFrame) {
    let mut t = DtmTracker::new(&DtmConfig::default());
    for _ in 0..10 {
        t.update(Some(s));
        if t.reference().is_some() {
            break;
        }
    }
    let r = t.reference().expect("a reference DTM").clone();
    (t, r)
}

fn figure_sil(spec: &FigureSpec, pose: &Pose, w: u32, h: u32) -> Silhouette {
    let mut m = GrayImage::new(w, h);
    figure_mask_into(spec, pose, &mut m);
    sil(&m)
}

/// The renderer's performer (320×240, 70% of the height) and the subject (stocky,
/// 60%, shifted left and up), in their reference poses.
fn renderer_pair() -> (Pose, Silhouette, Pose, Silhouette) {
    let (w, h) = (320, 240);
    let pp = place_standing(&FigureSpec::performer(), w, h, 0.7);
    let mut sp = place_standing(&FigureSpec::subject(), w, h, 0.6);
    sp.root.x -= 40.0;
    sp.root.y -= 10.0;
    let ps = figure_sil(&FigureSpec::performer(), &pp, w, h);
    let ss = figure_sil(&FigureSpec::subject(), &sp, w, h);
    (pp, ps, sp, ss)
}

/// The reference frame with every vertex moved by `m`.
fn moved(reference: &DtmFrame, m: &Affine) -> DtmFrame {
    let mut f = reference.clone();
    for v in &mut f.vertices {
        v.pos = m.apply(&v.pos);
    }
    for (t, node) in f.triangles.iter_mut().zip(f.graph.nodes.iter_mut()) {
        t.motion_ref = *m;
        *node = m.apply(node);
    }
    f.is_reference = false;
    f
}

/// Checks that the subject moved by the conjugated map of `m`.
fn assert_conjugated(rt: &mut Retargeter, reference: &DtmFrame, m: &Affine, tol: f64) {
    let frame = moved(reference, m);
    let k = rt.size_ratio();
    let root = reference.graph.root.expect("a root");
    let rt_ids = reference.triangles[root].v;
    let pose = rt.update(&frame).clone();
    let still = |id: u32| pose.still[pose.ids.iter().position(|&i| i == id).unwrap()];
    let c = |f: &dyn Fn(u32) -> Point| {
        let p: Vec<Point> = rt_ids.iter().map(|&i| f(i)).collect();
        pt(
            (p[0].x + p[1].x + p[2].x) / 3.0,
            (p[0].y + p[1].y + p[2].y) / 3.0,
        )
    };
    let perf = |id: u32| reference.vertex(id).unwrap().pos;
    let cr = c(&perf);
    let t = m.apply(&cr) - cr;
    let cs = c(&still);
    for (i, q) in pose.now.iter().enumerate() {
        let want = cs + t * k + m.a * (pose.still[i] - cs);
        assert!(
            (q - want).norm() < tol,
            "vertex {}: {q:?} vs {want:?}",
            pose.ids[i]
        );
    }
    if m.det() > 0.0 {
        assert_eq!(pose.flipped, 0);
    }
}

#[test]
fn config_defaults_validate_and_ranges_are_checked() {
    let mut c = Checker::new();
    RetargetConfig::default().validate("retarget", &mut c);
    assert!(c.issues().is_empty(), "{:?}", c.issues());
    let bad = RetargetConfig {
        samples: 1,
        band_frac: 2.0,
        smoothing_beta: -1.0,
        born_vertex_blend: 1.5,
        ring_blend: f64::NAN,
        ..RetargetConfig::default()
    };
    let mut c = Checker::new();
    bad.validate("retarget", &mut c);
    let keys: Vec<&str> = c.issues().iter().map(|i| i.key.as_str()).collect();
    assert_eq!(
        keys,
        [
            "retarget.samples",
            "retarget.band_frac",
            "retarget.smoothing_beta",
            "retarget.born_vertex_blend",
            "retarget.ring_blend"
        ]
    );
}

#[test]
fn identity_motion_gives_the_still_positions_exactly() {
    let (pp, ps, _sp, ss) = renderer_pair();
    let _ = pp;
    let (mut tracker, reference) = reference_of(&ps);
    let mut rt = Retargeter::new(&RetargetConfig::default(), &reference, &ps, &ss).unwrap();
    let pose = rt.update(&reference).clone();
    assert_eq!(pose.now, pose.still);
    assert_eq!(pose.ids.len(), reference.vertices.len());
    for (id, p) in pose.ids.iter().zip(&pose.still) {
        assert_eq!(rt.subject().positions[id], *p);
    }
    // The tracker on the same silhouette again: still exactly the still.
    for _ in 0..3 {
        let f = tracker.update(Some(&ps)).clone();
        let pose = rt.update(&f);
        assert_eq!(pose.now, pose.still);
    }
    // Also with smoothing on.
    let cfg = RetargetConfig {
        smoothing: Smoothing::OneEuro,
        ..RetargetConfig::default()
    };
    let mut rt = Retargeter::new(&cfg, &reference, &ps, &ss).unwrap();
    for _ in 0..3 {
        let pose = rt.update(&reference);
        assert_eq!(pose.now, pose.still);
    }
}

#[test]
fn whole_body_affine_motions_are_reproduced_exactly() {
    let (_pp, ps, _sp, ss) = renderer_pair();
    let (_, reference) = reference_of(&ps);
    let mut rt = Retargeter::new(&mesh(), &reference, &ps, &ss).unwrap();
    assert!((rt.size_ratio() - ss_height(&ss) / ss_height(&ps)).abs() < 1e-12);
    let c = pt(160.0, 120.0);
    let about = |a: Matrix2<f64>| Affine {
        a,
        t: c.coords - a * c.coords,
    };
    let r = |th: f64| Matrix2::new(th.cos(), -th.sin(), th.sin(), th.cos());
    let cases = [
        Affine::translation(12.0, -5.0),
        about(r(0.3)),
        about(Matrix2::identity() * 1.2),
        Affine {
            a: Matrix2::new(1.1, 0.2, -0.15, 0.9),
            t: Vector2::new(7.0, 3.0),
        },
    ];
    for m in &cases {
        assert_conjugated(&mut rt, &reference, m, 1e-6);
    }
    // Translation only: every vertex moves by k·t.
    let pose = rt
        .update(&moved(&reference, &Affine::translation(10.0, 4.0)))
        .clone();
    for (q, s) in pose.now.iter().zip(&pose.still) {
        assert!((q - s - Vector2::new(10.0, 4.0) * rt.size_ratio()).norm() < 1e-6);
    }
}

fn ss_height(s: &Silhouette) -> f64 {
    (s.bbox[3] - s.bbox[1] + 1) as f64
}

#[test]
fn correspondence_of_a_contour_with_itself_is_the_identity() {
    let (_pp, ps, _sp, _ss) = renderer_pair();
    let (_, reference) = reference_of(&ps);
    let d = correspond(&reference, &ps, &ps, &RetargetConfig::default()).unwrap();
    assert!(d.warnings.is_empty(), "{:?}", d.warnings);
    assert!((d.size_ratio - 1.0).abs() < 1e-12);
    assert!(d.shape_distance < 1e-9, "{}", d.shape_distance);
    for v in &reference.vertices {
        let q = d.positions[&v.id];
        assert!(
            (q - v.pos).norm() < 1e-6,
            "vertex {}: {q:?} vs {:?}",
            v.id,
            v.pos
        );
    }
    assert_eq!(d.triangles.len(), reference.triangles.len());
}

#[test]
fn correspondence_of_a_scaled_shifted_copy_follows_the_similarity() {
    let (w, h) = (480, 400);
    let spec = FigureSpec::performer();
    let pa = Pose {
        root: pt(150.0, 150.0),
        ..Pose::standing(pt(0.0, 0.0), 160.0)
    };
    let s = 1.6;
    let pb = Pose {
        root: pt(300.0, 190.0),
        height_px: 160.0 * s,
        ..pa
    };
    let a = figure_sil(&spec, &pa, w, h);
    let b = figure_sil(&spec, &pb, w, h);
    let (_, reference) = reference_of(&a);
    let d = correspond(&reference, &a, &b, &RetargetConfig::default()).unwrap();
    assert!(d.warnings.is_empty(), "{:?}", d.warnings);
    let (mut worst, mut sum) = (0.0f64, 0.0);
    for v in &reference.vertices {
        let want = pb.root + (v.pos - pa.root) * s;
        let e = (d.positions[&v.id] - want).norm();
        worst = worst.max(e);
        sum += e;
    }
    let mean = sum / reference.vertices.len() as f64;
    println!(
        "scaled copy: {} vertices, mean error {mean:.2} px, max {worst:.2} px",
        reference.vertices.len()
    );
    // The acute armpits differ by more than the scale (the silhouette's closing fills a
    // fixed number of pixels there), hence the larger bound on the maximum.
    assert!(mean < 1.0 && worst < 4.0, "mean {mean}, max {worst}");
    // The simple shape too, at another scale.
    let a = sil(&cross_mask(200, 200, 70.0, 80.0, 5.0));
    let b = sil(&cross_mask(300, 260, 170.0, 120.0, 8.0));
    let (_, reference) = reference_of(&a);
    let d = correspond(&reference, &a, &b, &RetargetConfig::default()).unwrap();
    let mut sum = 0.0;
    for v in &reference.vertices {
        let want = pt(170.0, 120.0) + (v.pos - pt(70.0, 80.0)) * 1.6;
        let e = (d.positions[&v.id] - want).norm();
        sum += e;
        // Vertices next to a rasterised corner may be up to ~2.5 px off.
        assert!(
            e < 3.0,
            "vertex {} at {:?}: error {e}: {:?} instead of {want:?}",
            v.id,
            v.pos,
            d.positions[&v.id]
        );
    }
    assert!(sum / (reference.vertices.len() as f64) < 1.0);
}

#[test]
fn renderer_pair_has_no_flipped_subject_triangles() {
    let (_pp, ps, _sp, ss) = renderer_pair();
    let (_, reference) = reference_of(&ps);
    let d = correspond(&reference, &ps, &ss, &RetargetConfig::default()).unwrap();
    println!(
        "renderer pair: k = {:.3}, shape distance {:.4}, warnings {:?}",
        d.size_ratio, d.shape_distance, d.warnings
    );
    assert!(d.warnings.is_empty(), "{:?}", d.warnings);
    assert!(d.bad_triangles.is_empty());
    for t in &d.triangles {
        let p = [d.positions[&t[0]], d.positions[&t[1]], d.positions[&t[2]]];
        assert!(cross(&p[0], &p[1], &p[2]) > 0.0, "flipped {t:?}");
    }
    // Every vertex lies on the subject's boundary (within a pixel and a half).
    for p in d.positions.values() {
        assert!(boundary_distance(&ss.mask, p) <= 1.5, "{p:?}");
    }
}

/// Distance from `p` to the nearest pixel centre of the mask's boundary.
fn boundary_distance(m: &GrayImage, p: &Point) -> f64 {
    let fg = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && x < m.width() as i64
            && y < m.height() as i64
            && m.get_pixel(x as u32, y as u32).0[0] > 0
    };
    let mut best = f64::INFINITY;
    let (cx, cy) = (p.x.round() as i64, p.y.round() as i64);
    for y in cy - 6..=cy + 6 {
        for x in cx - 6..=cx + 6 {
            if fg(x, y) && (!fg(x - 1, y) || !fg(x + 1, y) || !fg(x, y - 1) || !fg(x, y + 1)) {
                best = best.min((pt(x as f64, y as f64) - p).norm());
            }
        }
    }
    best
}

/// Distance from `p` to the nearest foreground pixel centre (0 inside).
fn inside_distance(m: &GrayImage, p: &Point) -> f64 {
    let mut best = f64::INFINITY;
    let (cx, cy) = (p.x.round() as i64, p.y.round() as i64);
    for y in cy - 6..=cy + 6 {
        for x in cx - 6..=cx + 6 {
            if x >= 0
                && y >= 0
                && x < m.width() as i64
                && y < m.height() as i64
                && m.get_pixel(x as u32, y as u32).0[0] > 0
            {
                best = best.min((pt(x as f64, y as f64) - p).norm());
            }
        }
    }
    best
}

#[test]
fn born_vertices_get_positions_on_the_subject() {
    let (w, h) = (320, 240);
    let mut cfg = SceneConfig::small_test();
    cfg.width = w;
    cfg.height = h;
    cfg.motion = Motion::Wave;
    cfg.still_frames = None;
    cfg.empty_frames = 0;
    let scene = Scene::new(cfg.clone());
    let (_pp, _ps, _sp, ss) = renderer_pair();
    let mut tracker = DtmTracker::new(&DtmConfig::default());
    let mut rt: Option<Retargeter> = None;
    let (mut born, mut died, mut worst) = (0usize, 0usize, 0.0f64);
    for i in 0..45 {
        let s = figure_sil(&cfg.figure, &scene.pose_at(i).unwrap(), w, h);
        let f = tracker.update(Some(&s)).clone();
        if f.is_reference && rt.is_none() {
            rt = Some(Retargeter::new(&RetargetConfig::default(), &f, &s, &ss).unwrap());
        }
        let Some(r) = rt.as_mut() else { continue };
        let pose = r.update(&f).clone();
        assert_eq!(pose.ids.len(), f.vertices.len());
        for id in &f.born {
            if f.is_reference {
                break;
            }
            born += 1;
            let p = r
                .still_position(*id)
                .expect("born vertex has a still position");
            let d = inside_distance(&ss.mask, &p);
            worst = worst.max(d);
            assert!(d <= 1.5, "born {id} at {p:?} is {d} px outside the subject");
            assert!(
                boundary_distance(&ss.mask, &p) <= 1.5,
                "born {id} at {p:?} is off the boundary"
            );
        }
        for id in &f.died {
            died += 1;
            assert!(
                r.still_position(*id).is_none(),
                "dead vertex {id} is still known"
            );
        }
        assert!(pose.now.iter().all(|p| p.x.is_finite() && p.y.is_finite()));
    }
    println!("born {born}, died {died}, farthest from the subject's pixels {worst:.2} px");
    assert!(born > 0, "the wave makes new vertices");
}

#[test]
fn bad_input_gives_errors_not_panics() {
    let cfg = RetargetConfig::default();
    let (_pp, ps, _sp, ss) = renderer_pair();
    let (_, reference) = reference_of(&ps);
    // Empty DTM.
    let empty = DtmFrame::default();
    assert!(matches!(
        correspond(&empty, &ps, &ss, &cfg),
        Err(RetargetError::EmptyDtm { .. })
    ));
    // A triangle with an unknown vertex.
    let mut bad = reference.clone();
    bad.triangles[0].v[1] = 999_999;
    assert_eq!(
        correspond(&bad, &ps, &ss, &cfg).unwrap_err(),
        RetargetError::MissingVertex(999_999)
    );
    // Non-finite vertex.
    let mut nan = reference.clone();
    nan.vertices[2].pos.x = f64::NAN;
    assert!(matches!(
        correspond(&nan, &ps, &ss, &cfg),
        Err(RetargetError::NonFinite(_))
    ));
    // Degenerate silhouettes.
    let dot = Silhouette {
        contour: vec![[3, 3]].into(),
        area: 1,
        bbox: [3, 3, 3, 3],
        mask: GrayImage::new(8, 8),
    };
    let line = Silhouette {
        contour: vec![[1, 1], [2, 1], [3, 1], [4, 1], [5, 1]].into(),
        area: 5,
        bbox: [1, 1, 5, 1],
        mask: GrayImage::new(8, 8),
    };
    for s in [&dot, &line, &Silhouette::default()] {
        assert!(matches!(
            correspond(&reference, &ps, s, &cfg),
            Err(RetargetError::DegenerateSilhouette {
                which: "subject",
                ..
            })
        ));
        assert!(matches!(
            correspond(&reference, s, &ss, &cfg),
            Err(RetargetError::DegenerateSilhouette {
                which: "performer",
                ..
            })
        ));
        assert!(Retargeter::new(&cfg, &reference, s, &ss).is_err());
    }
    // Garbage frames never panic.
    let mut rt = Retargeter::new(&cfg, &reference, &ps, &ss).unwrap();
    assert!(rt.update(&DtmFrame::default()).ids.is_empty());
    let mut g = reference.clone();
    g.vertices[0].pos = pt(f64::NAN, 1.0);
    g.vertices[1].pos = pt(1e300, -1e300);
    g.triangles[1].v = [7_000_000, 7_000_001, 7_000_002];
    g.graph.root = Some(10_000);
    let pose = rt.update(&g);
    assert!(pose.now.iter().all(|p| p.x.is_finite() && p.y.is_finite()));
    let mut weird = DtmFrame {
        state: TrackState::Tracking,
        ..DtmFrame::default()
    };
    for i in 0..5 {
        weird.vertices.push(Vertex {
            id: 50_000 + i,
            pos: pt(3.0, 3.0),
            critical_value: 0.0,
            measured: true,
        });
    }
    weird.triangles = reference.triangles.clone();
    let pose = rt.update(&weird);
    assert_eq!(pose.ids.len(), 5);
    assert!(pose.now.iter().all(|p| p.x.is_finite() && p.y.is_finite()));
    // Back to a real frame after garbage: every id is re-born, positions stay finite.
    let pose = rt.update(&reference);
    assert!(pose.now.iter().all(|p| p.x.is_finite() && p.y.is_finite()));
}

#[test]
fn smoothing_follows_a_held_motion() {
    let (_pp, ps, _sp, ss) = renderer_pair();
    let (_, reference) = reference_of(&ps);
    let cfg = RetargetConfig {
        smoothing: Smoothing::OneEuro,
        ..mesh()
    };
    let mut rt = Retargeter::new(&cfg, &reference, &ps, &ss).unwrap();
    rt.update(&reference);
    let m = Affine::translation(20.0, 0.0);
    let f = moved(&reference, &m);
    let first = rt.update(&f).now[0] - rt.pose().still[0];
    assert!(
        first.x > 0.0 && first.x < 20.0 * rt.size_ratio(),
        "{first:?}"
    );
    for _ in 0..100 {
        rt.update(&f);
    }
    let last = rt.pose().now[0] - rt.pose().still[0];
    assert!((last.x - 20.0 * rt.size_ratio()).abs() < 0.05, "{last:?}");
}

#[test]
fn smoothed_rigid_parts_stay_rigid_and_reach_a_held_motion() {
    let a = sil(&cross_mask(200, 200, 100.0, 90.0, 5.0));
    let b = sil(&cross_mask(300, 300, 100.0, 150.0, 6.0));
    let (_, reference) = reference_of(&a);
    let mut rt = Retargeter::new(&RetargetConfig::default(), &reference, &a, &b).unwrap();
    rt.update(&reference);
    let c = pt(100.0, 90.0);
    let r = Matrix2::new(0.3f64.cos(), -0.3f64.sin(), 0.3f64.sin(), 0.3f64.cos());
    let m = Affine {
        a: r,
        t: Vector2::new(12.0, -8.0) + c.coords - r * c.coords,
    };
    let f = moved(&reference, &m);
    let rigid = |pose: &SubjectPose| {
        let (s, q) = (&pose.still, &pose.now);
        (1..s.len()).all(|j| ((s[j] - s[0]).norm() - (q[j] - q[0]).norm()).abs() < 1e-6)
    };
    let first = rt.update(&f).clone();
    assert!(rigid(&first));
    let far = (1..first.still.len())
        .max_by(|&i, &j| {
            let d = |k: usize| (first.still[k] - first.still[0]).norm();
            d(i).total_cmp(&d(j))
        })
        .unwrap();
    let turn = |pose: &SubjectPose| {
        let (u, v) = (pose.still[far] - pose.still[0], pose.now[far] - pose.now[0]);
        (u.x * v.y - u.y * v.x).atan2(u.dot(&v))
    };
    // Part of the way on the first frame, all of it once held.
    assert!(turn(&first) > 0.0 && turn(&first) < 0.3, "{}", turn(&first));
    for _ in 0..100 {
        rt.update(&f);
    }
    let last = rt.pose().clone();
    assert!(rigid(&last));
    assert!((turn(&last) - 0.3).abs() < 1e-3, "{}", turn(&last));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// The rigid parts carry any whole-body rigid motion of the performer (a rotation
    /// and a translation, from its DTM's vertices) as one rigid motion of the subject:
    /// the same rotation, every distance kept; a pure translation moves every vertex
    /// by k·t; the identity gives the still.
    #[test]
    fn rigid_parts_carry_a_rigid_motion_rigidly(
        th in -0.6f64..0.6, tx in -30.0f64..30.0, ty in -30.0f64..30.0,
        scale in 0.6f64..1.6, cx in 60.0f64..140.0,
    ) {
        let a = sil(&cross_mask(200, 200, 100.0, 90.0, 5.0));
        let b = sil(&cross_mask(300, 300, cx, 150.0, 5.0 * scale));
        let (_, reference) = reference_of(&a);
        // The fit itself: unsmoothed (smoothing is tested on its own).
        let cfg = RetargetConfig { part_smoothing: Smoothing::None, ..RetargetConfig::default() };
        let mut rt = Retargeter::new(&cfg, &reference, &a, &b).unwrap();
        let pose = rt.update(&reference).clone();
        prop_assert!(pose.parts.is_some());
        prop_assert_eq!(&pose.now, &pose.still);
        let c = pt(100.0, 90.0);
        let r = Matrix2::new(th.cos(), -th.sin(), th.sin(), th.cos());
        let m = Affine { a: r, t: Vector2::new(tx, ty) + c.coords - r * c.coords };
        let pose = rt.update(&moved(&reference, &m)).clone();
        let n = pose.now.len();
        for i in 0..n {
            for j in (i + 1)..n {
                let (d0, d1) = ((pose.still[i] - pose.still[j]).norm(), (pose.now[i] - pose.now[j]).norm());
                prop_assert!((d0 - d1).abs() < 1e-6, "{} {}: {} vs {}", i, j, d0, d1);
                if d0 > 10.0 {
                    let (u, v) = (pose.still[j] - pose.still[i], pose.now[j] - pose.now[i]);
                    let turn = (u.x * v.y - u.y * v.x).atan2(u.dot(&v));
                    prop_assert!((turn - th).abs() < 1e-6, "turn {} vs {}", turn, th);
                }
            }
        }
        let k = rt.size_ratio();
        let pose = rt.update(&moved(&reference, &Affine::translation(tx, ty))).clone();
        for (q, s) in pose.now.iter().zip(&pose.still) {
            prop_assert!((q - s - Vector2::new(tx, ty) * k).norm() < 1e-6);
        }
    }

    /// Any whole-body affine motion of the performer is reproduced exactly on the
    /// subject (conjugated map, translation scaled by the size ratio), by either
    /// transfer (`least_squares`, and the paper's `decomposition`); an identity motion
    /// gives the still.
    #[test]
    fn any_affine_motion_is_conjugated(
        th in -0.6f64..0.6, sx in 0.7f64..1.4, sy in 0.7f64..1.4, sh in -0.3f64..0.3,
        tx in -30.0f64..30.0, ty in -30.0f64..30.0,
        scale in 0.6f64..1.6, cx in 60.0f64..140.0,
    ) {
        let a = sil(&cross_mask(200, 200, 100.0, 90.0, 5.0));
        let b = sil(&cross_mask(300, 300, cx, 150.0, 5.0 * scale));
        let (_, reference) = reference_of(&a);
        let r = Matrix2::new(th.cos(), -th.sin(), th.sin(), th.cos());
        let m = Affine { a: r * Matrix2::new(sx, sh, 0.0, sy), t: Vector2::new(tx, ty) };
        for transfer in [Transfer::LeastSquares, Transfer::Decomposition] {
            let cfg = RetargetConfig { transfer, ..mesh() };
            let mut rt = Retargeter::new(&cfg, &reference, &a, &b).unwrap();
            let pose = rt.update(&reference).clone();
            prop_assert_eq!(&pose.now, &pose.still);
            assert_conjugated(&mut rt, &reference, &m, 1e-6);
        }
    }

    /// The subject's DTM of a scaled and shifted copy is the scaled and shifted DTM
    /// (scales up to 1.6×; near 2× the error on this synthetic shape reaches ~3 px at
    /// vertices next to pixel corners).
    #[test]
    fn scaled_copies_correspond(scale in 0.8f64..1.6, dx in -20.0f64..20.0, dy in -20.0f64..20.0) {
        let a = sil(&cross_mask(200, 200, 90.0, 80.0, 5.0));
        let (cx, cy) = (150.0 + dx, 130.0 + dy);
        let b = sil(&cross_mask(300, 300, cx, cy, 5.0 * scale));
        let (_, reference) = reference_of(&a);
        let d = correspond(&reference, &a, &b, &RetargetConfig::default()).unwrap();
        let mut sum = 0.0;
        for v in &reference.vertices {
            let want = pt(cx, cy) + (v.pos - pt(90.0, 80.0)) * scale;
            let e = (d.positions[&v.id] - want).norm();
            sum += e;
            prop_assert!(e < 4.0, "vertex {} error {}", v.id, e);
        }
        prop_assert!(sum / (reference.vertices.len() as f64) < 1.5);
        for t in &d.triangles {
            let p = [d.positions[&t[0]], d.positions[&t[1]], d.positions[&t[2]]];
            prop_assert!(cross(&p[0], &p[1], &p[2]) > 0.0);
        }
    }

    /// Random garbage frames never panic and never give non-finite positions.
    #[test]
    fn garbage_frames_never_panic(seed in any::<u64>(), n in 0usize..12) {
        let a = sil(&cross_mask(120, 120, 60.0, 50.0, 3.0));
        let (_, reference) = reference_of(&a);
        let mut rt = Retargeter::new(&RetargetConfig::default(), &reference, &a, &a).unwrap();
        let mut s = seed;
        let mut next = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 33) as f64 / (1u64 << 31) as f64 };
        let mut f = reference.clone();
        for v in f.vertices.iter_mut().take(n) {
            v.pos = pt(next() * 200.0 - 50.0, next() * 200.0 - 50.0);
        }
        for t in f.triangles.iter_mut().take(n / 3) {
            t.v[0] = (next() * 200.0) as u32;
        }
        let pose = rt.update(&f).clone();
        prop_assert!(pose.now.iter().all(|p| p.x.is_finite() && p.y.is_finite()));
        prop_assert_eq!(pose.now.len(), pose.ids.len());
    }
}

/// The size ratio of two silhouettes under `m`.
fn ratio_of(ps: &Silhouette, ss: &Silhouette, m: SizeMeasure) -> f64 {
    let (pc, sc) = (
        correspond::curve_of(ps, "performer").unwrap(),
        correspond::curve_of(ss, "subject").unwrap(),
    );
    let (a, b) = correspond::sizes_of((&pc, ps), (&sc, ss), m);
    b / a
}

/// `s` with every row above `frac` of its height (from its top) cleared.
fn beheaded(s: &Silhouette, frac: f64) -> Silhouette {
    let [_, y0, _, y1] = s.bbox;
    let cut = y0 + (frac * f64::from(y1 - y0)).round() as u32;
    let mut m = s.mask.clone();
    for (_, y, p) in m.enumerate_pixels_mut() {
        if y < cut {
            p.0[0] = 0;
        }
    }
    sil(&m)
}

#[test]
fn the_shoulder_line_is_below_the_head_and_above_the_chest() {
    let (_, ps, _, ss) = renderer_pair();
    for s in [&ps, &ss] {
        let [_, y0, _, y1] = s.bbox;
        let h = f64::from(y1 - y0);
        let y = correspond::shoulder_row(s).expect("a shoulder line");
        let frac = f64::from(y - y0) / h;
        assert!(
            (0.12..0.26).contains(&frac),
            "shoulders at {frac} of the height"
        );
    }
}

#[test]
fn a_lost_head_does_not_change_the_size_ratio_when_heads_are_checked() {
    let (_, ps, _, ss) = renderer_pair();
    let whole = ratio_of(&ps, &ss, SizeMeasure::Height);
    // Both heads there: the checked measure is the heights'.
    assert_eq!(ratio_of(&ps, &ss, SizeMeasure::HeightHeadChecked), whole);
    // The performer's head lost (skin in front of a beige wall): the heights are
    // far off, the checked measure is not.
    let headless = beheaded(&ps, 0.17);
    let plain = ratio_of(&headless, &ss, SizeMeasure::Height);
    let checked = ratio_of(&headless, &ss, SizeMeasure::HeightHeadChecked);
    assert!((plain / whole - 1.0).abs() > 0.1, "{plain} vs {whole}");
    assert!((checked / whole - 1.0).abs() < 0.05, "{checked} vs {whole}");
    // And the other way round.
    let checked = ratio_of(&ps, &beheaded(&ss, 0.17), SizeMeasure::HeightHeadChecked);
    assert!((checked / whole - 1.0).abs() < 0.05, "{checked} vs {whole}");
}

#[test]
fn a_body_cut_by_the_bottom_edge_is_measured_by_its_height() {
    let (w, h) = (320, 240);
    let mut pose = place_standing(&FigureSpec::performer(), w, h, 0.7);
    pose.root.y += 60.0; // the legs leave the picture
    let cut = figure_sil(&FigureSpec::performer(), &pose, w, h);
    assert_eq!(cut.bbox[3], h - 1);
    assert_eq!(correspond::shoulder_row(&cut), None);
    let (_, _, _, ss) = renderer_pair();
    let headless = beheaded(&cut, 0.2);
    assert_eq!(
        ratio_of(&headless, &ss, SizeMeasure::HeightHeadChecked),
        ratio_of(&headless, &ss, SizeMeasure::Height)
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    /// The limbs' search, tried nearest the last rotations first and giving up on what
    /// cannot win, chooses exactly what its plain reference does (every candidate
    /// scored in full, in the search's own order), on the renderer's performer moved
    /// through random poses (near and far jumps, so the all-round search runs too).
    #[test]
    fn the_ordered_limb_search_chooses_what_the_plain_one_does(
        moves in proptest::collection::vec((-1.6f64..1.6, -1.6f64..1.6, -0.5f64..0.5, -8.0f64..8.0), 1..5),
    ) {
        let (pp, ps, _, ss) = renderer_pair();
        let (mut tracker, reference) = reference_of(&ps);
        let cfg = RetargetConfig::default();
        let mut fast = Retargeter::new(&cfg, &reference, &ps, &ss).unwrap();
        let mut plain = Retargeter::new(&cfg, &reference, &ps, &ss).unwrap();
        plain.search_limbs_plainly();
        let mut pose = pp.clone();
        for (arm, elbow, leg, dx) in moves {
            let a = &mut pose.angles;
            (a.left_shoulder, a.right_elbow) = (a.left_shoulder + arm, a.right_elbow + elbow);
            (a.left_hip, a.right_knee) = (pp.angles.left_hip + leg, pp.angles.right_knee - leg);
            pose.root.x = pp.root.x + dx;
            let s = figure_sil(&FigureSpec::performer(), &pose, 320, 240);
            let f = tracker.update(Some(&s)).clone();
            let got = fast.update_seen(&f, Some(&s)).clone();
            let want = plain.update_seen(&f, Some(&s)).clone();
            prop_assert!(want.parts.is_some());
            let motions = |p: &SubjectPose| p.parts.as_ref().map(|r| r.motions.clone());
            prop_assert_eq!(motions(&got), motions(&want));
            prop_assert_eq!(&got.now, &want.now);
        }
    }
}
