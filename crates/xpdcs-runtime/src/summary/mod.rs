//! The end-of-run summary: tracking per joint, the emulated network (latency per channel,
//! use of links and CPUs), the schedule, and the emulator's own wall clock, which is never
//! mixed with virtual time: emulated values are `emulated_*`, wall-clock ones `host_*`.

mod build;
mod text;

pub(crate) use build::Parts;

use serde::{Deserialize, Serialize};

pub use crate::faults::FaultRecord;
pub use crate::safety::SafetyRecord;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointSummary {
    pub name: String,
    /// Eq. 11 of the paper exactly as printed: (1/t) (integral of e^2 dt)^(1/2), rad.
    pub l2_paper: f64,
    /// Root mean square error, rad.
    pub rms: f64,
    pub max_abs: f64,
    /// From a command's sample to its application at the motor, s: the static model's,
    /// and the emulated median and largest.
    pub predicted_apply_s: f64,
    pub apply_delay_p50_s: f64,
    pub apply_delay_max_s: f64,
    /// Commands the actuator's monitor saturated at the URDF's effort limit.
    pub saturated_commands: u64,
    /// Cycles the controller computed (or skipped) without this joint's state, by its
    /// `[safety] missing_state` policy.
    pub stale_states: u64,
}

/// One logical channel. Also the `/net/latency` record of a run log, field for field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelSummary {
    pub channel: String,
    /// Messages the receiving process took, and messages replaced by newer ones before
    /// they were taken (`latest`).
    pub messages: u64,
    pub overwritten: u64,
    /// Latency from the sender's output to the receiver's input, s: the static model's
    /// one-cycle prediction (0 for an e-stop, which no cycle carries), and the emulation's
    /// distribution (virtual time).
    pub predicted_s: f64,
    pub emulated_p50_s: f64,
    pub emulated_p99_s: f64,
    pub emulated_max_s: f64,
    /// The emulator's own wall-clock transport time (iceoryx2, or inline the thread's queues), end to end, s.
    pub host_p50_s: f64,
    pub host_p99_s: f64,
    pub host_max_s: f64,
}

/// One link direction. Also the `/net/links` record of a run log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkSummary {
    /// "from->to" by node names.
    pub link: String,
    pub messages: u64,
    /// Fraction of the run's virtual time it was transferring.
    pub utilisation: f64,
    /// Wall-clock time per hop through the transport, s.
    pub host_p50_s: f64,
    pub host_p99_s: f64,
    pub host_max_s: f64,
}

/// One transputer. Also the `/net/nodes` record of a run log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NodeSummary {
    pub name: String,
    /// Fraction of the run's virtual time its CPU was busy.
    pub cpu_busy: f64,
    /// Time its processes spent in outputs waiting for a receiver or a busy link, s.
    pub blocked_s: f64,
}

/// One wait of a deadlock's wait-for cycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Wait {
    pub node: String,
    pub process: String,
    /// "node.process"
    pub waits_for: String,
    pub channel: String,
}

/// Every process blocked, no timer left: when, and the cycle of waits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Deadlock {
    pub time_s: f64,
    pub cycle: u64,
    pub waits: Vec<Wait>,
}

impl Deadlock {
    /// "ctrl.control waits on state0 for act1.forward(act0->act1); ..."
    pub fn describe(&self) -> String {
        let waits: Vec<String> = self
            .waits
            .iter()
            .map(|w| {
                format!(
                    "{}.{} waits on {} for {}",
                    w.node, w.process, w.channel, w.waits_for
                )
            })
            .collect();
        format!(
            "the network deadlocked at t = {:.6} s (cycle {}): {}",
            self.time_s,
            self.cycle,
            waits.join("; ")
        )
    }
}

/// What only the end of the run knows. Also the `/run/end` record of a run log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunEnd {
    pub wall_s: f64,
    pub realtime_factor: f64,
    pub slack_s: Option<f64>,
    pub predicted_fits: bool,
    pub achieved_rate_hz: f64,
    pub unused_samples: u64,
    pub skipped_samples: u64,
    pub trajectory_fnv1a: String,
    pub deadlock: Option<Deadlock>,
    /// Per joint: the delay from sample to application.
    pub apply_s: Vec<ApplyDelay>,
    /// Per joint: commands saturated at the effort limit, and states the controller's
    /// policy stood in for.
    pub saturated_commands: Vec<u64>,
    pub stale_states: Vec<u64>,
    pub outcome: Outcome,
    pub faults: Vec<FaultRecord>,
    pub safety: Vec<SafetyRecord>,
}

/// One joint's delay from sample to command application, s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ApplyDelay {
    /// The static model's.
    pub predicted_s: f64,
    /// The emulated delays' median and largest.
    pub p50_s: f64,
    pub max_s: f64,
}

