//! The modeled timeline of one control cycle (DESIGN.md's time model, steps 1-4).
//!
//! - At t = 0 every actuator samples its joint ([`crate::Processor::sample_s`]) and sends its
//!   state; the host sends the cycle's reference.
//! - A message crosses each hop at the link's rate: every byte is an 11-bit data packet
//!   answered by a 2-bit acknowledge ([`BITS_PER_BYTE`] = 13 bit times). Messages in the same
//!   direction of one link queue behind each other (first come, first served; ties in
//!   channel order). An intermediate transputer stores the whole message, then spends its
//!   forwarding time on it; its CPU forwards one message at a time.
//! - Starting each send or receive costs the node's CPU [`crate::Processor::message_startup_s`].
//! - The controller computes once it has every state (`par`), or takes the states one after
//!   another, each last hop waiting for the previous state to be received (`seq`), then
//!   spends `flops / rate` on the law and sends the commands: all at once (`par`), or one
//!   after another (`seq`; with `sync` channels each send waits for its first hop to
//!   complete, the occam rendezvous).
//! - A command is applied when its actuator has received it and driven the motor. The slack
//!   is the period minus the last application: negative slack is a missed deadline.
//! - A split controller sends state and reference to its adaptation node once all states are
//!   in; the adaptation node returns new estimates for the next cycle.

use std::cmp::Ordering;
use std::collections::{BTreeMap, BinaryHeap};

use crate::model::{BoundTopology, ChannelPolicy, Exchange, LinkId, NodeId};
use crate::routes::{Channel, Hop, Route};

/// Bit times per byte on a T800 link: an 11-bit data packet and a 2-bit acknowledge.
pub const BITS_PER_BYTE: f64 = 13.0;

/// Values travel as 32-bit floats, as on the paper's T800s.
pub const FLOAT_BYTES: usize = 4;

/// What the control law costs, for the compute-time model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Workload {
    pub dof: usize,
    /// Flops of one control-law evaluation (the feed-forward and feedback).
    pub control_flops: u64,
    /// Flops of one adaptation update (ANLCT; 0 otherwise). A split controller runs them on
    /// its adaptation node, otherwise the controller runs them after the law.
    pub adaptation_flops: u64,
    /// Values in one estimates message (the adapted parameters).
    pub estimate_values: usize,
}

impl Workload {
    /// Bytes of one message on `channel`.
    pub fn message_bytes(&self, channel: Channel) -> usize {
        let n = self.dof;
        FLOAT_BYTES
            * match channel {
                Channel::State(_) => 2,          // position, velocity
                Channel::Torque(_) => 1,         // torque
                Channel::HostReference => 3 * n, // q_d, qd_d, qdd_d
                Channel::HostLog => 4 * n,       // q, qd, tau, e
                Channel::ToAdaptation => 5 * n,  // q, qd and the reference
                Channel::Estimates => self.estimate_values.max(1),
            }
    }
}

/// One hop of one message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HopTiming {
    pub hop: Hop,
    pub start: f64,
    pub end: f64,
}

/// One message of the cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct MessageTiming {
    pub channel: Channel,
    pub bytes: usize,
    /// When the sender started the send (after its start-up cost), s from t_k.
    pub sent: f64,
    /// When the last byte reached the destination's link.
    pub arrived: f64,
    pub hops: Vec<HopTiming>,
}

impl MessageTiming {
    /// Modeled latency, s.
    pub fn latency(&self) -> f64 {
        self.arrived - self.sent
    }
}

/// The timeline of one cycle, in s from the sampling instant t_k.
#[derive(Debug, Clone, PartialEq)]
pub struct CycleTiming {
    pub period: f64,
    pub messages: Vec<MessageTiming>,
    /// When the controller starts and finishes the control law.
    pub compute_start: f64,
    pub compute_end: f64,
    /// When each joint's command is applied at its motor (chain order).
    pub apply: Vec<f64>,
    /// When the controller holds the adaptation node's new estimates (split controller).
    pub estimates_ready: Option<f64>,
}

impl CycleTiming {
    /// Period minus the last application: negative means commands miss the next sample.
    pub fn slack(&self) -> f64 {
        self.period - self.apply.iter().copied().fold(0.0, f64::max)
    }

    pub fn message(&self, channel: Channel) -> Option<&MessageTiming> {
        self.messages.iter().find(|m| m.channel == channel)
    }

    /// Delay from sampling to application, per joint: what the plant sees.
    pub fn apply_delay(&self, joint: usize) -> f64 {
        self.apply[joint]
    }
}

