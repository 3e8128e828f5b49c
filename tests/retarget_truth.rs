//! Motion retargeting against the scene renderer's ground truth, end to end through the
//! library: TRUE performer masks → `Silhouette::from_mask` → `DtmTracker` →
//! `Retargeter` → `Warper` onto the subject's still. The truth of each frame is the
//! subject's own figure driven by the performer's joint angles
//! (`scene::retarget_pose`). Both warp methods are run and reported.
//!
//! Run with `cargo test --test retarget_truth -- --nocapture` to see the figures; with
//! `RT_DUMP=DIR` every scored frame is also written to DIR as a PNG (red: output matte,
//! green: true silhouette, yellow: both, blue: the subject's DTM).

use std::time::Instant;

use dtm_retarget::dtm::{DtmConfig, DtmFrame, DtmTracker};
use dtm_retarget::retarget::{RetargetConfig, Retargeter, SubjectPose};
use dtm_retarget::scene::{
    figure_bounds, figure_mask_into, place_standing, render_figure, retarget_pose, subject_still,
    FigureSpec, Motion, Pose, Scene, SceneConfig,
};
use dtm_retarget::segment::{Silhouette, SilhouetteConfig};
use dtm_retarget::warp::{WarpConfig, WarpMethod, Warper};
use image::{GrayImage, Luma, RgbImage, RgbaImage};

const W: u32 = 320;
const H: u32 = 240;

/// The subject's still: stocky figure, 60% of the frame height, shifted left.
fn subject() -> (Pose, RgbaImage, Silhouette) {
    let spec = FigureSpec::subject();
    let scale: f64 = std::env::var("RT_SH")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.6);
    let mut pose = place_standing(&spec, W, H, scale);
    pose.root.x -= std::env::var("RT_SX")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(30.0);
    pose.root.y -= 8.0;
    let still = subject_still(&spec, &pose, W, H, 99);
    let alpha = GrayImage::from_fn(W, H, |x, y| Luma([still.get_pixel(x, y).0[3]]));
    let sil =
        Silhouette::from_mask(&alpha, &SilhouetteConfig::default()).expect("subject silhouette");
    (pose, still, sil)
}

/// The truth of one frame: [`retarget_pose`] (the subject's skeleton driven by the
/// performer's joint angles), with the root displacement scaled by the ratio of the two
/// figures' true standing heights (top of the head to the soles, from the renderer's
/// geometry). `retarget_pose` scales by the ratio of the `height_px` parameters, which is
/// not the bodies' height ratio when the proportions differ: the stocky subject stands
/// 0.955 `height_px` tall, the average performer 0.987, so that convention asks for a
/// translation 3.3 % larger than the visible height ratio gives.
fn truth_pose(perf_ref: &Pose, perf_now: &Pose, subj_ref: &Pose) -> Pose {
    let standing = |spec: &FigureSpec, p: &Pose| {
        let (lo, hi) = figure_bounds(spec, &Pose::standing(p.root, p.height_px));
        hi.y - lo.y
    };
    let ratio =
        standing(&FigureSpec::subject(), subj_ref) / standing(&FigureSpec::performer(), perf_ref);
    let mut t = retarget_pose(perf_ref, perf_now, subj_ref);
    t.root = subj_ref.root + (perf_now.root - perf_ref.root) * ratio;
    t
}

/// One retargeted frame: the subject's pose and the truth.
struct Step {
    pose: SubjectPose,
    truth: Pose,
    perf: Vec<(u32, dtm_retarget::geom::Point)>,
    pposes: (Pose, Pose),
}

struct Run {
    k: f64,
    steps: Vec<Step>,
    retarget_ms: f64,
    warnings: Vec<String>,
}

/// Tracks the performer's clip and retargets every frame from the reference on.
fn run(motion: Motion, frames: u32, subj_ref: &Pose, subj_sil: &Silhouette) -> Run {
    let mut cfg = SceneConfig::small_test();
    cfg.width = W;
    cfg.height = H;
    cfg.motion = motion;
    if let Some(h) = std::env::var("RT_PH")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
    {
        cfg.height_fraction = h;
    }
    cfg.still_frames = None;
    cfg.absent_frames = None;
    cfg.empty_frames = 0;
    let scene = Scene::new(cfg.clone());
    let scfg = SilhouetteConfig::default();
    let mut dcfg = DtmConfig::default();
    if let Some(v) = std::env::var("RT_BIRTH").ok().and_then(|v| v.parse().ok()) {
        dcfg.birth_factor = v;
    }
    if let Some(v) = std::env::var("RT_DEATH").ok().and_then(|v| v.parse().ok()) {
        dcfg.death_factor = v;
    }
    let mut tracker = DtmTracker::new(&dcfg);
    let mut rt: Option<(Retargeter, Pose)> = None;
    let mut steps = Vec::new();
    let mut mask = GrayImage::new(W, H);
    let mut spent = 0.0;
    let mut warnings = Vec::new();
    for i in 0..frames {
        let now = scene.pose_at(i).expect("performer in view");
        figure_mask_into(&cfg.figure, &now, &mut mask);
        let sil = Silhouette::from_mask(&mask, &scfg);
        let f = tracker.update(sil.as_ref());
        if f.is_reference && rt.is_none() {
            let mut rcfg = RetargetConfig::default();
            if let Some(v) = std::env::var("RT_LLP").ok().and_then(|v| v.parse().ok()) {
                rcfg.lower_limb_pivot = v;
            }
            if let Some(v) = std::env::var("RT_PRIOR").ok().and_then(|v| v.parse().ok()) {
                rcfg.whole_body_prior = v;
            }
            let r =
                Retargeter::new(&rcfg, f, sil.as_ref().unwrap(), subj_sil).expect("correspondence");
            warnings = r.subject().warnings.clone();
            rt = Some((r, now));
        }
        let Some((r, perf_ref)) = rt.as_mut() else {
            continue;
        };
        if let Ok(dir) = std::env::var("RT_PDUMP") {
            let mut img = RgbImage::from_fn(W, H, |x, y| {
                image::Rgb([
                    0,
                    if mask.get_pixel(x, y).0[0] > 0 {
                        160
                    } else {
                        0
                    },
                    0,
                ])
            });
            let pos = |id: u32| f.vertices.iter().find(|v| v.id == id).map(|v| v.pos);
            for t in &f.triangles {
                for e in 0..3 {
                    if let (Some(a), Some(b)) = (pos(t.v[e]), pos(t.v[(e + 1) % 3])) {
                        for s in 0..=40 {
                            let q = a + (b - a) * (s as f64 / 40.0);
                            if q.x >= 0.0 && q.y >= 0.0 && (q.x as u32) < W && (q.y as u32) < H {
                                img.get_pixel_mut(q.x as u32, q.y as u32).0[2] = 255;
                            }
                        }
                    }
                }
            }
            img.save(format!("{dir}/perf_{:03}.png", steps.len())).ok();
        }
        let oracle;
        let f = if std::env::var("RT_ORACLE").is_ok() {
            use dtm_retarget::geom::Point;
            use dtm_retarget::scene::{joints, Joint};
            const BONES: [(Joint, Joint); 10] = [
                (Joint::Pelvis, Joint::Neck),
                (Joint::Neck, Joint::Head),
                (Joint::LeftShoulder, Joint::LeftElbow),
                (Joint::LeftElbow, Joint::LeftHand),
                (Joint::RightShoulder, Joint::RightElbow),
                (Joint::RightElbow, Joint::RightHand),
                (Joint::LeftHip, Joint::LeftKnee),
                (Joint::LeftKnee, Joint::LeftAnkle),
                (Joint::RightHip, Joint::RightKnee),
                (Joint::RightKnee, Joint::RightAnkle),
            ];
            let bones = |pose: &Pose| {
                let j = joints(&cfg.figure, pose);
                let at = |k: Joint| j.iter().find(|(q, _)| *q == k).expect("joint").1;
                BONES
                    .iter()
                    .map(|&(a, b)| (at(a), at(b)))
                    .collect::<Vec<_>>()
            };
            let seg_dist = |p: Point, (a, b): (Point, Point)| {
                let ab = b - a;
                let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
                (p - (a + ab * t)).norm()
            };
            let (b0, b1) = (bones(perf_ref), bones(&now));
            let mut g = f.clone();
            for v in g.vertices.iter_mut() {
                let Some(p0) = tracker
                    .reference()
                    .and_then(|rf| rf.vertices.iter().find(|x| x.id == v.id))
                    .map(|x| x.pos)
                else {
                    continue;
                };
                let bi = (0..10)
                    .min_by(|&x, &y| seg_dist(p0, b0[x]).total_cmp(&seg_dist(p0, b0[y])))
                    .unwrap();
                let ((a0, e0), (a1, e1)) = (b0[bi], b1[bi]);
                let (u0, u1) = (e0 - a0, e1 - a1);
                let tpar = (p0 - a0).dot(&u0) / u0.norm_squared().max(1e-9);
                let omode = std::env::var("RT_ORACLE").unwrap();
                let tmin: f64 = std::env::var("RT_OTMIN")
                    .ok()
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(0.5);
                let distal =
                    matches!(bi, 3 | 5 | 7 | 9) || (matches!(bi, 2 | 4 | 6 | 8) && tpar > tmin);
                let armonly = matches!(bi, 2 | 3 | 4 | 5);
                let jr: f64 = std::env::var("RT_OJR")
                    .ok()
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(0.0);
                let nearj = [2usize, 4, 6, 8]
                    .iter()
                    .any(|&b| (p0 - b0[b].0).norm() < jr);
                if nearj {
                    continue;
                }
                if omode == "legs" && !matches!(bi, 6 | 7 | 8 | 9) {
                    continue;
                }
                if omode == "tips" && !(matches!(bi, 3 | 5) && tpar > tmin) {
                    continue;
                }
                if omode == "forearms" && !matches!(bi, 3 | 5) {
                    continue;
                }
                if omode == "body" && !matches!(bi, 0 | 1) {
                    continue;
                }
                if (omode == "distal" && !distal) || (omode == "arms" && !(distal && armonly)) {
                    continue;
                }
                let (sn, cs) = (u1.y.atan2(u1.x) - u0.y.atan2(u0.x)).sin_cos();
                let d = p0 - a0;
                v.pos = a1 + nalgebra::Vector2::new(cs * d.x - sn * d.y, sn * d.x + cs * d.y);
            }
            oracle = g;
            &oracle
        } else {
            f
        };
        let t0 = Instant::now();
        let pose = r.update(f).clone();
        spent += t0.elapsed().as_secs_f64();
        steps.push(Step {
            pose,
            truth: truth_pose(perf_ref, &now, subj_ref),
            perf: f.vertices.iter().map(|v| (v.id, v.pos)).collect(),
            pposes: (perf_ref.clone(), now.clone()),
        });
    }
    let n = steps.len().max(1) as f64;
    Run {
        k: rt.as_ref().map(|r| r.0.size_ratio()).unwrap_or(1.0),
        steps,
        retarget_ms: 1e3 * spent / n,
        warnings,
    }
}

