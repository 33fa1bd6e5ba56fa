//! One module per subcommand; each returns a [`CliError`] that knows its exit code.

/// `print!` to standard output that a closed pipe does not crash ([`stdout`]).
macro_rules! out {
    ($($t:tt)*) => {
        $crate::commands::stdout(format_args!($($t)*))
    };
}

/// `println!` to standard output that a closed pipe does not crash ([`stdout`]).
macro_rules! outln {
    ($($t:tt)*) => {
        $crate::commands::stdout(format_args!("{}\n", format_args!($($t)*)))
    };
}

/// `eprintln!` that a closed standard error does not crash ([`stderr`]).
macro_rules! errln {
    ($($t:tt)*) => {
        $crate::commands::stderr(format_args!("{}\n", format_args!($($t)*)))
    };
}

pub mod check;
pub mod export;
pub mod model;
pub mod output;
pub mod progress;
pub mod recover;
pub mod report;
pub mod run;
pub mod sweep;

use std::fmt;
use std::path::{Path, PathBuf};

/// A log's bytes, whole (at most [`xpdcs_files::MAX_LOG_BYTES`]); an error names the file.
pub fn read_log(log: &Path) -> Result<Vec<u8>, CliError> {
    xpdcs_files::read(log, xpdcs_files::MAX_LOG_BYTES)
        .map_err(|e| CliError::Input(format!("{}: {e}", log.display())))
}

/// A shipped file by its path in the repository, looked up from the working directory and
/// from the topology's own checkout (so `run` and `check` work from anywhere in one).
pub fn shipped(relative: &Path, topology: &Path) -> Option<PathBuf> {
    let beside = topology
        .parent()
        .and_then(Path::parent)
        .map(|root| root.join(relative));
    [Some(relative.to_path_buf()), beside]
        .into_iter()
        .flatten()
        .find(|p| p.exists())
}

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

impl CliError {
    /// The user's input is wrong, for `map_err`: `e` says what to fix.
    pub fn input(e: impl fmt::Display) -> Self {
        CliError::Input(e.to_string())
    }

    /// The run failed, for `map_err`.
    pub fn run(e: impl fmt::Display) -> Self {
        CliError::Run(e.to_string())
    }
}

impl From<xpdcs_dynamics::UrdfError> for CliError {
    fn from(e: xpdcs_dynamics::UrdfError) -> Self {
        CliError::Input(e.to_string())
    }
}

/// Why standard output could not be written, other than a closed pipe: the command then
/// fails, since its output was lost.
static STDOUT_ERROR: std::sync::OnceLock<String> = std::sync::OnceLock::new();

/// Write to standard output. A reader that has closed its end (`xpdcs check | head`) has
/// what it wanted: the rest is dropped quietly. Any other failure is kept for
/// [`stdout_error`].
pub fn stdout(text: fmt::Arguments) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_fmt(text).and_then(|()| out.flush()) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {}
        Err(e) => {
            let _ = STDOUT_ERROR.set(e.to_string());
        }
    }
}

/// Write to standard error, dropping the text if it cannot be written: a diagnostic with
/// nowhere to go must not turn into a panic (`xpdcs run 2>&1 | true`).
pub fn stderr(text: fmt::Arguments) {
    use std::io::Write;
    let _ = std::io::stderr().lock().write_fmt(text);
}

/// The first failure to write standard output, if any.
pub fn stdout_error() -> Option<String> {
    STDOUT_ERROR.get().cloned()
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
