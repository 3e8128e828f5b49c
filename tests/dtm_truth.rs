//! The DTM against the scene renderer's ground truth. The TRUE masks go through
//! `Silhouette::from_mask`, which isolates the DTM from the background model.

use std::collections::{HashMap, HashSet};

use dtm_retarget::dtm::{DtmConfig, DtmFrame, DtmTracker, TrackState};
use dtm_retarget::geom::{cross, Point};
use dtm_retarget::scene::{figure_mask_into, Motion, Scene, SceneConfig};
use dtm_retarget::segment::{Silhouette, SilhouetteConfig};
use image::GrayImage;

struct Clip {
    frames: Vec<(GrayImage, Option<Silhouette>)>,
    empty: u32,
}

fn clip(motion: Motion, w: u32, h: u32, frames: u32, absent: Option<(u32, u32)>) -> Clip {
    let mut cfg = SceneConfig::small_test();
    cfg.width = w;
    cfg.height = h;
    cfg.frames = frames;
    cfg.motion = motion;
    cfg.still_frames = None;
    cfg.absent_frames = absent;
    cfg.empty_frames = 5;
    let scene = Scene::new(cfg.clone());
    // No morphological clean-up: the true mask's own boundary.
    let scfg = SilhouetteConfig {
        open_radius_px: 0,
        close_radius_px: 0,
        ..SilhouetteConfig::default()
    };
    let frames = (0..frames)
        .map(|i| {
            let mut m = GrayImage::new(w, h);
            if let Some(pose) = scene.pose_at(i) {
                figure_mask_into(&cfg.figure, &pose, &mut m);
            }
            let s = Silhouette::from_mask(&m, &scfg);
            (m, s)
        })
        .collect();
    Clip {
        frames,
        empty: cfg.empty_frames,
    }
}

fn points(f: &DtmFrame, t: &dtm_retarget::dtm::Triangle) -> [Point; 3] {
    f.triangle_points(t).expect("triangle vertices exist")
}

fn fg(m: &GrayImage, x: i64, y: i64) -> bool {
    x >= 0
        && y >= 0
        && (x as u32) < m.width()
        && (y as u32) < m.height()
        && m.get_pixel(x as u32, y as u32).0[0] > 0
}

/// IoU between the rasterised triangles (pixel centres in a closed triangle) and the mask.
fn iou(f: &DtmFrame, m: &GrayImage) -> f64 {
    let (w, h) = m.dimensions();
    let mut cover = vec![false; (w * h) as usize];
    for t in &f.triangles {
        let p = points(f, t);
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
                let q = Point::new(x as f64, y as f64);
                if cross(&p[0], &p[1], &q) >= -1e-9
                    && cross(&p[1], &p[2], &q) >= -1e-9
                    && cross(&p[2], &p[0], &q) >= -1e-9
                {
                    cover[(y * w + x) as usize] = true;
                }
            }
        }
    }
    let (mut i, mut u) = (0usize, 0usize);
    for (k, v) in m.as_raw().iter().enumerate() {
        i += (*v > 0 && cover[k]) as usize;
        u += (*v > 0 || cover[k]) as usize;
    }
    i as f64 / u.max(1) as f64
}

/// Distance from `p` to the nearest boundary pixel of the mask (a foreground pixel
/// with a background 4-neighbour or on the frame border).
fn boundary_distance(m: &GrayImage, p: &Point) -> f64 {
    let (cx, cy) = (p.x.round() as i64, p.y.round() as i64);
    let mut best = f64::INFINITY;
    for y in cy - 4..=cy + 4 {
        for x in cx - 4..=cx + 4 {
            if fg(m, x, y)
                && (!fg(m, x - 1, y) || !fg(m, x + 1, y) || !fg(m, x, y - 1) || !fg(m, x, y + 1))
            {
                best = best.min(((x as f64 - p.x).powi(2) + (y as f64 - p.y).powi(2)).sqrt());
            }
        }
    }
    best
}

/// Cyclic orientation class of a stored triangle: the sorted ids and whether the
/// stored order is an even permutation of them.
fn orient_key(v: [u32; 3]) -> ([u32; 3], bool) {
    let mut s = v;
    s.sort_unstable();
    let even = [[s[0], s[1], s[2]], [s[1], s[2], s[0]], [s[2], s[0], s[1]]].contains(&v);
    (s, even)
}