/// Box blur of radius `r` of the RGB channels.
fn blur(img: &RgbImage, r: i64) -> Vec<[f64; 3]> {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let mut integ = vec![[0.0f64; 3]; ((w + 1) * (h + 1)) as usize];
    for y in 0..h {
        for x in 0..w {
            let p = img.get_pixel(x as u32, y as u32).0;
            for c in 0..3 {
                let i = |xx: i64, yy: i64| (yy * (w + 1) + xx) as usize;
                integ[i(x + 1, y + 1)][c] =
                    p[c] as f64 + integ[i(x, y + 1)][c] + integ[i(x + 1, y)][c] - integ[i(x, y)][c];
            }
        }
    }
    let mut out = vec![[0.0; 3]; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            let (x0, x1, y0, y1) = (
                (x - r).max(0),
                (x + r + 1).min(w),
                (y - r).max(0),
                (y + r + 1).min(h),
            );
            let a = ((x1 - x0) * (y1 - y0)) as f64;
            let i = |xx: i64, yy: i64| (yy * (w + 1) + xx) as usize;
            for c in 0..3 {
                out[(y * w + x) as usize][c] =
                    (integ[i(x1, y1)][c] - integ[i(x0, y1)][c] - integ[i(x1, y0)][c]
                        + integ[i(x0, y0)][c])
                        / a;
            }
        }
    }
    out
}

/// The mask eroded by a square of radius `r`.
fn erode(m: &GrayImage, r: i64) -> GrayImage {
    let (w, h) = (m.width() as i64, m.height() as i64);
    GrayImage::from_fn(m.width(), m.height(), |x, y| {
        let (x, y) = (x as i64, y as i64);
        for yy in y - r..=y + r {
            for xx in x - r..=x + r {
                if xx < 0
                    || yy < 0
                    || xx >= w
                    || yy >= h
                    || m.get_pixel(xx as u32, yy as u32).0[0] == 0
                {
                    return Luma([0]);
                }
            }
        }
        Luma([255])
    })
}

#[derive(Debug, Default)]
struct Score {
    mean_iou: f64,
    min_iou: f64,
    psnr_db: f64,
    warp_ms: f64,
}

