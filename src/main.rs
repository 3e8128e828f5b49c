//! The `dtm-retarget` command line.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{anyhow, Context, Result};
use clap::{Args, Parser, Subcommand};
use dtm_retarget::config::{Config, ConfigError, ConfigLoader};
use dtm_retarget::pipeline::preview::{Preview, PreviewEvent};
use dtm_retarget::pipeline::{self, BuildError, ConfigWatcher, Controls, PipelineSpec, Reload};
use dtm_retarget::runtime::{RunReport, StopToken};

/// Image-based motion retargeting with the Delaunay Triangles Model (Lee & Jung).
#[derive(Parser, Debug)]
#[command(name = "dtm-retarget", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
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
struct ConfigArgs {
    /// A config file layered over the defaults (repeatable; later wins).
    #[arg(long = "config", value_name = "FILE")]
    configs: Vec<PathBuf>,
    /// Override one value: section.key=value (repeatable; applied last).
    #[arg(long = "set", value_name = "K=V")]
    sets: Vec<String>,
    /// Follow the person nearest to this point of the input frame (pixels; sets
    /// silhouette.performer_at).
    #[arg(long = "performer-at", value_name = "X,Y", value_parser = parse_point)]
    performer_at: Option<[f64; 2]>,
}

fn parse_point(s: &str) -> Result<[f64; 2], String> {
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
struct WatchArg {
    /// Apply edits of the --config files to the running stages.
    #[arg(long)]
    watch_config: bool,
}

#[derive(Args, Debug, Clone, Default)]
struct RunOpts {
    /// Print a per-stage table at the end.
    #[arg(long)]
    stats: bool,
    /// Write the run's figures as JSON.
    #[arg(long, value_name = "FILE")]
    stats_json: Option<PathBuf>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Args, Debug)]
struct AnalyzeArgs {
    /// The performer: a video file or an image pattern (dir/%05d.png, 0-based).
    #[arg(long, value_name = "VIDEO|PATTERN")]
    performer: String,
    /// Write one 8-bit PNG mask per input frame (255 = performer): a pattern such as masks/%05d.png.
    #[arg(long, value_name = "PATTERN")]
    performer_masks: Option<String>,
    /// Write the input with the silhouette and the DTM drawn on it (a video file or a PNG pattern).
    #[arg(long, value_name = "VIDEO|PATTERN")]
    overlay: Option<String>,
    /// Write the DTM of every frame as JSON lines.
    #[arg(long, value_name = "FILE.jsonl")]
    dtm_log: Option<String>,
    #[command(flatten)]
    config: ConfigArgs,
    #[command(flatten)]
    run: RunOpts,
}

#[derive(Args, Debug)]
struct TranscodeArgs {
    /// The performer: a video file or an image pattern (dir/%05d.png, 0-based).
    #[arg(long, value_name = "VIDEO|PATTERN")]
    performer: String,
    /// The subject still (PNG or JPEG); its alpha is the silhouette unless --subject-mask is given.
    #[arg(long, value_name = "IMAGE")]
    subject: PathBuf,
    /// The animated subject: a video file (.mp4, .mov, .mkv) or a PNG pattern.
    #[arg(long, value_name = "VIDEO|PATTERN")]
    output: String,
    /// A mask beside a plain subject image (white = subject).
    #[arg(long, value_name = "IMAGE")]
    subject_mask: Option<PathBuf>,
    /// A background plate to show the subject over.
    #[arg(long, value_name = "IMAGE")]
    background: Option<PathBuf>,
    /// Write the subject's warped matte per output frame (8-bit PNG pattern, 255 = subject).
    #[arg(long, value_name = "PATTERN")]
    subject_masks: Option<String>,
    /// Write the performer's silhouette per input frame (8-bit PNG pattern, 255 = performer).
    #[arg(long, value_name = "PATTERN")]
    performer_masks: Option<String>,
    /// Write the performer with the silhouette and the DTM drawn on it.
    #[arg(long, value_name = "VIDEO|PATTERN")]
    overlay: Option<String>,
    /// Write the DTM of every frame as JSON lines (with the subject's vertices).
    #[arg(long, value_name = "FILE.jsonl")]
    dtm_log: Option<String>,
    /// Write performer | DTM | result side by side.
    #[arg(long, value_name = "VIDEO|PATTERN")]
    side_by_side: Option<String>,
    /// Leave the performer's audio out of a video output (by default it is copied).
    #[arg(long)]
    no_audio: bool,
    #[command(flatten)]
    config: ConfigArgs,
    #[command(flatten)]
    run: RunOpts,
}