/// How a run ended. A run that returns a summary completed, safe-stopped or deadlocked;
/// the others are errors, and `xpdcs run --json` prints them as `{outcome, message}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    Completed,
    /// A monitor stopped the arm for good (a position or velocity limit).
    SafeStop,
    Deadlock,
    Diverged,
    Interrupted,
    Failed,
}

impl Outcome {
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Completed => "completed",
            Outcome::SafeStop => "safe-stop",
            Outcome::Deadlock => "deadlock",
            Outcome::Diverged => "diverged",
            Outcome::Interrupted => "interrupted",
            Outcome::Failed => "failed",
        }
    }

    /// The outcome of a run that ended with `e`.
    pub fn of_error(e: &crate::RunError) -> Outcome {
        match e.kind {
            crate::ErrorKind::Diverged => Outcome::Diverged,
            crate::ErrorKind::Interrupted => Outcome::Interrupted,
            crate::ErrorKind::Deadlock => Outcome::Deadlock,
            _ => Outcome::Failed,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub topology: String,
    pub robot: String,
    pub law: String,
    pub isolation: String,
    pub pacing: String,
    pub duration_s: f64,
    pub cycles: u64,
    pub rate_hz: f64,
    /// Commands applied per second and joint: the control rate the network achieved.
    pub achieved_rate_hz: f64,
    pub joints: Vec<JointSummary>,
    pub channels: Vec<ChannelSummary>,
    pub links: Vec<LinkSummary>,
    pub nodes: Vec<NodeSummary>,
    pub commands_applied: u64,
    /// Commands applied after the sample that followed their own.
    pub late_commands: u64,
    /// Samples (per joint, summed) the control law never used: skipped by a blocked
    /// sampler, overwritten (`latest`), or still in flight at the end.
    pub unused_samples: u64,
    /// Of those, samples a blocked sampler never took.
    pub skipped_samples: u64,
    /// Realtime pacing: periods whose events finished after the period's end in wall time.
    pub overruns: u64,
    /// Realtime pacing: release jitter (wake-up minus deadline), s.
    pub jitter_p50_s: Option<f64>,
    pub jitter_p99_s: Option<f64>,
    pub jitter_max_s: Option<f64>,
    /// Realtime pacing: the scheduling the run got ("SCHED_FIFO, memory locked", or what
    /// the OS refused).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scheduling: Option<String>,
    /// The static model's slack of a cycle's last command to its period, s (null if its
    /// cycle deadlocks), and whether its whole cycle fits in the period (then the emulation
    /// repeats it exactly).
    pub slack_s: Option<f64>,
    pub predicted_fits: bool,
    /// Null, or the deadlock that ended the run.
    pub deadlock: Option<Deadlock>,
    /// completed, safe-stop or deadlock (the other outcomes end a run with an error).
    pub outcome: Outcome,
    /// The fault schedule and what each fault struck.
    pub faults: Vec<FaultRecord>,
    /// Every action of the actuators' safety monitors, in time order.
    pub safety: Vec<SafetyRecord>,
    pub wall_s: f64,
    /// Simulated seconds per wall second.
    pub realtime_factor: f64,
    /// FNV-1a of the bits of the true joint positions and commanded torques at every
    /// sample, as hex: equal fingerprints mean bit-identical runs.
    pub trajectory_fnv1a: String,
    /// The MCAP log and its message count per channel, when the run wrote one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub log_file: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub log_messages: Option<std::collections::BTreeMap<String, u64>>,
    /// `report` on a log without its end-of-run records (a killed run, recovered): the
    /// tracking and schedule are the log's, the network's figures and the outcome unknown.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub partial: bool,
}

impl Summary {
    /// The first number of the summary that is not finite, named by its field: such a
    /// summary is a failure, never a result to print.
    pub fn non_finite(&self) -> Option<String> {
        let mut numbers: Vec<(String, f64)> = vec![
            ("duration_s".into(), self.duration_s),
            ("rate_hz".into(), self.rate_hz),
            ("achieved_rate_hz".into(), self.achieved_rate_hz),
            ("wall_s".into(), self.wall_s),
            ("realtime_factor".into(), self.realtime_factor),
        ];
        let optional = [
            ("jitter_p50_s", self.jitter_p50_s),
            ("jitter_p99_s", self.jitter_p99_s),
            ("jitter_max_s", self.jitter_max_s),
            ("slack_s", self.slack_s),
        ];
        numbers.extend(
            optional
                .iter()
                .filter_map(|(k, v)| v.map(|v| (k.to_string(), v))),
        );
        for j in &self.joints {
            let fields = [
                ("l2_paper", j.l2_paper),
                ("rms", j.rms),
                ("max_abs", j.max_abs),
                ("predicted_apply_s", j.predicted_apply_s),
                ("apply_delay_p50_s", j.apply_delay_p50_s),
                ("apply_delay_max_s", j.apply_delay_max_s),
            ];
            numbers.extend(fields.map(|(k, v)| (format!("joints.{}.{k}", j.name), v)));
        }
        for c in &self.channels {
            let fields = [
                ("predicted_s", c.predicted_s),
                ("emulated_p50_s", c.emulated_p50_s),
                ("emulated_p99_s", c.emulated_p99_s),
                ("emulated_max_s", c.emulated_max_s),
                ("host_p50_s", c.host_p50_s),
                ("host_p99_s", c.host_p99_s),
                ("host_max_s", c.host_max_s),
            ];
            numbers.extend(fields.map(|(k, v)| (format!("channels.{}.{k}", c.channel), v)));
        }
        for l in &self.links {
            let fields = [
                ("utilisation", l.utilisation),
                ("host_p50_s", l.host_p50_s),
                ("host_p99_s", l.host_p99_s),
                ("host_max_s", l.host_max_s),
            ];
            numbers.extend(fields.map(|(k, v)| (format!("links.{}.{k}", l.link), v)));
        }
        for n in &self.nodes {
            numbers.push((format!("nodes.{}.cpu_busy", n.name), n.cpu_busy));
            numbers.push((format!("nodes.{}.blocked_s", n.name), n.blocked_s));
        }
        numbers
            .into_iter()
            .find(|(_, v)| !v.is_finite())
            .map(|(k, v)| format!("{k} = {v}"))
    }

    /// The first of the summary's values that no run can have, though finite: a negative
    /// time, rate or delay, a link's or CPU's share outside 0 to 1, or a cycle said to fit
    /// its period with a negative slack (or not to fit with a positive one). What `report`
    /// checks of a log before it prints it.
    pub fn implausible(&self) -> Option<String> {
        let mut never_negative: Vec<(String, f64)> = vec![
            ("duration_s".into(), self.duration_s),
            ("achieved_rate_hz".into(), self.achieved_rate_hz),
            ("wall_s".into(), self.wall_s),
            ("realtime_factor".into(), self.realtime_factor),
        ];
        for j in &self.joints {
            never_negative.push((
                format!("joints.{}.predicted_apply_s", j.name),
                j.predicted_apply_s,
            ));
            never_negative.push((
                format!("joints.{}.apply_delay_p50_s", j.name),
                j.apply_delay_p50_s,
            ));
            never_negative.push((
                format!("joints.{}.apply_delay_max_s", j.name),
                j.apply_delay_max_s,
            ));
        }
        for c in &self.channels {
            never_negative.push((format!("channels.{}.predicted_s", c.channel), c.predicted_s));
            never_negative.push((
                format!("channels.{}.emulated_max_s", c.channel),
                c.emulated_max_s,
            ));
            never_negative.push((format!("channels.{}.host_max_s", c.channel), c.host_max_s));
        }
        let shares = self
            .links
            .iter()
            .map(|l| (format!("links.{}.utilisation", l.link), l.utilisation))
            .chain(
                self.nodes
                    .iter()
                    .map(|n| (format!("nodes.{}.cpu_busy", n.name), n.cpu_busy)),
            );
        for (k, v) in shares {
            if !(0.0..=1.0 + 1e-9).contains(&v) {
                return Some(format!("{k} = {v}"));
            }
        }
        if let Some((k, v)) = never_negative.into_iter().find(|(_, v)| *v < 0.0) {
            return Some(format!("{k} = {v}"));
        }
        match self.slack_s {
            Some(slack) if (slack >= 0.0) != self.predicted_fits => Some(format!(
                "slack_s = {slack} with predicted_fits = {}",
                self.predicted_fits
            )),
            _ => None,
        }
    }

    /// The `/run/end` record.
    pub fn run_end(&self) -> RunEnd {
        RunEnd {
            wall_s: self.wall_s,
            realtime_factor: self.realtime_factor,
            slack_s: self.slack_s,
            predicted_fits: self.predicted_fits,
            achieved_rate_hz: self.achieved_rate_hz,
            unused_samples: self.unused_samples,
            skipped_samples: self.skipped_samples,
            trajectory_fnv1a: self.trajectory_fnv1a.clone(),
            deadlock: self.deadlock.clone(),
            saturated_commands: self.joints.iter().map(|j| j.saturated_commands).collect(),
            stale_states: self.joints.iter().map(|j| j.stale_states).collect(),
            outcome: self.outcome,
            faults: self.faults.clone(),
            safety: self.safety.clone(),
            apply_s: self
                .joints
                .iter()
                .map(|j| ApplyDelay {
                    predicted_s: j.predicted_apply_s,
                    p50_s: j.apply_delay_p50_s,
                    max_s: j.apply_delay_max_s,
                })
                .collect(),
        }
    }
}