/// Warps every step with `method` and compares with the truth.
fn score(run: &Run, still: &RgbaImage, method: WarpMethod, motion_from: usize) -> Score {
    let spec = FigureSpec::subject();
    let cfg = WarpConfig {
        method,
        ..WarpConfig::default()
    };
    let mut warper = Warper::new(&cfg, W, H);
    let soft = dtm_retarget::warp::soften_matte(still, cfg.matte_soften_px);
    let still = soft.as_ref().unwrap_or(still);
    let mut out = RgbaImage::new(W, H);
    let (mut ious, mut se, mut cnt, mut spent) = (Vec::new(), 0.0, 0usize, 0.0);
    for step in run.steps.iter().skip(motion_from) {
        if std::env::var("RT_BASE").is_ok() {
            let mut tm = GrayImage::new(W, H);
            let mut tr = RgbImage::new(W, H);
            render_figure(&spec, &step.truth, &mut tr, &mut tm);
            let (mut i2, mut u2) = (0usize, 0usize);
            for (o, t) in still.pixels().zip(tm.pixels()) {
                let (a, b) = (o.0[3] >= 128, t.0[0] > 0);
                i2 += (a && b) as usize;
                u2 += (a || b) as usize;
            }
            eprintln!(
                "base iou still-vs-truth {:.3}",
                i2 as f64 / u2.max(1) as f64
            );
        }
        let t0 = Instant::now();
        let mut oracle_now: Vec<dtm_retarget::geom::Point>;
        let limb_now: Vec<dtm_retarget::geom::Point>;
        let limb_on = std::env::var("RT_LIMB").is_ok();
        if limb_on {
            K.with(|k| *k.borrow_mut() = run.k);
            limb_now = limb_transfer(&step.pose, &run.steps[0].perf, &step.perf);
        } else {
            limb_now = Vec::new();
        }
        let disp_now: Vec<dtm_retarget::geom::Point>;
        let now_pts = if limb_on {
            &limb_now
        } else if let Some(mix) = std::env::var("RT_DISP")
            .ok()
            .and_then(|v| v.parse::<f64>().ok())
        {
            let refp = &run.steps[0].perf;
            let k = run.k;
            disp_now = step
                .pose
                .ids
                .iter()
                .enumerate()
                .map(|(i, id)| {
                    let p0 = refp.iter().find(|x| x.0 == *id).map(|x| x.1);
                    let pn = step.perf.iter().find(|x| x.0 == *id).map(|x| x.1);
                    match (p0, pn) {
                        (Some(a), Some(b)) => {
                            let d = step.pose.still[i] + (b - a) * k;
                            step.pose.now[i] + (d - step.pose.now[i]) * mix
                        }
                        _ => step.pose.now[i],
                    }
                })
                .collect();
            &disp_now
        } else if std::env::var("RT_SORACLE").is_ok() {
            use dtm_retarget::geom::Point;
            use dtm_retarget::scene::{joints, Joint};
            const BONES: [(Joint, Joint); 10] = [
                (Joint::Pelvis, Joint::Neck),
                (Joint::Neck, Joint::Head),
                (Joint::LeftShoulder, Joint::LeftElbow),
                (Joint::LeftElbow, Joint::LeftHand),
                (Joint::RightShoulder, Joint::RightElbow),
                (Joint::RightElbow, Joint::RightHand),
                (Joint::LeftHip, Joint::LeftKnee),
                (Joint::LeftKnee, Joint::LeftAnkle),
                (Joint::RightHip, Joint::RightKnee),
                (Joint::RightKnee, Joint::RightAnkle),
            ];
            let bones = |pose: &Pose| {
                let j = joints(&spec, pose);
                let at = |k: Joint| j.iter().find(|(q, _)| *q == k).expect("joint").1;
                BONES
                    .iter()
                    .map(|&(a, b)| (at(a), at(b)))
                    .collect::<Vec<_>>()
            };
            let seg_dist = |p: Point, (a, b): (Point, Point)| {
                let ab = b - a;
                let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
                (p - (a + ab * t)).norm()
            };
            let (subj_ref, _, _) = subject();
            let (b0, b1) = (bones(&subj_ref), bones(&step.truth));
            oracle_now = step
                .pose
                .still
                .iter()
                .enumerate()
                .map(|(vi, &p0)| {
                    let bi = (0..10)
                        .min_by(|&x, &y| seg_dist(p0, b0[x]).total_cmp(&seg_dist(p0, b0[y])))
                        .unwrap();
                    let ((a0, e0), (a1, e1)) = (b0[bi], b1[bi]);
                    let (u0, u1) = (e0 - a0, e1 - a1);
                    let tpar = (p0 - a0).dot(&u0) / u0.norm_squared().max(1e-9);
                    let smode = std::env::var("RT_SORACLE").unwrap();
                    let tmin: f64 = std::env::var("RT_STMIN")
                        .ok()
                        .and_then(|v| v.parse().ok())
                        .unwrap_or(0.8);
                    let sel = match smode.as_str() {
                        "tips" => matches!(bi, 3 | 5) && tpar > tmin,
                        "forearms" => matches!(bi, 3 | 5),
                        "arms" => matches!(bi, 2 | 3 | 4 | 5),
                        "legs" => matches!(bi, 6 | 7 | 8 | 9),
                        "legs_low" => matches!(bi, 7 | 9) || (matches!(bi, 6 | 8) && tpar > tmin),
                        "hips" => matches!(bi, 6 | 8) && tpar <= tmin,
                        "shins" => matches!(bi, 7 | 9),
                        "thighs" => matches!(bi, 6 | 8),
                        "body" => matches!(bi, 0 | 1),
                        _ => true,
                    };
                    if !sel {
                        return step.pose.now[vi];
                    }
                    let (sn, cs) = (u1.y.atan2(u1.x) - u0.y.atan2(u0.x)).sin_cos();
                    let d = p0 - a0;
                    a1 + nalgebra::Vector2::new(cs * d.x - sn * d.y, sn * d.x + cs * d.y)
                })
                .collect();
            if std::env::var("RT_SPROJ").is_ok() {
                let mut tr = RgbImage::new(W, H);
                let mut tm = GrayImage::new(W, H);
                render_figure(&spec, &step.truth, &mut tr, &mut tm);
                let inside = |x: i64, y: i64| {
                    x >= 0
                        && y >= 0
                        && x < W as i64
                        && y < H as i64
                        && tm.get_pixel(x as u32, y as u32).0[0] > 0
                };
                let mut bnd = Vec::new();
                for y in 0..H as i64 {
                    for x in 0..W as i64 {
                        if inside(x, y)
                            && (!inside(x - 1, y)
                                || !inside(x + 1, y)
                                || !inside(x, y - 1)
                                || !inside(x, y + 1))
                        {
                            bnd.push(dtm_retarget::geom::Point::new(x as f64, y as f64));
                        }
                    }
                }
                for p in oracle_now.iter_mut() {
                    if let Some(b) = bnd.iter().min_by(|a, b| {
                        (**a - *p)
                            .norm_squared()
                            .total_cmp(&(**b - *p).norm_squared())
                    }) {
                        *p = *b;
                    }
                }
            }
            &oracle_now
        } else {
            &step.pose.now
        };
        warper
            .warp_into(
                still,
                now_pts,
                &step.pose.still,
                &step.pose.triangles,
                &mut out,
            )
            .expect("warp");
        if soft.is_some() {
            dtm_retarget::warp::sharpen_matte(&mut out);
        }
        spent += t0.elapsed().as_secs_f64();
        if std::env::var("RT_GHOST").is_ok() {
            let rast = |pts: &[dtm_retarget::geom::Point], grow: f64| {
                let mut m = vec![false; (W * H) as usize];
                for t in &step.pose.triangles {
                    let (a, b, c) = (pts[t[0]], pts[t[1]], pts[t[2]]);
                    let cr = |p: dtm_retarget::geom::Point,
                              q: dtm_retarget::geom::Point,
                              r: dtm_retarget::geom::Point| {
                        (q.x - p.x) * (r.y - p.y) - (q.y - p.y) * (r.x - p.x)
                    };
                    let ar = cr(a, b, c);
                    if ar.abs() < 1e-9 {
                        continue;
                    }
                    let sg = ar.signum();
                    let x0 = (a.x.min(b.x).min(c.x) - grow).floor().max(0.0) as u32;
                    let x1 = ((a.x.max(b.x).max(c.x) + grow).ceil().max(0.0) as u32).min(W - 1);
                    let y0 = (a.y.min(b.y).min(c.y) - grow).floor().max(0.0) as u32;
                    let y1 = ((a.y.max(b.y).max(c.y) + grow).ceil().max(0.0) as u32).min(H - 1);
                    let el = |p: dtm_retarget::geom::Point, q: dtm_retarget::geom::Point| {
                        (q - p).norm().max(1e-9)
                    };
                    let (lab, lbc, lca) = (el(a, b), el(b, c), el(c, a));
                    for y in y0..=y1 {
                        for x in x0..=x1 {
                            let q = dtm_retarget::geom::Point::new(x as f64, y as f64);
                            if sg * cr(a, b, q) / lab >= -grow
                                && sg * cr(b, c, q) / lbc >= -grow
                                && sg * cr(c, a, q) / lca >= -grow
                            {
                                m[(y * W + x) as usize] = true;
                            }
                        }
                    }
                }
                m
            };
            let shrink: f64 = std::env::var("RT_GHOST").unwrap().parse().unwrap_or(0.0);
            let outm = rast(now_pts, 0.0);
            let stillm = rast(&step.pose.still, -shrink);
            for y in 0..H {
                let (u, v) = warper.map_row(y);
                let (u, v) = (u.to_vec(), v.to_vec());
                for x in 0..W {
                    let k = (y * W + x) as usize;
                    if outm[k] {
                        continue;
                    }
                    let (sx, sy) = (
                        (u[x as usize] as f64 / 256.0).round(),
                        (v[x as usize] as f64 / 256.0).round(),
                    );
                    if sx < 0.0 || sy < 0.0 || sx >= W as f64 || sy >= H as f64 {
                        continue;
                    }
                    if stillm[(sy as u32 * W + sx as u32) as usize] {
                        out.get_pixel_mut(x, y).0[3] = 0;
                    }
                }
            }
        }
        if std::env::var("RT_PGATE").is_ok() {
            let gate_th: f64 = std::env::var("RT_PGATE").unwrap().parse().unwrap_or(0.0);
            let mut pm = GrayImage::new(W, H);
            figure_mask_into(&FigureSpec::performer(), &step.pposes.1, &mut pm);
            let dil: i64 = std::env::var("RT_PDIL")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(0);
            if dil > 0 {
                let src = pm.clone();
                pm = GrayImage::from_fn(W, H, |x, y| {
                    for dy in -dil..=dil {
                        for dx in -dil..=dil {
                            if dx * dx + dy * dy > dil * dil {
                                continue;
                            }
                            let (xx, yy) = (x as i64 + dx, y as i64 + dy);
                            if xx >= 0
                                && yy >= 0
                                && xx < W as i64
                                && yy < H as i64
                                && src.get_pixel(xx as u32, yy as u32).0[0] > 0
                            {
                                return Luma([255]);
                            }
                        }
                    }
                    Luma([0])
                });
            }
            let pos = |id: u32| step.perf.iter().find(|v| v.0 == id).map(|v| v.1);
            let mut cov = vec![false; (W * H) as usize];
            let mut keep = vec![false; (W * H) as usize];
            let samp = |q: dtm_retarget::geom::Point| -> f64 {
                let (x0, y0) = (q.x.floor(), q.y.floor());
                let (fx, fy) = (q.x - x0, q.y - y0);
                let g = |x: f64, y: f64| {
                    if x < 0.0 || y < 0.0 || x >= W as f64 || y >= H as f64 {
                        0.0
                    } else {
                        (pm.get_pixel(x as u32, y as u32).0[0] > 0) as u8 as f64
                    }
                };
                g(x0, y0) * (1.0 - fx) * (1.0 - fy)
                    + g(x0 + 1.0, y0) * fx * (1.0 - fy)
                    + g(x0, y0 + 1.0) * (1.0 - fx) * fy
                    + g(x0 + 1.0, y0 + 1.0) * fx * fy
            };
            for t in &step.pose.triangles {
                let (a, b, c) = (now_pts[t[0]], now_pts[t[1]], now_pts[t[2]]);
                let (Some(pa), Some(pb), Some(pc)) = (
                    pos(step.pose.ids[t[0]]),
                    pos(step.pose.ids[t[1]]),
                    pos(step.pose.ids[t[2]]),
                ) else {
                    continue;
                };
                let cr = |p: dtm_retarget::geom::Point,
                          q: dtm_retarget::geom::Point,
                          r: dtm_retarget::geom::Point| {
                    (q.x - p.x) * (r.y - p.y) - (q.y - p.y) * (r.x - p.x)
                };
                let ar = cr(a, b, c);
                if ar.abs() < 1e-9 {
                    continue;
                }
                let s = ar.signum();
                let x0 = a.x.min(b.x).min(c.x).floor().max(0.0) as u32;
                let x1 = (a.x.max(b.x).max(c.x).ceil() as u32).min(W - 1);
                let y0 = a.y.min(b.y).min(c.y).floor().max(0.0) as u32;
                let y1 = (a.y.max(b.y).max(c.y).ceil() as u32).min(H - 1);
                for y in y0..=y1 {
                    for x in x0..=x1 {
                        let q = dtm_retarget::geom::Point::new(x as f64, y as f64);
                        let (wa, wb, wc) = (cr(b, c, q) / ar, cr(c, a, q) / ar, cr(a, b, q) / ar);
                        if wa >= 0.0 && wb >= 0.0 && wc >= 0.0 {
                            let k = (y * W + x) as usize;
                            cov[k] = true;
                            let pp = dtm_retarget::geom::Point::new(
                                wa * pa.x + wb * pb.x + wc * pc.x,
                                wa * pa.y + wb * pb.y + wc * pc.y,
                            );
                            if samp(pp) > gate_th {
                                keep[k] = true;
                            }
                        }
                        let _ = s;
                    }
                }
            }
            for (k, px) in out.pixels_mut().enumerate() {
                if cov[k] && !keep[k] {
                    px.0[3] = 0;
                }
            }
        }
        if let Some(th) = std::env::var("RT_WEB")
            .ok()
            .and_then(|v| v.parse::<f64>().ok())
        {
            let mode = std::env::var("RT_WEBMODE").unwrap_or_default();
            let mut good = vec![false; (W * H) as usize];
            let mut bad = vec![false; (W * H) as usize];
            for t in &step.pose.triangles {
                let (a, b, c) = (now_pts[t[0]], now_pts[t[1]], now_pts[t[2]]);
                let (sa, sb, sc) = (
                    step.pose.still[t[0]],
                    step.pose.still[t[1]],
                    step.pose.still[t[2]],
                );
                let d = nalgebra::Matrix2::new(b.x - a.x, c.x - a.x, b.y - a.y, c.y - a.y);
                let e = nalgebra::Matrix2::new(sb.x - sa.x, sc.x - sa.x, sb.y - sa.y, sc.y - sa.y);
                let Some(ei) = e.try_inverse() else { continue };
                let m = d * ei;
                let sv = m.singular_values();
                let stretch = match mode.as_str() {
                    "area" => m.determinant().abs(),
                    "ratio" => sv.max() / sv.min().max(1e-6),
                    _ => sv.max(),
                };
                let x0 = a.x.min(b.x).min(c.x).floor().max(0.0) as u32;
                let x1 = (a.x.max(b.x).max(c.x).ceil() as u32).min(W - 1);
                let y0 = a.y.min(b.y).min(c.y).floor().max(0.0) as u32;
                let y1 = (a.y.max(b.y).max(c.y).ceil() as u32).min(H - 1);
                let cr = |p: dtm_retarget::geom::Point,
                          q: dtm_retarget::geom::Point,
                          r: dtm_retarget::geom::Point| {
                    (q.x - p.x) * (r.y - p.y) - (q.y - p.y) * (r.x - p.x)
                };
                let s = cr(a, b, c).signum();
                for y in y0..=y1 {
                    for x in x0..=x1 {
                        let q = dtm_retarget::geom::Point::new(x as f64, y as f64);
                        if s * cr(a, b, q) >= 0.0
                            && s * cr(b, c, q) >= 0.0
                            && s * cr(c, a, q) >= 0.0
                        {
                            if stretch > th {
                                bad[(y * W + x) as usize] = true;
                            } else {
                                good[(y * W + x) as usize] = true;
                            }
                        }
                    }
                }
            }
            for (k, px) in out.pixels_mut().enumerate() {
                if bad[k] && !good[k] {
                    px.0[3] = 0;
                }
            }
        }
        let mut truth_rgb = RgbImage::new(W, H);
        let mut truth_mask = GrayImage::new(W, H);
        render_figure(&spec, &step.truth, &mut truth_rgb, &mut truth_mask);
        let (mut inter, mut uni) = (0usize, 0usize);
        for (o, t) in out.pixels().zip(truth_mask.pixels()) {
            let (a, b) = (o.0[3] >= 128, t.0[0] > 0);
            inter += (a && b) as usize;
            uni += (a || b) as usize;
        }
        ious.push(inter as f64 / uni.max(1) as f64);
        if std::env::var("RT_CLASS").is_ok() {
            // classify XOR pixels: inside the warped triangles or not
            let mut intri = vec![false; (W * H) as usize];
            for t in &step.pose.triangles {
                let (a, b, c) = (now_pts[t[0]], now_pts[t[1]], now_pts[t[2]]);
                let x0 = a.x.min(b.x).min(c.x).floor().max(0.0) as u32;
                let x1 = (a.x.max(b.x).max(c.x).ceil() as u32).min(W - 1);
                let y0 = a.y.min(b.y).min(c.y).floor().max(0.0) as u32;
                let y1 = (a.y.max(b.y).max(c.y).ceil() as u32).min(H - 1);
                let cr = |p: dtm_retarget::geom::Point,
                          q: dtm_retarget::geom::Point,
                          r: dtm_retarget::geom::Point| {
                    (q.x - p.x) * (r.y - p.y) - (q.y - p.y) * (r.x - p.x)
                };
                let s = cr(a, b, c).signum();
                for y in y0..=y1 {
                    for x in x0..=x1 {
                        let q = dtm_retarget::geom::Point::new(x as f64, y as f64);
                        if s * cr(a, b, q) >= 0.0
                            && s * cr(b, c, q) >= 0.0
                            && s * cr(c, a, q) >= 0.0
                        {
                            intri[(y * W + x) as usize] = true;
                        }
                    }
                }
            }
            let mut cls = [0usize; 4];
            use dtm_retarget::scene::{joints, Joint};
            let j = joints(&spec, &step.truth);
            let at = |q: Joint| j.iter().find(|(x, _)| *x == q).unwrap().1;
            let bones = [
                (Joint::Pelvis, Joint::Neck),
                (Joint::Neck, Joint::Head),
                (Joint::LeftShoulder, Joint::LeftElbow),
                (Joint::LeftElbow, Joint::LeftHand),
                (Joint::RightShoulder, Joint::RightElbow),
                (Joint::RightElbow, Joint::RightHand),
                (Joint::LeftHip, Joint::LeftKnee),
                (Joint::LeftKnee, Joint::LeftAnkle),
                (Joint::RightHip, Joint::RightKnee),
                (Joint::RightKnee, Joint::RightAnkle),
            ];
            for (k, (o, t)) in out.pixels().zip(truth_mask.pixels()).enumerate() {
                let (a, b) = (o.0[3] >= 128, t.0[0] > 0);
                if a != b {
                    let c = (a as usize) * 2 + intri[k] as usize;
                    cls[c] += 1;
                    let q = dtm_retarget::geom::Point::new(
                        (k as u32 % W) as f64,
                        (k as u32 / W) as f64,
                    );
                    let (mut bi, mut bd, mut bt) = (0, f64::MAX, 0.0);
                    for (i, &(x, y)) in bones.iter().enumerate() {
                        let (pa, pb) = (at(x), at(y));
                        let ab = pb - pa;
                        let tt = ((q - pa).dot(&ab) / ab.norm_squared().max(1e-9)).clamp(0.0, 1.0);
                        let d = (q - (pa + ab * tt)).norm();
                        if d < bd {
                            bd = d;
                            bi = i;
                            bt = tt;
                        }
                    }
                    BONE.with(|bb| bb.borrow_mut()[c / 2][bi][(bt * 3.0).min(2.0) as usize] += 1);
                }
            }
            CLS.with(|c| {
                let mut c = c.borrow_mut();
                for i in 0..4 {
                    c[i] += cls[i];
                }
                c[4] += uni;
            });
        }
        if let Ok(dir) = std::env::var("RT_DUMP") {
            let k = ious.len();
            let img = RgbImage::from_fn(W, H, |x, y| {
                let a = out.get_pixel(x, y).0[3] >= 128;
                let b = truth_mask.get_pixel(x, y).0[0] > 0;
                image::Rgb([if a { 255 } else { 0 }, if b { 255 } else { 0 }, 0])
            });
            static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
            if k == 1 {
                RUNS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            }
            let r = RUNS.load(std::sync::atomic::Ordering::SeqCst);
            let mut img = img;
            for t in &step.pose.triangles {
                for e in 0..3 {
                    let (a, b) = (now_pts[t[e]], now_pts[t[(e + 1) % 3]]);
                    for s in 0..=40 {
                        let q = a + (b - a) * (s as f64 / 40.0);
                        if q.x >= 0.0 && q.y >= 0.0 && (q.x as u32) < W && (q.y as u32) < H {
                            img.get_pixel_mut(q.x as u32, q.y as u32).0[2] = 255;
                        }
                    }
                }
            }
            img.save(format!("{dir}/r{r}_{:?}_{k:03}.png", method)).ok();
            eprintln!("dump {k} iou {:.3}", ious[k - 1]);
        }
        // Low-pass PSNR inside the subject (eroded by the blur radius, so that the
        // truth's blur sees only the figure).
        let out_rgb = RgbImage::from_fn(W, H, |x, y| {
            let p = out.get_pixel(x, y).0;
            image::Rgb([p[0], p[1], p[2]])
        });
        let (bo, bt) = (blur(&out_rgb, 4), blur(&truth_rgb, 4));
        let inside = erode(&truth_mask, 4);
        for (k, m) in inside.as_raw().iter().enumerate() {
            if *m > 0 {
                for c in 0..3 {
                    se += (bo[k][c] - bt[k][c]).powi(2);
                }
                cnt += 3;
            }
        }
    }
    let n = ious.len().max(1) as f64;
    let mse = se / cnt.max(1) as f64;
    Score {
        mean_iou: ious.iter().sum::<f64>() / n,
        min_iou: ious.iter().copied().fold(1.0, f64::min),
        psnr_db: 10.0 * (255.0f64 * 255.0 / mse.max(1e-12)).log10(),
        warp_ms: 1e3 * spent / n,
    }
}

