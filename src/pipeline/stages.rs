//! Thin adapters between the runtime and the media and algorithm modules.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use image::GrayImage;

use super::live::ControlWatch;
use super::Subject;
use super::{draw_overlay, Frame, SinkContent};
use crate::dtm::{DtmConfig, DtmTracker, TrackState};
use crate::media::{self, FrameSource, FrameWriter, InputConfig, MediaError, Picture, StreamInfo};
use crate::media::{BackgroundMode, OutputConfig};
use crate::retarget::{
    keep_in_frame, keep_parts_in_frame, RetargetConfig, RetargetError, Retargeter, SubjectPose,
};
use crate::runtime::{BoxError, Output, Sink, Source, Stage};
use crate::segment::{BackgroundConfig, Miss, Segmenter, SilhouetteConfig};
use crate::warp::{Backdrop, WarpConfig, Warper};
use image::{RgbImage, RgbaImage};

/// A media source as a runtime source.
pub struct FileSource {
    inner: Box<dyn FrameSource>,
    info: StreamInfo,
    skipped: Arc<AtomicU64>,
    resized: Arc<std::sync::Mutex<(u64, Option<(u64, (u32, u32))>)>>,
}

impl FileSource {
    /// Opens a video file or an image pattern.
    pub fn open(spec: &str, cfg: &InputConfig) -> Result<Self, MediaError> {
        Ok(Self::from_source(media::open_source(spec, cfg)?))
    }

    /// Wraps any frame source (a camera, a test pattern).
    pub fn from_source(inner: Box<dyn FrameSource>) -> Self {
        let info = inner.info().clone();
        Self {
            inner,
            info,
            skipped: Arc::default(),
            resized: Arc::default(),
        }
    }

    /// Frames scaled after a resolution change, and the first change (readable while
    /// running).
    pub fn resized_counter(&self) -> Arc<std::sync::Mutex<(u64, Option<(u64, (u32, u32))>)>> {
        self.resized.clone()
    }

    /// A counter of undecodable packets skipped so far (readable while running).
    pub fn skipped_counter(&self) -> Arc<AtomicU64> {
        self.skipped.clone()
    }

    /// The stream's properties.
    pub fn info(&self) -> &StreamInfo {
        &self.info
    }
}

impl Source<Frame> for FileSource {
    fn next(&mut self) -> Result<Option<Frame>, BoxError> {
        let next = self.inner.next_frame();
        // A frame enters the pipeline when it is available (decoded, or captured and
        // converted): waiting for a paced or live source is not latency.
        let entered = self.inner.captured_at().unwrap_or_else(Instant::now);
        self.skipped.store(self.inner.skipped(), Ordering::Relaxed);
        let r = self.inner.resized();
        if r.0 > 0 {
            *self.resized.lock().unwrap_or_else(|p| p.into_inner()) = r;
        }
        Ok(next?.map(|(timing, img)| Frame {
            timing,
            entered,
            image: Arc::new(img),
            foreground: None,
            silhouette: None,
            miss: None,
            dtm: None,
            subject_pose: None,
            output: None,
        }))
    }

    fn len_hint(&self) -> Option<u64> {
        self.info.frames
    }

    fn waited(&self) -> std::time::Duration {
        self.inner.waited()
    }
}

/// The background model and silhouette (stage `background`).
pub struct BackgroundStage {
    bg: BackgroundConfig,
    sil: SilhouetteConfig,
    seg: Option<Segmenter>,
    controls: Option<ControlWatch>,
    /// Input time (s) of the last global-motion warning.
    warned_global: Option<f64>,
    /// Input time (s) of the last warning that two people merged.
    warned_merged: Option<f64>,
}

impl BackgroundStage {
    /// A stage with these parameters; the model is sized at the first frame.
    pub fn new(bg: &BackgroundConfig, sil: &SilhouetteConfig) -> Self {
        Self {
            bg: bg.clone(),
            sil: sil.clone(),
            seg: None,
            controls: None,
            warned_global: None,
            warned_merged: None,
        }
    }

    /// Follows live controls: re-learn requests and new config values.
    pub fn with_controls(mut self, c: ControlWatch) -> Self {
        self.controls = Some(c);
        self
    }
}

