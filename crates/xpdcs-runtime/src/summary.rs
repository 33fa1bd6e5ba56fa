//! The end-of-run summary: tracking per joint, latency per channel, the schedule.

use serde::{Deserialize, Serialize};
use xpdcs_control::ErrorNorms;

use crate::actors::{ChannelStats, PlantRecord};
use crate::config::Experiment;
use crate::plan::Plan;
use crate::run::RunOptions;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointSummary {
    pub name: String,
    /// Eq. 11 of the paper exactly as printed: (1/t) (integral of e^2 dt)^(1/2), rad.
    pub l2_paper: f64,
    /// Root mean square error, rad.
    pub rms: f64,
    pub max_abs: f64,
}

/// Also the `/net/latency` record of a run log, field for field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LatencySummary {
    pub channel: String,
    pub messages: usize,
    /// The timing model's latency, s.
    pub modeled_s: f64,
    /// Wall clock through iceoryx2, s.
    pub measured_p50_s: f64,
    pub measured_p99_s: f64,
    pub measured_max_s: f64,
}

/// One link direction: the hop latency of the packets that cross it. Also the `/net/links`
/// record of a run log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkSummary {
    /// "from->to" by node names.
    pub link: String,
    pub messages: usize,
    /// The timing model's hop latency (from the previous node's receipt) of the packets
    /// crossing it in one cycle: mean and largest, s.
    pub modeled_mean_s: f64,
    pub modeled_max_s: f64,
    /// Wall clock through iceoryx2, s.
    pub measured_p50_s: f64,
    pub measured_p99_s: f64,
    pub measured_max_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub topology: String,
    pub robot: String,
    pub law: String,
    pub isolation: String,
    pub pacing: String,
    pub duration_s: f64,
    pub cycles: u64,
    pub rate_hz: f64,
    pub joints: Vec<JointSummary>,
    pub channels: Vec<LatencySummary>,
    pub links: Vec<LinkSummary>,
    /// Commands the model lands after the next sample (per command).
    pub late_commands: u64,
    /// Realtime pacing: cycles whose commands came in after the next deadline.
    pub overruns: u64,
    /// Realtime pacing: release jitter (wake-up minus deadline), s.
    pub jitter_p50_s: Option<f64>,
    pub jitter_p99_s: Option<f64>,
    pub jitter_max_s: Option<f64>,
    /// Modeled slack of a cycle to its period, s (negative: commands land late).
    pub slack_s: f64,
    pub wall_s: f64,
    /// Simulated seconds per wall second.
    pub realtime_factor: f64,
    /// FNV-1a of the bits of every true joint position and commanded torque, as hex: equal
    /// fingerprints mean bit-identical runs.
    pub trajectory_fnv1a: String,
    /// The MCAP log and its message count per channel, when the run wrote one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub log_file: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub log_messages: Option<std::collections::BTreeMap<String, u64>>,
}

