//! A summary from what the run's actors report at its end.

use xpdcs_topology::time::seconds as s;

use super::{
    ChannelSummary, Deadlock, FaultRecord, JointSummary, LinkSummary, NodeSummary, Outcome,
    SafetyRecord, Summary,
};
use crate::packet::{Final, Stat};
use crate::plan::{Lp, Plan};
use crate::plant::PlantRecord;
use crate::safety::{SafetyAction, SafetyEvent};
use crate::stats::{fingerprint, quantile, quantiles};

/// Everything a summary is made from.
#[derive(Debug)]
pub(crate) struct Parts<'a> {
    pub plan: &'a Plan,
    pub experiment: &'a crate::config::Experiment,
    pub options: &'a crate::options::RunOptions,
    pub record: &'a PlantRecord,
    pub norms: &'a xpdcs_control::ErrorNorms,
    pub finals: &'a [(Lp, Final)],
    pub deadlock: Option<Deadlock>,
    pub wall_s: f64,
    /// Realtime pacing: the scheduling the run got.
    pub scheduling: Option<&'a str>,
}

impl Summary {
    pub(crate) fn new(p: Parts) -> Summary {
        let plan = p.plan;
        let end = plan.end_ns.max(1) as f64;
        let mut channels: Vec<ChannelSummary> = plan
            .channels
            .iter()
            .enumerate()
            .map(|(c, ch)| ChannelSummary {
                channel: ch.channel.label(),
                messages: 0,
                overwritten: 0,
                predicted_s: plan.predicted_latency(c),
                emulated_p50_s: 0.0,
                emulated_p99_s: 0.0,
                emulated_max_s: 0.0,
                host_p50_s: 0.0,
                host_p99_s: 0.0,
                host_max_s: 0.0,
            })
            .collect();
        let mut links: Vec<LinkSummary> = (0..plan.dirs.len())
            .map(|d| LinkSummary {
                link: plan.dir_label(d),
                messages: 0,
                utilisation: 0.0,
                host_p50_s: 0.0,
                host_p99_s: 0.0,
                host_max_s: 0.0,
            })
            .collect();
        let mut nodes: Vec<NodeSummary> = (0..plan.topology.topology.nodes.len())
            .map(|n| NodeSummary {
                name: plan.node_name(n).to_string(),
                cpu_busy: 0.0,
                blocked_s: 0.0,
            })
            .collect();
        let n = plan.dof();
        let (mut used, mut skipped) = (vec![0u64; n], 0u64);
        let mut saturated = vec![0u64; n];
        let mut stale = vec![0u64; n];
        let mut struck = vec![0u64; plan.faults.len()];
        let mut safety: Vec<(u64, usize, SafetyRecord)> = Vec::new();
        for (lp, f) in p.finals {
            for stat in &f.stats {
                match *stat {
                    Stat::Channel {
                        channel,
                        delivered,
                        overwritten,
                        emulated,
                        host,
                    } => {
                        let c = &mut channels[channel];
                        c.messages = delivered;
                        c.overwritten += overwritten;
                        [c.emulated_p50_s, c.emulated_p99_s, c.emulated_max_s] = emulated.map(s);
                        [c.host_p50_s, c.host_p99_s, c.host_max_s] = host.map(s);
                    }
                    Stat::Source {
                        channel,
                        overwritten,
                    } => channels[channel].overwritten += overwritten,
                    Stat::Sending {
                        dir,
                        messages,
                        busy_ns,
                    } => {
                        links[dir].messages = messages;
                        links[dir].utilisation = busy_ns as f64 / end;
                    }
                    Stat::Receiving { dir, host } => {
                        let l = &mut links[dir];
                        [l.host_p50_s, l.host_p99_s, l.host_max_s] = host.map(s);
                    }
                    Stat::Node {
                        busy_ns,
                        blocked_ns,
                        ..
                    } => {
                        nodes[lp - 1].cpu_busy = busy_ns as f64 / end;
                        nodes[lp - 1].blocked_s = s(blocked_ns);
                    }
                    Stat::Sampler { skipped: k, .. } => skipped += k,
                    Stat::Used { joint, samples } => used[joint] = samples,
                    Stat::Stale { joint, samples } => stale[joint] += samples,
                    Stat::Fault { fault, affected } => struck[fault] += affected,
                    Stat::Saturated { joint, commands } => saturated[joint] += commands,
                    Stat::Safety {
                        joint,
                        at,
                        event,
                        action,
                        value,
                    } => safety.push((
                        at,
                        joint,
                        SafetyRecord {
                            time_s: s(at),
                            node: plan.node_name(*lp - 1).to_string(),
                            joint: p.experiment.robot.joints[joint].name.clone(),
                            event: SafetyEvent::ALL[usize::from(event)].as_str().into(),
                            action: SafetyAction::ALL[usize::from(action)].as_str().into(),
                            value,
                        },
                    )),
                }
            }
        }
        // E-stop channels are listed only if one was sent.
        let mut index = 0;
        channels.retain(|c| {
            let keep = plan.channels[index].periodic || c.messages > 0;
            index += 1;
            keep
        });
        let record = p.record;
        let ticks = (record.true_q.len() / n.max(1)) as u64;
        let unused = used.iter().map(|u| ticks.saturating_sub(*u)).sum();
        let joints = p
            .experiment
            .robot
            .joints
            .iter()
            .enumerate()
            .map(|(j, joint)| {
                let [p50, _, max] = quantiles(&mut record.apply_delay_ns[j].clone());
                JointSummary {
                    name: joint.name.clone(),
                    l2_paper: p.norms.l2_paper(j),
                    rms: p.norms.rms(j),
                    max_abs: p.norms.max_abs(j),
                    predicted_apply_s: s(plan.predicted.apply_ns[j]),
                    apply_delay_p50_s: s(p50),
                    apply_delay_max_s: s(max),
                    saturated_commands: saturated[j],
                    stale_states: stale[j],
                }
            })
            .collect();
        // In time order, ties by joint: the same list whichever actor reported first.
        safety.sort_by_key(|(at, joint, _)| (*at, *joint));
        let safety: Vec<SafetyRecord> = safety.into_iter().map(|(_, _, r)| r).collect();
        let outcome = if p.deadlock.is_some() {
            Outcome::Deadlock
        } else if safety
            .iter()
            .any(|r| r.action == SafetyAction::SafeStop.as_str())
        {
            Outcome::SafeStop
        } else {
            Outcome::Completed
        };
        let faults = plan
            .faults
            .iter()
            .zip(&struck)
            .map(|(f, &n)| FaultRecord::new(&f.spec, n))
            .collect();
        let mut jitter: Vec<u64> = record
            .jitter_ns
            .iter()
            .map(|j| (*j).max(0) as u64)
            .collect();
        jitter.sort_unstable();
        let jitter_at = |q: f64| (!jitter.is_empty()).then(|| s(quantile(&jitter, q)));
        let duration_s = plan.cycles as f64 * plan.period();
        Summary {
            topology: plan.topology.topology.name.clone(),
            robot: p.experiment.robot.name.clone(),
            law: p.experiment.controller.name().into(),
            isolation: p.options.isolation.as_str().into(),
            pacing: p.options.pacing.as_str().into(),
            duration_s,
            cycles: plan.cycles,
            rate_hz: plan.clock.rate_hz,
            achieved_rate_hz: record.commands_applied as f64 / n.max(1) as f64 / duration_s,
            joints,
            channels,
            links,
            nodes,
            commands_applied: record.commands_applied,
            late_commands: record.late_commands,
            unused_samples: unused,
            skipped_samples: skipped,
            overruns: record.overruns,
            jitter_p50_s: jitter_at(0.5),
            jitter_p99_s: jitter_at(0.99),
            jitter_max_s: jitter.last().map(|j| s(*j)),
            scheduling: p.scheduling.map(str::to_string),
            slack_s: Some(plan.predicted.slack()).filter(|s| s.is_finite()),
            predicted_fits: plan.predicted.fits(),
            deadlock: p.deadlock,
            outcome,
            faults,
            safety,
            wall_s: p.wall_s,
            realtime_factor: if p.wall_s > 0.0 {
                duration_s / p.wall_s
            } else {
                0.0
            },
            log_file: None,
            log_messages: None,
            partial: false,
            trajectory_fnv1a: format!(
                "{:016x}",
                fingerprint(record.true_q.iter().chain(&record.commanded))
            ),
        }
    }
}