#[derive(Default, Debug)]
struct Stats {
    tracked: usize,
    min_iou: f64,
    mean_iou: f64,
    max_boundary_px: f64,
    flips: usize,
    neg_det_prev: usize,
    persistent_tris: usize,
    born: usize,
    died: usize,
    vertices: (usize, usize),
    triangles: usize,
    centroids_outside: usize,
}

/// Runs the tracker over the clip, checks the per-frame invariants, returns stats.
fn run(c: &Clip, cfg: &DtmConfig, mut per_frame: impl FnMut(u32, &DtmFrame)) -> Stats {
    let mut tr = DtmTracker::new(cfg);
    let mut st = Stats {
        min_iou: 1.0,
        vertices: (usize::MAX, 0),
        ..Stats::default()
    };
    let mut prev: HashMap<[u32; 3], bool> = HashMap::new();
    for (i, (m, s)) in c.frames.iter().enumerate() {
        let f = tr.update(s.as_ref());
        per_frame(i as u32, f);
        let mut now = HashMap::new();
        if f.state == TrackState::Tracking {
            st.tracked += 1;
            st.born += f.born.len();
            st.died += f.died.len();
            st.vertices.0 = st.vertices.0.min(f.vertices.len());
            st.vertices.1 = st.vertices.1.max(f.vertices.len());
            for t in &f.triangles {
                let p = points(f, t);
                assert!(
                    cross(&p[0], &p[1], &p[2]) > 0.0,
                    "frame {i}: inconsistent orientation"
                );
                let g = Point::new(
                    (p[0].x + p[1].x + p[2].x) / 3.0,
                    (p[0].y + p[1].y + p[2].y) / 3.0,
                );
                st.triangles += 1;
                if !fg(m, g.x.round() as i64, g.y.round() as i64) {
                    st.centroids_outside += 1;
                }
                let (k, even) = orient_key(t.v);
                if let Some(&e0) = prev.get(&k) {
                    st.persistent_tris += 1;
                    if e0 != even {
                        st.flips += 1;
                    }
                    if t.motion_prev.det() <= 0.0 {
                        st.neg_det_prev += 1;
                    }
                }
                now.insert(k, even);
            }
            for v in &f.vertices {
                let d = boundary_distance(m, &v.pos);
                st.max_boundary_px = st.max_boundary_px.max(d);
                assert!(
                    d <= 2.0,
                    "frame {i}: vertex {} at {:?} is {d} px from the boundary",
                    v.id,
                    v.pos
                );
            }
            let q = iou(f, m);
            st.min_iou = st.min_iou.min(q);
            st.mean_iou += q;
        }
        prev = now;
    }
    st.mean_iou /= st.tracked.max(1) as f64;
    // Known limitation: a few slivers at narrow concavities (crotch, armpits) have
    // their centroid on a background pixel; they must stay rare.
    assert!(
        st.centroids_outside * 200 <= st.triangles,
        "{} of {} triangle centroids outside the silhouette",
        st.centroids_outside,
        st.triangles
    );
    st
}

#[test]
fn wave_clip_640x480() {
    let c = clip(Motion::Wave, 640, 480, 95, None);
    let cfg = DtmConfig::default();
    let mut ref_ids: HashSet<u32> = HashSet::new();
    let mut last_ids: HashSet<u32> = HashSet::new();
    let mut first_tracking = None;
    let mut survival = (0usize, 0usize);
    let mut prev_ids: HashSet<u32> = HashSet::new();
    let st = run(&c, &cfg, |i, f| {
        if i < c.empty {
            assert_eq!(
                f.state,
                TrackState::Searching,
                "frame {i} before the performer appears"
            );
        }
        if f.is_reference {
            ref_ids = f.vertices.iter().map(|v| v.id).collect();
            first_tracking.get_or_insert(i);
        }
        let ids: HashSet<u32> = f.vertices.iter().map(|v| v.id).collect();
        if f.state == TrackState::Tracking && !f.is_reference {
            survival.0 += prev_ids.intersection(&ids).count();
            survival.1 += prev_ids.len();
        }
        prev_ids = ids.clone();
        last_ids = ids;
    });
    let kept = ref_ids.intersection(&last_ids).count();
    let per_frame = survival.0 as f64 / survival.1.max(1) as f64;
    eprintln!(
        "wave 640x480: {st:?}; reference at frame {first_tracking:?}; {kept}/{} reference ids alive at the end; per-frame id survival {per_frame:.4}",
        ref_ids.len()
    );
    assert_eq!(first_tracking, Some(c.empty + cfg.stable_frames - 1));
    assert!(st.min_iou >= 0.9, "min IoU {}", st.min_iou);
    assert_eq!(st.flips, 0);
    assert!(per_frame >= 0.97, "per-frame id survival {per_frame}");
    // Identities persist through the motion: most reference vertices are still the
    // same ids at the end of the wave (measured 36 of 47; the rest sit where the arm
    // meets the shoulder, whose outline really changes).
    assert!(
        kept * 5 >= ref_ids.len() * 3,
        "{kept}/{} reference ids survive the wave",
        ref_ids.len()
    );
}

