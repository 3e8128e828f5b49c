//! Failures by exit code, and how they are printed.

/// Failures, by exit code.
pub(crate) enum Failure {
    /// Bad usage, bad config, or unusable input found before processing: exit 2.
    Usage(anyhow::Error),
    /// Failure while running: exit 1.
    Runtime(anyhow::Error),
}

impl Failure {
    /// A problem found before anything runs (exit 2).
    pub(crate) fn usage(e: impl Into<anyhow::Error>) -> Self {
        Failure::Usage(e.into())
    }

    /// The exit code of this failure.
    pub(crate) fn exit_code(&self) -> u8 {
        match self {
            Failure::Usage(_) => 2,
            Failure::Runtime(_) => 1,
        }
    }

    /// Prints `error: …` with the causes, on one line.
    pub(crate) fn print(&self) {
        match self {
            Failure::Usage(e) | Failure::Runtime(e) => print_error(e),
        }
    }
}

/// A bad configuration is always found before the run.
impl From<dtm_retarget::config::ConfigError> for Failure {
    fn from(e: dtm_retarget::config::ConfigError) -> Self {
        Failure::Usage(e.into())
    }
}

/// So is a pipeline that cannot be built (its inputs opened, its outputs checked).
impl From<dtm_retarget::pipeline::BuildError> for Failure {
    fn from(e: dtm_retarget::pipeline::BuildError) -> Self {
        Failure::Usage(e.into())
    }
}

/// Prints `error: …` with the causes, on one line.
fn print_error(e: &anyhow::Error) {
    eprintln!("error: {}", error_chain(e.as_ref()));
}

/// An error and its causes in one line.
pub(crate) fn error_chain(e: &dyn std::error::Error) -> String {
    let mut msg = e.to_string();
    let mut src = e.source();
    while let Some(c) = src {
        msg.push_str(": ");
        msg.push_str(&c.to_string());
        src = c.source();
    }
    msg
}
