//! mask → silhouette (clean-up, largest component, holes, contour) → critical points →
//! triangulation → tracking, on arbitrary masks and mask sequences (the size may
//! change mid-sequence). No panic, no endless loop (libFuzzer's -timeout bounds one
//! input of at most 24 frames), and the DTM's own invariants hold.
#![no_main]

use dtm_core::dtm::{critical_points, triangulate, DtmConfig, DtmTracker, TrackState};
use dtm_core::geom::Point;
use dtm_core::segment::{Silhouette, SilhouetteConfig};
use fuzz_common::{mask, size, Bytes};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes::new(data);
    let flags = b.u8();
    let sil_cfg = SilhouetteConfig {
        open_radius_px: u32::from(flags & 3),
        close_radius_px: u32::from(flags >> 2 & 3),
        min_area_fraction: if flags & 16 == 0 { 0.0 } else { 0.002 },
        ..SilhouetteConfig::default()
    };
    let cfg = DtmConfig {
        stable_frames: u32::from(flags >> 5 & 3),
        smoothing_sigma_px: if flags & 128 == 0 { 1.5 } else { 0.0 },
        ..DtmConfig::default()
    };
    let mut tracker = DtmTracker::new(&cfg);
    let (mut w, mut h) = size(&mut b, 96);
    let mut prev = None;
    for frame in 0..24 {
        if b.is_empty() {
            break;
        }
        if frame > 0 && b.u8() == 0xff {
            // A resolution change mid-sequence.
            (w, h) = size(&mut b, 96);
        }
        let m = mask(&mut b, w, h, prev.as_ref());
        let sil = Silhouette::from_mask(&m, &sil_cfg);
        if let Some(s) = &sil {
            assert!(!s.contour.is_empty());
            assert_eq!(s.mask.dimensions(), (w, h));
            // The stages on their own, as a user of the library would call them.
            let cp = critical_points(&s.contour, &cfg);
            let poly: Vec<Point> = cp
                .critical
                .iter()
                .map(|&i| cp.pseudo[i].pos)
                .collect();
            if let Ok(tris) = triangulate(&poly) {
                for t in tris {
                    assert!(t.iter().all(|&i| i < poly.len()));
                }
            }
        }
        let f = tracker.update(sil.as_ref());
        for v in &f.vertices {
            assert!(v.pos.x.is_finite() && v.pos.y.is_finite(), "vertex {v:?}");
        }
        for t in &f.triangles {
            assert!(
                t.v.iter().all(|id| f.vertex(*id).is_some()),
                "triangle {t:?} names a missing vertex"
            );
        }
        if f.state == TrackState::Searching {
            assert!(f.vertices.is_empty());
        }
        prev = Some(m);
    }
});