#[derive(Args, Debug)]
struct LiveArgs {
    /// A V4L2 camera (/dev/videoN), or a video file standing in for one.
    #[arg(long, value_name = "DEVICE|FILE")]
    device: String,
    /// The subject still (PNG or JPEG); its alpha is the silhouette unless --subject-mask is given.
    #[arg(long, value_name = "IMAGE")]
    subject: PathBuf,
    /// A mask beside a plain subject image (white = subject).
    #[arg(long, value_name = "IMAGE")]
    subject_mask: Option<PathBuf>,
    /// A background plate to show the subject over.
    #[arg(long, value_name = "IMAGE")]
    background: Option<PathBuf>,
    /// Show a preview window (keys: V view, B re-learn background, R re-capture reference, Q quit).
    #[arg(long)]
    window: bool,
    /// Send the animated subject to a v4l2loopback device (see README).
    #[arg(long, value_name = "DEVICE")]
    virtual_camera: Option<String>,
    /// Record the animated subject to a video file or PNG pattern as well.
    #[arg(long, value_name = "VIDEO|PATTERN")]
    output: Option<String>,
    /// A file standing in for a camera is paced at its own frame rate.
    #[arg(long)]
    realtime: bool,
    /// A file standing in for a camera repeats until stopped.
    #[arg(long = "loop")]
    looped: bool,
    /// Apply edits of the --config files to the running stages.
    #[arg(long)]
    watch_config: bool,
    #[command(flatten)]
    config: ConfigArgs,
    #[command(flatten)]
    run: RunOpts,
}

#[derive(Args, Debug)]
struct DemoArgs {
    /// Where to write the demo's inputs and outputs.
    #[arg(long, value_name = "DIR", default_value = "demo-output")]
    output_dir: PathBuf,
    #[command(flatten)]
    config: ConfigArgs,
    #[command(flatten)]
    run: RunOpts,
}

#[derive(Args, Debug)]
struct RunArgs {
    /// The pipeline description.
    pipeline: PathBuf,
    #[command(flatten)]
    watch: WatchArg,
    #[command(flatten)]
    config: ConfigArgs,
    #[command(flatten)]
    run: RunOpts,
}

#[derive(Args, Debug)]
struct ValidateArgs {
    /// A pipeline (pipelines/*.toml) or config file.
    file: PathBuf,
}

/// Failures, by exit code.
enum Failure {
    /// Bad usage, bad config, or unusable input found before processing: exit 2.
    Usage(anyhow::Error),
    /// Failure while running: exit 1.
    Runtime(anyhow::Error),
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure::Usage(e.into())
    }
}

fn print_error(e: &anyhow::Error) {
    let mut msg = e.to_string();
    for cause in e.chain().skip(1) {
        msg.push_str(": ");
        msg.push_str(&cause.to_string());
    }
    eprintln!("error: {msg}");
}

/// Shows the library's warnings as `warning: …` lines on stderr, above the progress
/// bar while there is one.
struct Warnings;

/// The progress bar while a run shows one.
static BAR: std::sync::Mutex<Option<indicatif::ProgressBar>> = std::sync::Mutex::new(None);

impl log::Log for Warnings {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::Level::Warn && m.target().starts_with("dtm_retarget")
    }
    fn log(&self, r: &log::Record) {
        if !self.enabled(r.metadata()) {
            return;
        }
        let line = format!("warning: {}", r.args());
        let bar = BAR.lock().ok().and_then(|b| b.clone());
        match bar {
            Some(b) => b.println(line),
            None => eprintln!("{line}"),
        }
    }
    fn flush(&self) {}
}

static WARNINGS: Warnings = Warnings;