thread_local! { static BONE: std::cell::RefCell<[[[usize; 3]; 10]; 2]> = std::cell::RefCell::new([[[0; 3]; 10]; 2]); }
thread_local! { static CLS: std::cell::RefCell<[usize; 5]> = std::cell::RefCell::new([0; 5]); }
fn topo_stats(run: &Run) {
    let mut changes = 0;
    let mut sflip = 0;
    let mut pflip = 0;
    for (i, st) in run.steps.iter().enumerate() {
        if i > 0 {
            let a: std::collections::BTreeSet<[u32; 3]> = st
                .pose
                .triangles
                .iter()
                .map(|t| {
                    let mut x = [st.pose.ids[t[0]], st.pose.ids[t[1]], st.pose.ids[t[2]]];
                    x.sort();
                    x
                })
                .collect();
            let p = &run.steps[i - 1];
            let b: std::collections::BTreeSet<[u32; 3]> = p
                .pose
                .triangles
                .iter()
                .map(|t| {
                    let mut x = [p.pose.ids[t[0]], p.pose.ids[t[1]], p.pose.ids[t[2]]];
                    x.sort();
                    x
                })
                .collect();
            if a != b {
                changes += 1;
            }
        }
        for t in &st.pose.triangles {
            let c = dtm_retarget::geom::cross(
                &st.pose.still[t[0]],
                &st.pose.still[t[1]],
                &st.pose.still[t[2]],
            );
            if c <= 0.0 {
                sflip += 1;
            }
            let refp = &run.steps[0].perf;
            let g = |id: u32| refp.iter().find(|x| x.0 == id).map(|x| x.1);
            if let (Some(a), Some(b), Some(c)) = (
                g(st.pose.ids[t[0]]),
                g(st.pose.ids[t[1]]),
                g(st.pose.ids[t[2]]),
            ) {
                if dtm_retarget::geom::cross(&a, &b, &c) <= 0.0 {
                    pflip += 1;
                }
            }
        }
    }
    println!("topology changes {changes} of {} frames; still-flipped triangle-frames {sflip}; reference-flipped {pflip}", run.steps.len());
}

