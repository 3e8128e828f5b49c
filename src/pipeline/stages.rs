//! Thin adapters between the runtime and the media and algorithm modules.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use image::GrayImage;

use super::{draw_overlay, Frame, SinkContent};
use crate::media::{self, FrameSource, FrameWriter, InputConfig, MediaError, Picture, StreamInfo};
use crate::runtime::{BoxError, Output, Sink, Source, Stage};
use crate::dtm::{DtmConfig, DtmTracker};
use crate::segment::{BackgroundConfig, Segmenter, SilhouetteConfig};

/// A media source as a runtime source.
pub struct FileSource {
    inner: Box<dyn FrameSource>,
    info: StreamInfo,
    skipped: Arc<AtomicU64>,
}

impl FileSource {
    /// Opens a video file or an image pattern.
    pub fn open(spec: &str, cfg: &InputConfig) -> Result<Self, MediaError> {
        Ok(Self::from_source(media::open_source(spec, cfg)?))
    }

    /// Wraps any frame source (a camera, a test pattern).
    pub fn from_source(inner: Box<dyn FrameSource>) -> Self {
        let info = inner.info().clone();
        Self { inner, info, skipped: Arc::default() }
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
        let entered = Instant::now();
        let next = self.inner.next_frame();
        self.skipped.store(self.inner.skipped(), Ordering::Relaxed);
        Ok(next?.map(|(timing, img)| Frame {
            timing,
            entered,
            image: Arc::new(img),
            foreground: None,
            silhouette: None,
            dtm: None,
        }))
    }

    fn len_hint(&self) -> Option<u64> {
        self.info.frames
    }
}

/// The background model and silhouette (stage `background`).
pub struct BackgroundStage {
    bg: BackgroundConfig,
    sil: SilhouetteConfig,
    seg: Option<Segmenter>,
}

impl BackgroundStage {
    /// A stage with these parameters; the model is sized at the first frame.
    pub fn new(bg: &BackgroundConfig, sil: &SilhouetteConfig) -> Self {
        Self { bg: bg.clone(), sil: sil.clone(), seg: None }
    }
}

impl Stage<Frame> for BackgroundStage {
    fn process(&mut self, mut f: Frame, out: &mut Output<'_, Frame>) -> Result<(), BoxError> {
        let (w, h) = f.image.dimensions();
        if self.seg.as_ref().map(|s| s.size()) != Some((w, h)) {
            self.seg = Some(Segmenter::new(&self.bg, &self.sil, w, h));
        }
        let seg = self.seg.as_mut().expect("segmenter").process(&f.image);
        f.foreground = Some(Arc::new(seg.foreground));
        f.silhouette = seg.silhouette.map(Arc::new);
        out.push(f);
        Ok(())
    }
}

/// Critical points, the DTM, tracking and update (stage `dtm`).
pub struct DtmStage {
    tracker: DtmTracker,
}

impl DtmStage {
    /// A stage with these parameters.
    pub fn new(cfg: &DtmConfig) -> Self {
        Self { tracker: DtmTracker::new(cfg) }
    }
}

impl Stage<Frame> for DtmStage {
    fn process(&mut self, mut f: Frame, out: &mut Output<'_, Frame>) -> Result<(), BoxError> {
        let dtm = self.tracker.update(f.silhouette.as_deref());
        f.dtm = Some(Arc::new(dtm.clone()));
        out.push(f);
        Ok(())
    }
}

/// Writes the DTM of every frame as one JSON object per line.
pub struct DtmLogSink {
    path: std::path::PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    line: String,
}

impl DtmLogSink {
    /// Creates (truncates) the log file.
    pub fn create(path: &str) -> Result<Self, MediaError> {
        let p = std::path::PathBuf::from(path);
        if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| MediaError::Create { path: dir.to_path_buf(), source })?;
        }
        let f = std::fs::File::create(&p).map_err(|source| MediaError::Create { path: p.clone(), source })?;
        Ok(Self { path: p, out: std::io::BufWriter::new(f), line: String::new() })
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
            .map_err(|source| MediaError::Create { path: self.path.clone(), source })?;
        Ok(())
    }

    fn finish(&mut self) -> Result<(), BoxError> {
        use std::io::Write;
        self.out.flush().map_err(|source| MediaError::Create { path: self.path.clone(), source })?;
        Ok(())
    }
}

/// Writes one kind of picture of every frame.
pub struct WriterSink {
    content: SinkContent,
    writer: Box<dyn FrameWriter>,
    scratch_mask: Option<GrayImage>,
}

impl WriterSink {
    /// A sink writing `content` with `writer`.
    pub fn new(content: SinkContent, writer: Box<dyn FrameWriter>) -> Self {
        Self { content, writer, scratch_mask: None }
    }
}

impl Sink<Frame> for WriterSink {
    fn consume(&mut self, f: &Frame) -> Result<(), BoxError> {
        match self.content {
            SinkContent::Input => self.writer.write(&f.timing, Picture::Rgb(&f.image))?,
            SinkContent::PerformerMasks => match &f.silhouette {
                Some(s) => self.writer.write(&f.timing, Picture::Gray(&s.mask))?,
                None => {
                    let (w, h) = f.image.dimensions();
                    let m = self.scratch_mask.get_or_insert_with(|| GrayImage::new(w, h));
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
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<(), BoxError> {
        self.writer.finish()?;
        Ok(())
    }
}
