//! Assembles concrete stages from a pipeline description, and the thin adapters
//! between the runtime and the algorithm modules.
//!
//! A pipeline description (`pipelines/*.toml`, or built by a CLI command) names a
//! source, the algorithm stages in order, the sinks, link settings and optional
//! config overrides. [`PipelineSpec::check`] reports every problem at once;
//! [`build`] opens the source and the outputs (failures there are input errors, found
//! before processing) and returns a runnable [`Pipeline`].

mod endpoints;
pub mod evaluate;
mod live;
mod log;
mod overlay;
pub mod preview;
mod stages;
mod subject;

use std::sync::atomic::AtomicU64;
use std::sync::Arc;
use std::time::Instant;

use image::{GrayImage, RgbImage, RgbaImage};
use serde::{Deserialize, Serialize};

use crate::config::{Checker, Config, ConfigIssue, Validate};
use crate::dtm::DtmFrame;
use crate::media::{self, MediaError, Timing};
use crate::retarget::SubjectPose;
use crate::runtime::{Item, LinkSpec, Pipeline};
use crate::segment::{Miss, Silhouette};

pub use live::{
    changed_keys, ConfigWatcher, ControlWatch, Controls, LiveConfig, PreviewSlot, Reload, View,
    VirtualCameraSink, WindowSink,
};
pub use overlay::draw_overlay;
pub use stages::{
    BackgroundStage, DtmLogSink, DtmStage, FileSource, RetargetStage, TrackCounts, TrackSummary,
    WarpStage, WriterSink,
};
pub use subject::{load_subject, Subject, SubjectError};

/// One frame travelling through the pipeline, with everything computed so far.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Index, timestamp, duration.
    pub timing: Timing,
    /// When the frame entered the pipeline.
    pub entered: Instant,
    /// The decoded RGB image.
    pub image: Arc<RgbImage>,
    /// The raw foreground mask, once the background stage has run.
    pub foreground: Option<Arc<GrayImage>>,
    /// The performer's silhouette (None: nobody in view), once the background stage has run.
    pub silhouette: Option<Arc<Silhouette>>,
    /// Why there is no silhouette, once the background stage has run.
    pub miss: Option<Miss>,
    /// The performer's DTM, once the dtm stage has run.
    pub dtm: Option<Arc<DtmFrame>>,
    /// The subject's DTM now (None: show the still unchanged), once the retarget stage has run.
    pub subject_pose: Option<Arc<SubjectPose>>,
    /// The result: RGB composited over the chosen background, alpha = the subject's
    /// warped matte; once the warp stage has run.
    pub output: Option<Arc<RgbaImage>>,
}

impl Item for Frame {
    fn seq(&self) -> u64 {
        self.timing.index
    }
    fn entered(&self) -> Instant {
        self.entered
    }
}

/// The algorithm stages, in the order they must appear.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StageKind {
    /// Background model and silhouette (paper 2.1).
    Background,
    /// Critical points, the DTM, tracking and update (paper 2.2–3.2).
    Dtm,
    /// Correspondence with the subject and motion retargeting (paper 4.1).
    Retarget,
    /// Backward RBF texture mapping and compositing (paper 4.2).
    Warp,
}

impl StageKind {
    /// The stage this one needs before it.
    pub fn needs(self) -> Option<StageKind> {
        match self {
            StageKind::Background => None,
            StageKind::Dtm => Some(StageKind::Background),
            StageKind::Retarget => Some(StageKind::Dtm),
            StageKind::Warp => Some(StageKind::Retarget),
        }
    }

    /// The stage's name in stats.
    pub fn name(self) -> &'static str {
        match self {
            StageKind::Background => "background",
            StageKind::Dtm => "dtm",
            StageKind::Retarget => "retarget",
            StageKind::Warp => "warp",
        }
    }
}

/// What a sink writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SinkContent {
    /// The input frames as decoded.
    Input,
    /// The performer's silhouette as an 8-bit mask (255 = performer).
    PerformerMasks,
    /// The input with the silhouette's outline (and the DTM when present) drawn on it.
    Overlay,
    /// One JSON object per frame describing the DTM (`.jsonl`).
    DtmLog,
    /// The animated subject.
    Output,
    /// The subject's warped matte as an 8-bit mask (255 = subject).
    SubjectMasks,
    /// Performer | DTM overlay | result, side by side.
    SideBySide,
}

