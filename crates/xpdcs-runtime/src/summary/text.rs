//! The summary as a person reads it: the tables `run` and `report` print.

use super::Summary;

impl Summary {
    /// The summary as a person reads it.
    pub fn to_text(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        if self.partial {
            let _ = writeln!(
                s,
                "PARTIAL: the log has no end-of-run records (the run was killed or interrupted): tracking and schedule are of the {:.3} s it holds; latency, links, CPUs and the outcome are unknown",
                self.duration_s
            );
        }
        let _ = writeln!(
            s,
            "{} on '{}' ({} joints), {} over {:.3} s: {} cycles at {} Hz, {} isolation, {} pacing",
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
            "\ntracking error (rad)        L2 eq. 11 as printed          RMS      max |e|   sample to motor (us): predicted  emulated p50    max"
        );
        for j in &self.joints {
            let _ = writeln!(
                s,
                "  {:<24} {:>22.6e} {:>12.6e} {:>12.6e} {:>28.3} {:>14.3} {:>8.3}",
                j.name,
                j.l2_paper,
                j.rms,
                j.max_abs,
                j.predicted_apply_s * 1e6,
                j.apply_delay_p50_s * 1e6,
                j.apply_delay_max_s * 1e6
            );
        }
        let _ = writeln!(
            s,
            "\nlatency per channel, output to input (us)     emulated (virtual time)          host wall clock (iceoryx2)"
        );
        let _ = writeln!(
            s,
            "  {:<16} {:>8} {:>6} {:>10} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
            "channel", "messages", "lost", "predicted", "p50", "p99", "max", "p50", "p99", "max"
        );
        for c in &self.channels {
            let _ = writeln!(
                s,
                "  {:<16} {:>8} {:>6} {:>10.3} {:>9.3} {:>9.3} {:>9.3} {:>9.1} {:>9.1} {:>9.1}",
                c.channel,
                c.messages,
                c.overwritten,
                c.predicted_s * 1e6,
                c.emulated_p50_s * 1e6,
                c.emulated_p99_s * 1e6,
                c.emulated_max_s * 1e6,
                c.host_p50_s * 1e6,
                c.host_p99_s * 1e6,
                c.host_max_s * 1e6
            );
        }
        let _ = writeln!(
            s,
            "\nlinks                messages  busy   host p50/p99/max per hop (us)"
        );
        for l in &self.links {
            let _ = writeln!(
                s,
                "  {:<18} {:>8} {:>5.1}%   {:.1} / {:.1} / {:.1}",
                l.link,
                l.messages,
                l.utilisation * 100.0,
                l.host_p50_s * 1e6,
                l.host_p99_s * 1e6,
                l.host_max_s * 1e6
            );
        }
        let _ = writeln!(s, "\nnodes      cpu busy   blocked in outputs (s)");
        for n in &self.nodes {
            let _ = writeln!(
                s,
                "  {:<8} {:>7.1}%   {:.6}",
                n.name,
                n.cpu_busy * 100.0,
                n.blocked_s
            );
        }
        let _ = writeln!(
            s,
            "\nschedule: achieved {:.1} Hz of {} Hz ({} commands applied, {} late); {} samples unused ({} skipped by blocked samplers)",
            self.achieved_rate_hz,
            self.rate_hz,
            self.commands_applied,
            self.late_commands,
            self.unused_samples,
            self.skipped_samples
        );
        let _ = writeln!(
            s,
            "static model (`xpdcs check`): {}",
            match (self.slack_s, self.predicted_fits) {
                (None, _) => "its cycle deadlocks".to_string(),
                (Some(slack), fits) => format!(
                    "slack {:.1} us per cycle; the cycle {} the period",
                    slack * 1e6,
                    if fits { "fits in" } else { "does not fit in" }
                ),
            }
        );
        if let Some(d) = &self.deadlock {
            let _ = writeln!(s, "DEADLOCK: {}", d.describe());
        }
        let saturated: u64 = self.joints.iter().map(|j| j.saturated_commands).sum();
        let stale: u64 = self.joints.iter().map(|j| j.stale_states).sum();
        let _ = writeln!(
            s,
            "outcome: {}; {saturated} commands saturated at the URDF's effort limits; {stale} states missing when the controller's timeout ran out",
            self.outcome.as_str()
        );
        for f in &self.faults {
            let until = f
                .until_s
                .map_or("the end".to_string(), |u| format!("{u:.6} s"));
            let _ = writeln!(
                s,
                "fault {} on {} from {:.6} s to {until}: struck {}",
                f.kind, f.target, f.from_s, f.affected
            );
        }
        const SHOWN: usize = 20;
        for r in self.safety.iter().take(SHOWN) {
            let _ = writeln!(
                s,
                "safety t = {:.6} s: {} ({}) {} -> {} ({:.4e})",
                r.time_s, r.node, r.joint, r.event, r.action, r.value
            );
        }
        if self.safety.len() > SHOWN {
            let _ = writeln!(
                s,
                "safety: {} more actions (all in --json and on the log's /safety)",
                self.safety.len() - SHOWN
            );
        }
        if let (Some(p50), Some(p99), Some(max)) =
            (self.jitter_p50_s, self.jitter_p99_s, self.jitter_max_s)
        {
            let _ = writeln!(
                s,
                "release jitter: p50 {:.1} us, p99 {:.1} us, max {:.1} us; {} overruns ({})",
                p50 * 1e6,
                p99 * 1e6,
                max * 1e6,
                self.overruns,
                self.scheduling.as_deref().unwrap_or("scheduling unknown")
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