impl Stage<Frame> for BackgroundStage {
    fn process(&mut self, mut f: Frame, out: &mut Output<'_, Frame>) -> Result<(), BoxError> {
        if let Some(c) = self.controls.as_mut() {
            if let Some(cfg) = c.config() {
                self.bg = cfg.background.clone();
                self.sil = cfg.silhouette.clone();
                if let Some(seg) = self.seg.as_mut() {
                    seg.set_config(&self.bg, &self.sil);
                }
            }
            if c.relearn() {
                if let Some(seg) = self.seg.as_mut() {
                    seg.relearn();
                }
            }
        }
        let (w, h) = f.image.dimensions();
        if self.seg.as_ref().map(|s| s.size()) != Some((w, h)) {
            self.seg = Some(Segmenter::new(&self.bg, &self.sil, w, h));
        }
        let seg = self.seg.as_mut().expect("segmenter").process(&f.image);
        if seg.global_change {
            // Warn at the first such frame, then at most every 10 s of input.
            let t = f.timing.seconds();
            if self.warned_global.is_none_or(|w| t - w >= 10.0 || t < w) {
                self.warned_global = Some(t);
                ::log::warn!(
                    "frame {}: most of the picture changed at once (a shaking or moved camera?): the silhouette is not reliable; keep the camera still, then re-learn the background (key B, SIGUSR1)",
                    f.timing.index
                );
            }
        }
        if seg.merged {
            let t = f.timing.seconds();
            if self.warned_merged.is_none_or(|w| t - w >= 10.0 || t < w) {
                self.warned_merged = Some(t);
                ::log::warn!(
                    "frame {}: the performer's silhouette grew to more than {}x its size at once: two people have probably merged into one (the subject follows both); --performer-at X,Y chooses whom to follow",
                    f.timing.index,
                    crate::segment::MERGED_GROWTH
                );
            }
        }
        f.foreground = Some(Arc::new(seg.foreground));
        f.silhouette = seg.silhouette.map(Arc::new);
        f.miss = seg.miss;
        out.push(f);
        Ok(())
    }
}

/// Critical points, the DTM, tracking and update (stage `dtm`).
pub struct DtmStage {
    tracker: DtmTracker,
    controls: Option<ControlWatch>,
    counts: Arc<TrackCounts>,
}

/// Frames by the DTM's state, counted by the dtm stage for the end-of-run summary.
#[derive(Debug, Default)]
pub struct TrackCounts {
    /// Frames with the performer tracked.
    pub tracking: AtomicU64,
    /// Frames before a performer was found (or before it was stable).
    pub searching: AtomicU64,
    /// Frames with the performer lost.
    pub lost: AtomicU64,
    /// Frames not tracked whose silhouette was missing: smaller than the smallest
    /// silhouette (`segment::Miss::TooSmall`).
    pub missed_too_small: AtomicU64,
    /// See `missed_too_small`: nobody in view.
    pub missed_out_of_view: AtomicU64,
    /// See `missed_too_small`: only others in view.
    pub missed_others_only: AtomicU64,
    /// Vertex measurements by path over the run (`dtm::MeasurementCounts`): by the
    /// contour patch, by Eq. 2, none (the prediction kept).
    pub patch: AtomicU64,
    /// See `patch`.
    pub eq2: AtomicU64,
    /// See `patch`.
    pub predicted: AtomicU64,
    /// Frames placed by the rigid snap.
    pub rigid_snap: AtomicU64,
    /// Frames that re-acquired a lost performer.
    pub reacquired: AtomicU64,
}

impl TrackCounts {
    /// Adds one frame's measurement paths.
    fn add(&self, m: &crate::dtm::MeasurementCounts) {
        self.patch.fetch_add(u64::from(m.patch), Ordering::Relaxed);
        self.eq2.fetch_add(u64::from(m.eq2), Ordering::Relaxed);
        self.predicted
            .fetch_add(u64::from(m.predicted), Ordering::Relaxed);
        self.rigid_snap
            .fetch_add(u64::from(m.rigid_snap), Ordering::Relaxed);
        self.reacquired
            .fetch_add(u64::from(m.reacquired), Ordering::Relaxed);
    }

