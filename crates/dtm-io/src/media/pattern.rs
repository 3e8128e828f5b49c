//! printf-style frame-number patterns: `dir/%05d.png`, `frame_%d.png`.

use std::path::PathBuf;

use super::MediaError;

/// A file-name pattern with one `%d` / `%0Nd` directive (`%%` is a literal `%`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pattern {
    prefix: String,
    suffix: String,
    width: usize,
    original: String,
}

impl Pattern {
    /// Whether `s` contains a frame-number directive.
    pub fn looks_like(s: &str) -> bool {
        Self::parse(s).is_ok()
    }

    /// Parses a pattern; exactly one directive is required.
    ///
    /// ```
    /// use dtm_io::media::Pattern;
    /// let p = Pattern::parse("out/%05d.png").unwrap();
    /// assert_eq!(p.path(42).to_str(), Some("out/00042.png"));
    /// assert!(Pattern::parse("out/frame.png").is_err());
    /// ```
    pub fn parse(s: &str) -> Result<Pattern, MediaError> {
        let bad = || MediaError::BadPattern(s.to_string());
        let chars: Vec<char> = s.chars().collect();
        let mut prefix = String::new();
        let mut suffix = String::new();
        let mut width = None;
        let mut i = 0;
        while i < chars.len() {
            let c = chars[i];
            if c == '%' {
                if chars.get(i + 1) == Some(&'%') {
                    if width.is_none() {
                        prefix.push('%')
                    } else {
                        suffix.push('%')
                    }
                    i += 2;
                    continue;
                }
                let mut j = i + 1;
                let mut digits = String::new();
                while j < chars.len() && chars[j].is_ascii_digit() {
                    digits.push(chars[j]);
                    j += 1;
                }
                if chars.get(j) != Some(&'d') || width.is_some() {
                    return Err(bad());
                }
                let w: usize = if digits.is_empty() {
                    0
                } else {
                    digits.parse().map_err(|_| bad())?
                };
                if w > 20 {
                    return Err(bad());
                }
                width = Some(w);
                i = j + 1;
                continue;
            }
            if width.is_none() {
                prefix.push(c)
            } else {
                suffix.push(c)
            }
            i += 1;
        }
        let width = width.ok_or_else(bad)?;
        Ok(Pattern {
            prefix,
            suffix,
            width,
            original: s.to_string(),
        })
    }

    /// The path of frame `index`.
    pub fn path(&self, index: u64) -> PathBuf {
        PathBuf::from(format!(
            "{}{:0w$}{}",
            self.prefix,
            index,
            self.suffix,
            w = self.width
        ))
    }

    /// The frame index whose file `path` is, when this pattern writes that file
    /// (compared as text: give both absolute, or both relative to one folder).
    pub fn index_of_path(&self, path: &std::path::Path) -> Option<u64> {
        let s = path.to_str()?;
        let digits = s.strip_prefix(&self.prefix)?.strip_suffix(&self.suffix)?;
        if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        let index: u64 = digits.parse().ok()?;
        (self.path(index).as_path() == path).then_some(index)
    }

    /// Whether the two patterns can name the same file (same text around the
    /// number, or a file of one fits the other).
    pub fn overlaps(&self, other: &Pattern) -> bool {
        (self.prefix == other.prefix && self.suffix == other.suffix)
            || self.index_of_path(&other.path(0)).is_some()
            || other.index_of_path(&self.path(0)).is_some()
    }

    /// The pattern as written.
    pub fn as_str(&self) -> &str {
        &self.original
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns() {
        assert_eq!(
            Pattern::parse("a%d.png").unwrap().path(7).to_str(),
            Some("a7.png")
        );
        assert_eq!(
            Pattern::parse("100%%/%03d.png").unwrap().path(7).to_str(),
            Some("100%/007.png")
        );
        assert!(Pattern::parse("a%d%d.png").is_err());
        assert!(Pattern::parse("a%s.png").is_err());
        assert!(Pattern::parse("plain.mp4").is_err());
    }
}
