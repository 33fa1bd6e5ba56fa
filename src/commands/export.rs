//! `xpdcs export`: a run log's messages as CSV files, one per topic, for tools that do not
//! read MCAP.

use std::path::PathBuf;

use clap::Args;

use super::CliError;
use super::output::{self, Manifest, Writer};

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// A log written by `xpdcs run --out`.
    pub log: PathBuf,
    /// Write one CSV per topic into this directory (created if missing; a file of the same
    /// name is replaced only if an earlier export wrote it, as its `.xpdcs-files` lists):
    /// one row per message, `time_s` (virtual time, s) first, then the message's fields
    /// flattened (`joints.0.position`).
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
    let bytes = super::read_log(&args.log)?;
    let writer = Writer {
        command: "export",
        flag: "--csv",
        inputs: &[&args.log],
    };
    let mut manifest = Manifest::of(&args.csv);
    let mut refused = None;
    let mut approve = |name: &str| match output::may_write_in(&writer, &args.csv, &manifest, name) {
        Ok(_) => Ok(()),
        Err(e) => {
            let reason = e.to_string();
            refused = Some(e);
            Err(xpdcs_log::ReadError::Output {
                path: args.csv.join(name),
                reason,
            })
        }
    };
    let exported =
        xpdcs_log::export::to_csv(&bytes, &args.csv, args.topics.as_deref(), &mut approve);
    if let Some(e) = refused {
        return Err(e);
    }
    let exported = exported.map_err(|e| CliError::Input(format!("{}: {e}", args.log.display())))?;
    for e in &exported {
        if let Some(name) = e.file.file_name().and_then(|n| n.to_str()) {
            manifest.add(name);
        }
    }
    manifest.save(&args.csv)?;
    for e in &exported {
        errln!(
            "wrote {} ({} rows, {} columns)",
            e.file.display(),
            e.rows,
            e.columns
        );
    }
    Ok(())
}