    /// The run's totals, for `--stats-json` (`"dtm"`).
    pub fn snapshot(&self) -> TrackSummary {
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        TrackSummary {
            frames_tracking: g(&self.tracking),
            frames_searching: g(&self.searching),
            frames_lost: g(&self.lost),
            frames_missed_too_small: g(&self.missed_too_small),
            frames_missed_out_of_view: g(&self.missed_out_of_view),
            frames_missed_others_only: g(&self.missed_others_only),
            vertices_by_patch: g(&self.patch),
            vertices_by_eq2: g(&self.eq2),
            vertices_predicted: g(&self.predicted),
            frames_rigid_snap: g(&self.rigid_snap),
            frames_reacquired: g(&self.reacquired),
        }
    }
}

/// The DTM stage's totals over a run (`--stats`, `--stats-json`'s `"dtm"`).
#[derive(Clone, Copy, Debug, Default, serde::Serialize, PartialEq, Eq)]
pub struct TrackSummary {
    /// Frames by tracking state.
    pub frames_tracking: u64,
    /// See `frames_tracking`.
    pub frames_searching: u64,
    /// See `frames_tracking`.
    pub frames_lost: u64,
    /// Frames not tracked for want of a silhouette, by why: one smaller than
    /// `silhouette.min_area_fraction`.
    pub frames_missed_too_small: u64,
    /// See `frames_missed_too_small`: nobody in view.
    pub frames_missed_out_of_view: u64,
    /// See `frames_missed_too_small`: others in view, not the followed performer.
    pub frames_missed_others_only: u64,
    /// Vertex placements by the contour patch (`dtm.measurement = "contour_patch"`).
    pub vertices_by_patch: u64,
    /// Vertex placements by Eq. 2 (the fallback, or every one with `"eq2"`).
    pub vertices_by_eq2: u64,
    /// Vertices left at their prediction moved onto the contour.
    pub vertices_predicted: u64,
    /// Frames placed by the rigid snap.
    pub frames_rigid_snap: u64,
    /// Frames that re-acquired a lost performer.
    pub frames_reacquired: u64,
}

impl TrackSummary {
    /// One line for `--stats`.
    pub fn line(&self) -> String {
        format!(
            "dtm: vertex measurements by contour patch {}, by Eq. 2 {}, none (prediction) {}; rigid snap {} frame(s), re-acquired {} frame(s)\n",
            self.vertices_by_patch,
            self.vertices_by_eq2,
            self.vertices_predicted,
            self.frames_rigid_snap,
            self.frames_reacquired
        )
    }
}

impl DtmStage {
    /// A stage with these parameters.
    pub fn new(cfg: &DtmConfig) -> Self {
        Self {
            tracker: DtmTracker::new(cfg),
            controls: None,
            counts: Arc::default(),
        }
    }

    /// Counts the frames by state into `counts`.
    pub fn with_counts(mut self, counts: Arc<TrackCounts>) -> Self {
        self.counts = counts;
        self
    }

    /// Follows live controls: re-capture requests and new config values.
    pub fn with_controls(mut self, c: ControlWatch) -> Self {
        self.controls = Some(c);
        self
    }
}

impl Stage<Frame> for DtmStage {
    fn process(&mut self, mut f: Frame, out: &mut Output<'_, Frame>) -> Result<(), BoxError> {
        if let Some(c) = self.controls.as_mut() {
            if let Some(cfg) = c.config() {
                self.tracker.set_config(&cfg.dtm);
            }
            if c.recapture() {
                self.tracker.recapture_reference();
            }
        }
        let dtm = self.tracker.update(f.silhouette.as_deref());
        let counter = match dtm.state {
            TrackState::Tracking => &self.counts.tracking,
            TrackState::Searching => &self.counts.searching,
            TrackState::Lost => &self.counts.lost,
        };
        counter.fetch_add(1, Ordering::Relaxed);
        if dtm.state != TrackState::Tracking {
            let missed = match f.miss {
                Some(Miss::TooSmall) => Some(&self.counts.missed_too_small),
                Some(Miss::OutOfView) => Some(&self.counts.missed_out_of_view),
                Some(Miss::OthersOnly) => Some(&self.counts.missed_others_only),
                None => None,
            };
            if let Some(c) = missed {
                c.fetch_add(1, Ordering::Relaxed);
            }
        }
        self.counts.add(&dtm.measurement);
        f.dtm = Some(Arc::new(dtm.clone()));
        out.push(f);
        Ok(())
    }
}

