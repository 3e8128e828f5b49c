//! The command line's arguments (clap).

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};

/// Image-based motion retargeting with the Delaunay Triangles Model (Lee & Jung).
#[derive(Parser, Debug)]
#[command(name = "dtm-retarget", version, about, long_about = None)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Subcommand, Debug)]
pub(crate) enum Command {
    /// Run source → background model → DTM → sinks on a performer clip.
    Analyze(AnalyzeArgs),
    /// Animate a subject still with a performer clip: the main job.
    Transcode(TranscodeArgs),
    /// Render the built-in performer clip and subject still, and transcode them.
    Demo(DemoArgs),
    /// Mirror a performer live: a webcam (or a file standing in for one) in, the
    /// animated subject out to a window, a virtual camera and/or a recording.
    Live(LiveArgs),
    /// List the V4L2 cameras and virtual cameras with their formats, sizes and rates.
    Devices,
    /// Run a pipeline description (pipelines/*.toml).
    Run(RunArgs),
    /// Check a pipeline or config file and report every problem.
    Validate(ValidateArgs),
    /// Print the effective configuration.
    Config(ConfigArgs),
}

#[derive(Args, Debug, Clone, Default)]
pub(crate) struct ConfigArgs {
    /// A config file layered over the defaults (repeatable; later wins).
    #[arg(long = "config", value_name = "FILE")]
    pub(crate) configs: Vec<PathBuf>,
    /// Override one value: section.key=value (repeatable; applied last).
    #[arg(long = "set", value_name = "K=V")]
    pub(crate) sets: Vec<String>,
    /// Follow the person nearest to this point of the input frame (pixels; sets
    /// silhouette.performer_at).
    #[arg(long = "performer-at", value_name = "X,Y", value_parser = parse_point)]
    pub(crate) performer_at: Option<[f64; 2]>,
}

pub(crate) fn parse_point(s: &str) -> Result<[f64; 2], String> {
    let bad = || format!("expected X,Y in pixels of the input frame, e.g. 320,240 (got {s:?})");
    let (x, y) = s.split_once(',').ok_or_else(bad)?;
    let x: f64 = x.trim().parse().map_err(|_| bad())?;
    let y: f64 = y.trim().parse().map_err(|_| bad())?;
    if !(x.is_finite() && y.is_finite() && x >= 0.0 && y >= 0.0) {
        return Err(bad());
    }
    Ok([x, y])
}

#[derive(Args, Debug, Clone, Default)]
pub(crate) struct WatchArg {
    /// Apply edits of the --config files to the running stages.
    #[arg(long)]
    pub(crate) watch_config: bool,
}

#[derive(Args, Debug, Clone, Default)]
pub(crate) struct RunOpts {
    /// Print a per-stage table at the end.
    #[arg(long)]
    pub(crate) stats: bool,
    /// Write the run's figures as JSON.
    #[arg(long, value_name = "FILE")]
    pub(crate) stats_json: Option<PathBuf>,
    /// No progress bar.
    #[arg(long, short)]
    pub(crate) quiet: bool,
}

#[derive(Args, Debug)]
pub(crate) struct AnalyzeArgs {
    /// The performer: a video file or an image pattern (dir/%05d.png, 0-based).
    #[arg(long, value_name = "VIDEO|PATTERN")]
    pub(crate) performer: String,
    /// Write one 8-bit PNG mask per input frame (255 = performer): a pattern such as masks/%05d.png.
    #[arg(long, value_name = "PATTERN")]
    pub(crate) performer_masks: Option<String>,
    /// Write the input with the silhouette and the DTM drawn on it (a video file or a PNG pattern).
    #[arg(long, value_name = "VIDEO|PATTERN")]
    pub(crate) overlay: Option<String>,
    /// Write the DTM of every frame as JSON lines.
    #[arg(long, value_name = "FILE.jsonl")]
    pub(crate) dtm_log: Option<String>,
    #[command(flatten)]
    pub(crate) config: ConfigArgs,
    #[command(flatten)]
    pub(crate) run: RunOpts,
}