#[test]
fn dance_and_translate_clips() {
    for motion in [
        Motion::Dance,
        Motion::Translate {
            dx_px_per_s: 40.0,
            dy_px_per_s: 0.0,
        },
        Motion::Still,
    ] {
        let c = clip(motion, 320, 240, 70, None);
        let st = run(&c, &DtmConfig::default(), |_, _| {});
        eprintln!("{motion:?} 320x240: {st:?}");
        assert!(st.tracked > 50);
        assert!(st.min_iou >= 0.9, "{motion:?}: min IoU {}", st.min_iou);
        assert_eq!(st.flips, 0);
        // `born` counts the reference vertices too; `died` only later deaths. A rigid
        // motion keeps (almost) every vertex: measured 5 deaths translating, 0 still.
        match motion {
            Motion::Still => assert_eq!(st.died, 0, "a still performer loses vertices"),
            Motion::Translate { .. } => {
                assert!(st.died <= 10, "{} vertices die in a translation", st.died)
            }
            _ => {}
        }
    }
}

#[test]
fn elbow_bend_births_and_deaths() {
    // Period 3 s at 30 fps: bending over the first 45 frames of motion, straightening
    // over the next 45.
    let c = clip(Motion::ElbowBend, 640, 480, 5 + 92, None);
    let cfg = DtmConfig::default();
    let (mut born_bending, mut died_straightening) = (Vec::new(), Vec::new());
    let start = c.empty + cfg.stable_frames - 1;
    let st = run(&c, &cfg, |i, f| {
        if f.is_reference || f.state != TrackState::Tracking {
            return;
        }
        let phase = i.saturating_sub(c.empty);
        if phase < 45 {
            born_bending.extend(f.born.iter().copied());
        } else {
            died_straightening.extend(f.died.iter().copied());
        }
        let _ = start;
    });
    eprintln!("elbow bend: {st:?}; born while bending {born_bending:?}; died while straightening {died_straightening:?}");
    assert!(
        !born_bending.is_empty(),
        "bending the elbow makes a vertex appear"
    );
    assert!(
        !died_straightening.is_empty(),
        "straightening it makes one go"
    );
    assert!(st.min_iou >= 0.9, "min IoU {}", st.min_iou);
    assert_eq!(st.flips, 0);
}

#[test]
fn leaves_and_comes_back() {
    let c = clip(Motion::Wave, 320, 240, 60, Some((25, 35)));
    let cfg = DtmConfig::default();
    let mut states = Vec::new();
    let mut held = HashSet::new();
    let mut reacquired = None;
    let st = run(&c, &cfg, |i, f| {
        states.push(f.state);
        if i == 24 {
            held = f.vertices.iter().map(|v| v.id).collect::<HashSet<u32>>();
        }
        if i == 35 {
            reacquired = Some(f.vertices.iter().filter(|v| held.contains(&v.id)).count());
        }
    });
    eprintln!(
        "leave/return: {st:?}; {reacquired:?}/{} ids kept on re-acquisition",
        held.len()
    );
    assert!(states[..5].iter().all(|s| *s == TrackState::Searching));
    assert_eq!(states[24], TrackState::Tracking);
    assert!(
        states[25..35].iter().all(|s| *s == TrackState::Lost),
        "{states:?}"
    );
    assert!(
        states[35..].iter().all(|s| *s == TrackState::Tracking),
        "{states:?}"
    );
    assert!(
        reacquired.unwrap_or(0) * 2 >= held.len(),
        "most ids persist through re-acquisition"
    );
}

