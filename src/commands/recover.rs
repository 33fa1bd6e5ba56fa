//! `xpdcs recover`: a finished, readable log from one a killed run left unfinished.

use std::path::PathBuf;

use clap::Args;

use super::CliError;

#[derive(Debug, Args)]
pub struct RecoverArgs {
    /// The broken log: a run's `.NAME.PID-N.partial` file after a SIGKILL, or a cut copy.
    pub log: PathBuf,
    /// Where the recovered log goes (replaced if it exists).
    #[arg(short = 'o', long = "out", value_name = "FIXED.mcap")]
    pub out: PathBuf,
}

pub fn run(args: &RecoverArgs) -> Result<(), CliError> {
    let writer = super::output::Writer {
        command: "recovery",
        flag: "-o",
        inputs: &[&args.log],
    };
    super::output::file(&writer, &args.out)?;
    let bytes = super::read_log(&args.log)?;
    let r = xpdcs_log::recover::recover(&bytes, &args.out)
        .map_err(|e| CliError::Input(format!("{}: {e}", args.log.display())))?;
    let seconds = r.last_log_time.saturating_sub(xpdcs_log::EPOCH_NS) as f64 * 1e-9;
    match &r.damage {
        Some(d) => errln!(
            "{}: {d}\nrecovered {} messages, up to t = {seconds:.3} s, into {} (`xpdcs report` reads it as a partial run)",
            args.log.display(),
            r.messages,
            args.out.display()
        ),
        None => errln!(
            "{} was whole: copied its {} messages into {}",
            args.log.display(),
            r.messages,
            args.out.display()
        ),
    }
    Ok(())
}
