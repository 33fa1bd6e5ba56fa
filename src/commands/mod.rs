//! One module per subcommand; each returns a [`CliError`] that knows its exit code.

pub mod check;
pub mod export;
pub mod model;
pub mod progress;
pub mod recover;
pub mod report;
pub mod run;
pub mod sweep;

use std::fmt;
use std::path::Path;

/// A failure to report to the user: bad input exits 2 (like clap's usage errors), a failure
/// while running exits 1.
#[derive(Debug)]
pub enum CliError {
    /// The user's file or argument is wrong; the message says what to fix.
    Input(String),
    /// Valid input, but the run failed.
    Run(String),
}

impl CliError {
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Input(_) => 2,
            CliError::Run(_) => 1,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Input(m) | CliError::Run(m) => f.write_str(m),
        }
    }
}

impl From<xpdcs_dynamics::UrdfError> for CliError {
    fn from(e: xpdcs_dynamics::UrdfError) -> Self {
        CliError::Input(e.to_string())
    }
}

/// Refuse an output path that cannot take a file, or that names one of the run's inputs
/// (which the finished output would replace).
pub fn check_output(flag: &str, out: &Path, inputs: &[&Path]) -> Result<(), CliError> {
    let bad = |what: String| CliError::Input(format!("{flag} {}: {what}", out.display()));
    if out.as_os_str().is_empty() || out.file_name().is_none() {
        return Err(bad("names no file; give a path such as run.mcap".into()));
    }
    if let Ok(meta) = std::fs::metadata(out)
        && !meta.is_file()
    {
        return Err(bad(
            "exists and is not a regular file; name a new or existing .mcap file".into(),
        ));
    }
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        return Err(bad(format!(
            "its directory {} does not exist; create it first",
            parent.display()
        )));
    }
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if let Some(input) = inputs.iter().find(|i| same(out, i)) {
        return Err(bad(format!(
            "is an input of this run ({}); writing the log would replace it: choose another file",
            input.display()
        )));
    }
    Ok(())
}

/// A comma-separated joint vector on the command line (`--q 0.1,-0.2`).
#[derive(Debug, Clone, PartialEq)]
pub struct JointVector(pub Vec<f64>);

/// The largest magnitude of a joint state value on the command line (rad, rad/s, rad/s^2).
pub const MAX_STATE: f64 = 1e6;

/// Parse `a,b,c` into numbers (clap value parser for joint vectors).
pub fn parse_vector(text: &str) -> Result<JointVector, String> {
    text.split(',')
        .map(|item| {
            let item = item.trim();
            item.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && v.abs() <= MAX_STATE)
                .ok_or_else(|| {
                    format!(
                        "'{item}' is not a number of magnitude at most {MAX_STATE:e} (write values as 0.1,0.2,..)"
                    )
                })
        })
        .collect::<Result<_, _>>()
        .map(JointVector)
}