/// Correspondence and motion retargeting (stage `retarget`).
///
/// Before the reference frame the subject is shown unchanged (no pose); at the reference
/// frame the subject's DTM is built; while the performer is lost the last pose is held.
/// Off the stage's thread ([`RetargetStage::with_reference_off_thread`]), the frames
/// go on meanwhile with the last pose held (the still unchanged before the first).
pub struct RetargetStage {
    cfg: RetargetConfig,
    subject: Arc<Subject>,
    retargeter: Option<Retargeter>,
    last: Option<Arc<SubjectPose>>,
    warned_flips: bool,
    warned_frame: bool,
    controls: Option<ControlWatch>,
    off_thread: bool,
    /// The reference being built off the stage's thread, and its frame's index.
    pending: Option<(u64, ReferenceBuild)>,
    /// A newer reference, started once the pending one ends (which is then dropped).
    queued: Option<ReferenceInput>,
}

/// What a reference is built from: its frame's index, the performer's DTM and
/// silhouette there.
type ReferenceInput = (
    u64,
    Arc<crate::dtm::DtmFrame>,
    Arc<crate::segment::Silhouette>,
);

/// A reference being built on a thread of its own.
type ReferenceBuild = std::thread::JoinHandle<Result<Retargeter, RetargetError>>;

impl RetargetStage {
    /// A stage retargeting onto `subject`.
    pub fn new(cfg: &RetargetConfig, subject: Arc<Subject>) -> Self {
        Self {
            cfg: cfg.clone(),
            subject,
            retargeter: None,
            last: None,
            warned_flips: false,
            warned_frame: false,
            controls: None,
            off_thread: false,
            pending: None,
            queued: None,
        }
    }

    /// Follows live config changes (they apply from the next reference pose).
    pub fn with_controls(mut self, c: ControlWatch) -> Self {
        self.controls = Some(c);
        self
    }

    /// Builds each reference (tens of milliseconds) on a thread of its own
    /// (`live.reference_off_thread`), so that a live pipeline does not stall on it.
    pub fn with_reference_off_thread(mut self, on: bool) -> Self {
        self.off_thread = on;
        self
    }

    /// Takes `r` as the retargeter from the reference at frame `index`.
    fn adopt(&mut self, index: u64, r: Retargeter) {
        for w in &r.subject().warnings {
            ::log::warn!("frame {index}: {w}");
        }
        self.retargeter = Some(r);
    }

    /// A new reference at frame `index`: built here, or off the thread (after the one
    /// being built there, if any, which the new one supersedes).
    fn start_reference(&mut self, input: ReferenceInput) -> Result<(), BoxError> {
        if !self.off_thread {
            let (index, d, sil) = input;
            let r = Retargeter::new(&self.cfg, &d, &sil, &self.subject.silhouette)?;
            self.adopt(index, r);
            self.last = None;
            return Ok(());
        }
        // Until the new one is ready the last pose is held; the old retargeter's
        // vertices are the old reference's.
        self.retargeter = None;
        if self.pending.is_some() {
            self.queued = Some(input);
            return Ok(());
        }
        self.spawn_reference(input)
    }

    /// Starts building the reference from `input` on a thread of its own.
    fn spawn_reference(&mut self, (index, d, sil): ReferenceInput) -> Result<(), BoxError> {
        let (cfg, subject) = (self.cfg.clone(), self.subject.clone());
        let h = std::thread::Builder::new()
            .name("stage-retarget-reference".into())
            .spawn(move || Retargeter::new(&cfg, &d, &sil, &subject.silhouette))?;
        self.pending = Some((index, h));
        Ok(())
    }

