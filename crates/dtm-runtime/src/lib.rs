//! A generic streaming runtime: a source, stages and sinks, each on its own thread,
//! joined by bounded links; per-stage metrics; end of stream; first-error shutdown.
//! It knows nothing of video: items are any `T: Item`.
//!
//! End of stream is the closing of a link (every sender dropped): each stage flushes
//! and closes its own output in turn, so every sink finalises. The first error stops
//! the source, lets everything downstream of the failing stage flush what it already
//! has (so files stay playable), and is returned naming its stage.
//!
//! ```
//! use dtm_runtime::*;
//! #[derive(Clone)]
//! struct N(u64, std::time::Instant);
//! impl Item for N {
//!     fn seq(&self) -> u64 { self.0 }
//!     fn entered(&self) -> std::time::Instant { self.1 }
//! }
//! struct Count(u64);
//! impl Source<N> for Count {
//!     fn next(&mut self) -> Result<Option<N>, BoxError> {
//!         self.0 += 1;
//!         Ok((self.0 <= 5).then(|| N(self.0 - 1, std::time::Instant::now())))
//!     }
//! }
//! struct Collect(std::sync::Arc<std::sync::Mutex<Vec<u64>>>);
//! impl Sink<N> for Collect {
//!     fn consume(&mut self, item: &N) -> Result<(), BoxError> { self.0.lock().unwrap().push(item.0); Ok(()) }
//! }
//! let got = std::sync::Arc::new(std::sync::Mutex::new(vec![]));
//! let mut p = Pipeline::new("count", Box::new(Count(0)));
//! p.sink("collect", Box::new(Collect(got.clone())), LinkSpec::default());
//! let report = p.run(&StopToken::new()).unwrap();
//! assert_eq!(*got.lock().unwrap(), vec![0, 1, 2, 3, 4]);
//! assert_eq!(report.frames, 5);
//! ```

mod cpu;
mod link;
mod metrics;

use std::any::Any;
use std::collections::HashMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

pub use link::{link, Disconnected, LinkReceiver, LinkSender, LinkStats};
pub use metrics::{Latency, RunReport, StageStats, Summary};

use cpu::thread_cpu_ms;
use dtm_core::config::{Checker, Validate};

/// The error type stages return; the runtime wraps it with the stage's name.
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// What the runtime needs to know of an item.
pub trait Item: Send + 'static {
    /// Sequence number (frame index).
    fn seq(&self) -> u64;
    /// When the item entered the pipeline.
    fn entered(&self) -> Instant;
}

/// Produces items. `Ok(None)` ends the stream.
pub trait Source<T>: Send {
    /// The next item.
    fn next(&mut self) -> Result<Option<T>, BoxError>;
    /// How many items to expect, when known (for progress display).
    fn len_hint(&self) -> Option<u64> {
        None
    }
    /// Time the last `next` spent waiting for its input (a paced or live source),
    /// which is not counted as processing time.
    fn waited(&self) -> Duration {
        Duration::ZERO
    }
}

/// Where a stage puts its results.
pub struct Output<'a, T> {
    links: &'a [LinkSender<T>],
    emitted: u64,
    gone: bool,
    /// Time spent waiting for room downstream (not counted as processing time).
    blocked: Duration,
}

impl<'a, T> Output<'a, T> {
    fn new(links: &'a [LinkSender<T>]) -> Self {
        Self {
            links,
            emitted: 0,
            gone: false,
            blocked: Duration::ZERO,
        }
    }
}

impl<T: Clone> Output<'_, T> {
    /// Emits one item to every downstream link.
    pub fn push(&mut self, item: T) {
        let n = self.links.len();
        if n == 0 {
            return;
        }
        let t0 = Instant::now();
        for l in &self.links[..n - 1] {
            if l.send(item.clone()).is_err() {
                self.gone = true;
            }
        }
        if self.links[n - 1].send(item).is_err() {
            self.gone = true;
        }
        self.blocked += t0.elapsed();
        self.emitted += 1;
    }
}

