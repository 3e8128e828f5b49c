//! Sources and sinks: video files through FFmpeg, image sequences, PNG sequences.

use serde::{Deserialize, Serialize};

use crate::config::{Checker, Validate};

/// Input parameters (`[input]`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct InputConfig {
    /// Frame rate given to image sequences, frames per second.
    pub sequence_fps: f64,
    /// Decoder threads; 0 lets FFmpeg choose.
    pub decoder_threads: u32,
}

impl Default for InputConfig {
    fn default() -> Self {
        Self { sequence_fps: 30.0, decoder_threads: 0 }
    }
}

impl Validate for InputConfig {
    fn validate(&self, s: &str, c: &mut Checker) {
        c.range(&format!("{s}.sequence_fps"), self.sequence_fps, 0.1, 1000.0);
        c.range(&format!("{s}.decoder_threads"), self.decoder_threads, 0, 64);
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
pub const X264_PRESETS: &[&str] =
    &["ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower", "veryslow", "placebo"];

/// Encoder parameters (`[encoder]`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderConfig {
    /// x264 constant rate factor (quality; lower is better).
    pub crf: u32,
    /// x264 preset.
    pub preset: String,
    /// x264 tune (`""` for none, or e.g. `"zerolatency"`).
    pub tune: String,
    /// Codec for `.mkv` outputs.
    pub mkv_codec: MkvCodec,
    /// Encoder threads; 0 lets the encoder choose.
    pub threads: u32,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        Self { crf: 18, preset: "veryfast".into(), tune: String::new(), mkv_codec: MkvCodec::H264, threads: 0 }
    }
}

impl Validate for EncoderConfig {
    fn validate(&self, s: &str, c: &mut Checker) {
        c.range(&format!("{s}.crf"), self.crf, 0, 51);
        c.one_of(&format!("{s}.preset"), &self.preset, X264_PRESETS);
        c.one_of(
            &format!("{s}.tune"),
            &self.tune,
            &["", "film", "animation", "grain", "stillimage", "fastdecode", "zerolatency"],
        );
        c.range(&format!("{s}.threads"), self.threads, 0, 64);
    }
}

/// Output composition (`[output]`).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// PNG-sequence outputs carry the subject's matte as alpha.
    pub alpha: bool,
}

impl Validate for OutputConfig {
    fn validate(&self, _s: &str, _c: &mut Checker) {}
}