    /// The reference built off the thread, once it is ready (`wait`: until the newest
    /// one is). A superseded one is dropped and the queued one started.
    fn collect_reference(&mut self, wait: bool) -> Result<(), BoxError> {
        while self
            .pending
            .as_ref()
            .is_some_and(|(_, h)| wait || h.is_finished())
        {
            let (index, h) = self.pending.take().expect("checked: pending");
            let built = h.join().map_err(|p| {
                format!(
                    "building the reference: {}",
                    crate::runtime::panic_message(p)
                )
            })?;
            match self.queued.take() {
                Some(newer) => self.spawn_reference(newer)?,
                None => self.adopt(index, built?),
            }
        }
        Ok(())
    }
}

impl Stage<Frame> for RetargetStage {
    fn process(&mut self, mut f: Frame, out: &mut Output<'_, Frame>) -> Result<(), BoxError> {
        if let Some(cfg) = self.controls.as_mut().and_then(|c| c.config()) {
            self.cfg = cfg.retarget.clone();
        }
        if let (Some(d), Some(sil)) = (&f.dtm, &f.silhouette) {
            if d.is_reference {
                self.start_reference((f.timing.index, d.clone(), sil.clone()))?;
            }
        }
        self.collect_reference(false)?;
        match (f.dtm.as_deref(), self.retargeter.as_mut()) {
            (Some(d), Some(r)) if d.state == TrackState::Tracking => {
                let pose = r.update_seen(d, f.silhouette.as_deref());
                if pose.flipped > 0 && !self.warned_flips {
                    self.warned_flips = true;
                    ::log::warn!(
                    "frame {}: the motion folds {} subject triangle(s); the performer's and the subject's shapes may be too different (see --overlay)",
                        f.timing.index, pose.flipped
                    );
                }
                if !pose.ids.is_empty() {
                    let mut pose = pose.clone();
                    if self.cfg.keep_in_frame {
                        let (w, h) = self.subject.image.dimensions();
                        let d = match pose.parts.as_mut() {
                            Some(parts) => {
                                let d = keep_parts_in_frame(parts, w, h);
                                parts.shift(d);
                                for p in &mut pose.now {
                                    *p += d;
                                }
                                d
                            }
                            None => keep_in_frame(&mut pose.now, &pose.still, w, h),
                        };
                        // A shift under a pixel is made silently (it read "by 0 px").
                        if d.norm() >= 1.0 && !self.warned_frame {
                            self.warned_frame = true;
                            ::log::warn!(
                    "frame {}: the subject would leave the still by {:.0} px; it is held inside it (retarget.keep_in_frame)",
                                f.timing.index,
                                d.norm()
                            );
                        }
                    }
                    self.last = Some(Arc::new(pose));
                }
            }
            _ => {} // searching before the reference: no pose; lost: hold the last pose
        }
        f.subject_pose = self.last.clone();
        out.push(f);
        Ok(())
    }

    fn flush(&mut self, _out: &mut Output<'_, Frame>) -> Result<(), BoxError> {
        self.collect_reference(true)?;
        if self.retargeter.is_none() {
            ::log::warn!(
                    "no performer was found in the input: every output frame shows the subject still unchanged");
        }
        Ok(())
    }
}

/// Backward texture mapping and compositing (stage `warp`).
pub struct WarpStage {
    warper: Warper,
    subject: Arc<Subject>,
    out_cfg: OutputConfig,
    plate: Option<RgbImage>,
    /// The still with its subject filled in from the background ([`clean_plate`]):
    /// what the default background mode shows where the subject no longer is.
    ///
    /// [`clean_plate`]: crate::warp::clean_plate
    clean: RgbImage,
    /// The output without a subject ([`empty_output`] of the backdrop): each rigid-parts
    /// frame starts as a copy of it and is drawn only in the parts' box.
    ///
    /// [`empty_output`]: crate::warp::empty_output
    empty: RgbaImage,
    /// Output frames for reuse: one that no sink holds any more is drawn again.
    pool: Vec<Arc<RgbaImage>>,
    /// The still with its binary alpha softened ([`soften_matte`]), warped instead of
    /// the still when there is one.
    ///
    /// [`soften_matte`]: crate::warp::soften_matte
    soft: Option<RgbaImage>,
    /// What drawing the rigid parts works in, kept from frame to frame.
    parts_scratch: crate::warp::PartsScratch,
    /// The unchanged still, composited: shown before the reference frame.
    still: Option<Arc<RgbaImage>>,
    last: Option<Arc<RgbaImage>>,
    controls: Option<ControlWatch>,
}

