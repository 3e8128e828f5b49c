//! A file standing in for a camera: frames are released at the clip's own rate
//! (`--realtime`) and the clip can repeat (`--loop`), with timestamps that keep
//! increasing across repeats.

use std::time::Instant;

use image::RgbImage;

use super::sleep_until;
use crate::media::{open_source, FrameSource, InputConfig, MediaError, StreamInfo, Timing};

/// A file source paced like a camera.
pub struct PacedSource {
    path: String,
    cfg: InputConfig,
    inner: Box<dyn FrameSource>,
    info: StreamInfo,
    realtime: bool,
    looped: bool,
    start: Option<Instant>,
    /// Added to the inner source's timestamps (the length of the earlier repeats).
    offset: i64,
    /// End of the last frame, in the time base.
    end: i64,
    first_pts: Option<i64>,
    index: u64,
    skipped_before: u64,
    captured: Option<Instant>,
    waited: std::time::Duration,
}

impl PacedSource {
    /// Opens `path` (any input `open_source` takes).
    pub fn open(
        path: &str,
        cfg: &InputConfig,
        realtime: bool,
        looped: bool,
    ) -> Result<Self, MediaError> {
        let mut s = Self::new(open_source(path, cfg)?, realtime);
        s.path = path.into();
        s.cfg = cfg.clone();
        s.looped = looped;
        if looped {
            s.info.frames = None;
        }
        Ok(s)
    }

    fn new(inner: Box<dyn FrameSource>, realtime: bool) -> Self {
        let info = inner.info().clone();
        Self {
            path: String::new(),
            cfg: InputConfig::default(),
            inner,
            info,
            realtime,
            looped: false,
            start: None,
            offset: 0,
            end: 0,
            first_pts: None,
            index: 0,
            skipped_before: 0,
            captured: None,
            waited: std::time::Duration::ZERO,
        }
    }
}

impl FrameSource for PacedSource {
    fn info(&self) -> &StreamInfo {
        &self.info
    }

    fn next_frame(&mut self) -> Result<Option<(Timing, RgbImage)>, MediaError> {
        let mut reopened = false;
        let (mut t, img) = loop {
            match self.inner.next_frame()? {
                Some(f) => break f,
                None if self.looped && !self.path.is_empty() && !reopened => {
                    self.skipped_before += self.inner.skipped();
                    self.inner = open_source(&self.path, &self.cfg)?;
                    reopened = true;
                }
                None => return Ok(None),
            }
        };
        let first = *self.first_pts.get_or_insert(t.pts);
        if reopened {
            // The repeat starts where the previous one ended.
            self.offset = self.end - (t.pts - first);
        }
        t.pts += self.offset;
        t.index = self.index;
        self.index += 1;
        self.end = self.end.max(t.pts + t.duration.max(1));
        if self.realtime {
            let start = *self.start.get_or_insert_with(Instant::now);
            let secs = ((t.pts - first) as f64 * t.time_base.as_f64()).max(0.0);
            let due = start + std::time::Duration::from_secs_f64(secs);
            let t0 = Instant::now();
            sleep_until(due);
            self.waited = t0.elapsed();
            // The frame was "captured" when it was due, even if we are late.
            self.captured = Some(due);
        }
        Ok(Some((t, img)))
    }

    fn skipped(&self) -> u64 {
        self.skipped_before + self.inner.skipped()
    }

    fn resized(&self) -> (u64, Option<(u64, (u32, u32))>) {
        self.inner.resized()
    }

    fn captured_at(&self) -> Option<Instant> {
        self.captured
    }

    fn waited(&self) -> std::time::Duration {
        self.waited
    }
}
