//! Files written beside their target and moved into place when complete, so that a
//! failed or interrupted run never leaves a half-written file where a good one was.

use std::path::{Path, PathBuf};

/// A target path and the temporary file beside it that is written instead.
///
/// The temporary file is `.NAME.PID.partial.EXT` in the target's folder (same file
/// system, so the final rename is atomic; the extension kept, so FFmpeg picks the
/// muxer by it). Dropped without [`commit`](Self::commit) or
/// [`abandon`](Self::abandon), the temporary file is removed.
#[derive(Debug)]
pub struct StagedPath {
    target: PathBuf,
    temp: PathBuf,
    settled: bool,
}

impl StagedPath {
    /// The staging of `target`; nothing is created yet.
    pub fn new(target: &Path) -> Self {
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "output".into());
        let ext = target
            .extension()
            .map(|e| format!(".{}", e.to_string_lossy()))
            .unwrap_or_default();
        let temp_name = format!(".{name}.{}.partial{ext}", std::process::id());
        Self {
            target: target.to_path_buf(),
            temp: target.with_file_name(temp_name),
            settled: false,
        }
    }

    /// Where the data is written until it is complete.
    pub fn temp(&self) -> &Path {
        &self.temp
    }

    /// Where the data goes when it is complete.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The data is complete: moves it onto the target.
    pub fn commit(&mut self) -> std::io::Result<()> {
        self.settled = true;
        std::fs::rename(&self.temp, &self.target)
    }

    /// The run failed: the data (finalised as far as it goes) becomes the target when
    /// there was none, else it stays in the temporary file beside the untouched target.
    /// Returns where the data is.
    pub fn abandon(&mut self) -> std::io::Result<PathBuf> {
        self.settled = true;
        if std::fs::symlink_metadata(&self.target).is_ok() {
            return Ok(self.temp.clone());
        }
        std::fs::rename(&self.temp, &self.target)?;
        Ok(self.target.clone())
    }

    /// Nothing worth keeping was written: removes the temporary file.
    pub fn discard(&mut self) {
        self.settled = true;
        let _ = std::fs::remove_file(&self.temp);
    }
}

impl Drop for StagedPath {
    fn drop(&mut self) {
        if !self.settled {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("dtm-staged-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn commit_replaces_the_target_only_at_the_end() {
        let d = dir("commit");
        let target = d.join("out.mp4");
        std::fs::write(&target, b"good").unwrap();
        let mut s = StagedPath::new(&target);
        assert_eq!(s.temp().extension().unwrap(), "mp4");
        assert_eq!(s.temp().parent(), target.parent());
        std::fs::write(s.temp(), b"new").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"good");
        s.commit().unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
    }

    #[test]
    fn abandon_keeps_a_good_target_and_the_partial_data_beside_it() {
        let d = dir("abandon");
        let target = d.join("out.mkv");
        std::fs::write(&target, b"good").unwrap();
        let mut s = StagedPath::new(&target);
        std::fs::write(s.temp(), b"half").unwrap();
        let kept = s.abandon().unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"good");
        assert_eq!(std::fs::read(&kept).unwrap(), b"half");

        let fresh = d.join("fresh.mkv");
        let mut s = StagedPath::new(&fresh);
        std::fs::write(s.temp(), b"half").unwrap();
        assert_eq!(s.abandon().unwrap(), fresh);
        assert_eq!(std::fs::read(&fresh).unwrap(), b"half");
    }

    #[test]
    fn dropped_unsettled_leaves_nothing() {
        let d = dir("drop");
        let s = StagedPath::new(&d.join("x.mp4"));
        std::fs::write(s.temp(), b"half").unwrap();
        drop(s);
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0);
    }
}
