//! The library's warnings as `warning: …` lines, above the progress bar.

/// Shows the library's warnings as `warning: …` lines on stderr, above the progress
/// bar while there is one.
pub(crate) struct Warnings;

/// The progress bar while a run shows one.
pub(crate) static BAR: std::sync::Mutex<Option<indicatif::ProgressBar>> =
    std::sync::Mutex::new(None);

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

pub(crate) static WARNINGS: Warnings = Warnings;