/// Transforms items: zero, one or more out per item in.
pub trait Stage<T>: Send {
    /// Processes one item.
    fn process(&mut self, item: T, out: &mut Output<'_, T>) -> Result<(), BoxError>;
    /// Called once at end of stream, before the output closes.
    fn flush(&mut self, _out: &mut Output<'_, T>) -> Result<(), BoxError> {
        Ok(())
    }
}

/// Consumes items.
pub trait Sink<T>: Send {
    /// Consumes one item.
    fn consume(&mut self, item: &T) -> Result<(), BoxError>;
    /// Called once at end of stream: finalise outputs.
    fn finish(&mut self) -> Result<(), BoxError> {
        Ok(())
    }
    /// Called once instead of [`finish`](Self::finish) when the run failed: finalise
    /// outputs so they stay usable, without replacing earlier good ones.
    fn abandon(&mut self) -> Result<(), BoxError> {
        self.finish()
    }
}

/// A link's capacity and policy.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    /// Capacity in items.
    pub capacity_frames: usize,
    /// Policy when full.
    pub policy: LinkPolicy,
}

impl Default for LinkSpec {
    fn default() -> Self {
        let d = LinksConfig::default();
        Self {
            capacity_frames: d.capacity_frames,
            policy: d.policy,
        }
    }
}

/// What a link does when it is full.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LinkPolicy {
    /// Backpressure: the sender waits; no item is ever lost.
    #[default]
    Block,
    /// The oldest queued item is discarded (and counted) to make room.
    DropOldest,
}

dtm_core::param_choices!(LinkPolicy { Block => "block", DropOldest => "drop_oldest" });

dtm_core::params! {
    /// Links between stages.
    pub struct LinksConfig {
        /// Capacity of each link between stages.
        capacity_frames: usize = 4; "frames"; (range 1, MAX_LINK_CAPACITY_FRAMES);
        /// When a link is full: "block" (backpressure, nothing lost) or "drop_oldest"
        /// (discard the oldest queued frame, counted).
        policy: LinkPolicy = LinkPolicy::Block; ""; (choice);
    }
}

impl LinksConfig {
    /// As a [`LinkSpec`].
    pub fn spec(&self) -> LinkSpec {
        LinkSpec {
            capacity_frames: self.capacity_frames,
            policy: self.policy,
        }
    }
}

/// The name prefixes of the threads a pipeline spawns for its source, stages and sinks.
const SOURCE_THREAD: &str = "src-";
const STAGE_THREAD: &str = "stage-";
const SINK_THREAD: &str = "sink-";

/// Whether a thread named `name` was spawned by a pipeline: its panics are caught and
/// reported as its stage's error (a panic hook may stay quiet about them).
pub fn is_pipeline_thread(name: &str) -> bool {
    [SOURCE_THREAD, STAGE_THREAD, SINK_THREAD]
        .iter()
        .any(|p| name.starts_with(p))
}

/// The largest capacity a link may have, in items.
pub const MAX_LINK_CAPACITY_FRAMES: usize = 1024;

impl Validate for LinkSpec {
    fn validate(&self, section: &str, c: &mut Checker) {
        c.range(
            &format!("{section}.capacity_frames"),
            self.capacity_frames,
            1,
            MAX_LINK_CAPACITY_FRAMES,
        );
    }
}

/// Asks a running pipeline to stop: the source ends the stream, everything drains and
/// every output is finalised. Cheap to clone; safe to trigger from a signal handler.
#[derive(Clone, Debug, Default)]
pub struct StopToken(Arc<AtomicBool>);

