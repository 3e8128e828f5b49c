//! What a live run adds to a pipeline: its config section, the controls that reach the
//! running stages (re-learn the background, re-capture the reference, new config
//! values), the config-file watcher, and the window and virtual-camera sinks.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::time::SystemTime;

use super::Frame;
use crate::camera::{VirtualCamera, VirtualFormat};
use crate::config::{Config, ConfigError, ConfigLoader};
use crate::runtime::{BoxError, LinkPolicy, LinkSpec, Sink};

dtm_core::params! {
    /// Live runs: links, preview, virtual camera, config watching. Links of a live
    /// pipeline drop the oldest frame when full, so that latency stays bounded when a
    /// stage is slower than the camera.
    pub struct LiveConfig {
        /// Capacity of each link between stages and of the window and virtual-camera
        /// links.
        link_capacity_frames: usize = 2; "frames"; (range 1, 64);
        /// Policy of those links.
        link_policy: LinkPolicy = LinkPolicy::DropOldest; ""; (choice);
        /// Capacity of the link to a recording (`--output`); it drops the oldest frame
        /// too when the encoder falls behind.
        recording_link_capacity_frames: usize = 8; "frames";
            (range 1, crate::runtime::MAX_LINK_CAPACITY_FRAMES);
        /// How often `--watch-config` looks at the config files.
        watch_interval_ms: u64 = 250; "milliseconds"; (range 20, 10000);
        /// Pixel format written to a virtual camera.
        virtual_camera_format: VirtualFormat = VirtualFormat::Yuyv; ""; (choice);
        /// Build the subject's reference pose (30–40 ms at 640×480, 100–170 ms at
        /// 1280×720, when the performer is first seen or recaptured) on a thread of its
        /// own: meanwhile the frames go on with the last pose held (the still unchanged
        /// before the first), instead of the retarget stage stalling for that frame and
        /// the camera's frames being dropped. A file's transcode always builds it in the
        /// stage.
        reference_off_thread: bool = true; ""; (any);
    }
}

impl LiveConfig {
    /// The link between live stages.
    pub fn link(&self) -> LinkSpec {
        LinkSpec {
            capacity_frames: self.link_capacity_frames,
            policy: self.link_policy,
        }
    }
    /// The link to a recording.
    pub fn recording_link(&self) -> LinkSpec {
        LinkSpec {
            capacity_frames: self.recording_link_capacity_frames,
            policy: self.link_policy,
        }
    }
}

/// Requests to the running stages, from the window's keys, signals or the config
/// watcher. Stages look at them once per frame (see [`ControlWatch`]).
#[derive(Debug)]
pub struct Controls {
    relearn: AtomicU64,
    recapture: AtomicU64,
    generation: AtomicU64,
    config: Mutex<Arc<Config>>,
}

impl Controls {
    /// Controls starting from `cfg`.
    pub fn new(cfg: &Config) -> Arc<Self> {
        Arc::new(Self {
            relearn: AtomicU64::new(0),
            recapture: AtomicU64::new(0),
            generation: AtomicU64::new(0),
            config: Mutex::new(Arc::new(cfg.clone())),
        })
    }
    /// Forget the background and learn it again (the performer steps out of view).
    pub fn relearn_background(&self) {
        self.relearn.fetch_add(1, Ordering::SeqCst);
    }
    /// Take the next stable pose as the new reference.
    pub fn recapture_reference(&self) {
        self.recapture.fetch_add(1, Ordering::SeqCst);
    }
    /// Hands new config values to the stages.
    pub fn publish(&self, cfg: Config) {
        *self.config.lock().unwrap_or_else(|p| p.into_inner()) = Arc::new(cfg);
        self.generation.fetch_add(1, Ordering::SeqCst);
    }
    /// The config now in force.
    pub fn config(&self) -> Arc<Config> {
        self.config
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }
    /// A watcher for one stage.
    pub fn watch(self: &Arc<Self>) -> ControlWatch {
        ControlWatch {
            relearn: self.relearn.load(Ordering::SeqCst),
            recapture: self.recapture.load(Ordering::SeqCst),
            generation: self.generation.load(Ordering::SeqCst),
            c: self.clone(),
        }
    }
}

/// One stage's view of the [`Controls`]: each request is seen once.
#[derive(Debug)]
pub struct ControlWatch {
    c: Arc<Controls>,
    relearn: u64,
    recapture: u64,
    generation: u64,
}

impl ControlWatch {
    fn seen(counter: &AtomicU64, mine: &mut u64) -> bool {
        let now = counter.load(Ordering::SeqCst);
        let new = now != *mine;
        *mine = now;
        new
    }
    /// A re-learn of the background was asked for since the last call.
    pub fn relearn(&mut self) -> bool {
        Self::seen(&self.c.relearn, &mut self.relearn)
    }
    /// A re-capture of the reference was asked for since the last call.
    pub fn recapture(&mut self) -> bool {
        Self::seen(&self.c.recapture, &mut self.recapture)
    }
    /// New config values, if published since the last call.
    pub fn config(&mut self) -> Option<Arc<Config>> {
        Self::seen(&self.c.generation, &mut self.generation).then(|| self.c.config())
    }
}