fn report(
    name: &str,
    run: &Run,
    still: &RgbaImage,
    motion_from: usize,
) -> Vec<(WarpMethod, Score)> {
    let mut out = Vec::new();
    let flipped: usize = run.steps.iter().map(|s| s.pose.flipped).sum();
    let verts: usize =
        run.steps.iter().map(|s| s.pose.ids.len()).sum::<usize>() / run.steps.len().max(1);
    for method in [WarpMethod::Tps, WarpMethod::PiecewiseAffine] {
        let s = score(run, still, method, motion_from);
        println!(
            "{name:>9} {:>16}: IoU mean {:.4} min {:.4} | low-pass PSNR inside {:.2} dB | warp {:.1} ms/frame | \
             retarget {:.3} ms/frame | {} frames, ~{verts} vertices, {flipped} flipped triangle-frames, warnings {:?}",
            format!("{method:?}"),
            s.mean_iou,
            s.min_iou,
            s.psnr_db,
            s.warp_ms,
            run.retarget_ms,
            run.steps.len() - motion_from,
            run.warnings
        );
        CLS.with(|c| { let mut c = c.borrow_mut(); if c[4] > 0 { let u = c[4] as f64; println!("{name} {method:?} xor/union: miss-out {:.4} miss-in {:.4} extra-out {:.4} extra-in {:.4}", c[0] as f64 / u, c[1] as f64 / u, c[2] as f64 / u, c[3] as f64 / u); } *c = [0; 5]; });
        BONE.with(|bb| {
            let mut bb = bb.borrow_mut();
            let tot: usize = bb.iter().flatten().flatten().sum();
            if tot > 0 {
                for (m, nm) in ["miss", "extra"].iter().enumerate() {
                    print!("{name} {nm}:");
                    for i in 0..10 {
                        print!(
                            " b{i}[{:.0} {:.0} {:.0}]",
                            1000.0 * bb[m][i][0] as f64 / tot as f64,
                            1000.0 * bb[m][i][1] as f64 / tot as f64,
                            1000.0 * bb[m][i][2] as f64 / tot as f64
                        );
                    }
                    println!();
                }
            }
            *bb = [[[0; 3]; 10]; 2];
        });
        out.push((method, s));
    }
    out
}

/// Lower bounds: IoU from the issue; PSNR a little under what we measure (see the
/// printed figures).
const MIN_MEAN_IOU: f64 = 0.9;
const MIN_PSNR_DB: f64 = 20.0;

/// Runs a motion clip end to end and checks both warp methods against bounds.
fn check(name: &str, motion: Motion, frames: u32, min_iou: f64, min_psnr: f64) {
    let (subj_ref, still, subj_sil) = subject();
    let run = run(motion, frames, &subj_ref, &subj_sil);
    topo_stats(&run);
    assert!(run.steps.len() as u32 > frames * 2 / 3);
    for (m, s) in report(
        name,
        &run,
        &still,
        std::env::var("RT_FROM")
            .map(|v| v.parse().unwrap())
            .unwrap_or(1),
    ) {
        assert!(s.mean_iou >= min_iou, "{m:?}: {s:?}");
        assert!(s.psnr_db >= min_psnr, "{m:?}: {s:?}");
    }
}

// The targets. Not met yet (see docs/RETARGET.md): on a translation the tracker's
// vertices still slide along straight stretches of the outline (perfect tracking reaches
// 0.97, `translation_with_perfect_tracking_…`); on articulated motion the motion
// transfer leaves a web of subject texture between a raised arm and the head.
// Run them with `cargo test --test retarget_truth -- --ignored --nocapture`.

#[test]
#[ignore = "issue 4 target (mean IoU >= 0.9) not met yet: measured 0.84"]
fn wave_matches_the_truth() {
    check("wave", Motion::Wave, 64, MIN_MEAN_IOU, MIN_PSNR_DB);
}

#[test]
#[ignore = "issue 4 target (mean IoU >= 0.9) not met yet: measured 0.80"]
fn dance_matches_the_truth() {
    check("dance", Motion::Dance, 64, MIN_MEAN_IOU, MIN_PSNR_DB);
}

// Guards at the measured level (a little under it), so that nothing gets worse
// unnoticed while the targets above are open.

#[test]
fn wave_does_not_regress() {
    check("wave", Motion::Wave, 64, 0.81, 25.0);
}

#[test]
fn dance_does_not_regress() {
    check("dance", Motion::Dance, 64, 0.77, 23.0);
}

#[test]
fn still_performer_leaves_the_still_unchanged() {
    let (subj_ref, still, subj_sil) = subject();
    let run = run(Motion::Still, 12, &subj_ref, &subj_sil);
    assert!(run.steps.len() > 5);
    for method in [WarpMethod::Tps, WarpMethod::PiecewiseAffine] {
        let cfg = WarpConfig {
            method,
            ..WarpConfig::default()
        };
        let mut warper = Warper::new(&cfg, W, H);

        let mut worst = 0u8;
        for step in &run.steps {
            assert_eq!(step.pose.now, step.pose.still);
            let out = warper
                .warp(
                    &still,
                    &step.pose.now,
                    &step.pose.still,
                    &step.pose.triangles,
                )
                .expect("warp");
            for (a, b) in out.as_raw().iter().zip(still.as_raw()) {
                worst = worst.max(a.abs_diff(*b));
            }
        }
        println!(
            "still performer, {method:?}: largest difference from the still {worst} grey level(s)"
        );
        assert!(worst <= 1, "{method:?}: {worst}");
    }
}

fn translation(min_iou: f64) {
    let (subj_ref, still, subj_sil) = subject();
    let run = run(
        Motion::Translate {
            dx_px_per_s: 45.0,
            dy_px_per_s: -6.0,
        },
        40,
        &subj_ref,
        &subj_sil,
    );
    assert!(run.steps.len() > 30);
    for (m, s) in report("translate", &run, &still, 1) {
        assert!(s.mean_iou >= min_iou, "{m:?}: {s:?}");
    }
}

#[test]
#[ignore = "issue 4 target (IoU >= 0.97 for a whole-body translation) not met yet: measured 0.87"]
fn whole_body_translation_is_reproduced() {
    translation(0.97);
}

#[test]
fn whole_body_translation_does_not_regress() {
    translation(0.85);
}

#[test]
#[ignore]
fn diagnose_translate_tracking() {
    let (subj_ref, _still, subj_sil) = subject();
    let mut cfg = SceneConfig::small_test();
    cfg.width = W;
    cfg.height = H;
    cfg.motion = Motion::Translate {
        dx_px_per_s: 45.0,
        dy_px_per_s: -6.0,
    };
    cfg.still_frames = None;
    cfg.empty_frames = 0;
    let scene = Scene::new(cfg.clone());
    let mut tracker = DtmTracker::new(&DtmConfig::default());
    let mut rt: Option<(Retargeter, Pose)> = None;
    let mut mask = GrayImage::new(W, H);
    for i in 0..20 {
        let now = scene.pose_at(i).unwrap();
        figure_mask_into(&cfg.figure, &now, &mut mask);
        let sil = Silhouette::from_mask(&mask, &SilhouetteConfig::default());
        let f = tracker.update(sil.as_ref()).clone();
        if f.is_reference && rt.is_none() {
            rt = Some((
                Retargeter::new(
                    &RetargetConfig::default(),
                    &f,
                    sil.as_ref().unwrap(),
                    &subj_sil,
                )
                .unwrap(),
                now,
            ));
        }
        let Some((r, pr)) = rt.as_mut() else { continue };
        let k = r.size_ratio();
        let p = r.update(&f).clone();
        let t = retarget_pose(pr, &now, &subj_ref).root - subj_ref.root;
        let mean = p
            .now
            .iter()
            .zip(&p.still)
            .fold(nalgebra::Vector2::zeros(), |a, (n, s)| a + (n - s))
            / p.now.len() as f64;
        let root = f.graph.root.map(|r| f.triangles[r].v);
        let d = now.root - pr.root;
        let bad: Vec<(u32, f64)> = f
            .vertices
            .iter()
            .filter_map(|v| {
                tracker
                    .reference_position(v.id)
                    .map(|r| (v.id, (v.pos - r - d).norm()))
            })
            .filter(|x| x.1 > 3.0)
            .collect();
        println!("  mis-tracked (id, px): {bad:.1?}");
        let (mut sum, mut cnt) = (nalgebra::Vector2::zeros(), 0.0);
        for v in &f.vertices {
            if let Some(r) = tracker.reference_position(v.id) {
                sum += v.pos - r;
                cnt += 1.0;
            }
        }
        println!(
            "  performer mean disp (tracker refp) {:?} over {cnt}",
            sum / cnt
        );
        let kd = d * r.size_ratio();
        let errs: Vec<(u32, f64)> = p
            .ids
            .iter()
            .zip(p.now.iter().zip(&p.still))
            .map(|(&id, (n, s))| (id, (n - s - kd).norm()))
            .filter(|e| e.1 > 1.0)
            .collect();
        println!("  subject vertex errors > 1 px (id, px): {errs:.1?}");
        println!("frame {i}: {:?} verts {} born {:?} died {:?} flipped {} mean disp {:?} truth {:?} k {k:.3} root {root:?} perf disp {:?}", f.state, f.vertices.len(), f.born, f.died, p.flipped, mean, t, now.root - pr.root);
    }
}

