//! The run's endpoints, the one place that names and opens them: the files and
//! devices it reads and writes, named as the user named them (for the clash check
//! before anything is opened), then the source, the virtual cameras and the sinks.

use super::{
    BuildError, BuildInfo, DtmLogSink, FileSource, Frame, PipelineSpec, PreviewSlot, SinkContent,
    SinkTarget, VirtualCameraSink, WindowSink, WriterSink,
};
use crate::config::Config;
use crate::media::{self, MediaError};
use crate::runtime::{LinkSpec, Pipeline};

impl PipelineSpec {
    /// The files the run reads and the files it writes, named as the user named them:
    /// the command's flags for `analyze`, `transcode` and `live`, the description's
    /// keys for a pipeline file.
    pub fn endpoints(&self) -> (Vec<media::Endpoint>, Vec<media::Endpoint>) {
        let flags = self.from_flags();
        let role = |flag: &str, key: String| if flags { flag.to_string() } else { key };
        let mut inputs = Vec::new();
        match &self.source.device {
            Some(d) => inputs.push(media::Endpoint::new(
                role("--device", "source.device".into()),
                d,
            )),
            None => inputs.push(media::Endpoint::new(
                role("--performer", "source.path".into()),
                &self.source.path,
            )),
        }
        if let Some(sub) = &self.subject {
            inputs.push(media::Endpoint::new(
                role("--subject", "subject.image".into()),
                &sub.image,
            ));
            for (flag, key, path) in [
                ("--subject-mask", "subject.mask", &sub.mask),
                ("--background", "subject.background", &sub.background),
            ] {
                if let Some(p) = path {
                    inputs.push(media::Endpoint::new(role(flag, key.into()), p));
                }
            }
        }
        let outputs = self
            .sinks
            .iter()
            .enumerate()
            .filter(|(_, s)| s.target == SinkTarget::File)
            .map(|(i, s)| {
                let flag = format!("--{}", s.content.name().replace('_', "-"));
                media::Endpoint::new(role(&flag, format!("sinks[{i}].path")), &s.path)
            })
            .collect();
        (inputs, outputs)
    }
}

/// The virtual cameras of the spec's sinks, opened at the output size, in sink order.
pub(super) fn open_virtual_cameras(
    spec: &PipelineSpec,
    cfg: &Config,
    output_size: Option<(u32, u32)>,
) -> Result<Vec<crate::camera::VirtualCamera>, BuildError> {
    let (w, h) = output_size.unwrap_or((640, 480));
    spec.sinks
        .iter()
        .filter(|s| s.target == SinkTarget::VirtualCamera)
        .map(|s| {
            crate::camera::VirtualCamera::open(
                std::path::Path::new(&s.path),
                cfg.live.virtual_camera_format,
                w,
                h,
            )
            .map_err(|e| BuildError::Sink {
                sink: s.path.clone(),
                source: MediaError::Camera(e),
            })
        })
        .collect()
}

/// The frame source: the one given (a fake camera in tests), the spec's camera or its
/// file.
pub(super) fn open_source(
    spec: &PipelineSpec,
    cfg: &Config,
    given: Option<Box<dyn media::FrameSource>>,
) -> Result<FileSource, BuildError> {
    Ok(match (given, &spec.source.device) {
        (Some(src), _) => FileSource::from_source(src),
        (None, Some(dev)) => FileSource::from_source(
            crate::camera::open_live_source(
                dev,
                &cfg.camera,
                &cfg.input,
                spec.source.realtime,
                spec.source.looped,
            )
            .map_err(BuildError::Source)?,
        ),
        (None, None) => {
            FileSource::open(&spec.source.path, &cfg.input).map_err(BuildError::Source)?
        }
    })
}

/// The spec's sinks: the window, the virtual cameras (opened before), the DTM log and
/// the file writers (a live recording on its own, longer link).
pub(super) fn add_sinks(
    p: &mut Pipeline<Frame>,
    spec: &PipelineSpec,
    cfg: &Config,
    (info, default_link): (&media::StreamInfo, LinkSpec),
    vcams: Vec<crate::camera::VirtualCamera>,
    built: &mut BuildInfo,
) -> Result<(), BuildError> {
    let live = spec.source.is_live();
    let mut used = std::collections::HashMap::<&str, u32>::new();
    let mut vcams = vcams.into_iter();
    for s in &spec.sinks {
        let link = s.link.unwrap_or(default_link);
        match s.target {
            SinkTarget::Window => {
                let slot = PreviewSlot::new();
                built.preview = Some(slot.clone());
                p.sink("window", Box::new(WindowSink::new(slot)), link);
                continue;
            }
            SinkTarget::VirtualCamera => {
                let cam = vcams.next().expect("opened above");
                p.sink(
                    "virtual_camera",
                    Box::new(VirtualCameraSink::new(cam)),
                    link,
                );
                continue;
            }
            SinkTarget::File => {}
        }
        // A live recording drops only when the encoder falls behind for a while.
        let file_link = s.link.unwrap_or(if live {
            cfg.live.recording_link()
        } else {
            default_link
        });
        let sink_error = |source| BuildError::Sink {
            sink: s.path.clone(),
            source,
        };
        if s.content == SinkContent::DtmLog {
            let sink = DtmLogSink::create(&s.path).map_err(sink_error)?;
            p.sink(s.content.name(), Box::new(sink), file_link);
            continue;
        }
        let writer = media::open_writer(&s.path, &cfg.encoder, info.frame_rate, info.time_base)
            .map_err(sink_error)?;
        let base = s.content.name();
        let n = used.entry(base).or_insert(0);
        *n += 1;
        let name = if *n == 1 {
            base.to_string()
        } else {
            format!("{base}#{n}")
        };
        let alpha = cfg.output.alpha && s.path.to_ascii_lowercase().ends_with(".png");
        p.sink(
            &name,
            Box::new(WriterSink::new(s.content, writer, alpha)),
            file_link,
        );
    }
    Ok(())
}