/// Debug aid: `DTM_DUMP=dir cargo test --test dtm_truth dump -- --ignored` writes
/// frames with the mask (grey), the DTM (red edges) and the pseudo critical points
/// (blue; critical ones green).
#[test]
#[ignore]
fn dump() {
    let Some(dir) = std::env::var_os("DTM_DUMP") else {
        return;
    };
    let motion = match std::env::var("DTM_MOTION").as_deref() {
        Ok("wave") => Motion::Wave,
        Ok("dance") => Motion::Dance,
        _ => Motion::ElbowBend,
    };
    let (w, h) = if std::env::var_os("DTM_SMALL").is_some() {
        (320, 240)
    } else {
        (640, 480)
    };
    let c = clip(motion, w, h, 97, None);
    let cfg = DtmConfig::default();
    let mut tr = DtmTracker::new(&cfg);
    let mut last: Option<DtmFrame> = None;
    for (i, (m, s)) in c.frames.iter().enumerate() {
        let f = tr.update(s.as_ref()).clone();
        if f.state != TrackState::Tracking {
            continue;
        }
        if let Some(l) = &last {
            for d in &f.died {
                if let Some(v) = l.vertex(*d) {
                    eprintln!(
                        "   died {d}: measured {} value {:.1} at {:?}",
                        v.measured, v.critical_value, v.pos
                    );
                }
            }
            for b in &f.born {
                let v = f.vertex(*b).unwrap();
                eprintln!("   born {b}: value {:.1} at {:?}", v.critical_value, v.pos);
            }
        }
        last = Some(f.clone());
        let q = iou(&f, m);
        let mut img = image::RgbImage::from_fn(m.width(), m.height(), |x, y| {
            let v = if m.get_pixel(x, y).0[0] > 0 { 110 } else { 20 };
            image::Rgb([v, v, v])
        });
        let mut line = |a: Point, b: Point, col: [u8; 3]| {
            let n = ((b - a).norm().ceil() as usize).max(1);
            for k in 0..=n {
                let p = a + (b - a) * (k as f64 / n as f64);
                let (x, y) = (p.x.round() as u32, p.y.round() as u32);
                if x < img.width() && y < img.height() {
                    img.put_pixel(x, y, image::Rgb(col));
                }
            }
        };
        for t in &f.triangles {
            let p = points(&f, t);
            for e in 0..3 {
                line(p[e], p[(e + 1) % 3], [200, 40, 40]);
            }
        }
        let cp = tr.critical();
        for (k, c) in cp.pseudo.iter().enumerate() {
            let col = if cp.critical.contains(&k) {
                [0, 255, 0]
            } else {
                [60, 60, 255]
            };
            line(c.pos, c.pos, col);
        }
        for v in &f.vertices {
            let col = if v.measured {
                [255, 255, 0]
            } else {
                [255, 0, 255]
            };
            line(v.pos, v.pos + nalgebra::Vector2::new(1.0, 1.0), col);
        }
        eprintln!(
            "frame {i}: IoU {q:.3} {} v ({} measured) born {:?} died {:?} thr {:.1}",
            f.vertices.len(),
            f.vertices.iter().filter(|v| v.measured).count(),
            f.born,
            f.died,
            tr.critical().threshold
        );
        img.save(std::path::Path::new(&dir).join(format!("f{i:03}.png")))
            .unwrap();
    }
}

