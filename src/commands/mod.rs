//! One module per subcommand; each returns a [`CliError`] that knows its exit code.

pub mod check;
pub mod model;
pub mod progress;
pub mod report;
pub mod run;
pub mod sweep;

use std::fmt;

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

/// A comma-separated joint vector on the command line (`--q 0.1,-0.2`).
#[derive(Debug, Clone, PartialEq)]
pub struct JointVector(pub Vec<f64>);

/// Parse `a,b,c` into numbers (clap value parser for joint vectors).
pub fn parse_vector(text: &str) -> Result<JointVector, String> {
    text.split(',')
        .map(|item| {
            let item = item.trim();
            item.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    format!("'{item}' is not a finite number (write values as 0.1,0.2,..)")
                })
        })
        .collect::<Result<_, _>>()
        .map(JointVector)
}
