//! Running a built pipeline: signals, controls, the progress bar, the summary line
//! and `--stats` / `--stats-json`.

use std::io::IsTerminal;
use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result};
use dtm_retarget::config::Config;
use dtm_retarget::pipeline::preview::{Preview, PreviewEvent};
use dtm_retarget::pipeline::{self, ConfigWatcher, Controls, PipelineSpec, Reload};
use dtm_retarget::runtime::{RunReport, StopToken};

use super::args::*;
use super::error::*;
use super::warnings::*;

pub(crate) fn execute(spec: &PipelineSpec, cfg: &Config, opts: &RunOpts) -> Result<(), Failure> {
    execute_with(spec, cfg, opts, None)
}

/// Handles SIGUSR1 (re-learn the background), SIGUSR2 (re-capture the reference) and
/// SIGHUP (re-read the config files) for headless live runs.
pub(crate) fn control_signals(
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

pub(crate) fn report_reload(r: Reload, controls: &Controls, current: &Config) {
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

pub(crate) fn execute_with(
    spec: &PipelineSpec,
    cfg: &Config,
    opts: &RunOpts,
    mut watcher: Option<ConfigWatcher>,
) -> Result<(), Failure> {
    let (p, info) = build(spec, cfg, opts)?;
    let mut preview = open_preview(spec, &info)?;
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
    let bar = (!opts.quiet && std::io::stderr().is_terminal()).then(progress_bar);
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
    report_end(spec, &info, &report, opts, err.is_none(), stop.is_stopped());
    match err {
        Some(e) => Err(Failure::Runtime(e.into())),
        None => Ok(()),
    }
}

/// The pipeline of `spec`, with `--stats-json` checked among its outputs (its folder
/// created first).
fn build(
    spec: &PipelineSpec,
    cfg: &Config,
    opts: &RunOpts,
) -> Result<
    (
        dtm_retarget::runtime::Pipeline<pipeline::Frame>,
        pipeline::BuildInfo,
    ),
    Failure,
> {
    if let Some(dir) = opts.stats_json.as_deref().and_then(Path::parent) {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("--stats-json: cannot create {}", dir.display()))
                .map_err(Failure::usage)?;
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
    Ok(pipeline::build_with(spec, cfg, build)?)
}

/// The preview window, when the pipeline has a window sink.
fn open_preview(
    spec: &PipelineSpec,
    info: &pipeline::BuildInfo,
) -> Result<Option<Preview>, Failure> {
    let Some(slot) = &info.preview else {
        return Ok(None);
    };
    let (w, h) = info.output_size.unwrap_or((640, 480));
    let title = format!("dtm-retarget — {}", spec.source.name());
    Preview::open(&title, w, h, slot.clone(), info.controls.clone())
        .map(Some)
        .map_err(Failure::usage)
}

/// The progress bar (frames, integer fps, elapsed time, ETA), registered so that
/// warnings print above it.
fn progress_bar() -> indicatif::ProgressBar {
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
}

/// The lines after a run: skipped packets, a frame size that changed, the summary
/// line (when the run succeeded), an interruption.
fn report_end(
    spec: &PipelineSpec,
    info: &pipeline::BuildInfo,
    report: &RunReport,
    opts: &RunOpts,
    succeeded: bool,
    interrupted: bool,
) {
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
    if succeeded && !opts.quiet {
        eprintln!("{}", summary(spec, info, report));
    }
    if interrupted && !opts.quiet {
        eprintln!(
            "interrupted: stopped after {} frames; outputs finalised",
            report.frames
        );
    }
}

/// The end-of-run line: how much of the clip had a performer, and what was written.
pub(crate) fn summary(
    spec: &PipelineSpec,
    info: &pipeline::BuildInfo,
    report: &RunReport,
) -> String {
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
pub(crate) struct StatsJson<'a> {
    #[serde(flatten)]
    pub(crate) report: &'a RunReport,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) dtm: Option<pipeline::TrackSummary>,
}

pub(crate) fn write_stats(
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