/// A translation moves every vertex by the body's displacement: vertices on the long
/// straight stretches of the outline (the legs' and the torso's sides) must not slide
/// along them (the slide correction, docs/DTM.md). Error of the reference vertices
/// alive at the end against their reference position + the true displacement:
/// measured mean 0.35 px, max 0.35 px (the rigid snap; the slide correction alone left
/// 4.7 / 11.2 px, docs/notes/dtm-history.md).
#[test]
fn translation_does_not_slide_vertices() {
    let motion = Motion::Translate {
        dx_px_per_s: 45.0,
        dy_px_per_s: -6.0,
    };
    let frames = 45;
    let c = clip(motion, 320, 240, frames, None);
    let mut cfg = SceneConfig::small_test();
    cfg.width = 320;
    cfg.height = 240;
    cfg.frames = frames;
    cfg.motion = motion;
    cfg.still_frames = None;
    cfg.absent_frames = None;
    cfg.empty_frames = 5;
    let scene = Scene::new(cfg);
    let mut reference: Option<(u32, HashMap<u32, Point>)> = None;
    let mut errors = Vec::new();
    run(&c, &DtmConfig::default(), |i, f| {
        if f.is_reference && reference.is_none() {
            reference = Some((i, f.vertices.iter().map(|v| (v.id, v.pos)).collect()));
        }
        if i + 1 == frames {
            let (r, ref_pos) = reference.as_ref().expect("a reference frame");
            let d = scene.pose_at(i).unwrap().root - scene.pose_at(*r).unwrap().root;
            errors = f
                .vertices
                .iter()
                .filter_map(|v| ref_pos.get(&v.id).map(|p| (v.pos - (p + d)).norm()))
                .collect();
        }
    });
    let mean = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
    let worst = errors.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "translation: {} reference vertices alive, position error mean {mean:.2} px, max {worst:.2} px",
        errors.len()
    );
    assert!(
        errors.len() >= 30,
        "{} reference vertices alive",
        errors.len()
    );
    // The rigid snap (the silhouette is the reference one translated) puts every
    // vertex at its reference position moved by the silhouettes' centroid shift:
    // errors are the binary masks' sub-pixel quantisation only.
    assert!(mean <= 0.5, "mean slide {mean:.2} px");
    assert!(worst <= 1.0, "worst slide {worst:.2} px");
}

/// The performer comes closer and leans while keeping the reference pose: each frame
/// is the reference mask scaled by 1 + 0.5 % per frame and turned by 0.3° per frame
/// about its centre (nearest-neighbour resampling). The rigid snap's similarity (scale
/// and turn from the two outlines' moments) is used in the frames where it lays the
/// reference vertices on the outline. Measured: 61 of 67 reference vertices alive,
/// mean error 2.05 px, max 8.97 px; with a translation-only snap (the tracker alone on
/// this clip) 55 alive, 6.99 / 16.97 px.
#[test]
fn scaling_and_turning_is_followed() {
    let (w, h) = (320u32, 240u32);
    let cfg = SceneConfig::in_view(w, h, Motion::Still);
    let scene = Scene::new(cfg.clone());
    let mut m0 = GrayImage::new(w, h);
    figure_mask_into(&cfg.figure, &scene.pose_at(0).expect("pose"), &mut m0);
    let (mut n, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for (x, y, p) in m0.enumerate_pixels() {
        if p.0[0] > 0 {
            n += 1.0;
            cx += f64::from(x);
            cy += f64::from(y);
        }
    }
    let c = Point::new(cx / n, cy / n);
    // Frame i: the reference moved by S_i (scale and turn about c).
    let motion = |i: u32| {
        let s = 1.0 + 0.005 * f64::from(i);
        let th = (0.3 * f64::from(i)).to_radians();
        nalgebra::Matrix2::new(th.cos(), -th.sin(), th.sin(), th.cos()) * s
    };
    let scfg = SilhouetteConfig {
        open_radius_px: 0,
        close_radius_px: 0,
        ..SilhouetteConfig::default()
    };
    let frames = 45;
    let mut tracker = DtmTracker::new(&DtmConfig::default());
    let mut reference: Option<(u32, HashMap<u32, Point>)> = None;
    let mut errors = Vec::new();
    for i in 0..frames {
        let a = motion(i);
        let inv = a.try_inverse().expect("invertible");
        let m = GrayImage::from_fn(w, h, |x, y| {
            let q = c + inv * (Point::new(f64::from(x), f64::from(y)) - c);
            let (qx, qy) = (q.x.round(), q.y.round());
            let inside = qx >= 0.0
                && qy >= 0.0
                && qx < f64::from(w)
                && qy < f64::from(h)
                && m0.get_pixel(qx as u32, qy as u32).0[0] > 0;
            image::Luma([if inside { 255 } else { 0 }])
        });
        let sil = Silhouette::from_mask(&m, &scfg);
        let f = tracker.update(sil.as_ref());
        if f.is_reference && reference.is_none() {
            reference = Some((i, f.vertices.iter().map(|v| (v.id, v.pos)).collect()));
        }
        if i + 1 == frames {
            let (r, ref_pos) = reference.as_ref().expect("a reference frame");
            // Reference frame → now: S_now ∘ S_r⁻¹.
            let rel = motion(i) * motion(*r).try_inverse().expect("invertible");
            errors = f
                .vertices
                .iter()
                .filter_map(|v| {
                    ref_pos
                        .get(&v.id)
                        .map(|p| (v.pos - (c + rel * (p - c))).norm())
                })
                .collect();
            assert!(
                errors.len() * 100 >= ref_pos.len() * 88,
                "{} of {} reference vertices alive",
                errors.len(),
                ref_pos.len()
            );
        }
    }
    let mean = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
    let worst = errors.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "scaling and turning: {} reference vertices alive, position error mean {mean:.2} px, max {worst:.2} px",
        errors.len()
    );
    assert!(mean <= 3.0, "mean error {mean:.2} px");
    assert!(worst <= 12.0, "worst error {worst:.2} px");
}

