//! `xpdcs report`: a run's summary recomputed from its MCAP log alone.

use std::path::PathBuf;

use clap::Args;

use super::CliError;

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A log written by `xpdcs run --out`.
    pub log: PathBuf,
    /// Print the summary as one JSON object (the fields of `xpdcs run --json`).
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &ReportArgs) -> Result<(), CliError> {
    let summary = xpdcs_runtime::report::summarize(&args.log)
        .map_err(|e| CliError::Input(format!("{}: {e}", args.log.display())))?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&summary).expect("a summary serializes")
        );
    } else {
        print!("{}", summary.to_text());
    }
    Ok(())
}
