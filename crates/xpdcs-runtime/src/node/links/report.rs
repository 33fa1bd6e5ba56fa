//! What a transputer's links report at the end of a run: per channel, link direction and
//! message its statistics, and, for a deadlock, what each blocked process waits for.

use xpdcs_topology::{ChannelPolicy, NodeId};

use super::Links;
use crate::packet::{Blocked, Stat};
use crate::plan::{Plan, Process};
use crate::stats::quantiles;

impl Links {
    /// End-of-run statistics of the channels, links and messages handled here.
    pub fn stats(&self, plan: &Plan, id: NodeId) -> Vec<Stat> {
        let mut out = Vec::new();
        for (c, e) in self.endpoints.iter().enumerate() {
            if let Some(e) = e {
                out.push(Stat::Channel {
                    channel: c,
                    delivered: e.delivered,
                    overwritten: e.overwritten,
                    emulated: quantiles(&mut e.emulated.clone()),
                    host: quantiles(&mut e.host.clone()),
                });
            }
        }
        for (c, &n) in self.overwritten_here.iter().enumerate() {
            if n > 0 {
                out.push(Stat::Source {
                    channel: c,
                    overwritten: n,
                });
            }
        }
        for o in &self.out {
            out.push(Stat::Sending {
                dir: o.dir,
                messages: o.messages,
                busy_ns: o.busy_ns,
            });
        }
        for (d, samples) in self.host_in.iter().enumerate() {
            if plan.dirs[d].to == id && !samples.is_empty() {
                out.push(Stat::Receiving {
                    dir: d,
                    host: quantiles(&mut samples.clone()),
                });
            }
        }
        out
    }

    /// Who each waiting process here waits for.
    pub fn blocked(&self, plan: &Plan, id: NodeId) -> Vec<Blocked> {
        let mut out = Vec::new();
        let policy = self.policy;
        for o in &self.out {
            for (i, &slot) in o.queue.iter().enumerate() {
                let m = &self.msgs[slot];
                let c = &plan.channels[m.channel];
                let dir = &plan.dirs[o.dir];
                let last = m.hop + 1 == c.hops.len();
                let (node, process, channel, on) = if i > 0 || o.crossing.is_some() {
                    let head = o.crossing.unwrap_or(o.queue[0]);
                    (id, self.msgs[head].owner, None, Some(o.dir))
                } else if last {
                    (dir.to, c.consumer, Some(m.channel), None)
                } else {
                    (dir.to, Process::Forward(o.dir), Some(m.channel), None)
                };
                if policy == ChannelPolicy::Latest && i == 0 && o.crossing.is_none() {
                    continue; // a latest message waits for nobody
                }
                out.push(Blocked {
                    node: id,
                    process: m.owner,
                    waits_for_node: node,
                    waits_for: process,
                    channel,
                    dir: on,
                });
            }
        }
        for (ch, e) in self.endpoints.iter().enumerate() {
            let Some(e) = e else { continue };
            let (Some(process), true) = (e.waiting, e.buffer.is_empty()) else {
                continue;
            };
            let c = &plan.channels[ch];
            if !c.periodic {
                continue; // a monitor listening for an e-stop is idle, not stuck
            }
            let last = c.dirs.len() - 1;
            let (node, sender) = if last == 0 {
                (c.from, c.producer)
            } else {
                (
                    plan.dirs[c.dirs[last]].from,
                    Process::Forward(c.dirs[last - 1]),
                )
            };
            out.push(Blocked {
                node: id,
                process,
                waits_for_node: node,
                waits_for: sender,
                channel: Some(ch),
                dir: None,
            });
        }
        out
    }
}