/// A turning forearm's vertices stay on their material points: on the Dance clip, the
/// tracked positions of the reference vertices nearest to the forearms, against their
/// reference positions moved rigidly with their bones. Translation-only patch matching
/// let them creep around the rounded hand ends and slide along the forearm (mean 5.5
/// px); re-anchoring the limbs' curved stretches to the reference contour keeps them
/// within ≈ 2 px (docs/DTM.md).
#[test]
fn turning_forearms_do_not_creep() {
    use dtm_retarget::geom::segment_distance;
    use dtm_retarget::scene::bones;
    let (w, h) = (320u32, 240u32);
    let cfg = SceneConfig::in_view(w, h, Motion::Dance);
    let scene = Scene::new(cfg.clone());
    let nearest = |p: Point, b: &[(Point, Point); 10]| {
        (0..10)
            .min_by(|&x, &y| {
                segment_distance(&b[x].0, &b[x].1, &p)
                    .total_cmp(&segment_distance(&b[y].0, &b[y].1, &p))
            })
            .expect("bones")
    };
    let scfg = SilhouetteConfig::default();
    let mut tracker = DtmTracker::new(&DtmConfig::default());
    let mut mask = GrayImage::new(w, h);
    // Reference: each vertex's position and bone, and the bones then.
    type Owners = HashMap<u32, (Point, usize)>;
    let mut reference: Option<(Owners, [(Point, Point); 10])> = None;
    let (mut sum, mut count) = (0.0, 0usize);
    for i in 0..64 {
        let pose = scene.pose_at(i).expect("performer in view");
        figure_mask_into(&cfg.figure, &pose, &mut mask);
        let sil = Silhouette::from_mask(&mask, &scfg);
        let f = tracker.update(sil.as_ref());
        let b1 = bones(&cfg.figure, &pose);
        if f.is_reference && reference.is_none() {
            let owner = f
                .vertices
                .iter()
                .map(|v| (v.id, (v.pos, nearest(v.pos, &b1))))
                .collect();
            reference = Some((owner, b1));
            continue;
        }
        let Some((owner, b0)) = reference.as_ref() else {
            continue;
        };
        for v in &f.vertices {
            let Some(&(p0, bi)) = owner.get(&v.id) else {
                continue;
            };
            if bi != 3 && bi != 5 {
                continue;
            }
            let ((a0, e0), (a1, e1)) = (b0[bi], b1[bi]);
            let (u0, u1) = (e0 - a0, e1 - a1);
            let r = nalgebra::Rotation2::new(u1.y.atan2(u1.x) - u0.y.atan2(u0.x));
            sum += (v.pos - (a1 + r * (p0 - a0))).norm();
            count += 1;
        }
    }
    let mean = sum / count.max(1) as f64;
    eprintln!("turning forearms: mean material error {mean:.2} px over {count} vertex-frames");
    assert!(count > 300, "{count} forearm vertex-frames");
    assert!(mean <= 3.5, "mean forearm error {mean:.2} px");
}