/// Output frames kept for reuse by [`WarpStage`] (more in flight are allocated).
const OUTPUT_POOL: usize = 16;

impl WarpStage {
    /// A stage warping `subject`; the output has the still's size.
    pub fn new(
        cfg: &WarpConfig,
        out_cfg: &OutputConfig,
        subject: Arc<Subject>,
        plate: Option<RgbImage>,
    ) -> Self {
        let (w, h) = subject.image.dimensions();
        let plate = plate.map(|p| {
            if p.dimensions() == (w, h) {
                p
            } else {
                image::imageops::resize(&p, w, h, image::imageops::FilterType::Triangle)
            }
        });
        let mut stage = Self {
            warper: Warper::new(cfg, w, h),
            soft: crate::warp::soften_matte(&subject.image, cfg.matte_soften_px),
            clean: crate::warp::clean_plate(&subject.image),
            subject,
            out_cfg: out_cfg.clone(),
            plate,
            empty: RgbaImage::new(0, 0),
            pool: Vec::new(),
            parts_scratch: crate::warp::PartsScratch::default(),
            still: None,
            last: None,
            controls: None,
        };
        stage.empty = crate::warp::empty_output(stage.backdrop(), w, h);
        stage
    }

    /// Follows live config changes (warp parameters, background colour).
    pub fn with_controls(mut self, c: ControlWatch) -> Self {
        self.controls = Some(c);
        self
    }

    /// What the output shows where the subject is not: the plate, else the still's own
    /// background (anchored), or the chosen colour.
    fn backdrop(&self) -> Backdrop<'_> {
        match (&self.plate, self.out_cfg.background) {
            (Some(p), _) => Backdrop::Image(p),
            (None, BackgroundMode::Still) => Backdrop::Image(&self.clean),
            (None, BackgroundMode::Color) => Backdrop::Color(self.out_cfg.background_rgb),
        }
    }

    /// Applies a new config from the controls, if there is one.
    fn follow_controls(&mut self) {
        let Some(cfg) = self.controls.as_mut().and_then(|c| c.config()) else {
            return;
        };
        if &cfg.warp != self.warper.config() {
            let (w, h) = self.warper.size();
            if cfg.warp.matte_soften_px != self.warper.config().matte_soften_px {
                self.soft =
                    crate::warp::soften_matte(&self.subject.image, cfg.warp.matte_soften_px);
            }
            self.warper = Warper::new(&cfg.warp, w, h);
        }
        if cfg.output != self.out_cfg {
            self.out_cfg = cfg.output.clone();
            self.still = None;
            let (w, h) = self.subject.image.dimensions();
            self.empty = crate::warp::empty_output(self.backdrop(), w, h);
        }
    }

    /// An output frame that nothing else holds: from the pool, else a new one.
    fn take_output(&mut self) -> Arc<RgbaImage> {
        match self.pool.iter().position(|a| Arc::strong_count(a) == 1) {
            Some(i) => self.pool.swap_remove(i),
            None => Arc::new(self.empty.clone()),
        }
    }

    /// The subject drawn at `p` and composited; `Err` for a degenerate fit.
    fn draw(&mut self, p: &SubjectPose) -> Result<Arc<RgbaImage>, crate::warp::WarpError> {
        let mut img = self.take_output();
        let out = Arc::get_mut(&mut img).expect("an output nothing else holds");
        let still = self.soft.as_ref().unwrap_or(&self.subject.image);
        match &p.parts {
            Some(parts) => {
                // Only the parts' box changes; the rest is the empty output.
                out.copy_from_slice(self.empty.as_raw());
                let scratch = &mut self.parts_scratch;
                if let Some(rect) = crate::warp::render_parts_in(still, parts, scratch, out) {
                    if self.soft.is_some() {
                        crate::warp::sharpen_matte_in(out, rect);
                    }
                    crate::warp::composite_in(out, self.backdrop(), rect);
                }
            }
            None => {
                self.warper
                    .warp_into(still, &p.now, &p.still, &p.triangles, out)?;
                if self.soft.is_some() {
                    crate::warp::sharpen_matte(out);
                }
                crate::warp::composite(out, self.backdrop());
            }
        }
        if self.pool.len() < OUTPUT_POOL {
            self.pool.push(img.clone());
        }
        Ok(img)
    }

    fn still_output(&mut self) -> Arc<RgbaImage> {
        if self.still.is_none() {
            let mut img = self.subject.image.clone();
            crate::warp::composite(&mut img, self.backdrop());
            self.still = Some(Arc::new(img));
        }
        self.still.clone().expect("just set")
    }
}