/// Isolates the retarget + warp side: the retargeter is fed the performer's reference
/// DTM translated by the true displacement (perfect tracking) on the translation clip.
/// What is left is the size ratio (measured on the silhouettes) and the binary matte's
/// half-pixel quantisation. Measured: IoU mean 0.970 (tps) / 0.971 (piecewise_affine),
/// min 0.952.
#[test]
fn translation_with_perfect_tracking_is_reproduced() {
    use dtm_retarget::geom::Affine;
    let motion = Motion::Translate {
        dx_px_per_s: 45.0,
        dy_px_per_s: -6.0,
    };
    let run = perfect_tracking(
        motion,
        40,
        |pr, now, rf| {
            let d = now.root - pr.root;
            let mut g = rf.clone();
            for v in &mut g.vertices {
                v.pos += d;
            }
            for n in &mut g.graph.nodes {
                *n += d;
            }
            for t in &mut g.triangles {
                t.motion_ref = Affine::translation(d.x, d.y);
            }
            g
        },
        |pose, pr, now, k| {
            // The subject moves as a whole by k·d.
            let kd = (now.root - pr.root) * k;
            for (n, s) in pose.now.iter().zip(&pose.still) {
                assert!((n - s - kd).norm() < 1e-6, "{n:?} {s:?} {kd:?}");
            }
        },
    );
    assert!(run.steps.len() > 30);
    let (_, still, _) = subject();
    for (m, s) in report("perfect", &run, &still, 1) {
        assert!(s.mean_iou >= 0.96, "{m:?}: {s:?}");
        assert!(s.min_iou >= 0.94, "{m:?}: {s:?}");
    }
}

/// Tracks `motion` with the real tracker only up to the reference frame; from there
/// the retargeter is fed `perfect(performer's reference pose, pose now, reference DTM)`
/// instead of the tracker's frames, and `check(subject pose, reference pose, pose now,
/// size ratio)` sees each result.
fn perfect_tracking(
    motion: Motion,
    frames: u32,
    mut perfect: impl FnMut(&Pose, &Pose, &DtmFrame) -> DtmFrame,
    mut check: impl FnMut(&SubjectPose, &Pose, &Pose, f64),
) -> Run {
    let (subj_ref, _still, subj_sil) = subject();
    let mut cfg = SceneConfig::small_test();
    cfg.width = W;
    cfg.height = H;
    cfg.motion = motion;
    cfg.still_frames = None;
    cfg.absent_frames = None;
    cfg.empty_frames = 0;
    let scene = Scene::new(cfg.clone());
    let mut tracker = DtmTracker::new(&DtmConfig::default());
    let mut mask = GrayImage::new(W, H);
    let mut rt: Option<(Retargeter, Pose, DtmFrame)> = None;
    let mut steps = Vec::new();
    for i in 0..frames {
        let now = scene.pose_at(i).expect("performer in view");
        if rt.is_none() {
            figure_mask_into(&cfg.figure, &now, &mut mask);
            let sil = Silhouette::from_mask(&mask, &SilhouetteConfig::default());
            let f = tracker.update(sil.as_ref());
            if f.is_reference {
                let r = Retargeter::new(
                    &RetargetConfig::default(),
                    f,
                    sil.as_ref().expect("silhouette"),
                    &subj_sil,
                )
                .expect("correspondence");
                rt = Some((r, now.clone(), f.clone()));
            }
        }
        let Some((r, pr, rf)) = rt.as_mut() else {
            continue;
        };
        let mut g = perfect(pr, &now, rf);
        g.is_reference = false;
        let pose = r.update(&g).clone();
        check(&pose, pr, &now, r.size_ratio());
        steps.push(Step {
            pose,
            truth: truth_pose(pr, &now, &subj_ref),
            perf: vec![],
            pposes: (pr.clone(), now.clone()),
        });
    }
    Run {
        k: 1.0,
        steps,
        retarget_ms: 0.0,
        warnings: vec![],
    }
}

/// The ceiling of retarget + warp on articulated motion: the retargeter is fed the
/// performer's reference DTM with every vertex moved rigidly with the body part
/// (skeleton bone) nearest to it in the reference pose, i.e. tracking that follows the
/// material points exactly (except where the skin stretches at a joint).
fn articulated_perfect_tracking(
    name: &str,
    motion: Motion,
    frames: u32,
) -> Vec<(WarpMethod, Score)> {
    let run = articulated_run(motion, frames);
    let (_, still, _) = subject();
    report(name, &run, &still, 1)
}

fn articulated_run(motion: Motion, frames: u32) -> Run {
    use dtm_retarget::geom::{Affine, Point};
    use dtm_retarget::scene::{joints, Joint};
    const BONES: [(Joint, Joint); 10] = [
        (Joint::Pelvis, Joint::Neck),
        (Joint::Neck, Joint::Head),
        (Joint::LeftShoulder, Joint::LeftElbow),
        (Joint::LeftElbow, Joint::LeftHand),
        (Joint::RightShoulder, Joint::RightElbow),
        (Joint::RightElbow, Joint::RightHand),
        (Joint::LeftHip, Joint::LeftKnee),
        (Joint::LeftKnee, Joint::LeftAnkle),
        (Joint::RightHip, Joint::RightKnee),
        (Joint::RightKnee, Joint::RightAnkle),
    ];
    let figure = SceneConfig::small_test().figure;
    let bones = |pose: &Pose| {
        let j = joints(&figure, pose);
        let at = |k: Joint| j.iter().find(|(q, _)| *q == k).expect("joint").1;
        BONES
            .iter()
            .map(|&(a, b)| (at(a), at(b)))
            .collect::<Vec<_>>()
    };
    let seg_dist = |p: Point, (a, b): (Point, Point)| {
        let ab = b - a;
        let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
        (p - (a + ab * t)).norm()
    };
    // Each reference vertex's bone, found at the first call.
    let mut owner: Vec<usize> = Vec::new();
    let run = perfect_tracking(
        motion,
        frames,
        |pr, now, rf| {
            let (b0, b1) = (bones(pr), bones(now));
            if owner.is_empty() {
                owner = rf
                    .vertices
                    .iter()
                    .map(|v| {
                        (0..b0.len())
                            .min_by(|&x, &y| {
                                seg_dist(v.pos, b0[x]).total_cmp(&seg_dist(v.pos, b0[y]))
                            })
                            .expect("bones")
                    })
                    .collect();
            }
            let mut g = rf.clone();
            for (v, &k) in g.vertices.iter_mut().zip(&owner) {
                let ((a0, e0), (a1, e1)) = (b0[k], b1[k]);
                let (u0, u1) = (e0 - a0, e1 - a1);
                let (s, c) = (u1.y.atan2(u1.x) - u0.y.atan2(u0.x)).sin_cos();
                let q = v.pos - a0;
                v.pos = a1 + nalgebra::Vector2::new(c * q.x - s * q.y, s * q.x + c * q.y);
            }
            let pos =
                |f: &DtmFrame, id: u32| f.vertices.iter().find(|v| v.id == id).expect("id").pos;
            let moved = g.clone();
            for (k, t) in g.triangles.iter_mut().enumerate() {
                let a = t.v.map(|id| pos(rf, id));
                let b = t.v.map(|id| pos(&moved, id));
                t.motion_ref = Affine::from_triangles(&a, &b).unwrap_or(Affine::identity());
                if let Some(n) = g.graph.nodes.get_mut(k) {
                    *n = Point::new(
                        (b[0].x + b[1].x + b[2].x) / 3.0,
                        (b[0].y + b[1].y + b[2].y) / 3.0,
                    );
                }
            }
            g
        },
        |_, _, _, _| {},
    );
    run
}

/// Measured: Wave 0.77, Dance 0.75 (both methods) — below the real tracker's 0.84 /
/// 0.80: with the reference triangles kept, the triangles around a shoulder shear
/// without bound as the arm rises, where the tracker re-triangulates. So the tracker is
/// not what limits articulated motion; the motion transfer is (docs/RETARGET.md).
#[test]
fn wave_and_dance_with_perfect_tracking() {
    for (name, motion) in [("wave*", Motion::Wave), ("dance*", Motion::Dance)] {
        for (m, s) in articulated_perfect_tracking(name, motion, 64) {
            assert!(s.mean_iou >= 0.72, "{name} {m:?}: {s:?}");
        }
    }
}

