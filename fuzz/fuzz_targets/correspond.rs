//! Subject correspondence on arbitrary pairs of masks: the performer's reference DTM
//! (built by the tracker from the first mask) carried onto an arbitrary subject
//! silhouette, then a few frames of motion retargeting (the mesh or the rigid parts,
//! fitted to the silhouettes and drawn). No panic, no endless loop, finite positions;
//! errors are fine.
#![no_main]

use dtm_core::dtm::{DtmConfig, DtmTracker};
use dtm_core::retarget::{MotionModel, RetargetConfig, Retargeter};
use dtm_core::warp::render_parts;
use image::{Rgba, RgbaImage};
use dtm_core::segment::{Silhouette, SilhouetteConfig};
use fuzz_common::{mask, size, Bytes};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes::new(data);
    let sil_cfg = SilhouetteConfig {
        min_area_fraction: 0.0,
        ..SilhouetteConfig::default()
    };
    let dcfg = DtmConfig {
        stable_frames: 0,
        min_area_frac_frame: 0.0,
        ..DtmConfig::default()
    };
    let (pw, ph) = size(&mut b, 128);
    let (sw, sh) = size(&mut b, 128);
    let pm = mask(&mut b, pw, ph, None);
    let sm = mask(&mut b, sw, sh, None);
    let (Some(perf), Some(subj)) = (
        Silhouette::from_mask(&pm, &sil_cfg),
        Silhouette::from_mask(&sm, &sil_cfg),
    ) else {
        return;
    };
    let mut tracker = DtmTracker::new(&dcfg);
    for _ in 0..3 {
        tracker.update(Some(&perf));
    }
    let Some(reference) = tracker.reference().cloned() else {
        return;
    };
    let motion = if b.is_empty() || data[0] % 2 == 0 {
        MotionModel::RigidParts
    } else {
        MotionModel::Mesh
    };
    let rcfg = RetargetConfig {
        motion,
        ..RetargetConfig::default()
    };
    let still = RgbaImage::from_fn(sw, sh, |x, y| {
        let a = subj.mask.get_pixel(x, y).0[0];
        Rgba([(x * 5) as u8, (y * 7) as u8, 90, a])
    });
    let mut out = RgbaImage::new(1, 1);
    // `Retargeter::new` runs the correspondence (`correspond`) and builds on it.
    let Ok(mut r) = Retargeter::new(&rcfg, &reference, &perf, &subj) else {
        return;
    };
    let d = r.subject();
    for p in d.positions.values() {
        assert!(p.x.is_finite() && p.y.is_finite(), "{p:?}");
    }
    for t in &d.triangles {
        assert!(t.iter().all(|id| d.positions.contains_key(id)));
    }
    // A few frames of performer motion from the rest of the input.
    let mut prev = Some(pm);
    for _ in 0..6 {
        if b.is_empty() {
            break;
        }
        let m = mask(&mut b, pw, ph, prev.as_ref());
        let s = Silhouette::from_mask(&m, &sil_cfg);
        let f = tracker.update(s.as_ref()).clone();
        let pose = r.update_seen(&f, s.as_ref());
        assert!(pose.now.iter().all(|p| p.x.is_finite() && p.y.is_finite()));
        if let Some(parts) = &pose.parts {
            render_parts(&still, parts, &mut out);
        }
        prev = Some(m);
    }
});