impl Stage<Frame> for WarpStage {
    fn process(&mut self, mut f: Frame, out: &mut Output<'_, Frame>) -> Result<(), BoxError> {
        self.follow_controls();
        let result = match f.subject_pose.clone() {
            Some(p) if !p.ids.is_empty() => match self.draw(&p) {
                Ok(img) => {
                    self.last = Some(img.clone());
                    img
                }
                // A degenerate fit: hold the last good output.
                Err(_) => self.last.clone().unwrap_or_else(|| self.still_output()),
            },
            _ => self.still_output(),
        };
        f.output = Some(result);
        out.push(f);
        Ok(())
    }
}

/// Writes the DTM of every frame as one JSON object per line.
pub struct DtmLogSink {
    path: std::path::PathBuf,
    staged: media::StagedPath,
    out: std::io::BufWriter<std::fs::File>,
    line: String,
}

impl DtmLogSink {
    /// Creates the log, written beside `path` and moved there when finished.
    pub fn create(path: &str) -> Result<Self, MediaError> {
        let p = std::path::PathBuf::from(path);
        if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| MediaError::Create {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        let staged = media::StagedPath::new(&p);
        let f = std::fs::File::create(staged.temp()).map_err(|source| MediaError::Create {
            path: p.clone(),
            source,
        })?;
        Ok(Self {
            path: p,
            staged,
            out: std::io::BufWriter::new(f),
            line: String::new(),
        })
    }
}

impl Sink<Frame> for DtmLogSink {
    fn consume(&mut self, f: &Frame) -> Result<(), BoxError> {
        use std::io::Write;
        self.line.clear();
        super::log::dtm_line(f, &mut self.line);
        self.line.push('\n');
        self.out
            .write_all(self.line.as_bytes())
            .map_err(|source| MediaError::Create {
                path: self.path.clone(),
                source,
            })?;
        Ok(())
    }

    fn finish(&mut self) -> Result<(), BoxError> {
        self.flush()?;
        self.staged.commit().map_err(|e| self.io_error(e))?;
        Ok(())
    }

    fn abandon(&mut self) -> Result<(), BoxError> {
        self.flush()?;
        self.staged.abandon().map_err(|e| self.io_error(e))?;
        Ok(())
    }
}

impl DtmLogSink {
    fn io_error(&self, source: std::io::Error) -> MediaError {
        MediaError::Create {
            path: self.path.clone(),
            source,
        }
    }