impl SinkContent {
    /// The sink's name in stats.
    pub fn name(self) -> &'static str {
        match self {
            SinkContent::Input => "input",
            SinkContent::PerformerMasks => "performer_masks",
            SinkContent::Overlay => "overlay",
            SinkContent::DtmLog => "dtm_log",
            SinkContent::Output => "output",
            SinkContent::SubjectMasks => "subject_masks",
            SinkContent::SideBySide => "side_by_side",
        }
    }
    /// The first stage this content needs.
    pub fn needs(self) -> Option<StageKind> {
        match self {
            SinkContent::Input => None,
            SinkContent::PerformerMasks | SinkContent::Overlay => Some(StageKind::Background),
            SinkContent::DtmLog => Some(StageKind::Dtm),
            SinkContent::Output | SinkContent::SubjectMasks | SinkContent::SideBySide => {
                Some(StageKind::Warp)
            }
        }
    }
}

/// The source of a pipeline: a file (`path`) or a live device (`device`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceSpec {
    /// A video file, or an image-sequence pattern such as `dir/%05d.png`.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub path: String,
    /// A V4L2 camera (`/dev/videoN`), or a file standing in for one. A device makes the
    /// pipeline live: its links drop the oldest frame when full (`[live]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub device: Option<String>,
    /// A file standing in for a camera is paced at its own frame rate.
    #[serde(default)]
    pub realtime: bool,
    /// A file standing in for a camera repeats until stopped.
    #[serde(default, rename = "loop")]
    pub looped: bool,
}

impl SourceSpec {
    /// A file source.
    pub fn file(path: &str) -> Self {
        Self {
            path: path.into(),
            ..Self::default()
        }
    }
    /// What the source reads, for messages.
    pub fn name(&self) -> &str {
        self.device.as_deref().unwrap_or(&self.path)
    }
    /// Whether the pipeline is live (a device source).
    pub fn is_live(&self) -> bool {
        self.device.is_some()
    }
}

/// The subject of a retargeting pipeline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SubjectSpec {
    /// The still (PNG or JPEG); its alpha is the silhouette unless `mask` is given.
    pub image: String,
    /// A mask beside a plain image (white = subject).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask: Option<String>,
    /// A background plate to show the subject over.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub background: Option<String>,
}

/// An algorithm stage of a pipeline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageSpec {
    /// Which stage.
    pub kind: StageKind,
    /// Its input link (default: `[links]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link: Option<LinkSpec>,
}

/// Where a sink's frames go.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SinkTarget {
    /// A file: video or PNG pattern (`path`), or a `.jsonl` log.
    #[default]
    File,
    /// The preview window (live runs; `path` unused).
    Window,
    /// A v4l2loopback device (`path` = `/dev/videoN`).
    VirtualCamera,
}

/// A sink of a pipeline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SinkSpec {
    /// What it writes.
    pub content: SinkContent,
    /// Where: a video file (`.mp4`, `.mov`, `.mkv`) or a PNG pattern (`dir/%05d.png`);
    /// the device of a virtual camera.
    #[serde(default)]
    pub path: String,
    /// A file (default), the preview window or a virtual camera.
    #[serde(default, skip_serializing_if = "is_file_target")]
    pub target: SinkTarget,
    /// Its input link (default: `[links]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link: Option<LinkSpec>,
}

/// A whole pipeline description (`pipelines/*.toml`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineSpec {
    /// A name for messages.
    #[serde(default)]
    pub name: String,
    /// Where frames come from.
    pub source: SourceSpec,
    /// The subject (needed by the `retarget` and `warp` stages).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub subject: Option<SubjectSpec>,
    /// Algorithm stages, in order.
    #[serde(default)]
    pub stages: Vec<StageSpec>,
    /// Where results go (none: only the stats).
    #[serde(default)]
    pub sinks: Vec<SinkSpec>,
    /// Config overrides, with the keys of `config/default.toml`.
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    pub config: toml::Table,
}