/// Sections whose values are read only when a run starts.
const RESTART_SECTIONS: [&str; 5] = ["input", "links", "encoder", "camera", "live"];

/// Dotted keys whose values differ between two configs.
pub fn changed_keys(a: &Config, b: &Config) -> Vec<String> {
    fn walk(prefix: &str, a: &toml::Value, b: &toml::Value, out: &mut Vec<String>) {
        match (a, b) {
            (toml::Value::Table(x), toml::Value::Table(y)) => {
                for (k, va) in x {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    match y.get(k) {
                        Some(vb) => walk(&key, va, vb, out),
                        None => out.push(key),
                    }
                }
                for k in y.keys().filter(|k| !x.contains_key(*k)) {
                    out.push(format!("{prefix}.{k}"));
                }
            }
            _ if a != b => out.push(prefix.to_string()),
            _ => {}
        }
    }
    let (Ok(x), Ok(y)) = (toml::Value::try_from(a), toml::Value::try_from(b)) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    walk("", &x, &y, &mut out);
    out
}

/// What a config reload found.
#[derive(Debug)]
pub enum Reload {
    /// Valid new values: published to the stages.
    Applied {
        /// Keys that changed and now apply.
        changed: Vec<String>,
        /// Keys that changed but are read only at start (restart to apply).
        restart: Vec<String>,
    },
    /// The edit is invalid: the previous values stay in force.
    Rejected(ConfigError),
}

/// Watches the config files of a run (`--watch-config`) and rebuilds the config from
/// the same layers when one changes.
#[derive(Debug)]
pub struct ConfigWatcher {
    overrides: Option<toml::Table>,
    files: Vec<(PathBuf, Option<SystemTime>)>,
    sets: Vec<String>,
    current: Config,
}

fn mtime(p: &PathBuf) -> Option<SystemTime> {
    std::fs::metadata(p).and_then(|m| m.modified()).ok()
}

impl ConfigWatcher {
    /// Watches `files` (layered over the defaults and the pipeline's `[config]`, with
    /// `sets` applied last), whose values are now `current`.
    pub fn new(
        overrides: Option<toml::Table>,
        files: &[PathBuf],
        sets: &[String],
        current: Config,
    ) -> Self {
        Self {
            overrides,
            files: files.iter().map(|f| (f.clone(), mtime(f))).collect(),
            sets: sets.to_vec(),
            current,
        }
    }

    /// The values in force.
    pub fn current(&self) -> &Config {
        &self.current
    }

    /// Rebuilds the config from the layers.
    pub fn load(&self) -> Result<Config, ConfigError> {
        let mut l = ConfigLoader::new();
        if let Some(t) = &self.overrides {
            l.add_table(t.clone(), "pipeline [config]");
        }
        for (f, _) in &self.files {
            l.add_file(f)?;
        }
        for s in &self.sets {
            l.add_set(s)?;
        }
        l.build()
    }

    /// Reloads now, whether or not a file changed (SIGHUP).
    pub fn reload(&mut self) -> Option<Reload> {
        for (f, seen) in &mut self.files {
            *seen = mtime(f);
        }
        self.apply()
    }

    /// Looks at the files; when one changed, reloads. `None`: nothing changed (or the
    /// content is the same).
    pub fn poll(&mut self) -> Option<Reload> {
        let mut touched = false;
        for (f, seen) in &mut self.files {
            let now = mtime(f);
            if now != *seen {
                *seen = now;
                touched = true;
            }
        }
        if !touched {
            return None;
        }
        self.apply()
    }

    fn apply(&mut self) -> Option<Reload> {
        match self.load() {
            Err(e) => Some(Reload::Rejected(e)),
            Ok(cfg) => {
                let all = changed_keys(&self.current, &cfg);
                if all.is_empty() {
                    return None;
                }
                let (restart, changed): (Vec<String>, Vec<String>) =
                    all.into_iter().partition(|k| {
                        RESTART_SECTIONS
                            .iter()
                            .any(|s| k.split('.').next() == Some(s))
                    });
                self.current = cfg;
                Some(Reload::Applied { changed, restart })
            }
        }
    }
}

/// The views of the preview window.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum View {
    /// The animated subject.
    Result = 0,
    /// Performer | DTM overlay | result.
    SideBySide = 1,
}

/// The latest frame for the preview window, written by the window sink (in its
/// thread) and read by the window (on the main thread). The sink never waits for the
/// window: a newer frame replaces one not yet shown.
#[derive(Debug, Default)]
pub struct PreviewSlot {
    latest: Mutex<Option<Frame>>,
    received: AtomicU64,
    view: AtomicU8,
}