    fn flush(&mut self) -> Result<(), MediaError> {
        use std::io::Write;
        self.out.flush().map_err(|e| self.io_error(e))
    }
}

/// Writes one kind of picture of every frame.
pub struct WriterSink {
    content: SinkContent,
    writer: Box<dyn FrameWriter>,
    alpha: bool,
    scratch_mask: Option<GrayImage>,
}

impl WriterSink {
    /// A sink writing `content` with `writer`; `alpha`: keep the matte as alpha (PNG).
    pub fn new(content: SinkContent, writer: Box<dyn FrameWriter>, alpha: bool) -> Self {
        Self {
            content,
            writer,
            alpha,
            scratch_mask: None,
        }
    }
}

fn missing(what: &str) -> BoxError {
    format!("no {what} on this frame (the pipeline lacks the stage that makes it)").into()
}

impl Sink<Frame> for WriterSink {
    fn consume(&mut self, f: &Frame) -> Result<(), BoxError> {
        match self.content {
            SinkContent::Input => self.writer.write(&f.timing, Picture::Rgb(&f.image))?,
            SinkContent::PerformerMasks => match &f.silhouette {
                Some(s) => self.writer.write(&f.timing, Picture::Gray(&s.mask))?,
                None => {
                    let (w, h) = f.image.dimensions();
                    let m = self
                        .scratch_mask
                        .get_or_insert_with(|| GrayImage::new(w, h));
                    if m.dimensions() != (w, h) {
                        *m = GrayImage::new(w, h);
                    }
                    self.writer.write(&f.timing, Picture::Gray(m))?
                }
            },
            SinkContent::Overlay => {
                let img = draw_overlay(f);
                self.writer.write(&f.timing, Picture::Rgb(&img))?
            }
            SinkContent::DtmLog => return Err("the DTM log is not a picture sink".into()),
            SinkContent::Output => {
                let o = f.output.as_deref().ok_or_else(|| missing("output"))?;
                if self.alpha {
                    self.writer.write(&f.timing, Picture::Rgba(o))?
                } else {
                    self.writer.write(&f.timing, Picture::Opaque(o))?
                }
            }
            SinkContent::SubjectMasks => {
                let o = f.output.as_deref().ok_or_else(|| missing("output"))?;
                let m = self
                    .scratch_mask
                    .get_or_insert_with(|| GrayImage::new(o.width(), o.height()));
                if m.dimensions() != o.dimensions() {
                    *m = GrayImage::new(o.width(), o.height());
                }
                for (d, s) in m.pixels_mut().zip(o.pixels()) {
                    d.0[0] = if s.0[3] >= 128 { 255 } else { 0 };
                }
                self.writer.write(&f.timing, Picture::Gray(m))?
            }
            SinkContent::SideBySide => {
                let img = super::overlay::side_by_side(f).ok_or_else(|| missing("output"))?;
                self.writer.write(&f.timing, Picture::Rgb(&img))?
            }
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<(), BoxError> {
        self.writer.finish()?;
        Ok(())
    }

    fn abandon(&mut self) -> Result<(), BoxError> {
        self.writer.abandon()?;
        Ok(())
    }
}

/// Test aid: a stage made slow on purpose (see `BuildOptions::slow_stage`).
pub struct SlowStage {
    inner: Box<dyn Stage<Frame>>,
    delay: std::time::Duration,
}

impl SlowStage {
    /// `inner`, sleeping `ms` before each frame.
    pub fn new(inner: Box<dyn Stage<Frame>>, ms: u64) -> Self {
        Self {
            inner,
            delay: std::time::Duration::from_millis(ms),
        }
    }
}

impl Stage<Frame> for SlowStage {
    fn process(&mut self, f: Frame, out: &mut Output<'_, Frame>) -> Result<(), BoxError> {
        std::thread::sleep(self.delay);
        self.inner.process(f, out)
    }
    fn flush(&mut self, out: &mut Output<'_, Frame>) -> Result<(), BoxError> {
        self.inner.flush(out)
    }
}

/// Test aid: a stage that fails at its `n`-th frame (0-based; see
/// `BuildOptions::fail_stage`), to show what a failed run leaves behind.
pub struct FailingStage {
    inner: Box<dyn Stage<Frame>>,
    left: u64,
}

impl FailingStage {
    /// `inner`, failing when frame `n` arrives.
    pub fn new(inner: Box<dyn Stage<Frame>>, n: u64) -> Self {
        Self { inner, left: n }
    }
}

impl Stage<Frame> for FailingStage {
    fn process(&mut self, f: Frame, out: &mut Output<'_, Frame>) -> Result<(), BoxError> {
        if self.left == 0 {
            return Err("failure injected by DTM_TEST_FAIL_STAGE".into());
        }
        self.left -= 1;
        self.inner.process(f, out)
    }
    fn flush(&mut self, out: &mut Output<'_, Frame>) -> Result<(), BoxError> {
        self.inner.flush(out)
    }
}