/// A message in flight through [`Network::transport`].
struct Transit {
    channel: Channel,
    hops: Vec<Hop>,
    bytes: usize,
    sent: f64,
    next: usize,
    done: Vec<HopTiming>,
    /// `seq` exchange: its last hop waits for this transit to arrive.
    after: Option<usize>,
}

/// Event-queue key: earliest time first, then the lower transit index (channel order).
#[derive(PartialEq)]
struct Event(f64, usize);

impl Eq for Event {}
impl PartialOrd for Event {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Event {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}

/// Busy-until times of every CPU and every link direction.
struct Network<'a> {
    bound: &'a BoundTopology,
    cpu_free: Vec<f64>,
    link_free: BTreeMap<(LinkId, NodeId), f64>,
}

impl Network<'_> {
    /// Occupy `node`'s CPU for `duration` from no earlier than `at`; returns the end.
    fn cpu(&mut self, node: NodeId, at: f64, duration: f64) -> f64 {
        let start = at.max(self.cpu_free[node]);
        self.cpu_free[node] = start + duration;
        start + duration
    }

    fn startup(&mut self, node: NodeId, at: f64) -> f64 {
        let cost = self.bound.topology.nodes[node].cpu.message_startup_s;
        self.cpu(node, at, cost)
    }

    fn byte_time(&self, link: LinkId) -> f64 {
        BITS_PER_BYTE / (self.bound.topology.links[link].mbps * 1e6)
    }

    /// Move every transit to its destination, hop by hop, in time order.
    fn transport(&mut self, transits: &mut [Transit]) {
        let mut queue: BinaryHeap<Event> = transits
            .iter()
            .enumerate()
            .map(|(i, t)| Event(t.sent, i))
            .collect();
        let mut parked: BTreeMap<usize, f64> = BTreeMap::new();
        let mut arrived: Vec<Option<f64>> = vec![None; transits.len()];
        while let Some(Event(time, i)) = queue.pop() {
            let last = transits[i].next + 1 == transits[i].hops.len();
            if last && let Some(before) = transits[i].after {
                match arrived[before] {
                    None => {
                        parked.insert(before, time);
                        continue;
                    }
                    Some(t) if t > time => {
                        queue.push(Event(t, i));
                        continue;
                    }
                    Some(_) => {}
                }
            }
            let hop = transits[i].hops[transits[i].next];
            let free = self.link_free.entry((hop.link, hop.from)).or_insert(0.0);
            let start = time.max(*free);
            let end = start + transits[i].bytes as f64 * self.byte_time(hop.link);
            *self
                .link_free
                .get_mut(&(hop.link, hop.from))
                .expect("just inserted") = end;
            let transit = &mut transits[i];
            transit.done.push(HopTiming { hop, start, end });
            transit.next += 1;
            if transit.next == transit.hops.len() {
                arrived[i] = Some(end);
                // Release the transit that waited for this one (seq exchange).
                if let Some(waiting_since) = parked.remove(&i)
                    && let Some(j) = transits.iter().position(|t| t.after == Some(i))
                {
                    queue.push(Event(waiting_since.max(end), j));
                }
            } else {
                let forward = self.bound.topology.nodes[hop.to].cpu.forward_s;
                let ready = self.cpu(hop.to, end, forward);
                queue.push(Event(ready, i));
            }
        }
    }
}

fn transit(route: &Route, bytes: usize, sent: f64) -> Transit {
    Transit {
        channel: route.channel,
        hops: route.hops.clone(),
        bytes,
        sent,
        next: 0,
        done: Vec::new(),
        after: None,
    }
}

fn finish(t: Transit) -> MessageTiming {
    let arrived = t.done.last().map_or(t.sent, |h| h.end);
    MessageTiming {
        channel: t.channel,
        bytes: t.bytes,
        sent: t.sent,
        arrived,
        hops: t.done,
    }
}

