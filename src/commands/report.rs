//! `xpdcs report`: a run's summary recomputed from its MCAP log alone, and with `--plot` a
//! quick look at the run: its tracking error, torques and emulated latency over time.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use clap::Args;

use super::CliError;

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A log written by `xpdcs run --out`.
    pub log: PathBuf,
    /// Print the summary as one JSON object (the fields of `xpdcs run --json`).
    #[arg(long)]
    pub json: bool,
    /// Also draw tracking-error.svg, torques.svg (commanded and applied) and latency.svg
    /// (emulated: per joint from sample to torque, and per channel when the log has
    /// /net/messages) into this directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
}

pub fn run(args: &ReportArgs) -> Result<(), CliError> {
    let summary = xpdcs_runtime::summarize_log(&args.log)
        .map_err(|e| CliError::Input(format!("{}: {e}", args.log.display())))?;
    if args.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&summary).expect("a summary serializes")
        );
    } else {
        out!("{}", summary.to_text());
    }
    if let Some(dir) = &args.plot {
        for file in plot(&args.log, dir)? {
            errln!("wrote {}", file.display());
        }
    }
    Ok(())
}

/// Named series against time: (t, y) per name, in the order first seen.
#[derive(Default)]
struct Traces {
    order: Vec<String>,
    points: BTreeMap<String, (Vec<f64>, Vec<f64>)>,
}

impl Traces {
    fn push(&mut self, name: String, t: f64, y: f64) {
        if !self.points.contains_key(&name) {
            self.order.push(name.clone());
        }
        let (ts, ys) = self.points.entry(name).or_default();
        ts.push(t);
        ys.push(y);
    }

    fn series(&self) -> Vec<(String, &[f64], &[f64])> {
        self.order
            .iter()
            .map(|n| {
                let (t, y) = &self.points[n];
                (n.clone(), t.as_slice(), y.as_slice())
            })
            .collect()
    }
}

/// Draw the quick-look figures of a log `summarize` has already checked.
fn plot(log: &Path, dir: &Path) -> Result<Vec<PathBuf>, CliError> {
    let bytes = super::read_log(log)?;
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::Input(format!("--plot {}: {e}", dir.display())))?;
    let (mut error, mut torque, mut latency) =
        (Traces::default(), Traces::default(), Traces::default());
    let joints = xpdcs_log::run_metadata(&bytes)
        .map_err(|e| CliError::Input(format!("{}: {e}", log.display())))?
        .get("joints")
        .map_or_else(Vec::new, |j| j.split(',').map(str::to_string).collect());
    let stream = mcap::MessageStream::new(&bytes)
        .map_err(|e| CliError::Input(format!("{}: {e}", log.display())))?;
    for message in stream {
        let message = message.map_err(|e| CliError::Input(format!("{}: {e}", log.display())))?;
        let t = message.log_time.saturating_sub(xpdcs_log::EPOCH_NS) as f64 * 1e-9;
        let topic = message.channel.topic.as_str();
        if !matches!(topic, "/joint_states" | "/net/messages") {
            continue;
        }
        let Ok(v) = xpdcs_log::decode(&message) else {
            continue;
        };
        // Per-joint arrays, named by the log's joint order.
        let numbers = |v: &serde_json::Value| -> Vec<(String, f64)> {
            let values = v.as_array().map_or(&[][..], Vec::as_slice);
            joints
                .iter()
                .zip(values)
                .filter_map(|(name, x)| x.as_f64().map(|x| (name.clone(), x)))
                .collect()
        };
        match topic {
            "/joint_states" => {
                for (joint, e) in numbers(&v["error"]) {
                    error.push(joint, t, e);
                }
                for which in ["commanded", "applied"] {
                    for (joint, tau) in numbers(&v[format!("{which}_torque").as_str()]) {
                        torque.push(format!("{joint} {which}"), t, tau);
                    }
                }
                // The loop's latency, sample to torque: none (NaN, null in JSON) before the
                // first command, and -1 in logs of earlier versions.
                for (joint, d) in numbers(&v["apply_delay_s"]) {
                    if d >= 0.0 {
                        latency.push(joint, t, d * 1e6);
                    }
                }
            }
            _ => {
                if let (Some(c), Some(e)) = (v["channel"].as_str(), v["emulated_s"].as_f64()) {
                    latency.push(c.to_string(), t, e * 1e6);
                }
            }
        }
    }
    let run = log
        .file_stem()
        .map_or(String::new(), |s| format!(" ({})", s.to_string_lossy()));
    let figure = |name: &str| dir.join(name);
    let mut written = Vec::new();
    let draw = |r: Result<(), xpdcs_sweep::FileError>| r.map_err(CliError::run);
    if !error.order.is_empty() {
        let path = figure("tracking-error.svg");
        let title = format!("Tracking error q - q_d per joint{run}");
        draw(xpdcs_sweep::plot::time_series(
            &path,
            &title,
            "position error (rad)",
            &error.series(),
            false,
        ))?;
        written.push(path);
    }
    if !torque.order.is_empty() {
        let path = figure("torques.svg");
        let title = format!("Torques, commanded and applied at the link{run}");
        draw(xpdcs_sweep::plot::curves(
            &path,
            &title,
            "torque (N m)",
            &torque.series(),
        ))?;
        written.push(path);
    }
    if latency.order.is_empty() {
        errln!(
            "note: {} has no applied command and no /net/messages, so no latency figure",
            log.display()
        );
    } else {
        let path = figure("latency.svg");
        let title = format!("Emulated latency, per joint sample to torque and per channel{run}");
        draw(xpdcs_sweep::plot::curves(
            &path,
            &title,
            "latency (us)",
            &latency.series(),
        ))?;
        written.push(path);
    }
    Ok(written)
}