fn main() -> ExitCode {
    if log::set_logger(&WARNINGS).is_ok() {
        log::set_max_level(log::LevelFilter::Warn);
    }
    // Panics inside pipeline threads are caught and reported as errors naming the
    // stage; anything else is a bug, reported in one line.
    std::panic::set_hook(Box::new(|info| {
        let t = std::thread::current();
        let name = t.name().unwrap_or("");
        if !(name.starts_with("src-") || name.starts_with("stage-") || name.starts_with("sink-")) {
            eprintln!("error: internal error (please report): {info}");
        }
    }));
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let r = match cli.command {
        Command::Analyze(a) => analyze(a),
        Command::Transcode(a) => transcode(a),
        Command::Demo(a) => demo(a),
        Command::Live(a) => live(a),
        Command::Devices => devices(),
        Command::Run(a) => run_file(a),
        Command::Validate(a) => validate(a),
        Command::Config(a) => print_config(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Usage(e)) => {
            print_error(&e);
            ExitCode::from(2)
        }
        Err(Failure::Runtime(e)) => {
            print_error(&e);
            ExitCode::from(1)
        }
    }
}

fn load_config(args: &ConfigArgs, pipeline_overrides: Option<&toml::Table>) -> Result<Config> {
    Ok(config_layers(args, pipeline_overrides)?)
}

fn config_layers(
    args: &ConfigArgs,
    pipeline_overrides: Option<&toml::Table>,
) -> Result<Config, ConfigError> {
    let mut l = ConfigLoader::new();
    if let Some(t) = pipeline_overrides {
        l.add_table(t.clone(), "pipeline [config]");
    }
    for f in &args.configs {
        l.add_file(f)?;
    }
    for s in &args.sets {
        l.add_set(s)?;
    }
    if let Some([x, y]) = args.performer_at {
        l.add_set(&format!("silhouette.performer_at=[{x:?}, {y:?}]"))?;
    }
    l.build()
}

fn print_config(a: ConfigArgs) -> Result<(), Failure> {
    let cfg = load_config(&a, None)?;
    print!(
        "{}",
        toml::to_string_pretty(&cfg).context("cannot print the configuration")?
    );
    Ok(())
}

fn validate(a: ValidateArgs) -> Result<(), Failure> {
    let text = std::fs::read_to_string(&a.file)
        .with_context(|| format!("cannot read {}", a.file.display()))?;
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        anyhow!("{} is not valid TOML: {}", a.file.display(), e.message())
    })?;
    if table.contains_key("source") || table.contains_key("sinks") || table.contains_key("stages") {
        let spec =
            PipelineSpec::from_toml(&text).map_err(|m| anyhow!("{}: {m}", a.file.display()))?;
        let mut problems = spec.check();
        match config_layers(&ConfigArgs::default(), Some(&spec.config)) {
            Err(ConfigError::Invalid(v)) => problems.extend(v),
            Err(e) => return Err(e.into()),
            Ok(_) => {}
        }
        if !problems.is_empty() {
            return Err(BuildError::Invalid(problems).into());
        }
        println!("{}: a valid pipeline", a.file.display());
    } else {
        let mut l = ConfigLoader::new();
        l.add_str(&text, &a.file.display().to_string())?;
        l.build()?;
        println!("{}: a valid configuration", a.file.display());
    }
    Ok(())
}

fn run_file(a: RunArgs) -> Result<(), Failure> {
    let text = std::fs::read_to_string(&a.pipeline)
        .with_context(|| format!("cannot read {}", a.pipeline.display()))?;
    // `--set source.…`, `--set subject.…` and `--set name=…` address the pipeline; other
    // keys the config.
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        anyhow!(
            "{} is not valid TOML: {}",
            a.pipeline.display(),
            e.message()
        )
    })?;
    let mut config_sets = Vec::new();
    for s in &a.config.sets {
        let key = s.split('=').next().unwrap_or("");
        if key.starts_with("source.") || key.starts_with("subject.") || key == "name" {
            let t = dtm_retarget::config::parse_assignment(s)?;
            merge(&mut table, t);
        } else {
            config_sets.push(s.clone());
        }
    }
    let spec: PipelineSpec = table.try_into().map_err(|e: toml::de::Error| {
        anyhow!("{}: {}", a.pipeline.display(), e.message().trim())
    })?;
    let cfg = load_config(
        &ConfigArgs {
            configs: a.config.configs.clone(),
            sets: config_sets.clone(),
            performer_at: a.config.performer_at,
        },
        Some(&spec.config),
    )?;
    let watcher = a.watch.watch_config.then(|| {
        ConfigWatcher::new(
            Some(spec.config.clone()),
            &a.config.configs,
            &config_sets,
            cfg.clone(),
        )
    });
    execute_with(&spec, &cfg, &a.run, watcher)
}