#[test]
#[ignore]
fn zz_vertex_errors() {
    use dtm_retarget::geom::Point;
    use dtm_retarget::scene::{joints, Joint};
    const BONES: [(Joint, Joint); 10] = [
        (Joint::Pelvis, Joint::Neck),
        (Joint::Neck, Joint::Head),
        (Joint::LeftShoulder, Joint::LeftElbow),
        (Joint::LeftElbow, Joint::LeftHand),
        (Joint::RightShoulder, Joint::RightElbow),
        (Joint::RightElbow, Joint::RightHand),
        (Joint::LeftHip, Joint::LeftKnee),
        (Joint::LeftKnee, Joint::LeftAnkle),
        (Joint::RightHip, Joint::RightKnee),
        (Joint::RightKnee, Joint::RightAnkle),
    ];
    let spec = FigureSpec::subject();
    let bones = |pose: &Pose| {
        let j = joints(&spec, pose);
        let at = |k: Joint| j.iter().find(|(q, _)| *q == k).expect("joint").1;
        BONES
            .iter()
            .map(|&(a, b)| (at(a), at(b)))
            .collect::<Vec<_>>()
    };
    let seg_dist = |p: Point, (a, b): (Point, Point)| {
        let ab = b - a;
        let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
        (p - (a + ab * t)).norm()
    };
    let motion = match std::env::var("RT_CLIP").as_deref() {
        Ok("dance") => Motion::Dance,
        Ok("translate") => Motion::Translate {
            dx_px_per_s: 45.0,
            dy_px_per_s: -6.0,
        },
        _ => Motion::Wave,
    };
    let (subj_ref, _still, subj_sil) = subject();
    let run = if std::env::var("RT_PERFECT").is_ok() {
        articulated_run(motion, 64)
    } else {
        run(motion, 64, &subj_ref, &subj_sil)
    };
    let b0 = bones(&subj_ref);
    for (k, st) in run.steps.iter().enumerate() {
        let b1 = bones(&st.truth);
        let mut per = vec![(0.0f64, 0usize, nalgebra::Vector2::zeros()); 10];
        let mut tot = nalgebra::Vector2::zeros();
        K.with(|kk| *kk.borrow_mut() = run.k);
        let lnow = if std::env::var("RT_LIMB").is_ok() {
            limb_transfer(&st.pose, &run.steps[0].perf, &st.perf)
        } else {
            st.pose.now.clone()
        };
        for ((s0, q), id) in st.pose.still.iter().zip(&lnow).zip(&st.pose.ids) {
            let pp = |s: &Step| s.perf.iter().find(|x| x.0 == *id).map(|x| x.1);
            let bi = (0..10)
                .min_by(|&x, &y| seg_dist(*s0, b0[x]).total_cmp(&seg_dist(*s0, b0[y])))
                .unwrap();
            let ((a0, e0), (a1, e1)) = (b0[bi], b1[bi]);
            let (u0, u1) = (e0 - a0, e1 - a1);
            let (s, c) = (u1.y.atan2(u1.x) - u0.y.atan2(u0.x)).sin_cos();
            let d = s0 - a0;
            let t = a1 + nalgebra::Vector2::new(c * d.x - s * d.y, s * d.x + c * d.y);
            let e = q - t;
            if std::env::var("RT_V").is_ok_and(|v| v.parse::<usize>().unwrap() == k)
                && (bi >= 6 || bi == 0)
            {
                println!("  b{bi} id {id} s0 ({:.1},{:.1}) now ({:.1},{:.1}) truth ({:.1},{:.1}) err {:.1} ({:+.1},{:+.1}) perf ref {:?} now {:?} s0@0 {:?}", s0.x, s0.y, q.x, q.y, t.x, t.y, e.norm(), e.x, e.y, pp(&run.steps[0]), pp(st), run.steps[0].pose.ids.iter().position(|x| x == id).map(|i| run.steps[0].pose.still[i]));
            }
            per[bi].0 += e.norm();
            per[bi].1 += 1;
            per[bi].2 += e;
            tot += e;
        }
        let n = st.pose.still.len().max(1) as f64;
        let mut line = format!("{k:3} mean ({:+.2},{:+.2}) |", tot.x / n, tot.y / n);
        for (bi, p) in per.iter().enumerate() {
            if p.1 > 0 {
                let m = p.1 as f64;
                line += &format!(" b{bi}:{:.1}({:+.1},{:+.1})", p.0 / m, p.2.x / m, p.2.y / m);
            }
        }
        println!("{line}");
    }
}

#[test]
#[ignore]
fn zz_perf_errors() {
    use dtm_retarget::geom::Point;
    use dtm_retarget::scene::{joints, Joint};
    const BONES: [(Joint, Joint); 10] = [
        (Joint::Pelvis, Joint::Neck),
        (Joint::Neck, Joint::Head),
        (Joint::LeftShoulder, Joint::LeftElbow),
        (Joint::LeftElbow, Joint::LeftHand),
        (Joint::RightShoulder, Joint::RightElbow),
        (Joint::RightElbow, Joint::RightHand),
        (Joint::LeftHip, Joint::LeftKnee),
        (Joint::LeftKnee, Joint::LeftAnkle),
        (Joint::RightHip, Joint::RightKnee),
        (Joint::RightKnee, Joint::RightAnkle),
    ];
    let figure = SceneConfig::small_test().figure;
    let bones = |pose: &Pose| {
        let j = joints(&figure, pose);
        let at = |k: Joint| j.iter().find(|(q, _)| *q == k).expect("joint").1;
        BONES
            .iter()
            .map(|&(a, b)| (at(a), at(b)))
            .collect::<Vec<_>>()
    };
    let seg_dist = |p: Point, (a, b): (Point, Point)| {
        let ab = b - a;
        let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
        (p - (a + ab * t)).norm()
    };
    let motion = match std::env::var("RT_CLIP").as_deref() {
        Ok("dance") => Motion::Dance,
        _ => Motion::Wave,
    };
    let (subj_ref, _still, subj_sil) = subject();
    let run = run(motion, 64, &subj_ref, &subj_sil);
    let refpos: std::collections::HashMap<u32, Point> = run.steps[0].perf.iter().copied().collect();
    let b0 = bones(&run.steps[0].pposes.0);
    let mut tot = vec![(0.0f64, 0usize, nalgebra::Vector2::zeros()); 10];
    for st in run.steps.iter() {
        let b1 = bones(&st.pposes.1);
        for (id, q) in &st.perf {
            let Some(p0) = refpos.get(id) else { continue };
            let bi = (0..10)
                .min_by(|&x, &y| seg_dist(*p0, b0[x]).total_cmp(&seg_dist(*p0, b0[y])))
                .unwrap();
            let ((a0, e0), (a1, e1)) = (b0[bi], b1[bi]);
            let (u0, u1) = (e0 - a0, e1 - a1);
            let (s, c) = (u1.y.atan2(u1.x) - u0.y.atan2(u0.x)).sin_cos();
            let d = p0 - a0;
            let t = a1 + nalgebra::Vector2::new(c * d.x - s * d.y, s * d.x + c * d.y);
            let e = q - t;
            if std::env::var("RT_PV").is_ok_and(|x| x.parse::<usize>().unwrap() == bi)
                && (st.perf.len() > 0)
            {
                let (a, b) = b0[bi];
                let ab = b - a;
                let tt = (p0 - a).dot(&ab) / ab.norm_squared();
                let side = (ab.x * (p0 - a).y - ab.y * (p0 - a).x) / ab.norm();
                println!(
                    "pv id {id} t {tt:.2} side {side:+.1} err ({:+.1},{:+.1}) |e|={:.1}",
                    e.x,
                    e.y,
                    e.norm()
                );
            }
            tot[bi].0 += e.norm();
            tot[bi].1 += 1;
            tot[bi].2 += e;
        }
    }
    for (bi, p) in tot.iter().enumerate() {
        if p.1 > 0 {
            let m = p.1 as f64;
            println!(
                "perf b{bi}: mean err {:.2} bias ({:+.2},{:+.2}) n {}",
                p.0 / m,
                p.2.x / m,
                p.2.y / m,
                p.1
            );
        }
    }
}

#[test]
#[ignore]
fn zz_correspondence() {
    use dtm_retarget::geom::Point;
    use dtm_retarget::scene::{joints, Joint};
    const BONES: [(Joint, Joint); 10] = [
        (Joint::Pelvis, Joint::Neck),
        (Joint::Neck, Joint::Head),
        (Joint::LeftShoulder, Joint::LeftElbow),
        (Joint::LeftElbow, Joint::LeftHand),
        (Joint::RightShoulder, Joint::RightElbow),
        (Joint::RightElbow, Joint::RightHand),
        (Joint::LeftHip, Joint::LeftKnee),
        (Joint::LeftKnee, Joint::LeftAnkle),
        (Joint::RightHip, Joint::RightKnee),
        (Joint::RightKnee, Joint::RightAnkle),
    ];
    let bones = |spec: &FigureSpec, pose: &Pose| {
        let j = joints(spec, pose);
        let at = |k: Joint| j.iter().find(|(q, _)| *q == k).expect("joint").1;
        BONES
            .iter()
            .map(|&(a, b)| (at(a), at(b)))
            .collect::<Vec<_>>()
    };
    let near = |p: Point, b: &[(Point, Point)]| {
        let mut best = (f64::MAX, 0, 0.0, 0.0);
        for (i, &(a, e)) in b.iter().enumerate() {
            let ab = e - a;
            let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
            let d = (p - (a + ab * t)).norm();
            let side = (ab.x * (p - a).y - ab.y * (p - a).x).signum();
            if d < best.0 {
                best = (d, i, t, side);
            }
        }
        best
    };
    let motion = match std::env::var("RT_CLIP").as_deref() {
        Ok("dance") => Motion::Dance,
        _ => Motion::Wave,
    };
    let (subj_ref, _still, subj_sil) = subject();
    let run = run(motion, 64, &subj_ref, &subj_sil);
    let st = &run.steps[0];
    let (pref, _) = &st.pposes;
    let bp = bones(&FigureSpec::performer(), pref);
    let bs = bones(&FigureSpec::subject(), &subj_ref);
    for (i, id) in st.pose.ids.iter().enumerate() {
        let Some(pp) = st.perf.iter().find(|x| x.0 == *id).map(|x| x.1) else {
            continue;
        };
        let a = near(pp, &bp);
        let b = near(st.pose.still[i], &bs);
        println!(
            "id {id:3} perf b{} t{:.2} s{:+} d{:.1} | subj b{} t{:.2} s{:+} d{:.1} {}",
            a.1,
            a.2,
            a.3,
            a.0,
            b.1,
            b.2,
            b.3,
            b.0,
            if a.1 != b.1 || (a.2 - b.2).abs() > 0.15 {
                "<<<"
            } else {
                ""
            }
        );
    }
}

