//! `xpdcs report`: a run's summary recomputed from its MCAP log alone.

use std::collections::BTreeMap;
use std::path::PathBuf;

use clap::Args;
use serde_json::Value;
use xpdcs_control::ErrorNorms;
use xpdcs_runtime::Summary;
use xpdcs_runtime::summary::{JointSummary, LatencySummary, LinkSummary, quantile};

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
    let summary = summarize(&args.log)?;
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

fn bad(log: &std::path::Path, what: impl std::fmt::Display) -> CliError {
    CliError::Input(format!("{}: {what}", log.display()))
}

/// Read the whole log and rebuild the run's summary.
pub fn summarize(log: &std::path::Path) -> Result<Summary, CliError> {
    let bytes = std::fs::read(log).map_err(|e| bad(log, format!("cannot read the file: {e}")))?;
    if !bytes.starts_with(b"\x89MCAP") {
        return Err(bad(log, "not an MCAP file (no MCAP magic at its start)"));
    }
    let meta = metadata(log, &bytes)?;
    let get = |k: &str| {
        meta.get(k).cloned().ok_or_else(|| {
            bad(
                log,
                format!("metadata lacks '{k}': is this an xpdcs run log?"),
            )
        })
    };
    let rate_hz: f64 = get("rate_hz")?
        .parse()
        .map_err(|_| bad(log, "metadata rate_hz is not a number"))?;
    let names: Vec<String> = get("joints")?.split(',').map(str::to_string).collect();
    let mut norms = ErrorNorms::new(names.len());
    let mut error = vec![0.0; names.len()];
    let (mut cycles, mut late, mut overruns) = (0u64, 0u64, 0u64);
    let mut jitter: Vec<u64> = Vec::new();
    let mut channels: Vec<LatencySummary> = Vec::new();
    let mut links: Vec<LinkSummary> = Vec::new();
    let mut end: Option<Value> = None;
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let stream =
        mcap::MessageStream::new(&bytes).map_err(|e| bad(log, format!("unreadable MCAP: {e}")))?;
    for message in stream {
        let message = message.map_err(|e| bad(log, format!("damaged or truncated MCAP ({e}); `mcap recover` may salvage its complete chunks")))?;
        let topic = message.channel.topic.as_str();
        *counts.entry(topic.to_string()).or_insert(0) += 1;
        if !matches!(
            topic,
            "/tracking_error" | "/sched/cycle" | "/net/latency" | "/net/links" | "/run/end"
        ) {
            continue;
        }
        let v: Value = serde_json::from_slice(&message.data)
            .map_err(|e| bad(log, format!("{topic}: not JSON: {e}")))?;
        let number = |v: &Value, k: &str| {
            v[k].as_f64()
                .ok_or_else(|| bad(log, format!("{topic}: field '{k}' missing")))
        };
        match topic {
            "/tracking_error" => {
                for (j, name) in names.iter().enumerate() {
                    error[j] = number(&v, name)?;
                }
                norms.add(&error, 1.0 / rate_hz);
                cycles += 1;
            }
            "/sched/cycle" => {
                late += number(&v, "late_commands")? as u64;
                overruns += u64::from(v["overrun"].as_bool() == Some(true));
                jitter.push((number(&v, "release_jitter_s")? * 1e9).round().max(0.0) as u64);
            }
            "/net/latency" => channels
                .push(serde_json::from_value(v).map_err(|e| bad(log, format!("{topic}: {e}")))?),
            "/net/links" => links
                .push(serde_json::from_value(v).map_err(|e| bad(log, format!("{topic}: {e}")))?),
            _ => end = Some(v),
        }
    }
    if cycles == 0 {
        return Err(bad(
            log,
            "no /tracking_error messages: is this an xpdcs run log?",
        ));
    }
    let end = end.ok_or_else(|| bad(log, "no /run/end record: the run did not complete (its cycles are still readable with any MCAP viewer)"))?;
    let pacing = get("pacing")?;
    jitter.sort_unstable();
    let realtime = pacing == "realtime";
    let jitter_at = |p: f64| realtime.then(|| quantile(&jitter, p) as f64 * 1e-9);
    Ok(Summary {
        topology: get("topology")?,
        robot: get("robot")?,
        law: get("law")?,
        isolation: get("isolation")?,
        pacing,
        duration_s: cycles as f64 / rate_hz,
        cycles,
        rate_hz,
        joints: names
            .iter()
            .enumerate()
            .map(|(j, name)| JointSummary {
                name: name.clone(),
                l2_paper: norms.l2_paper(j),
                rms: norms.rms(j),
                max_abs: norms.max_abs(j),
            })
            .collect(),
        channels,
        links,
        late_commands: late,
        overruns,
        jitter_p50_s: jitter_at(0.5),
        jitter_p99_s: jitter_at(0.99),
        jitter_max_s: realtime.then(|| jitter.last().copied().unwrap_or(0) as f64 * 1e-9),
        slack_s: end["slack_s"].as_f64().unwrap_or(0.0),
        wall_s: end["wall_s"].as_f64().unwrap_or(0.0),
        realtime_factor: end["realtime_factor"].as_f64().unwrap_or(0.0),
        trajectory_fnv1a: end["trajectory_fnv1a"]
            .as_str()
            .unwrap_or_default()
            .to_string(),
        log_file: Some(log.display().to_string()),
        log_messages: Some(counts),
    })
}

/// The run's metadata record.
fn metadata(log: &std::path::Path, bytes: &[u8]) -> Result<BTreeMap<String, String>, CliError> {
    let summary = mcap::Summary::read(bytes)
        .map_err(|e| bad(log, format!("unreadable MCAP summary ({e}); `mcap recover` rebuilds a killed run's file")))?
        .ok_or_else(|| bad(log, "the file was not finished (no summary); `mcap recover` rebuilds it from its complete chunks"))?;
    for index in &summary.metadata_indexes {
        if index.name == "xpdcs.run" {
            let record = mcap::read::metadata(bytes, index)
                .map_err(|e| bad(log, format!("metadata: {e}")))?;
            return Ok(record.metadata);
        }
    }
    Err(bad(log, "no xpdcs.run metadata: is this an xpdcs run log?"))
}
