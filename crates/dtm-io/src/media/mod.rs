//! Sources and sinks: video files through FFmpeg, image sequences, PNG sequences.
//!
//! A source yields RGB frames with their timing ([`FrameSource`]); a writer takes
//! pictures with their timing ([`FrameWriter`]). A V4L2 camera plugs in as another
//! [`FrameSource`].

mod aac;
mod clash;
mod pattern;
mod sequence;
mod staged;
mod video;

use std::path::{Path, PathBuf};

use image::{GrayImage, RgbImage, RgbaImage};
use serde::{Deserialize, Serialize};

pub use clash::{clashes, Endpoint};
pub use pattern::Pattern;
pub use sequence::{ImageSequenceSource, PngSequenceWriter};
pub use staged::StagedPath;
pub use video::{add_audio, AudioOutcome, VideoFileSource, VideoFileWriter};

/// A rational number (time bases, frame rates).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Rational {
    /// Numerator.
    pub num: i32,
    /// Denominator.
    pub den: i32,
}

impl Rational {
    /// `num / den`.
    pub const fn new(num: i32, den: i32) -> Self {
        Self { num, den }
    }
    /// As a float (0 when the denominator is 0).
    pub fn as_f64(self) -> f64 {
        if self.den == 0 {
            0.0
        } else {
            f64::from(self.num) / f64::from(self.den)
        }
    }
}

/// When a frame is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Timing {
    /// 0-based index in the input.
    pub index: u64,
    /// Presentation timestamp, in `time_base` units.
    pub pts: i64,
    /// How long the frame is shown, in `time_base` units.
    pub duration: i64,
    /// Unit of `pts` and `duration`, in seconds.
    pub time_base: Rational,
}

impl Timing {
    /// The presentation time in seconds.
    pub fn seconds(&self) -> f64 {
        self.pts as f64 * self.time_base.as_f64()
    }
}

/// What a source knows of its stream before the first frame.
#[derive(Clone, Debug, PartialEq)]
pub struct StreamInfo {
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// Time base of the timestamps.
    pub time_base: Rational,
    /// Average frame rate.
    pub frame_rate: Rational,
    /// Number of frames, when the container says.
    pub frames: Option<u64>,
}

/// A source of RGB frames.
pub trait FrameSource: Send {
    /// The stream's properties.
    fn info(&self) -> &StreamInfo;
    /// The next frame, or `None` at the end.
    fn next_frame(&mut self) -> Result<Option<(Timing, RgbImage)>, MediaError>;
    /// Packets or frames that could not be decoded and were skipped.
    fn skipped(&self) -> u64 {
        0
    }
    /// When the last frame was captured, for live sources (a camera's dequeue time; a
    /// paced file's due time). `None`: when it was returned.
    fn captured_at(&self) -> Option<std::time::Instant> {
        None
    }
    /// Frames scaled to the first frame's size after a resolution change mid-stream,
    /// and the first change (frame index, decoded size).
    fn resized(&self) -> (u64, Option<(u64, (u32, u32))>) {
        (0, None)
    }
    /// Time the last `next_frame` spent waiting (pacing, or for the camera's next
    /// frame) rather than decoding.
    fn waited(&self) -> std::time::Duration {
        std::time::Duration::ZERO
    }
}