fn merge(dst: &mut toml::Table, src: toml::Table) {
    for (k, v) in src {
        match (dst.get_mut(&k), v) {
            (Some(toml::Value::Table(d)), toml::Value::Table(s)) => merge(d, s),
            (_, v) => {
                dst.insert(k, v);
            }
        }
    }
}

fn analyze(a: AnalyzeArgs) -> Result<(), Failure> {
    let cfg = load_config(&a.config, None)?;
    let spec = pipeline::analyze_spec(
        &a.performer,
        a.performer_masks.as_deref(),
        a.overlay.as_deref(),
        a.dtm_log.as_deref(),
    );
    execute(&spec, &cfg, &a.run)
}

fn transcode(a: TranscodeArgs) -> Result<(), Failure> {
    let cfg = load_config(&a.config, None)?;
    let subject = pipeline::SubjectSpec {
        image: a.subject.to_string_lossy().into_owned(),
        mask: a.subject_mask.map(|p| p.to_string_lossy().into_owned()),
        background: a.background.map(|p| p.to_string_lossy().into_owned()),
    };
    let outs = pipeline::TranscodeOutputs {
        output: a.output,
        subject_masks: a.subject_masks,
        performer_masks: a.performer_masks,
        overlay: a.overlay,
        dtm_log: a.dtm_log,
        side_by_side: a.side_by_side,
    };
    let spec = pipeline::transcode_spec(&a.performer, subject, &outs);
    execute(&spec, &cfg, &a.run)?;
    let video_out = !outs.output.to_ascii_lowercase().ends_with(".png");
    if !a.no_audio && video_out && !dtm_retarget::media::Pattern::looks_like(&a.performer) {
        copy_audio(Path::new(&a.performer), Path::new(&outs.output));
    }
    Ok(())
}

/// An error and its causes in one line.
fn error_chain(e: &dyn std::error::Error) -> String {
    let mut msg = e.to_string();
    let mut src = e.source();
    while let Some(c) = src {
        msg.push_str(": ");
        msg.push_str(&c.to_string());
        src = c.source();
    }
    msg
}

/// The performer's audio into the finished output (README: Audio); a failure leaves
/// the video-only output and a warning.
fn copy_audio(performer: &Path, output: &Path) {
    use dtm_retarget::media::{add_audio, AudioOutcome};
    match add_audio(performer, output) {
        Ok(AudioOutcome::NoAudio | AudioOutcome::Copied(_) | AudioOutcome::Encoded(_)) => {}
        Err(e) => log::warn!(
            "{}: its audio could not be copied ({}); {} has the video only",
            performer.display(),
            error_chain(&e),
            output.display()
        ),
        Ok(AudioOutcome::Unsupported(codec)) => log::warn!(
            "{}: its audio ({codec}) cannot be stored in {}, nor as AAC; the output has no audio (use .mkv, or --no-audio to silence this)",
            performer.display(),
            output.display()
        ),
    }
}

fn demo(a: DemoArgs) -> Result<(), Failure> {
    let cfg = load_config(&a.config, None)?;
    let dir = &a.output_dir;
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the output directory {}", dir.display()))?;
    let clip = dir.join("performer.mkv");
    let still = dir.join("subject.png");
    if !a.run.quiet {
        eprintln!(
            "rendering the built-in performer clip to {} and the subject still to {}",
            clip.display(),
            still.display()
        );
    }
    render_demo_inputs(&clip, &still).map_err(Failure::Runtime)?;
    let path = |name: &str| dir.join(name).to_string_lossy().into_owned();
    let outs = pipeline::TranscodeOutputs {
        output: path("result.mp4"),
        subject_masks: None,
        performer_masks: Some(path("performer-masks/%05d.png")),
        overlay: Some(path("overlay.mp4")),
        dtm_log: Some(path("dtm.jsonl")),
        side_by_side: Some(path("side-by-side.mp4")),
    };
    let subject = pipeline::SubjectSpec {
        image: path("subject.png"),
        mask: None,
        background: None,
    };
    let spec = pipeline::transcode_spec(&clip.to_string_lossy(), subject, &outs);
    execute(&spec, &cfg, &a.run)?;
    if !a.run.quiet {
        eprintln!(
            "wrote {}: result.mp4, side-by-side.mp4, overlay.mp4, dtm.jsonl, performer-masks/",
            dir.display()
        );
    }
    Ok(())
}

