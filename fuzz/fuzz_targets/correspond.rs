//! Subject correspondence on arbitrary pairs of masks: the performer's reference DTM
//! (built by the tracker from the first mask) carried onto an arbitrary subject
//! silhouette, then a few frames of motion retargeting. No panic, no endless loop,
//! finite positions; errors are fine.
#![no_main]

use dtm_core::dtm::{DtmConfig, DtmTracker};
use dtm_core::retarget::{RetargetConfig, Retargeter};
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
    let rcfg = RetargetConfig::default();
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
        let pose = r.update(&f);
        let _ = pose;
        prev = Some(m);
    }
});
