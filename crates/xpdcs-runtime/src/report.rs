//! A run's summary rebuilt from its MCAP log alone (`xpdcs report`): tracking norms,
//! late commands and overruns from each sample's `/joint_states`, latency and the rest
//! from the end-of-run records. The file's structure is checked first
//! ([`xpdcs_log::check`]), so the MCAP reader only sees well-formed files; a reader panic
//! on one it still cannot read is contained as that file's error.

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::Value;
use xpdcs_control::ErrorNorms;
use xpdcs_log::schema;

use xpdcs_log::ReadError;

use crate::stats::quantile;
use crate::summary::{ChannelSummary, JointSummary, LinkSummary, NodeSummary, RunEnd, Summary};

/// The summary of the log at `log`; the error says what is wrong with the file.
pub fn summarize(log: &Path) -> Result<Summary, ReadError> {
    let bytes = xpdcs_log::check::read_file(log)?;
    from_log_bytes(log, &bytes)
}

/// The summary of a log's bytes, as if read from `log` (which names it in the summary).
pub fn from_log_bytes(log: &Path, bytes: &[u8]) -> Result<Summary, ReadError> {
    // The structure first, so that the MCAP reader only ever sees a well-formed file.
    xpdcs_log::check::check(bytes)?;
    let read = || from_bytes(log, bytes);
    let summary = xpdcs_log::check::contained(read).unwrap_or_else(Err)?;
    match summary.non_finite().or_else(|| summary.implausible()) {
        Some(field) => Err(ReadError::Content(format!(
            "the log yields a value no run can have ({field}): it is damaged or not written by xpdcs"
        ))),
        None => Ok(summary),
    }
}

/// A [`ReadError::Content`]: the file is whole, but not a run's log this build can read.
macro_rules! content {
    ($($why:tt)*) => {
        ReadError::Content(format!($($why)*))
    };
}