fn render_demo_inputs(path: &Path, still_path: &Path) -> Result<()> {
    use dtm_retarget::scene::{place_standing, subject_still, FigureSpec, Scene, SceneConfig};
    let spec = FigureSpec::subject();
    let pose = place_standing(&spec, 480, 540, 0.8);
    subject_still(&spec, &pose, 480, 540, 11)
        .save(still_path)
        .with_context(|| format!("cannot write {}", still_path.display()))?;
    let scene = Scene::new(SceneConfig::demo());
    pipeline::evaluate::render_clip(&scene, &path.to_string_lossy(), None)
        .map_err(|e| anyhow!(e))?;
    Ok(())
}

fn live(a: LiveArgs) -> Result<(), Failure> {
    if !a.window && a.virtual_camera.is_none() && a.output.is_none() {
        return Err(Failure::Usage(anyhow!(
            "live needs somewhere to show the result: give --window, --virtual-camera DEVICE and/or --output PATH"
        )));
    }
    let cfg = load_config(&a.config, None)?;
    let subject = pipeline::SubjectSpec {
        image: a.subject.to_string_lossy().into_owned(),
        mask: a.subject_mask.map(|p| p.to_string_lossy().into_owned()),
        background: a.background.map(|p| p.to_string_lossy().into_owned()),
    };
    let spec = pipeline::live_spec(
        &a.device,
        a.realtime,
        a.looped,
        subject,
        &pipeline::LiveOutputs {
            window: a.window,
            virtual_camera: a.virtual_camera,
            output: a.output,
        },
    );
    let watcher = a
        .watch_config
        .then(|| ConfigWatcher::new(None, &a.config.configs, &a.config.sets, cfg.clone()));
    execute_with(&spec, &cfg, &a.run, watcher)
}

fn devices() -> Result<(), Failure> {
    let list = dtm_retarget::camera::v4l2::list_devices();
    if list.is_empty() {
        println!("no V4L2 devices found (/dev/video* is empty or unreadable)");
        return Ok(());
    }
    for d in list {
        let mut roles = Vec::new();
        if d.capture {
            roles.push("capture");
        }
        if d.output {
            roles.push("output (virtual camera)");
        }
        println!(
            "{}  {:?} ({})  {}",
            d.path.display(),
            d.name,
            d.driver,
            if roles.is_empty() {
                "neither capture nor output".to_string()
            } else {
                roles.join(", ")
            }
        );
        for f in &d.formats {
            let sizes: Vec<String> = f
                .sizes
                .iter()
                .map(|s| {
                    let fps: Vec<String> = s.fps.iter().map(|r| format!("{r:.0}")).collect();
                    if fps.is_empty() {
                        format!("{}×{}", s.width, s.height)
                    } else {
                        format!("{}×{} @ {} fps", s.width, s.height, fps.join("/"))
                    }
                })
                .collect();
            println!(
                "    {:<4}  {}: {}",
                f.fourcc,
                f.description,
                sizes.join("; ")
            );
        }
    }
    Ok(())
}

fn execute(spec: &PipelineSpec, cfg: &Config, opts: &RunOpts) -> Result<(), Failure> {
    execute_with(spec, cfg, opts, None)
}