/// FNV-1a over the bit patterns of `values`.
pub fn fingerprint<'a>(values: impl IntoIterator<Item = &'a f64>) -> u64 {
    values.into_iter().fold(0xcbf2_9ce4_8422_2325u64, |h, v| {
        v.to_bits().to_le_bytes().iter().fold(h, |h, b| {
            (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
        })
    })
}

/// The p-quantile (0..1) of sorted values, nearest rank.
pub fn quantile(sorted: &[u64], p: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

impl Summary {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        plan: &Plan,
        experiment: &Experiment,
        options: &RunOptions,
        record: &PlantRecord,
        norms: &ErrorNorms,
        stats: &[Option<ChannelStats>],
        link_stats: &[Option<ChannelStats>],
        wall_s: f64,
        duration_s: f64,
    ) -> Summary {
        let joints = experiment
            .robot
            .joints
            .iter()
            .enumerate()
            .map(|(j, joint)| JointSummary {
                name: joint.name.clone(),
                l2_paper: norms.l2_paper(j),
                rms: norms.rms(j),
                max_abs: norms.max_abs(j),
            })
            .collect();
        let channels = plan
            .channels
            .iter()
            .enumerate()
            .map(|(i, (c, _, _))| {
                let st = stats.get(i).copied().flatten().unwrap_or_default();
                let (sent, arrived) = plan.modeled(i);
                LatencySummary {
                    channel: c.label(),
                    messages: st.messages,
                    modeled_s: (arrived - sent) as f64 * 1e-9,
                    measured_p50_s: st.p50_ns as f64 * 1e-9,
                    measured_p99_s: st.p99_ns as f64 * 1e-9,
                    measured_max_s: st.max_ns as f64 * 1e-9,
                }
            })
            .collect();
        let nodes = plan.topology.topology.nodes.len();
        let links = plan
            .link_traffic()
            .into_iter()
            .map(|((from, to), crossings)| {
                let st = link_stats
                    .get(from * nodes + to)
                    .copied()
                    .flatten()
                    .unwrap_or_default();
                let max = crossings.iter().copied().max().unwrap_or(0);
                let mean = crossings.iter().sum::<u64>() as f64 / crossings.len().max(1) as f64;
                LinkSummary {
                    link: plan.link_label(from, to),
                    messages: st.messages,
                    modeled_mean_s: mean * 1e-9,
                    modeled_max_s: max as f64 * 1e-9,
                    measured_p50_s: st.p50_ns as f64 * 1e-9,
                    measured_p99_s: st.p99_ns as f64 * 1e-9,
                    measured_max_s: st.max_ns as f64 * 1e-9,
                }
            })
            .collect();
        let mut jitter: Vec<u64> = record
            .jitter_ns
            .iter()
            .map(|j| (*j).max(0) as u64)
            .collect();
        jitter.sort_unstable();
        let jitter_at = |p: f64| (!jitter.is_empty()).then(|| quantile(&jitter, p) as f64 * 1e-9);
        Summary {
            topology: plan.topology.topology.name.clone(),
            robot: experiment.robot.name.clone(),
            law: experiment.controller.kind().as_str().into(),
            isolation: options.isolation.as_str().into(),
            pacing: options.pacing.as_str().into(),
            duration_s,
            cycles: plan.cycles,
            rate_hz: plan.topology.topology.rate_hz,
            joints,
            channels,
            links,
            late_commands: record.late_commands,
            overruns: record.overruns,
            jitter_p50_s: jitter_at(0.5),
            jitter_p99_s: jitter_at(0.99),
            jitter_max_s: jitter.last().map(|j| *j as f64 * 1e-9),
            slack_s: plan.timing.slack(),
            wall_s,
            realtime_factor: if wall_s > 0.0 {
                duration_s / wall_s
            } else {
                0.0
            },
            log_file: None,
            log_messages: None,
            trajectory_fnv1a: format!(
                "{:016x}",
                fingerprint(record.true_q.iter().chain(&record.commanded))
            ),
        }
    }

    /// The summary as a person reads it.
    pub fn to_text(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} on '{}' ({} joints), {} over {:.1} s: {} cycles at {} Hz, {} isolation, {} pacing",
            self.law,
            self.topology,
            self.joints.len(),
            self.robot,
            self.duration_s,
            self.cycles,
            self.rate_hz,
            self.isolation,
            self.pacing
        );
        let _ = writeln!(
            s,
            "\ntracking error (rad)          L2 eq. 11 as printed         RMS      max |e|"
        );
        for j in &self.joints {
            let _ = writeln!(
                s,
                "  {:<26} {:>22.6e} {:>12.6e} {:>12.6e}",
                j.name, j.l2_paper, j.rms, j.max_abs
            );
        }
        let _ = writeln!(
            s,
            "\nlatency per channel (us)   messages   modeled   measured p50      p99      max"
        );
        for c in &self.channels {
            let _ = writeln!(
                s,
                "  {:<24} {:>8} {:>9.1} {:>14.1} {:>8.1} {:>8.1}",
                c.channel,
                c.messages,
                c.modeled_s * 1e6,
                c.measured_p50_s * 1e6,
                c.measured_p99_s * 1e6,
                c.measured_max_s * 1e6
            );
        }
        let _ = writeln!(
            s,
            "\nlatency per link (us)      messages   modeled mean/max   measured p50      p99      max"
        );
        for l in &self.links {
            let _ = writeln!(
                s,
                "  {:<24} {:>8} {:>8.1} {:>8.1} {:>14.1} {:>8.1} {:>8.1}",
                l.link,
                l.messages,
                l.modeled_mean_s * 1e6,
                l.modeled_max_s * 1e6,
                l.measured_p50_s * 1e6,
                l.measured_p99_s * 1e6,
                l.measured_max_s * 1e6
            );
        }
        let _ = writeln!(
            s,
            "\nschedule: modeled slack {:.1} us per cycle; {} late commands; {} overruns",
            self.slack_s * 1e6,
            self.late_commands,
            self.overruns
        );
        if let (Some(p50), Some(p99), Some(max)) =
            (self.jitter_p50_s, self.jitter_p99_s, self.jitter_max_s)
        {
            let _ = writeln!(
                s,
                "release jitter: p50 {:.1} us, p99 {:.1} us, max {:.1} us",
                p50 * 1e6,
                p99 * 1e6,
                max * 1e6
            );
        }
        let _ = writeln!(
            s,
            "wall time {:.3} s, {:.1} simulated seconds per wall second",
            self.wall_s, self.realtime_factor
        );
        if let (Some(file), Some(counts)) = (&self.log_file, &self.log_messages) {
            let total: u64 = counts.values().sum();
            let _ = writeln!(
                s,
                "log: {file} ({total} messages on {} channels)",
                counts.len()
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn quantiles_use_nearest_rank() {
        let v: Vec<u64> = (1..=100).collect();
        assert_eq!(super::quantile(&v, 0.5), 50);
        assert_eq!(super::quantile(&v, 0.99), 99);
        assert_eq!(super::quantile(&[7], 0.99), 7);
        assert_eq!(super::quantile(&[], 0.5), 0);
    }
}