impl BoundTopology {
    /// The modeled timeline of one cycle under `workload`.
    pub fn cycle_timing(&self, workload: &Workload) -> CycleTiming {
        let t = &self.topology;
        let routes = self.routes();
        let route = |c: Channel| {
            routes
                .iter()
                .find(|r| r.channel == c)
                .expect("every channel has a route")
        };
        let mut net = Network {
            bound: self,
            cpu_free: vec![0.0; t.nodes.len()],
            link_free: BTreeMap::new(),
        };
        let ctrl = t.controller();
        let seq = t.protocol.exchange == Exchange::Seq;
        let mut messages = Vec::new();

        // Inbound: states (and the host's reference) leave at t = 0 after sampling.
        let mut inbound: Vec<Transit> = Vec::new();
        for (j, &act) in self.actuators.iter().enumerate() {
            let ready = net.cpu(act, 0.0, t.nodes[act].cpu.sample_s);
            let sent = net.startup(act, ready);
            let mut tr = transit(
                route(Channel::State(j)),
                workload.message_bytes(Channel::State(j)),
                sent,
            );
            if seq && j > 0 {
                tr.after = Some(j - 1);
            }
            inbound.push(tr);
        }
        if let Some(host) = t.host() {
            let sent = net.startup(host, 0.0);
            inbound.push(transit(
                route(Channel::HostReference),
                workload.message_bytes(Channel::HostReference),
                sent,
            ));
        }
        net.transport(&mut inbound);
        // The controller takes each arrival (a receive start-up each), in arrival order.
        let mut order: Vec<usize> = (0..inbound.len()).collect();
        order.sort_by(|&a, &b| {
            let (ta, tb) = (
                inbound[a].done.last().unwrap().end,
                inbound[b].done.last().unwrap().end,
            );
            ta.total_cmp(&tb).then(a.cmp(&b))
        });
        let mut all_in: f64 = 0.0;
        for &i in &order {
            let end = inbound[i].done.last().unwrap().end;
            all_in = all_in.max(net.startup(ctrl, end));
        }
        messages.extend(inbound.into_iter().map(finish));

        // A split controller hands state and reference to its adaptation node first.
        let mut estimates_ready = None;
        let adaptation_here = t.adaptation().is_none();
        let mut to_adaptation = Vec::new();
        if let Some(adapt) = t.adaptation() {
            let sent = net.startup(ctrl, all_in);
            to_adaptation.push(transit(
                route(Channel::ToAdaptation),
                workload.message_bytes(Channel::ToAdaptation),
                sent,
            ));
            net.transport(&mut to_adaptation);
            let arrived = to_adaptation[0].done.last().unwrap().end;
            let received = net.startup(adapt, arrived);
            let computed = net.cpu(
                adapt,
                received,
                t.nodes[adapt].cpu.compute_s(workload.adaptation_flops),
            );
            let sent = net.startup(adapt, computed);
            let mut back = vec![transit(
                route(Channel::Estimates),
                workload.message_bytes(Channel::Estimates),
                sent,
            )];
            net.transport(&mut back);
            let back_arrived = back[0].done.last().unwrap().end;
            // The controller takes the estimates when its CPU is next free.
            estimates_ready = Some(back_arrived);
            messages.extend(to_adaptation.into_iter().chain(back).map(finish));
        }

        // The law, then the commands.
        let flops = workload.control_flops
            + if adaptation_here {
                workload.adaptation_flops
            } else {
                0
            };
        let compute_start = all_in.max(net.cpu_free[ctrl]);
        let compute_end = net.cpu(ctrl, compute_start, t.nodes[ctrl].cpu.compute_s(flops));
        let mut outbound: Vec<Transit> = Vec::new();
        let rendezvous = seq && t.protocol.channel == ChannelPolicy::Sync;
        let mut next_send = compute_end;
        for j in 0..self.actuators.len() {
            let sent = net.startup(ctrl, next_send);
            let tr = transit(
                route(Channel::Torque(j)),
                workload.message_bytes(Channel::Torque(j)),
                sent,
            );
            if rendezvous {
                // The next output waits until this one's first hop has been taken.
                let mut one = vec![tr];
                net.transport(&mut one);
                next_send = one[0].done[0].end;
                outbound.extend(one);
            } else {
                next_send = sent;
                outbound.push(tr);
            }
        }
        if !rendezvous {
            net.transport(&mut outbound);
        }
        let mut apply = vec![0.0; self.actuators.len()];
        for (j, &act) in self.actuators.iter().enumerate() {
            let arrived = outbound[j].done.last().unwrap().end;
            let received = net.startup(act, arrived);
            apply[j] = net.cpu(act, received, t.nodes[act].cpu.apply_s);
        }
        messages.extend(outbound.into_iter().map(finish));

        if t.host().is_some() {
            let sent = net.startup(ctrl, next_send);
            let mut log = vec![transit(
                route(Channel::HostLog),
                workload.message_bytes(Channel::HostLog),
                sent,
            )];
            net.transport(&mut log);
            messages.extend(log.into_iter().map(finish));
        }
        if let Some(ready) = estimates_ready {
            // Receiving the estimates costs the controller a start-up once it is free.
            estimates_ready = Some(net.startup(ctrl, ready));
        }
        messages.sort_by_key(|m| m.channel);
        CycleTiming {
            period: t.period(),
            messages,
            compute_start,
            compute_end,
            apply,
            estimates_ready,
        }
    }
}