/// Handles SIGUSR1 (re-learn the background), SIGUSR2 (re-capture the reference) and
/// SIGHUP (re-read the config files) for headless live runs.
fn control_signals(
    controls: std::sync::Arc<Controls>,
    reload: std::sync::Arc<std::sync::atomic::AtomicBool>,
) -> Option<signal_hook::iterator::Handle> {
    use signal_hook::consts::{SIGHUP, SIGUSR1, SIGUSR2};
    let mut signals = signal_hook::iterator::Signals::new([SIGUSR1, SIGUSR2, SIGHUP]).ok()?;
    let handle = signals.handle();
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            for s in signals.forever() {
                match s {
                    SIGUSR1 => {
                        eprintln!("control: re-learning the background");
                        controls.relearn_background();
                    }
                    SIGUSR2 => {
                        eprintln!("control: re-capturing the reference pose");
                        controls.recapture_reference();
                    }
                    _ => reload.store(true, std::sync::atomic::Ordering::SeqCst),
                }
            }
        })
        .ok()?;
    Some(handle)
}

fn report_reload(r: Reload, controls: &Controls, current: &Config) {
    match r {
        Reload::Applied { changed, restart } => {
            if !changed.is_empty() {
                controls.publish(current.clone());
                eprintln!("config: applied {}", changed.join(", "));
            }
            for k in restart {
                log::warn!("config: {k} is read when a run starts; restart to apply it");
            }
        }
        Reload::Rejected(e) => {
            let msg = error_chain(&e);
            log::warn!("config edit rejected, the previous values stay in force: {msg}");
        }
    }
}

fn execute_with(
    spec: &PipelineSpec,
    cfg: &Config,
    opts: &RunOpts,
    mut watcher: Option<ConfigWatcher>,
) -> Result<(), Failure> {
    if let Some(dir) = opts.stats_json.as_deref().and_then(Path::parent) {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("--stats-json: cannot create {}", dir.display()))?;
        }
    }
    let stats = opts
        .stats_json
        .iter()
        .map(|p| dtm_retarget::media::Endpoint::new("--stats-json", p.to_string_lossy()));
    let build = pipeline::BuildOptions {
        extra_outputs: stats.collect(),
        ..Default::default()
    };
    let (p, info) = pipeline::build_with(spec, cfg, build)?;
    let mut preview = match &info.preview {
        Some(slot) => {
            let (w, h) = info.output_size.unwrap_or((640, 480));
            Some(
                Preview::open(
                    &format!("dtm-retarget — {}", spec.source.name()),
                    w,
                    h,
                    slot.clone(),
                    info.controls.clone(),
                )
                .map_err(|e| Failure::Usage(e.into()))?,
            )
        }
        None => None,
    };
    let reload = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let signals = spec
        .source
        .is_live()
        .then(|| control_signals(info.controls.clone(), reload.clone()))
        .flatten();
    let watch_every = Duration::from_millis(cfg.live.watch_interval_ms);
    let mut last_watch = std::time::Instant::now();
    let stop = StopToken::new();
    {
        let stop = stop.clone();
        // A second handler cannot be installed (tests call several commands); ignore that.
        let _ = ctrlc::set_handler(move || stop.stop());
    }
    let bar = (!opts.quiet && std::io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(0);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} {pos}/{len} frames, {fps} fps, {elapsed} elapsed, ETA {eta} {wide_bar}",
            )
            .map(|s| {
                s.with_key(
                    "fps",
                    |st: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                        let _ = write!(w, "{:.0}", st.per_sec());
                    },
                )
            })
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b.enable_steady_tick(Duration::from_millis(200));
        if let Ok(mut g) = BAR.lock() {
            *g = Some(b.clone());
        }
        b
    });
    let controls = info.controls.clone();
    let (report, err) = p.run_report(&stop, |pr| {
        if let Some(b) = &bar {
            b.set_length(pr.total());
            b.set_position(pr.done());
        }
        if let Some(w) = preview.as_mut() {
            if w.tick() == PreviewEvent::Quit {
                stop.stop();
            }
        }
        if let Some(w) = watcher.as_mut() {
            let forced = reload.swap(false, std::sync::atomic::Ordering::SeqCst);
            if forced || last_watch.elapsed() >= watch_every {
                last_watch = std::time::Instant::now();
                let r = if forced { w.reload() } else { w.poll() };
                if let Some(r) = r {
                    report_reload(r, &controls, w.current());
                }
            }
        }
    });
    if let Some(h) = signals {
        h.close();
    }
    drop(preview);
    if let Some(b) = &bar {
        if let Ok(mut g) = BAR.lock() {
            *g = None;
        }
        b.finish_and_clear();
    }
    let dtm = spec
        .stages
        .iter()
        .any(|s| s.kind == pipeline::StageKind::Dtm)
        .then(|| info.track.snapshot());
    write_stats(&report, dtm, opts).map_err(Failure::Runtime)?;
    let skipped = info.skipped.load(std::sync::atomic::Ordering::Relaxed);
    if skipped > 0 {
        eprintln!(
            "warning: {}: skipped {skipped} undecodable packet(s) or frame(s); decoded {} frame(s)",
            spec.source.name(),
            report.frames
        );
    }
    let (resized, first) = *info.resized.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((at, (w, h))) = first {
        eprintln!(
            "warning: {}: the frame size changed to {w}×{h} at frame {at}; {resized} frame(s) scaled to the first size {}×{}",
            spec.source.name(),
            info.stream.width,
            info.stream.height
        );
    }
    if err.is_none() && !opts.quiet {
        eprintln!("{}", summary(spec, &info, &report));
    }
    if stop.is_stopped() && !opts.quiet {
        eprintln!(
            "interrupted: stopped after {} frames; outputs finalised",
            report.frames
        );
    }
    match err {
        Some(e) => Err(Failure::Runtime(e.into())),
        None => Ok(()),
    }
}