#[derive(Args, Debug)]
pub(crate) struct TranscodeArgs {
    /// The performer: a video file or an image pattern (dir/%05d.png, 0-based).
    #[arg(long, value_name = "VIDEO|PATTERN")]
    pub(crate) performer: String,
    /// The subject still (PNG or JPEG); its alpha is the silhouette unless --subject-mask is given.
    #[arg(long, value_name = "IMAGE")]
    pub(crate) subject: PathBuf,
    /// The animated subject: a video file (.mp4, .mov, .mkv) or a PNG pattern.
    #[arg(long, value_name = "VIDEO|PATTERN")]
    pub(crate) output: String,
    /// A mask beside a plain subject image (white = subject).
    #[arg(long, value_name = "IMAGE")]
    pub(crate) subject_mask: Option<PathBuf>,
    /// A background plate to show the subject over.
    #[arg(long, value_name = "IMAGE")]
    pub(crate) background: Option<PathBuf>,
    /// Write the subject's warped matte per output frame (8-bit PNG pattern, 255 = subject).
    #[arg(long, value_name = "PATTERN")]
    pub(crate) subject_masks: Option<String>,
    /// Write the performer's silhouette per input frame (8-bit PNG pattern, 255 = performer).
    #[arg(long, value_name = "PATTERN")]
    pub(crate) performer_masks: Option<String>,
    /// Write the performer with the silhouette and the DTM drawn on it.
    #[arg(long, value_name = "VIDEO|PATTERN")]
    pub(crate) overlay: Option<String>,
    /// Write the DTM of every frame as JSON lines (with the subject's vertices).
    #[arg(long, value_name = "FILE.jsonl")]
    pub(crate) dtm_log: Option<String>,
    /// Write performer | DTM | result side by side.
    #[arg(long, value_name = "VIDEO|PATTERN")]
    pub(crate) side_by_side: Option<String>,
    /// Leave the performer's audio out of a video output (by default it is copied).
    #[arg(long)]
    pub(crate) no_audio: bool,
    #[command(flatten)]
    pub(crate) config: ConfigArgs,
    #[command(flatten)]
    pub(crate) run: RunOpts,
}

#[derive(Args, Debug)]
pub(crate) struct LiveArgs {
    /// A V4L2 camera (/dev/videoN), or a video file standing in for one.
    #[arg(long, value_name = "DEVICE|FILE")]
    pub(crate) device: String,
    /// The subject still (PNG or JPEG); its alpha is the silhouette unless --subject-mask is given.
    #[arg(long, value_name = "IMAGE")]
    pub(crate) subject: PathBuf,
    /// A mask beside a plain subject image (white = subject).
    #[arg(long, value_name = "IMAGE")]
    pub(crate) subject_mask: Option<PathBuf>,
    /// A background plate to show the subject over.
    #[arg(long, value_name = "IMAGE")]
    pub(crate) background: Option<PathBuf>,
    /// Show a preview window (keys: V view, B re-learn background, R re-capture reference, Q quit).
    #[arg(long)]
    pub(crate) window: bool,
    /// Send the animated subject to a v4l2loopback device (see README).
    #[arg(long, value_name = "DEVICE")]
    pub(crate) virtual_camera: Option<String>,
    /// Record the animated subject to a video file or PNG pattern as well.
    #[arg(long, value_name = "VIDEO|PATTERN")]
    pub(crate) output: Option<String>,
    /// A file standing in for a camera is paced at its own frame rate.
    #[arg(long)]
    pub(crate) realtime: bool,
    /// A file standing in for a camera repeats until stopped.
    #[arg(long = "loop")]
    pub(crate) looped: bool,
    /// Apply edits of the --config files to the running stages.
    #[arg(long)]
    pub(crate) watch_config: bool,
    #[command(flatten)]
    pub(crate) config: ConfigArgs,
    #[command(flatten)]
    pub(crate) run: RunOpts,
}

#[derive(Args, Debug)]
pub(crate) struct DemoArgs {
    /// Where to write the demo's inputs and outputs.
    #[arg(long, value_name = "DIR", default_value = "demo-output")]
    pub(crate) output_dir: PathBuf,
    #[command(flatten)]
    pub(crate) config: ConfigArgs,
    #[command(flatten)]
    pub(crate) run: RunOpts,
}

#[derive(Args, Debug)]
pub(crate) struct RunArgs {
    /// The pipeline description.
    pub(crate) pipeline: PathBuf,
    #[command(flatten)]
    pub(crate) watch: WatchArg,
    #[command(flatten)]
    pub(crate) config: ConfigArgs,
    #[command(flatten)]
    pub(crate) run: RunOpts,
}

#[derive(Args, Debug)]
pub(crate) struct ValidateArgs {
    /// A pipeline (pipelines/*.toml) or config file.
    pub(crate) file: PathBuf,
}
