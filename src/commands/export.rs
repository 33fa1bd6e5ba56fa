//! `xpdcs export`: a run log's messages as CSV files, one per topic, for tools that do not
//! read MCAP.

use std::path::PathBuf;

use clap::Args;

use super::CliError;

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// A log written by `xpdcs run --out`.
    pub log: PathBuf,
    /// Write one CSV per topic into this directory (created if missing; files of the same
    /// name are replaced): one row per message, `time_s` (virtual time, s) first, then the
    /// message's fields flattened (`joints.0.position`).
    #[arg(long, value_name = "DIR")]
    pub csv: PathBuf,
    /// Only these topics (e.g. /joint_states,/tf) [default: every topic].
    #[arg(long, value_delimiter = ',', value_name = "TOPICS")]
    pub topics: Option<Vec<String>>,
}

pub fn run(args: &ExportArgs) -> Result<(), CliError> {
    if std::fs::metadata(&args.csv).is_ok_and(|m| !m.is_dir()) {
        return Err(CliError::Input(format!(
            "--csv {}: exists and is not a directory; name a directory for the CSV files",
            args.csv.display()
        )));
    }
    let bytes =
        xpdcs_files::read(&args.log, xpdcs_files::MAX_LOG_BYTES).map_err(CliError::Input)?;
    let exported = xpdcs_log::export::to_csv(&bytes, &args.csv, args.topics.as_deref())
        .map_err(|e| CliError::Input(format!("{}: {e}", args.log.display())))?;
    for e in &exported {
        eprintln!(
            "wrote {} ({} rows, {} columns)",
            e.file.display(),
            e.rows,
            e.columns
        );
    }
    Ok(())
}