impl PreviewSlot {
    /// An empty slot.
    pub fn new() -> Arc<Self> {
        Arc::new(Self::default())
    }
    /// Takes the newest frame, if one arrived since the last call.
    pub fn take(&self) -> Option<Frame> {
        self.latest.lock().unwrap_or_else(|p| p.into_inner()).take()
    }
    /// Frames received so far.
    pub fn received(&self) -> u64 {
        self.received.load(Ordering::Relaxed)
    }
    /// The view shown.
    pub fn view(&self) -> View {
        if self.view.load(Ordering::Relaxed) == View::SideBySide as u8 {
            View::SideBySide
        } else {
            View::Result
        }
    }
    /// Switches between the views.
    pub fn toggle_view(&self) {
        self.view.fetch_xor(1, Ordering::Relaxed);
    }
}

/// Hands every frame to the preview window (stage name `window`).
pub struct WindowSink {
    slot: Arc<PreviewSlot>,
}

impl WindowSink {
    /// A sink feeding `slot`.
    pub fn new(slot: Arc<PreviewSlot>) -> Self {
        Self { slot }
    }
}

impl Sink<Frame> for WindowSink {
    fn consume(&mut self, f: &Frame) -> Result<(), BoxError> {
        *self.slot.latest.lock().unwrap_or_else(|p| p.into_inner()) = Some(f.clone());
        self.slot.received.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }
}

/// Writes the animated subject to a virtual camera (stage name `virtual_camera`).
pub struct VirtualCameraSink {
    cam: VirtualCamera,
}

impl VirtualCameraSink {
    /// A sink writing to `cam`.
    pub fn new(cam: VirtualCamera) -> Self {
        Self { cam }
    }
}

impl Sink<Frame> for VirtualCameraSink {
    fn consume(&mut self, f: &Frame) -> Result<(), BoxError> {
        let out = f
            .output
            .as_deref()
            .ok_or("the virtual camera needs the warp stage's output")?;
        self.cam.send(out)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_request_is_seen_once_by_each_stage() {
        let c = Controls::new(&Config::default());
        let mut a = c.watch();
        let mut b = c.watch();
        assert!(!a.relearn() && !a.recapture() && a.config().is_none());
        c.relearn_background();
        assert!(a.relearn());
        assert!(!a.relearn());
        assert!(b.relearn());
        let mut cfg = Config::default();
        cfg.output.background_rgb = [1, 2, 3];
        c.publish(cfg);
        assert_eq!(a.config().unwrap().output.background_rgb, [1, 2, 3]);
        assert!(a.config().is_none());
    }

    #[test]
    fn changed_keys_are_listed_by_dotted_name() {
        let a = Config::default();
        let mut b = a.clone();
        b.dtm.search_radius_frac_size = a.dtm.search_radius_frac_size * 2.0;
        b.encoder.crf = 30;
        let mut k = changed_keys(&a, &b);
        k.sort();
        assert_eq!(k, vec!["dtm.search_radius_frac_size", "encoder.crf"]);
    }

    #[test]
    fn the_watcher_applies_valid_edits_and_rejects_invalid_ones() {
        let dir = std::env::temp_dir().join(format!("dtm-watch-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("live.toml");
        std::fs::write(&f, "[output]\nbackground = \"still\"\n").unwrap();
        let files = vec![f.clone()];
        let cfg = {
            let mut l = ConfigLoader::new();
            l.add_file(&f).unwrap();
            l.build().unwrap()
        };
        let mut w = ConfigWatcher::new(None, &files, &[], cfg);
        assert!(w.poll().is_none());
        let bump = |text: &str| {
            std::fs::write(&f, text).unwrap();
            // Make sure the modification time moves even on coarse clocks.
            let t = SystemTime::now() + std::time::Duration::from_secs(w_counter());
            let file = std::fs::File::options().write(true).open(&f).unwrap();
            file.set_modified(t).unwrap();
        };
        bump("[output]\nbackground = \"color\"\n[encoder]\ncrf = 30\n");
        match w.poll() {
            Some(Reload::Applied { changed, restart }) => {
                assert_eq!(changed, vec!["output.background"]);
                assert_eq!(restart, vec!["encoder.crf"]);
            }
            other => panic!("{other:?}"),
        }
        bump("[output]\nbackground = \"plaid\"\n");
        match w.poll() {
            Some(Reload::Rejected(e)) => {
                assert!(e.to_string().contains("output"), "{e}");
                assert!(e.to_string().contains("plaid"), "{e}");
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(
            w.current().output.background,
            crate::media::BackgroundMode::Color
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    fn w_counter() -> u64 {
        static N: AtomicU64 = AtomicU64::new(1);
        N.fetch_add(1, Ordering::Relaxed)
    }
}