impl StopToken {
    /// A token that has not been triggered.
    pub fn new() -> Self {
        Self::default()
    }
    /// Requests the stop.
    pub fn stop(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
    /// Whether a stop was requested.
    pub fn is_stopped(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}

/// Errors of a pipeline run.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// A stage returned an error.
    #[error("stage `{stage}` failed")]
    Stage {
        /// The stage's name.
        stage: String,
        /// Its error.
        #[source]
        source: BoxError,
    },
    /// A stage panicked (a bug).
    #[error("stage `{stage}` panicked: {message}")]
    Panic {
        /// The stage's name.
        stage: String,
        /// The panic's message.
        message: String,
    },
    /// A thread could not be started.
    #[error("cannot start the thread of stage `{stage}`")]
    Spawn {
        /// The stage's name.
        stage: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
}

impl RuntimeError {
    /// The name of the stage that failed.
    pub fn stage(&self) -> &str {
        match self {
            RuntimeError::Stage { stage, .. }
            | RuntimeError::Panic { stage, .. }
            | RuntimeError::Spawn { stage, .. } => stage,
        }
    }
}

/// Progress observers: the number of items the last sink has finished.
#[derive(Clone, Debug, Default)]
pub struct Progress {
    done: Arc<AtomicU64>,
    total: Arc<AtomicU64>,
}

impl Progress {
    /// Items finished so far.
    pub fn done(&self) -> u64 {
        self.done.load(Ordering::Relaxed)
    }
    /// Items expected (0 when unknown).
    pub fn total(&self) -> u64 {
        self.total.load(Ordering::Relaxed)
    }
}

enum Node<T> {
    Stage(String, Box<dyn Stage<T>>, LinkSpec),
    Sink(String, Box<dyn Sink<T>>, LinkSpec),
}

/// A linear pipeline: source → stages → one or more sinks (each sink gets every item).
pub struct Pipeline<T> {
    source_name: String,
    source: Box<dyn Source<T>>,
    nodes: Vec<Node<T>>,
    progress: Progress,
}

struct Shared {
    failed: AtomicBool,
    first_error: Mutex<Option<RuntimeError>>,
    latencies: Mutex<HashMap<u64, f64>>,
}

impl Shared {
    /// Runs `f`; an error or a panic becomes the run's failure, naming `stage`.
    fn guard<R>(&self, stage: &str, f: impl FnOnce() -> Result<R, BoxError>) -> Option<R> {
        match catch_unwind(AssertUnwindSafe(f)) {
            Ok(Ok(r)) => Some(r),
            Ok(Err(source)) => {
                self.fail(RuntimeError::Stage {
                    stage: stage.into(),
                    source,
                });
                None
            }
            Err(p) => {
                self.fail(RuntimeError::Panic {
                    stage: stage.into(),
                    message: panic_message(p),
                });
                None
            }
        }
    }

    fn fail(&self, e: RuntimeError) {
        self.failed.store(true, Ordering::SeqCst);
        let mut g = self.first_error.lock().unwrap_or_else(|p| p.into_inner());
        if g.is_none() {
            *g = Some(e);
        }
    }
}

/// The message of a thread's panic payload (a `&str` or a `String`), for errors.
pub fn panic_message(p: Box<dyn Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

#[derive(Default)]
struct Timings {
    ms: Vec<f64>,
    /// The thread's CPU time per item, ms.
    cpu: Vec<f64>,
    frames_in: u64,
    frames_out: u64,
}

impl<T: Item + Clone> Pipeline<T> {
    /// A pipeline reading from `source`.
    pub fn new(source_name: &str, source: Box<dyn Source<T>>) -> Self {
        Self {
            source_name: source_name.into(),
            source,
            nodes: Vec::new(),
            progress: Progress::default(),
        }
    }

    /// Appends a processing stage fed by a link of `spec`. Stages must come before sinks.
    pub fn stage(&mut self, name: &str, stage: Box<dyn Stage<T>>, spec: LinkSpec) -> &mut Self {
        self.nodes.push(Node::Stage(name.into(), stage, spec));
        self
    }

    /// Adds a sink fed by its own link of `spec`; every sink gets every item.
    pub fn sink(&mut self, name: &str, sink: Box<dyn Sink<T>>, spec: LinkSpec) -> &mut Self {
        self.nodes.push(Node::Sink(name.into(), sink, spec));
        self
    }

    /// A handle to watch progress while [`run`](Self::run) is under way.
    pub fn progress(&self) -> Progress {
        self.progress.clone()
    }

    /// Runs to the end of the stream, a stop request or the first error.
    pub fn run(self, stop: &StopToken) -> Result<RunReport, RuntimeError> {
        let (report, err) = self.run_report(stop, |_| {});
        match err {
            Some(e) => Err(e),
            None => Ok(report),
        }
    }

    /// Runs and always returns the report, with the first error if any.
    /// `tick` is called on the calling thread about ten times a second while running.
    pub fn run_report(
        self,
        stop: &StopToken,
        mut tick: impl FnMut(&Progress),
    ) -> (RunReport, Option<RuntimeError>) {
        let Pipeline {
            source_name,
            source,
            nodes,
            progress,
        } = self;
        if let Some(n) = source.len_hint() {
            progress.total.store(n, Ordering::Relaxed);
        }
        let shared = Arc::new(Shared {
            failed: AtomicBool::new(false),
            first_error: Mutex::new(None),
            latencies: Mutex::new(HashMap::new()),
        });
        let start = Instant::now();
        let (stages, sinks) = split_nodes(nodes);
        // Links: source → stage0 → … → stageN → (sink links). outputs[i]: the links
        // node i (0 = the source) writes to.
        let mut outputs: Vec<Vec<LinkSender<T>>> = Vec::new();
        let mut stage_rxs = Vec::new();
        for (_, _, spec) in &stages {
            let (tx, rx) = link::<T>(spec.capacity_frames, spec.policy);
            outputs.push(vec![tx]);
            stage_rxs.push(rx);
        }
        let (sink_txs, sink_rxs): (Vec<_>, Vec<_>) = sinks
            .iter()
            .map(|(_, _, spec)| link::<T>(spec.capacity_frames, spec.policy))
            .unzip();
        outputs.push(sink_txs);
        let mut outputs = outputs.into_iter();
        let mut names = vec![source_name.clone()];
        let mut in_stats: Vec<Option<Arc<LinkStats>>> = vec![None];
        let mut handles: Vec<thread::JoinHandle<Timings>> = Vec::new();
        let mut spawned = |name: &str, r: std::io::Result<thread::JoinHandle<Timings>>| match r {
            Ok(h) => handles.push(h),
            Err(e) => shared.fail(RuntimeError::Spawn {
                stage: name.into(),
                source: e,
            }),
        };
        let out = outputs.next().unwrap_or_default();
        let r = spawn_source(&source_name, source, out, shared.clone(), stop.clone());
        spawned(&source_name, r);
        for ((name, stage, _), rx) in stages.into_iter().zip(stage_rxs) {
            in_stats.push(Some(rx.stats()));
            names.push(name.clone());
            let out = outputs.next().unwrap_or_default();
            spawned(&name, spawn_stage(&name, stage, rx, out, shared.clone()));
        }
        for (k, ((name, sink, _), rx)) in sinks.into_iter().zip(sink_rxs).enumerate() {
            in_stats.push(Some(rx.stats()));
            names.push(name.clone());
            // The first sink's frames are the run's progress.
            let counts = (k == 0).then(|| progress.clone());
            spawned(&name, spawn_sink(&name, sink, rx, counts, shared.clone()));
        }
        // Wait, ticking the observer.
        while handles.iter().any(|h| !h.is_finished()) {
            tick(&progress);
            thread::sleep(Duration::from_millis(10));
        }
        tick(&progress);
        let report = collect_report(handles, &names, &in_stats, &shared, start);
        let err = shared
            .first_error
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take();
        (report, err)
    }
}

/// A stage or a sink as the pipeline holds it.
type Named<N> = (String, N, LinkSpec);

/// The nodes as stages then sinks (a stage after a sink is a programming error).
#[allow(clippy::type_complexity)]
fn split_nodes<T>(
    nodes: Vec<Node<T>>,
) -> (Vec<Named<Box<dyn Stage<T>>>>, Vec<Named<Box<dyn Sink<T>>>>) {
    let (mut stages, mut sinks) = (Vec::new(), Vec::new());
    for n in nodes {
        match n {
            Node::Stage(name, stage, spec) if sinks.is_empty() => stages.push((name, stage, spec)),
            Node::Stage(name, ..) => panic!("stage {name} added after a sink"),
            Node::Sink(name, sink, spec) => sinks.push((name, sink, spec)),
        }
    }
    (stages, sinks)
}

/// The source's thread: items out until the source ends, a stop, a failure, or nobody
/// downstream.
fn spawn_source<T: Item + Clone>(
    name: &str,
    mut source: Box<dyn Source<T>>,
    out_links: Vec<LinkSender<T>>,
    shared: Arc<Shared>,
    stop: StopToken,
) -> std::io::Result<thread::JoinHandle<Timings>> {
    let name = name.to_string();
    thread::Builder::new()
        .name(format!("{SOURCE_THREAD}{name}"))
        .spawn(move || {
            let mut t = Timings::default();
            let mut out = Output::new(&out_links);
            while !(stop.is_stopped() || shared.failed.load(Ordering::SeqCst) || out.gone) {
                let t0 = Instant::now();
                let c0 = thread_cpu_ms();
                let Some(Some(item)) = shared.guard(&name, || source.next()) else {
                    break;
                };
                let busy = t0.elapsed().saturating_sub(source.waited());
                t.ms.push(busy.as_secs_f64() * 1e3);
                t.cpu.push(thread_cpu_ms() - c0);
                out.push(item);
            }
            t.frames_out = out.emitted;
            t
        })
}

/// A stage's thread: each item in, processed, out; flushed at the end of its input.
fn spawn_stage<T: Item + Clone>(
    name: &str,
    mut stage: Box<dyn Stage<T>>,
    rx: LinkReceiver<T>,
    out_links: Vec<LinkSender<T>>,
    shared: Arc<Shared>,
) -> std::io::Result<thread::JoinHandle<Timings>> {
    let name = name.to_string();
    thread::Builder::new()
        .name(format!("{STAGE_THREAD}{name}"))
        .spawn(move || {
            let mut t = Timings::default();
            let mut out = Output::new(&out_links);
            let mut ok = true;
            while let Some(item) = rx.recv() {
                t.frames_in += 1;
                let t0 = Instant::now();
                let c0 = thread_cpu_ms();
                let blocked0 = out.blocked;
                ok = shared
                    .guard(&name, || stage.process(item, &mut out))
                    .is_some();
                if !ok || out.gone {
                    break;
                }
                let busy = t0.elapsed().saturating_sub(out.blocked - blocked0);
                t.ms.push(busy.as_secs_f64() * 1e3);
                t.cpu.push(thread_cpu_ms() - c0);
            }
            drop(rx);
            if ok {
                shared.guard(&name, || stage.flush(&mut out));
            }
            t.frames_out = out.emitted;
            t
        })
}

/// A sink's thread: each item consumed (counted in `progress` when given), its latency
/// kept; finished at the end — abandoned after a failure upstream, but finalised
/// either way, so that files stay playable.
fn spawn_sink<T: Item + Clone>(
    name: &str,
    mut sink: Box<dyn Sink<T>>,
    rx: LinkReceiver<T>,
    progress: Option<Progress>,
    shared: Arc<Shared>,
) -> std::io::Result<thread::JoinHandle<Timings>> {
    let name = name.to_string();
    thread::Builder::new()
        .name(format!("{SINK_THREAD}{name}"))
        .spawn(move || {
            let mut t = Timings::default();
            let mut lat: Vec<(u64, f64)> = Vec::new();
            while let Some(item) = rx.recv() {
                t.frames_in += 1;
                let t0 = Instant::now();
                let c0 = thread_cpu_ms();
                if shared.guard(&name, || sink.consume(&item)).is_none() {
                    break;
                }
                t.ms.push(t0.elapsed().as_secs_f64() * 1e3);
                t.cpu.push(thread_cpu_ms() - c0);
                t.frames_out += 1;
                lat.push((item.seq(), item.entered().elapsed().as_secs_f64() * 1e3));
                if let Some(p) = &progress {
                    p.done.fetch_add(1, Ordering::Relaxed);
                }
            }
            drop(rx);
            shared.guard(&name, || {
                if shared.failed.load(Ordering::SeqCst) {
                    sink.abandon()
                } else {
                    sink.finish()
                }
            });
            let mut g = shared.latencies.lock().unwrap_or_else(|p| p.into_inner());
            for (seq, ms) in lat {
                let e = g.entry(seq).or_insert(0.0);
                *e = e.max(ms);
            }
            t
        })
}

/// Joins the threads (a panic becomes the run's failure) and sums up the run.
fn collect_report(
    handles: Vec<thread::JoinHandle<Timings>>,
    names: &[String],
    in_stats: &[Option<Arc<LinkStats>>],
    shared: &Shared,
    start: Instant,
) -> RunReport {
    let mut stats = Vec::new();
    for (i, h) in handles.into_iter().enumerate() {
        let t = h.join().unwrap_or_else(|p| {
            shared.fail(RuntimeError::Panic {
                stage: names[i].clone(),
                message: panic_message(p),
            });
            Timings::default()
        });
        let s = Summary::of(&t.ms);
        let cpu = Summary::of(&t.cpu);
        let link = in_stats.get(i).cloned().flatten();
        stats.push(StageStats {
            stage: names[i].clone(),
            frames_in: t.frames_in,
            frames_out: t.frames_out,
            dropped: link.as_ref().map_or(0, |l| l.dropped()),
            mean_ms: s.mean,
            p50_ms: s.p50,
            p95_ms: s.p95,
            max_ms: s.max,
            cpu_mean_ms: cpu.mean,
            cpu_p95_ms: cpu.p95,
            queue_high_water: link.as_ref().map_or(0, |l| l.high_water()),
            drop_reasons: link.as_ref().map(|l| l.drop_reasons()).unwrap_or_default(),
        });
    }
    let wall_s = start.elapsed().as_secs_f64();
    let frames = stats.first().map_or(0, |s| s.frames_out);
    let lat: Vec<f64> = shared
        .latencies
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .values()
        .copied()
        .collect();
    let l = Summary::of(&lat);
    RunReport {
        stages: stats,
        frames,
        wall_s,
        fps: if wall_s > 0.0 {
            frames as f64 / wall_s
        } else {
            0.0
        },
        latency_ms: Latency {
            p50: l.p50,
            p95: l.p95,
            max: l.max,
        },
    }
}
