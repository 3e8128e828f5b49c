//! Outputs that would overwrite an input or another output.
//!
//! Two paths name the same file when they resolve to the same device and inode (the
//! same path, a symbolic link to it, or a hard link). A file that does not exist yet is
//! compared by its absolute, normalised path (its folder resolved through links). A PNG
//! pattern output clashes with every file it could write: an input whose path fits the
//! pattern, or another output with the same pattern.

use std::os::unix::fs::MetadataExt;
use std::path::{Component, Path, PathBuf};

use super::Pattern;

/// A file the run reads or writes, with the words the user knows it by.
#[derive(Clone, Debug)]
pub struct Endpoint {
    /// How the user named it, e.g. `--output` or `sinks[1].path`.
    pub role: String,
    /// The path (or PNG pattern) as given.
    pub path: String,
}

impl Endpoint {
    /// An endpoint named `role` at `path`.
    pub fn new(role: impl Into<String>, path: impl Into<String>) -> Self {
        Self {
            role: role.into(),
            path: path.into(),
        }
    }
}

/// Where an endpoint points.
#[derive(Debug, PartialEq, Eq)]
enum Target {
    /// An existing file: device and inode.
    Inode(u64, u64),
    /// A file not there yet: its absolute, normalised path.
    Path(PathBuf),
    /// A PNG pattern (outputs only): its folder and the pattern's file-name part.
    Pattern(Pattern),
}

fn inode(path: &Path) -> Option<Target> {
    let m = std::fs::metadata(path).ok()?;
    Some(Target::Inode(m.dev(), m.ino()))
}

/// `path` made absolute, `.` and `..` folded, the folder resolved through links.
fn absolute(path: &Path) -> PathBuf {
    let base = std::env::current_dir().unwrap_or_default();
    let mut out = PathBuf::new();
    for c in base.join(path).components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            other => out.push(other),
        }
    }
    match (out.parent(), out.file_name()) {
        (Some(dir), Some(name)) => dir.canonicalize().unwrap_or(dir.into()).join(name),
        _ => out,
    }
}

fn target(path: &str, output: bool) -> Target {
    if output && path.to_ascii_lowercase().ends_with(".png") {
        if let Ok(p) = Pattern::parse(&absolute(Path::new(path)).to_string_lossy()) {
            return Target::Pattern(p);
        }
    }
    let p = Path::new(path);
    let abs = absolute(p);
    inode(p)
        .or_else(|| inode(&abs))
        .unwrap_or(Target::Path(abs))
}

fn same(a: &Target, a_path: &str, b: &Target, b_path: &str) -> bool {
    let writes = |p: &Pattern, file: &str| p.index_of_path(&absolute(Path::new(file))).is_some();
    match (a, b) {
        (Target::Pattern(p), Target::Pattern(q)) => p.overlaps(q),
        (Target::Pattern(p), _) => writes(p, b_path),
        (_, Target::Pattern(q)) => writes(q, a_path),
        (x, y) => x == y,
    }
}

/// Every output that names an input or another output, as one sentence each
/// (`--output a.mp4 is the same file as --performer a.mp4`). Empty paths are skipped.
pub fn clashes(inputs: &[Endpoint], outputs: &[Endpoint]) -> Vec<String> {
    let ins: Vec<_> = inputs
        .iter()
        .filter(|e| !e.path.trim().is_empty())
        .map(|e| (e, target(&e.path, false)))
        .collect();
    let outs: Vec<_> = outputs
        .iter()
        .filter(|e| !e.path.trim().is_empty())
        .map(|e| (e, target(&e.path, true)))
        .collect();
    let mut found = Vec::new();
    for (i, (o, ot)) in outs.iter().enumerate() {
        for (e, t) in &ins {
            if same(ot, &o.path, t, &e.path) {
                found.push(format!(
                    "{} {} would overwrite the input {} {}",
                    o.role, o.path, e.role, e.path
                ));
            }
        }
        for (e, t) in &outs[..i] {
            if same(ot, &o.path, t, &e.path) {
                found.push(format!(
                    "{} {} is the same file as {} {}",
                    o.role, o.path, e.role, e.path
                ));
            }
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir() -> PathBuf {
        let d = std::env::temp_dir().join(format!(
            "dtm-clash-{}-{}",
            std::process::id(),
            std::thread::current()
                .name()
                .unwrap_or("t")
                .replace("::", "-")
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn s(p: &Path) -> String {
        p.to_string_lossy().into_owned()
    }

    #[test]
    fn the_same_path_a_symlink_and_a_hard_link_clash() {
        let d = dir();
        let a = d.join("a.mp4");
        std::fs::write(&a, b"x").unwrap();
        std::os::unix::fs::symlink(&a, d.join("link.mp4")).unwrap();
        std::fs::hard_link(&a, d.join("hard.mp4")).unwrap();
        let input = [Endpoint::new("--performer", s(&a))];
        for out in ["a.mp4", "link.mp4", "hard.mp4", "./sub/../a.mp4"] {
            let o = [Endpoint::new("--output", s(&d.join(out)))];
            let c = clashes(&input, &o);
            assert_eq!(c.len(), 1, "{out}: {c:?}");
            assert!(c[0].contains("--output") && c[0].contains("--performer"));
        }
        let other = [Endpoint::new("--output", s(&d.join("b.mp4")))];
        assert!(clashes(&input, &other).is_empty());
    }

    #[test]
    fn two_outputs_on_one_new_file_clash() {
        let d = dir();
        let outs = [
            Endpoint::new("--output", s(&d.join("o.mp4"))),
            Endpoint::new("--overlay", s(&d.join("./o.mp4"))),
            Endpoint::new("--side-by-side", s(&d.join("p.mp4"))),
        ];
        let c = clashes(&[], &outs);
        assert_eq!(c.len(), 1, "{c:?}");
        assert!(c[0].starts_with("--overlay"));
    }

    #[test]
    fn a_png_pattern_clashes_with_an_input_it_would_write_and_with_itself() {
        let d = dir();
        std::fs::write(d.join("00007.png"), b"x").unwrap();
        let input = [Endpoint::new("--subject", s(&d.join("00007.png")))];
        let pat = [Endpoint::new("--output", s(&d.join("%05d.png")))];
        assert_eq!(clashes(&input, &pat).len(), 1);
        let wider = [Endpoint::new("--output", s(&d.join("%06d.png")))];
        assert!(clashes(&input, &wider).is_empty());
        let elsewhere = [Endpoint::new("--output", s(&d.join("out/%05d.png")))];
        assert!(clashes(&input, &elsewhere).is_empty());
        let two = [
            Endpoint::new("--performer-masks", s(&d.join("m/%05d.png"))),
            Endpoint::new("--subject-masks", s(&d.join("m/%d.png"))),
        ];
        assert_eq!(clashes(&[], &two).len(), 1);
    }
}