fn from_bytes(log: &Path, bytes: &[u8]) -> Result<Summary, ReadError> {
    let meta = xpdcs_log::run_metadata(bytes)?;
    let get = |k: &str| {
        meta.get(k)
            .cloned()
            .ok_or_else(|| content!("metadata lacks '{k}': is this an xpdcs run log?"))
    };
    let rate_hz: f64 = get("rate_hz")?
        .parse()
        .ok()
        .filter(|r| xpdcs_topology::RATE_HZ.admits(*r))
        .ok_or_else(|| {
            content!(
                "metadata rate_hz is not a rate a run can have ({})",
                xpdcs_topology::RATE_HZ.describe()
            )
        })?;
    // A log thinned by `run --log-topics` or `--log-every` lacks samples the norms need.
    let every = meta.get("log_every").map_or("1", String::as_str);
    let topics = meta.get("log_topics").map_or("all", String::as_str);
    let has = |t: &str| topics == "all" || topics.split(',').any(|w| w == t);
    if every != "1" || !has(schema::JOINT_STATES.0) {
        return Err(content!(
            "written with --log-topics {topics} --log-every {every}: report rebuilds the summary from every sample of {}, which this log thins; `xpdcs export` reads what it holds, and `run --json` printed its summary",
            schema::JOINT_STATES.0
        ));
    }
    let names: Vec<String> = get("joints")?.split(',').map(str::to_string).collect();
    if names.len() > xpdcs_topology::MAX_JOINTS || names.iter().any(String::is_empty) {
        return Err(content!(
            "metadata joints is not a list of joint names: is this an xpdcs run log?"
        ));
    }
    let mut norms = ErrorNorms::new(names.len());
    let mut error = vec![0.0; names.len()];
    let (mut cycles, mut late, mut applied, mut overruns) = (0u64, 0u64, 0u64, 0u64);
    let mut jitter: Vec<u64> = Vec::new();
    let mut channels: Vec<ChannelSummary> = Vec::new();
    let mut links: Vec<LinkSummary> = Vec::new();
    let mut nodes: Vec<NodeSummary> = Vec::new();
    let mut end: Option<RunEnd> = None;
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let stream = mcap::MessageStream::new(bytes).map_err(|e| content!("unreadable MCAP: {e}"))?;
    for message in stream {
        let message = message.map_err(|e| content!("damaged or truncated MCAP ({e})"))?;
        let topic = message.channel.topic.as_str();
        *counts.entry(topic.to_string()).or_insert(0) += 1;
        let wanted = [
            schema::JOINT_STATES.0,
            schema::LATENCY.0,
            schema::LINKS.0,
            schema::NODES.0,
            schema::RUN_END.0,
        ];
        if !wanted.contains(&topic) {
            continue;
        }
        let v: Value = xpdcs_log::decode(&message)?;
        let number = |v: &Value, k: &str| {
            v[k].as_f64()
                .ok_or_else(|| content!("{topic}: field '{k}' missing"))
        };
        match topic {
            t if t == schema::JOINT_STATES.0 => {
                let values = v["error"].as_array().filter(|e| e.len() == names.len());
                let values = values.ok_or_else(|| match v["error"].as_array() {
                    // Logs before /joint_states carried the whole sample had a topic per
                    // quantity, the errors on /tracking_error.
                    Some(e) if !e.is_empty() => content!("{topic}: one error per joint expected"),
                    _ => content!(
                        "{topic} has no tracking errors: the layout of an older xpdcs's logs (a topic per quantity); viewers still read it from its own schemas; rerun the experiment to report it"
                    ),
                })?;
                for (e, value) in error.iter_mut().zip(values) {
                    *e = value
                        .as_f64()
                        .ok_or_else(|| content!("{topic}: an error is not a number"))?;
                }
                norms.add(&error, 1.0 / rate_hz);
                cycles += 1;
                // Counts of one sample: whole, non-negative, and summed without wrapping.
                let count = |k: &str| -> Result<u64, ReadError> {
                    let n = number(&v, k)?;
                    if !(n >= 0.0 && n <= names.len() as f64 && n.fract() == 0.0) {
                        return Err(content!(
                            "{topic}: {k} = {} is not a count of this sample's {} commands: the file is damaged or not written by xpdcs",
                            xpdcs_toml::readable(n),
                            names.len()
                        ));
                    }
                    Ok(n as u64)
                };
                late = late.saturating_add(count("late_commands")?);
                applied = applied.saturating_add(count("commands_applied")?);
                overruns += u64::from(v["overrun"].as_bool() == Some(true));
                jitter.push((number(&v, "release_jitter_s")? * 1e9).round().max(0.0) as u64);
            }
            t if t == schema::LATENCY.0 => channels.push(record(topic, v)?),
            t if t == schema::LINKS.0 => links.push(record(topic, v)?),
            t if t == schema::NODES.0 => nodes.push(record(topic, v)?),
            _ => end = Some(record(topic, v)?),
        }
    }
    if cycles == 0 {
        // The metadata was an xpdcs run's: its run ended before its first sample.
        return Err(content!(
            "no /joint_states messages: the run ended before its first sample (a signal at its start?), so there is nothing to report"
        ));
    }
    // A killed run's log, recovered, has its cycles but not the end-of-run records: its
    // summary is partial, what only the end knows left empty.
    let partial = end.is_none();
    let duration_s = cycles as f64 / rate_hz;
    let end = end.unwrap_or_else(|| RunEnd {
        wall_s: 0.0,
        realtime_factor: 0.0,
        slack_s: None,
        predicted_fits: false,
        achieved_rate_hz: applied as f64 / names.len().max(1) as f64 / duration_s,
        unused_samples: 0,
        skipped_samples: 0,
        trajectory_fnv1a: String::new(),
        deadlock: None,
        apply_s: vec![
            crate::summary::ApplyDelay {
                predicted_s: 0.0,
                p50_s: 0.0,
                max_s: 0.0,
            };
            names.len()
        ],
        saturated_commands: vec![0; names.len()],
        stale_states: vec![0; names.len()],
        outcome: crate::summary::Outcome::Interrupted,
        faults: Vec::new(),
        safety: Vec::new(),
    });
    let per_joint = [
        end.apply_s.len(),
        end.saturated_commands.len(),
        end.stale_states.len(),
    ];
    if per_joint.iter().any(|&n| n != names.len()) {
        return Err(content!(
            "/run/end: one delay, saturation and stale count per joint expected"
        ));
    }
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
        duration_s,
        cycles,
        rate_hz,
        achieved_rate_hz: end.achieved_rate_hz,
        joints: names
            .iter()
            .enumerate()
            .map(|(j, name)| JointSummary {
                name: name.clone(),
                l2_paper: norms.l2_paper(j),
                rms: norms.rms(j),
                max_abs: norms.max_abs(j),
                predicted_apply_s: end.apply_s[j].predicted_s,
                apply_delay_p50_s: end.apply_s[j].p50_s,
                apply_delay_max_s: end.apply_s[j].max_s,
                saturated_commands: end.saturated_commands[j],
                stale_states: end.stale_states[j],
            })
            .collect(),
        channels,
        links,
        nodes,
        commands_applied: applied,
        late_commands: late,
        unused_samples: end.unused_samples,
        skipped_samples: end.skipped_samples,
        overruns,
        jitter_p50_s: jitter_at(0.5),
        jitter_p99_s: jitter_at(0.99),
        jitter_max_s: realtime.then(|| jitter.last().copied().unwrap_or(0) as f64 * 1e-9),
        scheduling: meta.get("scheduling").cloned(),
        slack_s: end.slack_s,
        predicted_fits: end.predicted_fits,
        deadlock: end.deadlock,
        outcome: end.outcome,
        faults: end.faults,
        safety: end.safety,
        wall_s: end.wall_s,
        realtime_factor: end.realtime_factor,
        trajectory_fnv1a: end.trajectory_fnv1a,
        log_file: Some(log.display().to_string()),
        log_messages: Some(counts),
        partial,
    })
}

/// An end-of-run record as the summary type it was written from.
fn record<T: serde::de::DeserializeOwned>(topic: &str, v: Value) -> Result<T, ReadError> {
    serde_json::from_value(v).map_err(|e| {
        // A field this xpdcs writes and the file lacks: a log of an older layout.
        if e.to_string().starts_with("missing field") {
            content!(
                "{topic}: {e}: this log has an older layout than this xpdcs writes; report reads its own layout, so rerun the experiment (export reads any layout's messages)"
            )
        } else {
            content!("{topic}: {e}")
        }
    })
}