/// A picture to write.
#[derive(Clone, Copy, Debug)]
pub enum Picture<'a> {
    /// Colour.
    Rgb(&'a RgbImage),
    /// Colour with alpha.
    Rgba(&'a RgbaImage),
    /// Colour held as RGBA whose alpha is not written: an RGB picture, without a
    /// conversion before the writer's own.
    Opaque(&'a RgbaImage),
    /// 8-bit grey (masks).
    Gray(&'a GrayImage),
}

impl Picture<'_> {
    /// Width and height.
    pub fn dimensions(&self) -> (u32, u32) {
        match self {
            Picture::Rgb(i) => i.dimensions(),
            Picture::Rgba(i) | Picture::Opaque(i) => i.dimensions(),
            Picture::Gray(i) => i.dimensions(),
        }
    }
}

/// A writer of frames (an encoder or an image sequence).
pub trait FrameWriter: Send {
    /// Writes one frame.
    fn write(&mut self, timing: &Timing, picture: Picture<'_>) -> Result<(), MediaError>;
    /// Finalises the output (drains the encoder, writes the trailer) and puts it in
    /// place. Idempotent.
    fn finish(&mut self) -> Result<(), MediaError>;
    /// Finalises after the run failed: the output is kept playable, but an existing
    /// file at the target is not replaced by it. Idempotent.
    fn abandon(&mut self) -> Result<(), MediaError> {
        self.finish()
    }
}

/// Errors of sources and writers.
#[derive(Debug, thiserror::Error)]
pub enum MediaError {
    /// The input does not exist.
    #[error("{0}: no such file")]
    NotFound(PathBuf),
    /// FFmpeg could not open or read the input.
    #[error("{path}: cannot open as a video")]
    Open {
        /// The input.
        path: PathBuf,
        /// FFmpeg's error.
        #[source]
        source: ffmpeg_next::Error,
    },
    /// The input has no video stream.
    #[error("{0}: has no video stream")]
    NoVideoStream(PathBuf),
    /// The input decoded to no frame at all.
    #[error("{0}: contains no decodable video frame")]
    NoFrames(PathBuf),
    /// An image could not be read.
    #[error("{path}: cannot read image")]
    Image {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: image::ImageError,
    },
    /// Frames of an image sequence differ in size.
    #[error("{path}: is {got:?} but the sequence started at {want:?}")]
    SizeChange {
        /// The file.
        path: PathBuf,
        /// Its size.
        got: (u32, u32),
        /// The first frame's size.
        want: (u32, u32),
    },
    /// An output pattern has no frame-number directive.
    #[error("output pattern {0:?} has no frame number: use a printf directive such as %05d")]
    BadPattern(String),
    /// An output's extension is not supported.
    #[error(
        "{0}: unsupported output format (use .mp4, .mov, .mkv, or a PNG pattern like dir/%05d.png)"
    )]
    UnsupportedOutput(PathBuf),
    /// An output cannot be created.
    #[error("{path}: cannot create output")]
    Create {
        /// The output.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// FFmpeg failed while decoding, encoding or muxing.
    #[error("{path}: {what}")]
    Ffmpeg {
        /// The file.
        path: PathBuf,
        /// What was being done.
        what: String,
        /// FFmpeg's error.
        #[source]
        source: ffmpeg_next::Error,
    },
    /// Writing an image failed.
    #[error("{path}: cannot write image")]
    WriteImage {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: image::ImageError,
    },
    /// A frame of another size than the output's.
    #[error("{path}: frame is {got:?} but the output is {want:?}")]
    FrameSize {
        /// The output.
        path: PathBuf,
        /// The frame's size.
        got: (u32, u32),
        /// The output's size.
        want: (u32, u32),
    },
    /// A camera failed (cannot be opened, negotiated or read).
    #[error(transparent)]
    Camera(#[from] crate::camera::CameraError),
}

/// Opens a video file or an image-sequence pattern as a source.
pub fn open_source(spec: &str, cfg: &InputConfig) -> Result<Box<dyn FrameSource>, MediaError> {
    if Pattern::looks_like(spec) {
        Ok(Box::new(ImageSequenceSource::open(spec, cfg.sequence_fps)?))
    } else {
        Ok(Box::new(VideoFileSource::open(Path::new(spec), cfg)?))
    }
}

/// Opens a writer for `spec`: a PNG pattern (`dir/%05d.png`) or a video file by
/// extension. `rate` and `time_base` describe the incoming frames.
pub fn open_writer(
    spec: &str,
    enc: &EncoderConfig,
    rate: Rational,
    time_base: Rational,
) -> Result<Box<dyn FrameWriter>, MediaError> {
    let lower = spec.to_ascii_lowercase();
    if lower.ends_with(".png") {
        Ok(Box::new(PngSequenceWriter::create(spec)?))
    } else {
        Ok(Box::new(VideoFileWriter::create(
            Path::new(spec),
            enc,
            rate,
            time_base,
        )?))
    }
}

use dtm_core::param_choices;

dtm_core::params! {
    /// Input decoding and image sequences.
    pub struct InputConfig {
        /// Frame rate given to image-sequence inputs.
        sequence_fps: f64 = 30.0; "frames/s"; (range 0.1, 1000.0);
        /// Decoder threads; 0 = let FFmpeg choose. One: the pipeline's own stages keep
        /// the cores busy, and FFmpeg's choice beside them was 6-7 % slower end to end
        /// on 2 cores (docs/RESULTS.md, `scripts/bench-transcode.sh --threads`).
        decoder_threads: u32 = 1; "threads"; (range 0, 64);
    }
}

/// Codec of `.mkv` outputs.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum MkvCodec {
    /// H.264 through libx264.
    #[default]
    H264,
    /// Lossless FFV1.
    Ffv1,
}

/// x264 presets, fastest first.
pub const X264_PRESETS: &[&str] = &[
    "ultrafast",
    "superfast",
    "veryfast",
    "faster",
    "fast",
    "medium",
    "slow",
    "slower",
    "veryslow",
    "placebo",
];

dtm_core::params! {
    /// Video encoding of outputs.
    pub struct EncoderConfig {
        /// x264 constant rate factor: lower is better quality.
        crf: u32 = 18; "CRF"; (range 0, 51);
        /// x264 preset.
        preset: String = "veryfast".into(); ""; (one_of_list X264_PRESETS);
        /// x264 tune; "" for none.
        tune: String = String::new(); "";
            (one_of "", "film", "animation", "grain", "stillimage", "fastdecode", "zerolatency");
        /// Codec of .mkv outputs: "h264" (libx264) or "ffv1" (lossless).
        mkv_codec: MkvCodec = MkvCodec::H264; ""; (choice);
        /// Encoder threads; 0 = let the encoder choose. One, as for the decoder
        /// ([input] decoder_threads).
        threads: u32 = 1; "threads"; (range 0, 64);
    }
}

param_choices!(MkvCodec { H264 => "h264", Ffv1 => "ffv1" });
param_choices!(BackgroundMode { Still => "still", Color => "color" });

/// What the animated subject is shown over.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum BackgroundMode {
    /// The still's own background, in place: the warped subject is composited over a
    /// clean plate of the still (its subject filled from the surrounding background,
    /// [`dtm_core::warp::clean_plate`]), so a moved limb leaves no ghost.
    #[default]
    Still,
    /// A solid colour (`output.background_rgb`).
    Color,
}

dtm_core::params! {
    /// Output composition.
    pub struct OutputConfig {
        /// PNG-sequence outputs carry the subject's matte as alpha.
        alpha: bool = false; ""; (any);
        /// What the animated subject is shown over: "still" (the still's own
        /// background, in place; where the subject no longer is, a smooth fill from the
        /// surrounding background) or "color" (background_rgb). A --background IMAGE
        /// plate overrides both.
        background: BackgroundMode = BackgroundMode::Still; ""; (choice);
        /// The colour for background = "color", 0–255 each.
        background_rgb: [u8; 3] = [0, 177, 64]; "RGB"; (any);
    }
}