/// The end-of-run line: how much of the clip had a performer, and what was written.
fn summary(spec: &PipelineSpec, info: &pipeline::BuildInfo, report: &RunReport) -> String {
    use std::sync::atomic::Ordering::Relaxed;
    let mut parts = Vec::new();
    if spec
        .stages
        .iter()
        .any(|s| s.kind == pipeline::StageKind::Dtm)
    {
        let t = &info.track;
        let (tracking, searching, lost) = (
            t.tracking.load(Relaxed),
            t.searching.load(Relaxed),
            t.lost.load(Relaxed),
        );
        let why: Vec<String> = [
            (&t.missed_too_small, "too small"),
            (&t.missed_out_of_view, "out of view"),
            (&t.missed_others_only, "only others in view"),
        ]
        .into_iter()
        .map(|(n, what)| (n.load(Relaxed), what))
        .filter(|&(n, _)| n > 0)
        .map(|(n, what)| format!("{what} {n}"))
        .collect();
        let why = if why.is_empty() {
            String::new()
        } else {
            format!("; no performer: {}", why.join(", "))
        };
        parts.push(format!(
            "tracked {tracking} of {} frames (searching {searching}, lost {lost}{why})",
            tracking + searching + lost
        ));
    }
    let rate = info.stream.frame_rate;
    let fps = if rate.num > 0 && rate.den > 0 {
        f64::from(rate.num) / f64::from(rate.den)
    } else {
        0.0
    };
    for s in spec
        .sinks
        .iter()
        .filter(|s| s.target == pipeline::SinkTarget::File)
    {
        let seconds = if fps > 0.0 {
            format!(", {:.1} s", report.frames as f64 / fps)
        } else {
            String::new()
        };
        parts.push(format!(
            "wrote {} ({} frames{seconds})",
            s.path, report.frames
        ));
    }
    if parts.is_empty() {
        format!("done: {} frames", report.frames)
    } else {
        parts.join("; ")
    }
}

/// `--stats-json`: the runtime's report, with the DTM stage's totals as `"dtm"`.
#[derive(serde::Serialize)]
struct StatsJson<'a> {
    #[serde(flatten)]
    report: &'a RunReport,
    #[serde(skip_serializing_if = "Option::is_none")]
    dtm: Option<pipeline::TrackSummary>,
}

fn write_stats(
    report: &RunReport,
    dtm: Option<pipeline::TrackSummary>,
    opts: &RunOpts,
) -> Result<()> {
    if opts.stats {
        eprint!("{}", report.table());
        if let Some(d) = &dtm {
            eprint!("{}", d.line());
        }
    }
    if let Some(p) = &opts.stats_json {
        let text = serde_json::to_string_pretty(&StatsJson { report, dtm })?;
        std::fs::write(p, text).with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(())
}