/// Errors of building a pipeline.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// The description is inconsistent; every problem is listed.
    #[error("{} problem(s):\n  {}", .0.len(), .0.iter().map(|i| i.to_string()).collect::<Vec<_>>().join("\n  "))]
    Invalid(Vec<ConfigIssue>),
    /// The source could not be opened.
    #[error("cannot open the input")]
    Source(#[source] MediaError),
    /// The subject cannot be used.
    #[error("unusable subject")]
    Subject(#[source] SubjectError),
    /// The background plate cannot be read.
    #[error("{path}: cannot read the background image")]
    Background {
        /// The file.
        path: String,
        /// The cause.
        #[source]
        source: image::ImageError,
    },
    /// An output names an input or another output; every such output is listed.
    #[error("{}", .0.join("\n  "))]
    Clash(Vec<String>),
    /// An output could not be created.
    #[error("cannot create output `{sink}`")]
    Sink {
        /// The sink's name.
        sink: String,
        /// The cause.
        #[source]
        source: MediaError,
    },
}

fn is_file_target(t: &SinkTarget) -> bool {
    *t == SinkTarget::File
}

fn issue(key: &str, value: impl std::fmt::Display, expected: &str) -> ConfigIssue {
    ConfigIssue {
        key: key.into(),
        value: value.to_string(),
        expected: expected.into(),
        origin: "pipeline".into(),
    }
}

/// A link's own problems (it validates itself), as the pipeline's.
fn link_issues(link: &LinkSpec, key: &str, v: &mut Vec<ConfigIssue>) {
    let mut c = Checker::new();
    link.validate(key, &mut c);
    v.extend(c.into_issues().into_iter().map(|i| ConfigIssue {
        origin: "pipeline".into(),
        ..i
    }));
}

impl PipelineSpec {
    /// Parses a pipeline description.
    pub fn from_toml(text: &str) -> Result<PipelineSpec, String> {
        toml::from_str(text).map_err(|e: toml::de::Error| e.message().trim().to_string())
    }

    /// Whether the description was built from a command's flags (`analyze`,
    /// `transcode`, `live`) rather than read from a pipeline file.
    pub(super) fn from_flags(&self) -> bool {
        matches!(self.name.as_str(), "analyze" | "transcode" | "live")
    }

    /// Every inconsistency at once (stage order, sink needs, output patterns), named
    /// by the command's flags when the description came from them.
    pub fn check(&self) -> Vec<ConfigIssue> {
        let mut v = self.check_keys();
        if self.from_flags() {
            for i in &mut v {
                i.origin = "command line".into();
                if let Some(k) = i
                    .key
                    .strip_prefix("sinks[")
                    .and_then(|r| r.split_once("].path"))
                    .and_then(|(n, _)| n.parse::<usize>().ok())
                    .and_then(|n| self.sinks.get(n))
                {
                    i.key = match k.target {
                        SinkTarget::VirtualCamera => "--virtual-camera".into(),
                        _ => format!("--{}", k.content.name().replace('_', "-")),
                    };
                }
            }
        }
        v
    }

    fn check_keys(&self) -> Vec<ConfigIssue> {
        let mut v = Vec::new();
        self.check_source(&mut v);
        self.check_stages(&mut v);
        for (i, s) in self.sinks.iter().enumerate() {
            self.check_sink(i, s, &mut v);
        }
        v
    }

    /// `source`: a path or a device, not both; realtime and loop only for a device.
    fn check_source(&self, v: &mut Vec<ConfigIssue>) {
        match (&self.source.device, self.source.path.trim().is_empty()) {
            (None, true) => v.push(issue(
                "source.path",
                "\"\"",
                "a video file or an image pattern (or source.device for a camera)",
            )),
            (Some(d), false) => v.push(issue(
                "source.device",
                format!("{d:?}"),
                "either source.path or source.device, not both",
            )),
            (Some(d), true) if d.trim().is_empty() => v.push(issue(
                "source.device",
                "\"\"",
                "a camera (/dev/videoN) or a file standing in for one",
            )),
            _ => {}
        }
        if !self.source.is_live() && (self.source.realtime || self.source.looped) {
            v.push(issue(
                "source.realtime",
                "true",
                "source.realtime and source.loop only with source.device",
            ));
        }
    }

    /// One window at most, a subject for the retarget and warp stages, the stages in
    /// order with what each needs before it, and their links.
    fn check_stages(&self, v: &mut Vec<ConfigIssue>) {
        let windows = self
            .sinks
            .iter()
            .filter(|s| s.target == SinkTarget::Window)
            .count();
        if windows > 1 {
            v.push(issue("sinks", windows, "at most one window sink"));
        }
        let wants_subject = self
            .stages
            .iter()
            .any(|s| matches!(s.kind, StageKind::Retarget | StageKind::Warp));
        if wants_subject
            && self
                .subject
                .as_ref()
                .is_none_or(|s| s.image.trim().is_empty())
        {
            v.push(issue(
                "subject.image",
                "(none)",
                "a subject image for the retarget and warp stages",
            ));
        }
        for (i, st) in self.stages.iter().enumerate() {
            if let Some(need) = st.kind.needs() {
                if !self.stages[..i].iter().any(|s| s.kind == need) {
                    v.push(issue(
                        &format!("stages[{i}].kind"),
                        st.kind.name(),
                        &format!("the `{}` stage before it", need.name()),
                    ));
                }
            }
        }
        for (i, w) in self.stages.windows(2).enumerate() {
            if w[0].kind >= w[1].kind {
                v.push(issue(
                    &format!("stages[{}].kind", i + 1),
                    w[1].kind.name(),
                    "stages in the order background, dtm, retarget, warp, each once",
                ));
            }
        }
        for (i, s) in self.stages.iter().enumerate() {
            for link in s.link.iter() {
                link_issues(link, &format!("stages[{i}].link"), v);
            }
        }
    }

    /// Sink `i`: its content's stage, its target and path, its link.
    fn check_sink(&self, i: usize, s: &SinkSpec, v: &mut Vec<ConfigIssue>) {
        if let Some(need) = s.content.needs() {
            if !self.stages.iter().any(|st| st.kind == need) {
                v.push(issue(
                    &format!("sinks[{i}].content"),
                    s.content.name(),
                    &format!("a pipeline with the `{}` stage", need.name()),
                ));
            }
        }
        let lower = s.path.to_ascii_lowercase();
        if s.target != SinkTarget::File {
            if s.content != SinkContent::Output {
                v.push(issue(
                    &format!("sinks[{i}].content"),
                    s.content.name(),
                    "\"output\" for a window or virtual-camera sink",
                ));
            }
            if !self.source.is_live() {
                v.push(issue(
                    &format!("sinks[{i}].target"),
                    format!("{:?}", s.target).to_lowercase(),
                    "a live pipeline (source.device) for a window or virtual camera",
                ));
            }
            if s.target == SinkTarget::VirtualCamera && s.path.trim().is_empty() {
                v.push(issue(
                    &format!("sinks[{i}].path"),
                    "\"\"",
                    "the virtual camera's device, e.g. /dev/video10",
                ));
            }
        } else if s.content == SinkContent::DtmLog {
            if !(lower.ends_with(".jsonl") || lower.ends_with(".json")) {
                v.push(issue(
                    &format!("sinks[{i}].path"),
                    &s.path,
                    "a .jsonl file for the DTM log",
                ));
            }
        } else if lower.ends_with(".png") {
            if media::Pattern::parse(&s.path).is_err() {
                v.push(issue(
                    &format!("sinks[{i}].path"),
                    &s.path,
                    "a PNG pattern with a frame number, e.g. dir/%05d.png",
                ));
            }
        } else if !(lower.ends_with(".mp4")
            || lower.ends_with(".mov")
            || lower.ends_with(".m4v")
            || lower.ends_with(".mkv"))
        {
            v.push(issue(
                &format!("sinks[{i}].path"),
                &s.path,
                "a .mp4, .mov or .mkv file, or a PNG pattern",
            ));
        }
        for link in s.link.iter() {
            link_issues(link, &format!("sinks[{i}].link"), v);
        }
    }
}

/// What [`build`] knows of the run besides the pipeline itself.
#[derive(Clone, Debug)]
pub struct BuildInfo {
    /// The input stream.
    pub stream: media::StreamInfo,
    /// Frames by the DTM's state (when the pipeline has the dtm stage).
    pub track: Arc<TrackCounts>,
    /// Undecodable packets skipped by the source so far.
    pub skipped: Arc<AtomicU64>,
    /// Frames scaled to the first size after a resolution change, and the first change.
    pub resized: Arc<std::sync::Mutex<(u64, Option<(u64, (u32, u32))>)>>,
    /// The controls reaching the running stages (re-learn, re-capture, new config).
    pub controls: Arc<Controls>,
    /// The preview window's frame slot, when the pipeline has a window sink.
    pub preview: Option<Arc<PreviewSlot>>,
    /// The output's size (the subject still's), when the pipeline has the warp stage.
    pub output_size: Option<(u32, u32)>,
}

/// Options of [`build_with`] beyond the description and the config.
#[derive(Default)]
pub struct BuildOptions {
    /// A frame source to use instead of opening `spec.source` (a fake camera in tests).
    pub source: Option<Box<dyn media::FrameSource>>,
    /// Test aid: `(stage name, ms)` — that stage sleeps this long per frame, to show
    /// what a slow stage does to a live pipeline. Also read from the environment
    /// variable `DTM_TEST_SLOW_STAGE=name:ms`.
    pub slow_stage: Option<(String, u64)>,
    /// Test aid: `(stage name, n)` — that stage fails at its n-th frame. Also read from
    /// the environment variable `DTM_TEST_FAIL_STAGE=name:n`.
    pub fail_stage: Option<(String, u64)>,
    /// Files the caller writes besides the sinks (`--stats-json`), checked with them.
    pub extra_outputs: Vec<media::Endpoint>,
}

fn stage_aid_from_env(var: &str) -> Option<(String, u64)> {
    let v = std::env::var(var).ok()?;
    let (name, ms) = v.split_once(':')?;
    Some((name.to_string(), ms.parse().ok()?))
}

/// Opens the source and every output and wires the stages. Everything that can be
/// found wrong before processing is found here.
pub fn build(
    spec: &PipelineSpec,
    cfg: &Config,
) -> Result<(Pipeline<Frame>, BuildInfo), BuildError> {
    build_with(spec, cfg, BuildOptions::default())
}

/// [`build`] with options.
pub fn build_with(
    spec: &PipelineSpec,
    cfg: &Config,
    opts: BuildOptions,
) -> Result<(Pipeline<Frame>, BuildInfo), BuildError> {
    let problems = spec.check();
    if !problems.is_empty() {
        return Err(BuildError::Invalid(problems));
    }
    let (inputs, mut outputs) = spec.endpoints();
    outputs.extend(opts.extra_outputs.iter().cloned());
    let clashes = media::clashes(&inputs, &outputs);
    if !clashes.is_empty() {
        return Err(BuildError::Clash(clashes));
    }
    let subject = subject_of(spec, cfg)?;
    let plate = plate_of(spec, subject.as_deref())?;
    let output_size = spec
        .stages
        .iter()
        .any(|s| s.kind == StageKind::Warp)
        .then(|| subject.as_ref().map(|s| s.image.dimensions()))
        .flatten();
    // Outputs that are devices are opened before the source, so that a camera is not
    // started for nothing.
    let vcams = endpoints::open_virtual_cameras(spec, cfg, output_size)?;
    let source = endpoints::open_source(spec, cfg, opts.source)?;
    let info = source.info().clone();
    let controls = Controls::new(cfg);
    let mut built = BuildInfo {
        stream: info.clone(),
        track: Arc::default(),
        skipped: source.skipped_counter(),
        resized: source.resized_counter(),
        controls: controls.clone(),
        preview: None,
        output_size,
    };
    let aids = StageAids {
        slow: opts
            .slow_stage
            .or_else(|| stage_aid_from_env("DTM_TEST_SLOW_STAGE")),
        failing: opts
            .fail_stage
            .or_else(|| stage_aid_from_env("DTM_TEST_FAIL_STAGE")),
    };
    let mut p = Pipeline::new("decode", Box::new(source));
    let default_link = if spec.source.is_live() {
        cfg.live.link()
    } else {
        cfg.links.spec()
    };
    let live = spec.source.is_live();
    for st in &spec.stages {
        let stage = stage_of(st.kind, cfg, live, &controls, &built, (&subject, &plate));
        let stage = aids.wrap(st.kind.name(), stage);
        p.stage(st.kind.name(), stage, st.link.unwrap_or(default_link));
    }
    endpoints::add_sinks(&mut p, spec, cfg, (&info, default_link), vcams, &mut built)?;
    Ok((p, built))
}

/// The subject still, loaded when a retarget or warp stage needs it (its warnings
/// logged).
fn subject_of(spec: &PipelineSpec, cfg: &Config) -> Result<Option<Arc<Subject>>, BuildError> {
    let needed = spec
        .stages
        .iter()
        .any(|s| matches!(s.kind, StageKind::Retarget | StageKind::Warp));
    let Some(sub) = spec.subject.as_ref().filter(|_| needed) else {
        return Ok(None);
    };
    let s = load_subject(
        std::path::Path::new(&sub.image),
        sub.mask.as_deref().map(std::path::Path::new),
        &cfg.silhouette,
    )
    .map_err(BuildError::Subject)?;
    for w in &s.warnings {
        ::log::warn!("{w}");
    }
    Ok(Some(Arc::new(s)))
}

/// The `--background` plate, scaled to cover the still when its size differs (with a
/// warning).
fn plate_of(
    spec: &PipelineSpec,
    subject: Option<&Subject>,
) -> Result<Option<RgbImage>, BuildError> {
    let Some(path) = spec.subject.as_ref().and_then(|s| s.background.as_ref()) else {
        return Ok(None);
    };
    let img = image::open(path)
        .map_err(|source| BuildError::Background {
            path: path.clone(),
            source,
        })?
        .into_rgb8();
    Ok(Some(match subject.map(|s| s.image.dimensions()) {
        Some((w, h)) if img.dimensions() != (w, h) => {
            ::log::warn!(
                "{path}: the background is {}×{} but the still is {w}×{h}; it is scaled to cover the still (aspect kept, centred)",
                img.width(),
                img.height()
            );
            crate::warp::cover(&img, w, h)
        }
        _ => img,
    }))
}

/// One processing stage of `kind`, on the run's controls (`live`: a device source).
fn stage_of(
    kind: StageKind,
    cfg: &Config,
    live: bool,
    controls: &Arc<Controls>,
    built: &BuildInfo,
    (subject, plate): (&Option<Arc<Subject>>, &Option<RgbImage>),
) -> Box<dyn crate::runtime::Stage<Frame>> {
    match kind {
        StageKind::Background => Box::new(
            BackgroundStage::new(&cfg.background, &cfg.silhouette).with_controls(controls.watch()),
        ),
        StageKind::Dtm => Box::new(
            DtmStage::new(&cfg.dtm)
                .with_controls(controls.watch())
                .with_counts(built.track.clone()),
        ),
        StageKind::Retarget => {
            let sub = subject.clone().expect("checked: a subject");
            Box::new(
                RetargetStage::new(&cfg.retarget, sub)
                    .with_controls(controls.watch())
                    .with_reference_off_thread(live && cfg.live.reference_off_thread),
            )
        }
        StageKind::Warp => {
            let sub = subject.clone().expect("checked: a subject");
            Box::new(
                WarpStage::new(&cfg.warp, &cfg.output, sub, plate.clone())
                    .with_controls(controls.watch()),
            )
        }
    }
}

/// The test aids that slow a stage down or make it fail (`BuildOptions`).
struct StageAids {
    slow: Option<(String, u64)>,
    failing: Option<(String, u64)>,
}

impl StageAids {
    /// `stage`, wrapped by the aids that name it.
    fn wrap(
        &self,
        name: &str,
        stage: Box<dyn crate::runtime::Stage<Frame>>,
    ) -> Box<dyn crate::runtime::Stage<Frame>> {
        let stage = match &self.slow {
            Some((n, ms)) if n == name => Box::new(stages::SlowStage::new(stage, *ms)) as _,
            _ => stage,
        };
        match &self.failing {
            Some((n, k)) if n == name => Box::new(stages::FailingStage::new(stage, *k)) as _,
            _ => stage,
        }
    }
}

/// The pipeline of `dtm-retarget analyze`.
pub fn analyze_spec(
    performer: &str,
    masks: Option<&str>,
    overlay: Option<&str>,
    dtm_log: Option<&str>,
) -> PipelineSpec {
    let mut sinks = Vec::new();
    if let Some(l) = dtm_log {
        sinks.push(SinkSpec {
            content: SinkContent::DtmLog,
            path: l.into(),
            target: SinkTarget::File,
            link: None,
        });
    }
    if let Some(m) = masks {
        sinks.push(SinkSpec {
            content: SinkContent::PerformerMasks,
            path: m.into(),
            target: SinkTarget::File,
            link: None,
        });
    }
    if let Some(o) = overlay {
        sinks.push(SinkSpec {
            content: SinkContent::Overlay,
            path: o.into(),
            target: SinkTarget::File,
            link: None,
        });
    }
    PipelineSpec {
        name: "analyze".into(),
        source: SourceSpec::file(performer),
        subject: None,
        stages: vec![
            StageSpec {
                kind: StageKind::Background,
                link: None,
            },
            StageSpec {
                kind: StageKind::Dtm,
                link: None,
            },
        ],
        sinks,
        config: toml::Table::new(),
    }
}

/// What `dtm-retarget transcode` writes.
#[derive(Clone, Debug, Default)]
pub struct TranscodeOutputs {
    /// The animated subject (video file or PNG pattern).
    pub output: String,
    /// The subject's warped matte per frame (PNG pattern).
    pub subject_masks: Option<String>,
    /// The performer's silhouette per frame (PNG pattern).
    pub performer_masks: Option<String>,
    /// The performer with the silhouette and DTM drawn on it.
    pub overlay: Option<String>,
    /// The DTM log.
    pub dtm_log: Option<String>,
    /// Performer | DTM | result.
    pub side_by_side: Option<String>,
}

/// The pipeline of `dtm-retarget transcode`.
pub fn transcode_spec(
    performer: &str,
    subject: SubjectSpec,
    out: &TranscodeOutputs,
) -> PipelineSpec {
    let mut spec = analyze_spec(
        performer,
        out.performer_masks.as_deref(),
        out.overlay.as_deref(),
        out.dtm_log.as_deref(),
    );
    spec.name = "transcode".into();
    spec.subject = Some(subject);
    spec.stages.push(StageSpec {
        kind: StageKind::Retarget,
        link: None,
    });
    spec.stages.push(StageSpec {
        kind: StageKind::Warp,
        link: None,
    });
    spec.sinks.insert(
        0,
        SinkSpec {
            content: SinkContent::Output,
            path: out.output.clone(),
            target: SinkTarget::File,
            link: None,
        },
    );
    if let Some(m) = &out.subject_masks {
        spec.sinks.push(SinkSpec {
            content: SinkContent::SubjectMasks,
            path: m.clone(),
            target: SinkTarget::File,
            link: None,
        });
    }
    if let Some(m) = &out.side_by_side {
        spec.sinks.push(SinkSpec {
            content: SinkContent::SideBySide,
            path: m.clone(),
            target: SinkTarget::File,
            link: None,
        });
    }
    spec
}

/// What `dtm-retarget live` shows the result on.
#[derive(Clone, Debug, Default)]
pub struct LiveOutputs {
    /// The preview window.
    pub window: bool,
    /// A v4l2loopback device.
    pub virtual_camera: Option<String>,
    /// A recording (video file or PNG pattern).
    pub output: Option<String>,
}

/// The pipeline of `dtm-retarget live`: a device (or a file standing in for one)
/// through every stage to the window, a virtual camera and/or a recording.
pub fn live_spec(
    device: &str,
    realtime: bool,
    looped: bool,
    subject: SubjectSpec,
    out: &LiveOutputs,
) -> PipelineSpec {
    let mut sinks = Vec::new();
    if out.window {
        sinks.push(SinkSpec {
            content: SinkContent::Output,
            path: String::new(),
            target: SinkTarget::Window,
            link: None,
        });
    }
    if let Some(v) = &out.virtual_camera {
        sinks.push(SinkSpec {
            content: SinkContent::Output,
            path: v.clone(),
            target: SinkTarget::VirtualCamera,
            link: None,
        });
    }
    if let Some(o) = &out.output {
        sinks.push(SinkSpec {
            content: SinkContent::Output,
            path: o.clone(),
            target: SinkTarget::File,
            link: None,
        });
    }
    let stages = [
        StageKind::Background,
        StageKind::Dtm,
        StageKind::Retarget,
        StageKind::Warp,
    ]
    .into_iter()
    .map(|kind| StageSpec { kind, link: None })
    .collect();
    PipelineSpec {
        name: "live".into(),
        source: SourceSpec {
            path: String::new(),
            device: Some(device.into()),
            realtime,
            looped,
        },
        subject: Some(subject),
        stages,
        sinks,
        config: toml::Table::new(),
    }
}