/// Prototype: limb branches of the dual graph move by per-vertex (rotation, scale) of
/// their vector to the branch's attachment chord midpoint.
thread_local! { static K: std::cell::RefCell<f64> = std::cell::RefCell::new(1.0); }
fn limb_transfer(
    pose: &SubjectPose,
    refp: &[(u32, dtm_retarget::geom::Point)],
    nowp: &[(u32, dtm_retarget::geom::Point)],
) -> Vec<dtm_retarget::geom::Point> {
    use dtm_retarget::geom::Point;
    use std::collections::HashMap;
    let kk = K.with(|k| *k.borrow());
    let tris = &pose.triangles;
    let nt = tris.len();
    let mut edge: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (k, t) in tris.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            edge.entry((a.min(b), a.max(b))).or_default().push(k);
        }
    }
    let mut adj = vec![Vec::new(); nt];
    for (e, ts) in &edge {
        if ts.len() == 2 {
            adj[ts[0]].push((ts[1], *e));
            adj[ts[1]].push((ts[0], *e));
        }
    }
    let junction: Vec<bool> = adj.iter().map(|a| a.len() >= 3).collect();
    let mut comp = vec![usize::MAX; nt];
    let mut out = pose.now.clone();
    let minsz: usize = std::env::var("RT_LIMB_MIN")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let mode = std::env::var("RT_LIMB").unwrap();
    let pivot = std::env::var("RT_PIVOT").unwrap_or_default();
    let w: f64 = std::env::var("RT_LIMB_W")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1.0);
    let pos = |l: &[(u32, Point)], id: u32| l.iter().find(|x| x.0 == id).map(|x| x.1);
    let mut branches = Vec::new();
    for start in 0..nt {
        if junction[start] || comp[start] != usize::MAX {
            continue;
        }
        let mut stack = vec![start];
        let mut members = Vec::new();
        comp[start] = start;
        let mut chords = Vec::new();
        while let Some(k) = stack.pop() {
            members.push(k);
            for &(j, e) in &adj[k] {
                if junction[j] {
                    chords.push(e);
                } else if comp[j] == usize::MAX {
                    comp[j] = start;
                    stack.push(j);
                }
            }
        }
        if chords.len() != 1 || members.len() < minsz {
            continue;
        }
        let (ca, cb) = chords[0];
        let mut verts: Vec<usize> = members
            .iter()
            .flat_map(|&k| tris[k].iter().copied())
            .collect();
        verts.sort_unstable();
        verts.dedup();
        branches.push((ca, cb, verts));
    }
    let mut in_limb = vec![false; pose.ids.len()];
    for (ca, cb, verts) in &branches {
        for &v in verts {
            if v != *ca && v != *cb {
                in_limb[v] = true;
            }
        }
    }
    // performer core rigid motion
    let (mut c0, mut c1, mut nc) = (Point::new(0.0, 0.0), Point::new(0.0, 0.0), 0.0);
    let mut cs0 = Point::new(0.0, 0.0);
    let mut core = Vec::new();
    for v in 0..pose.ids.len() {
        if in_limb[v] {
            continue;
        }
        if let (Some(a), Some(b)) = (pos(refp, pose.ids[v]), pos(nowp, pose.ids[v])) {
            c0 = Point::new(c0.x + a.x, c0.y + a.y);
            c1 = Point::new(c1.x + b.x, c1.y + b.y);
            cs0 = Point::new(cs0.x + pose.still[v].x, cs0.y + pose.still[v].y);
            nc += 1.0;
            core.push((a, b));
        }
    }
    let (c0, c1, cs0) = (
        Point::new(c0.x / nc, c0.y / nc),
        Point::new(c1.x / nc, c1.y / nc),
        Point::new(cs0.x / nc, cs0.y / nc),
    );
    let (mut sc, mut ss) = (0.0, 0.0);
    for (a, b) in &core {
        let (a, b) = (*a - c0, *b - c1);
        sc += a.dot(&b);
        ss += a.x * b.y - a.y * b.x;
    }
    let thc = ss.atan2(sc);
    let rotv = |th: f64, d: nalgebra::Vector2<f64>| {
        let (sn, cs) = th.sin_cos();
        nalgebra::Vector2::new(cs * d.x - sn * d.y, sn * d.x + cs * d.y)
    };
    for (ca, cb, verts) in &branches {
        let (ca, cb) = (*ca, *cb);
        let cy = verts.iter().map(|&v| pose.still[v].y).sum::<f64>() / verts.len() as f64;
        let cx = verts.iter().map(|&v| pose.still[v].x).sum::<f64>() / verts.len() as f64;
        let part = if cy > cs0.y + 25.0 {
            "legs"
        } else if cy < cs0.y - 25.0 && (cx - cs0.x).abs() < 15.0 {
            "head"
        } else {
            "arms"
        };
        if let Ok(sel) = std::env::var("RT_LIMB_SEL") {
            if !sel.contains(part) {
                continue;
            }
        }
        let (Some(pa0), Some(pb0), Some(pa1), Some(pb1)) = (
            pos(refp, pose.ids[ca]),
            pos(refp, pose.ids[cb]),
            pos(nowp, pose.ids[ca]),
            pos(nowp, pose.ids[cb]),
        ) else {
            continue;
        };
        let mp0 = Point::new((pa0.x + pb0.x) / 2.0, (pa0.y + pb0.y) / 2.0);
        let ms0 = Point::new(
            (pose.still[ca].x + pose.still[cb].x) / 2.0,
            (pose.still[ca].y + pose.still[cb].y) / 2.0,
        );
        let (mp1, ms1) = match pivot.as_str() {
            "core" => (
                c1 + rotv(thc, mp0 - c0),
                cs0 + (c1 - c0) * kk + rotv(thc, ms0 - cs0),
            ),
            "now" => {
                let m = Point::new((pa1.x + pb1.x) / 2.0, (pa1.y + pb1.y) / 2.0);
                (
                    m,
                    Point::new(
                        (pose.now[ca].x + pose.now[cb].x) / 2.0,
                        (pose.now[ca].y + pose.now[cb].y) / 2.0,
                    ),
                )
            }
            _ => {
                let m = Point::new((pa1.x + pb1.x) / 2.0, (pa1.y + pb1.y) / 2.0);
                (m, ms0 + (m - mp0) * kk)
            }
        };
        let (mut sc, mut ss) = (0.0, 0.0);
        for &v in verts {
            let (Some(p0), Some(p1)) = (pos(refp, pose.ids[v]), pos(nowp, pose.ids[v])) else {
                continue;
            };
            let (a, b) = (p0 - mp0, p1 - mp1);
            sc += a.dot(&b);
            ss += a.x * b.y - a.y * b.x;
        }
        let th_b = ss.atan2(sc);
        let (mut n2, mut d2) = (0.0, 0.0);
        for &v in verts {
            let (Some(p0), Some(p1)) = (pos(refp, pose.ids[v]), pos(nowp, pose.ids[v])) else {
                continue;
            };
            let (a, b) = (p0 - mp0, p1 - mp1);
            n2 += a.norm_squared();
            d2 += a.dot(&rotv(-th_b, b));
        }
        let sg_b = d2 / n2.max(1e-9);
        let ring_sim = |v: usize| -> Option<(f64, f64)> {
            let (mut sc, mut ss, mut nn) = (0.0, 0.0, 0.0);
            for t in tris.iter() {
                if !t.contains(&v) {
                    continue;
                }
                for &u in t {
                    if !verts.contains(&u) {
                        continue;
                    }
                    let (Some(p0), Some(p1)) = (pos(refp, pose.ids[u]), pos(nowp, pose.ids[u]))
                    else {
                        continue;
                    };
                    let (a, b) = (p0 - mp0, p1 - mp1);
                    sc += a.dot(&b);
                    ss += a.x * b.y - a.y * b.x;
                    nn += a.norm_squared();
                }
            }
            if nn <= 0.0 {
                return None;
            }
            let th = ss.atan2(sc);
            Some((th, (sc * th.cos() + ss * th.sin()) / nn))
        };
        for &v in verts {
            if (pivot == "now" || std::env::var("RT_SKIPC").is_ok()) && (v == ca || v == cb) {
                continue;
            }
            let (Some(p0), Some(p1)) = (pos(refp, pose.ids[v]), pos(nowp, pose.ids[v])) else {
                continue;
            };
            let (a, b) = (p0 - mp0, p1 - mp1);
            let (th, sg) = if mode == "rigid" {
                (th_b, 1.0)
            } else if mode == "sim" {
                (th_b, sg_b)
            } else if mode == "ring" {
                match ring_sim(v) {
                    Some(x) => x,
                    None => continue,
                }
            } else {
                (
                    (a.x * b.y - a.y * b.x).atan2(a.dot(&b)),
                    b.norm() / a.norm().max(1e-9),
                )
            };
            let se: f64 = std::env::var("RT_SGE")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(1.0);
            let sg = sg.powf(se);
            let q = if mode == "shift" {
                let cur = Point::new(
                    (pose.now[ca].x + pose.now[cb].x) / 2.0,
                    (pose.now[ca].y + pose.now[cb].y) / 2.0,
                );
                pose.now[v] + (ms1 - cur)
            } else {
                ms1 + rotv(th, pose.still[v] - ms0) * sg
            };
            out[v] = out[v] + (q - out[v]) * w;
        }
    }
    out
}
