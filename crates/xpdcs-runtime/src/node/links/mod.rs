//! A transputer's communication: outputs queued on its link directions, credits from the
//! receivers, forwarding processes, and the receiving end of every channel that ends here.
//!
//! - A link direction carries one message at a time, first come first served. Its head
//!   starts when its receiver accepts it (a credit): the forwarder's slot at the next node,
//!   or at the destination the channel's policy (`sync`: the receiving process has input;
//!   `buffered`: room in its buffer; `latest`: always). Messages behind a waiting head
//!   wait too.
//! - Outputs complete when the first hop's transfer ends, except `latest`, which never
//!   waits: a newer message replaces one of its channel still queued.
//! - The destination's start-up on arrival is high priority, like forwarding.

use std::collections::VecDeque;

use iceoryx2::prelude::Service;
use xpdcs_topology::cpu::Priority;
use xpdcs_topology::{ChannelPolicy, NodeId, Ns};

mod faults;
mod report;

use super::{Callback, Core, EventKind, Job};
use crate::error::RunError;
use crate::faults::Target;
use crate::packet::{Data, Message, wall_ns};
use crate::plan::{MAX_HOPS, MAX_VALUES, Plan, Process, lp_of};

/// A message held by this transputer: being output, forwarded, or received.
#[derive(Debug, Clone)]
pub(crate) struct Msg {
    channel: usize,
    seq: u64,
    tick: u64,
    sent_ns: Ns,
    /// Hops crossed so far: the index of the hop it crosses next.
    hop: usize,
    hop_start: [Ns; MAX_HOPS],
    hop_end: [Ns; MAX_HOPS],
    wall_sent: u64,
    wall_arrived: u64,
    host_hop: [u32; MAX_HOPS],
    /// Sized for the longest message here; this one's values are the first `len`.
    values: Vec<f64>,
    len: usize,
    parts_got: usize,
    /// When it joined its current link direction's queue.
    offered: Ns,
    /// The process it belongs to here: its producer, or the forwarder holding it.
    owner: Process,
    /// A link-down fault has held it (counted once).
    held: bool,
    /// A link fault flipped a bit of it.
    corrupt: bool,
}

/// A link direction this transputer sends on.
#[derive(Debug)]
struct Outgoing {
    dir: usize,
    queue: VecDeque<usize>,
    crossing: Option<usize>,
    /// Free slots of the forwarder at the other end.
    slot_credits: u32,
    messages: u64,
    busy_ns: u64,
    /// The plan's link faults of this direction.
    faults: Vec<usize>,
    /// When a link-down ends, once its wake-up is set.
    resume_at: Option<Ns>,
}

/// The receiving end of a channel that ends here.
#[derive(Debug)]
struct Endpoint {
    waiting: Option<Process>,
    /// Received and not yet input (buffered: up to the depth; latest: the newest).
    buffer: VecDeque<usize>,
    emulated: Vec<u64>,
    host: Vec<u64>,
    delivered: u64,
    overwritten: u64,
}

#[derive(Debug)]
pub(crate) struct Links {
    policy: ChannelPolicy,
    msgs: Vec<Msg>,
    free_slots: Vec<usize>,
    /// Values a slot is sized for: the longest message through here.
    max_values: usize,
    out: Vec<Outgoing>,
    /// Plan link direction -> index into `out`.
    out_of: Vec<Option<usize>>,
    /// Per channel whose last hop leaves here: credits from its receiver.
    credits: Vec<u32>,
    /// Per channel that starts here: the next message number, and messages replaced
    /// before they left (`latest`).
    next_seq: Vec<u64>,
    overwritten_here: Vec<u64>,
    /// Per plan link direction into this node: the forwarder's message, and the
    /// wall-clock time of each hop that ended here.
    forwarding: Vec<Option<usize>>,
    host_in: Vec<Vec<u64>>,
    endpoints: Vec<Option<Endpoint>>,
    pub blocked_ns: u64,
    pub forwarded: u64,
}

impl Links {
    pub fn new(plan: &Plan, id: NodeId) -> Links {
        let policy = plan.policy();
        let cycles = plan.cycles as usize + 1;
        let touches = |c: &crate::plan::ChannelPlan| {
            c.from == id || c.to == id || c.hops.iter().any(|h| h.to == id || h.from == id)
        };
        let max_values = plan
            .channels
            .iter()
            .filter(|c| touches(c))
            .map(|c| c.values)
            .max()
            .unwrap_or(1);
        let depth = match policy {
            ChannelPolicy::Buffered { depth } => depth,
            _ => 1,
        };
        let mut out = Vec::new();
        let mut out_of = vec![None; plan.dirs.len()];
        for (d, dir) in plan.dirs.iter().enumerate() {
            if dir.from == id {
                out_of[d] = Some(out.len());
                out.push(Outgoing {
                    dir: d,
                    queue: VecDeque::with_capacity(8),
                    crossing: None,
                    slot_credits: 1,
                    messages: 0,
                    busy_ns: 0,
                    faults: (0..plan.faults.len())
                        .filter(|&f| plan.faults[f].target == Target::Dir(d))
                        .collect(),
                    resume_at: None,
                });
            }
        }
        let initial = match policy {
            ChannelPolicy::Sync => 0,
            ChannelPolicy::Buffered { depth } => u32::try_from(depth).unwrap_or(u32::MAX),
            ChannelPolicy::Latest => u32::MAX,
        };
        // Credits live at the sender of a channel's last hop.
        let credits = plan
            .channels
            .iter()
            .map(|c| {
                let last = *c.dirs.last().expect("a route has a hop");
                if plan.dirs[last].from == id {
                    initial
                } else {
                    0
                }
            })
            .collect();
        let endpoints = plan
            .channels
            .iter()
            .map(|c| {
                // An e-stop carries one message at most.
                let records = if c.periodic { cycles } else { 1 };
                (c.to == id).then(|| Endpoint {
                    waiting: None,
                    buffer: VecDeque::with_capacity(depth.min(1024) + 1),
                    emulated: Vec::with_capacity(records),
                    host: Vec::with_capacity(records),
                    delivered: 0,
                    overwritten: 0,
                })
            })
            .collect();
        let host_in = plan
            .dirs
            .iter()
            .enumerate()
            .map(|(d, dir)| {
                if dir.to != id {
                    return Vec::new();
                }
                let crossings = plan
                    .channels
                    .iter()
                    .filter(|c| c.periodic && c.dirs.contains(&d))
                    .count();
                Vec::with_capacity(cycles * crossings)
            })
            .collect();
        let slots = 8 + 2 * plan.channels.iter().filter(|c| touches(c)).count() * depth.min(1024);
        let mut links = Links {
            policy,
            msgs: Vec::with_capacity(slots),
            free_slots: Vec::with_capacity(slots),
            max_values,
            out,
            out_of,
            credits,
            next_seq: vec![0; plan.channels.len()],
            overwritten_here: vec![0; plan.channels.len()],
            forwarding: vec![None; plan.dirs.len()],
            host_in,
            endpoints,
            blocked_ns: 0,
            forwarded: 0,
        };
        for _ in 0..slots {
            let slot = links.grow();
            links.free_slots.push(slot);
        }
        links
    }

    fn grow(&mut self) -> usize {
        self.msgs.push(Msg {
            channel: 0,
            seq: 0,
            tick: 0,
            sent_ns: 0,
            hop: 0,
            hop_start: [0; MAX_HOPS],
            hop_end: [0; MAX_HOPS],
            wall_sent: 0,
            wall_arrived: 0,
            host_hop: [0; MAX_HOPS],
            values: vec![0.0; self.max_values],
            len: 0,
            parts_got: 0,
            offered: 0,
            owner: Process::Control,
            held: false,
            corrupt: false,
        });
        self.msgs.len() - 1
    }

    fn alloc(&mut self) -> usize {
        // The slab is sized for what the processes can hold at once; it grows only if that
        // estimate was short, and then keeps its size.
        self.free_slots.pop().unwrap_or_else(|| self.grow())
    }

    pub fn free(&mut self, slot: usize) {
        self.free_slots.push(slot);
    }

    pub fn values(&self, slot: usize) -> &[f64] {
        let m = &self.msgs[slot];
        &m.values[..m.len]
    }

    pub fn tick(&self, slot: usize) -> u64 {
        self.msgs[slot].tick
    }

    pub fn credit(&mut self, dir: usize, channel: Option<usize>) {
        match channel {
            Some(c) => self.credits[c] = self.credits[c].saturating_add(1),
            None => {
                if let Some(o) = self.out_of[dir] {
                    self.out[o].slot_credits += 1;
                }
            }
        }
    }

    /// Take one part of a message; the slot once every part is in.
    pub fn assemble(
        &mut self,
        plan: &Plan,
        assembling: &mut Option<usize>,
        d: &Data,
        wall: u64,
    ) -> Result<Option<usize>, RunError> {
        let c = &plan.channels[d.channel];
        let slot = match *assembling {
            Some(slot) if d.part > 0 => slot,
            None if d.part == 0 => {
                let slot = self.alloc();
                let m = &mut self.msgs[slot];
                m.channel = d.channel;
                m.seq = d.seq;
                m.tick = d.tick;
                m.sent_ns = d.sent_ns;
                m.hop = d.hops;
                m.hop_end = d.hop_end;
                for h in 0..d.hops {
                    m.hop_start[h] = d.hop_end[h] - c.transfer_ns[h];
                }
                m.wall_sent = d.wall_sent;
                m.wall_arrived = wall;
                m.host_hop = d.host_hop;
                let hop_wall = wall.saturating_sub(d.wall_hop);
                m.host_hop[d.hops - 1] = u32::try_from(hop_wall).unwrap_or(u32::MAX);
                m.parts_got = 0;
                m.len = c.values;
                m.held = false;
                m.corrupt = d.corrupt;
                self.host_in[c.dirs[d.hops - 1]].push(hop_wall);
                *assembling = Some(slot);
                slot
            }
            _ => {
                return Err(RunError::actor(format!(
                    "part {} of a message of {} arrived out of order",
                    d.part,
                    c.channel.label()
                )));
            }
        };
        let m = &mut self.msgs[slot];
        if m.parts_got != d.part || m.seq != d.seq || m.channel != d.channel {
            return Err(RunError::actor(format!(
                "part {} of a message of {} arrived out of order",
                d.part,
                c.channel.label()
            )));
        }
        let at = d.part * MAX_VALUES;
        m.values[at..at + d.len].copy_from_slice(d.values());
        m.parts_got += 1;
        if m.parts_got < c.parts {
            return Ok(None);
        }
        *assembling = None;
        Ok(Some(slot))
    }
}

impl<S: Service> Core<S> {
    /// Output `values` on `channel` for the sample of `tick`: a start-up, then the link.
    /// The process hears back through [`Callback::Output`].
    pub fn output(
        &mut self,
        process: Process,
        channel: usize,
        tick: u64,
        values: &[f64],
    ) -> Result<(), RunError> {
        let slot = self.links.alloc();
        let seq = self.links.next_seq[channel];
        self.links.next_seq[channel] += 1;
        let m = &mut self.links.msgs[slot];
        m.channel = channel;
        m.seq = seq;
        m.tick = tick;
        m.hop = 0;
        m.owner = process;
        m.held = false;
        m.corrupt = false;
        m.values[..values.len()].copy_from_slice(values);
        m.len = values.len();
        let ns = self.cpu_model.startup_ns();
        self.cpu(Priority::Low, ns, Job::Startup(slot))
    }

    /// The output's start-up is done: the message joins its first link's queue.
    pub(super) fn offer_output(&mut self, slot: usize) -> Result<(), RunError> {
        self.links.msgs[slot].sent_ns = self.now;
        let channel = self.links.msgs[slot].channel;
        self.offer(slot)?;
        if self.links.policy == ChannelPolicy::Latest {
            self.deferred.push_back(Callback::Output(channel));
        }
        Ok(())
    }

    fn offer(&mut self, slot: usize) -> Result<(), RunError> {
        let m = &mut self.links.msgs[slot];
        m.offered = self.now;
        let (channel, hop) = (m.channel, m.hop);
        let dir = self.plan.channels[channel].dirs[hop];
        let o = self.links.out_of[dir].expect("a hop leaves from its sender");
        let replaced = if self.links.policy == ChannelPolicy::Latest {
            let msgs = &self.links.msgs;
            self.links.out[o]
                .queue
                .iter()
                .position(|&q| msgs[q].channel == channel)
        } else {
            None
        };
        match replaced {
            Some(at) => {
                let old = std::mem::replace(&mut self.links.out[o].queue[at], slot);
                self.links.overwritten_here[channel] += 1;
                self.links.free(old);
            }
            None => self.links.out[o].queue.push_back(slot),
        }
        self.try_start(dir)
    }

    pub(super) fn try_start(&mut self, dir: usize) -> Result<(), RunError> {
        let Some(o) = self.links.out_of[dir] else {
            return Ok(());
        };
        let out = &self.links.out[o];
        let (Some(&slot), None) = (out.queue.front(), out.crossing) else {
            return Ok(());
        };
        let (channel, hop) = (self.links.msgs[slot].channel, self.links.msgs[slot].hop);
        let plan = self.plan.clone();
        if self.link_down(o, slot) {
            return Ok(());
        }
        let c = &plan.channels[channel];
        let last = hop + 1 == c.hops.len();
        let latest = self.links.policy == ChannelPolicy::Latest;
        if last {
            if !latest {
                if self.links.credits[channel] == 0 {
                    return Ok(());
                }
                self.links.credits[channel] -= 1;
            }
        } else {
            if self.links.out[o].slot_credits == 0 {
                return Ok(());
            }
            self.links.out[o].slot_credits -= 1;
        }
        let now = self.now;
        let strike = self.link_faults(o, slot);
        let end = now + c.transfer_ns[hop] + strike.delay_ns;
        let out = &mut self.links.out[o];
        out.queue.pop_front();
        out.crossing = Some(slot);
        out.messages += 1;
        out.busy_ns += end - now;
        if !latest {
            self.links.blocked_ns += now - self.links.msgs[slot].offered;
        }
        if let Some((value, bit)) = strike.corrupt {
            // Values cross the link as 32-bit floats (FLOAT_BYTES): one of those bits flips.
            let m = &mut self.links.msgs[slot];
            let wire = (m.values[value] as f32).to_bits() ^ (1u32 << bit);
            m.values[value] = f64::from(f32::from_bits(wire));
            m.corrupt = true;
        }
        if strike.lost {
            // The receiving interface discards it: nothing reaches the receiver, and the
            // credit it used is free again one acknowledge after the transfer.
            let d = plan.dirs[dir];
            let credit = if last {
                (!latest).then_some(Some(channel))
            } else {
                Some(None)
            };
            if let Some(channel) = credit {
                self.push_local(end + d.ack_ns, EventKind::Credit { dir, channel });
            }
            let m = &mut self.links.msgs[slot];
            m.hop_start[hop] = now;
            m.hop_end[hop] = end;
            self.push_local(end, EventKind::LinkFree(dir));
            return Ok(());
        }
        let m = &mut self.links.msgs[slot];
        m.hop_start[hop] = now;
        m.hop_end[hop] = end;
        let wall = wall_ns();
        if hop == 0 {
            m.wall_sent = wall;
        }
        let mut data = Data {
            channel,
            seq: m.seq,
            tick: m.tick,
            part: 0,
            sent_ns: m.sent_ns,
            hops: hop + 1,
            hop_end: m.hop_end,
            wall_sent: m.wall_sent,
            wall_hop: wall,
            host_hop: m.host_hop,
            len: 0,
            values: [0.0; MAX_VALUES],
            corrupt: m.corrupt,
        };
        let to = lp_of(plan.dirs[dir].to);
        for part in 0..c.parts {
            let values = &self.links.msgs[slot].values;
            let from = part * MAX_VALUES;
            let len = (c.values - from).min(MAX_VALUES);
            data.part = part;
            data.len = len;
            data.values[..len].copy_from_slice(&values[from..from + len]);
            self.send(to, Message::Data(data), end)?;
        }
        self.push_local(end, EventKind::LinkFree(dir));
        Ok(())
    }

    pub(super) fn link_free(&mut self, dir: usize) -> Result<(), RunError> {
        let o = self.links.out_of[dir].expect("a link direction of ours");
        let slot = self.links.out[o].crossing.take().expect("a transfer ended");
        let (channel, hop) = (self.links.msgs[slot].channel, self.links.msgs[slot].hop);
        if self.links.policy != ChannelPolicy::Latest {
            if hop == 0 {
                self.deferred.push_back(Callback::Output(channel));
            } else {
                self.free_forwarder(channel, hop)?;
            }
        }
        self.links.free(slot);
        self.try_start(dir)
    }

    /// The forwarder that sent a message of `channel` on over hop `hop` is free again: a
    /// credit goes back over the hop before.
    fn free_forwarder(&mut self, channel: usize, hop: usize) -> Result<(), RunError> {
        let upstream = self.plan.channels[channel].dirs[hop - 1];
        self.links.forwarding[upstream] = None;
        self.send_credit(upstream, None)
    }

    /// A credit back over `dir` to its sender, which arrives after the acknowledge: for the
    /// forwarder's slot (`channel` None) or for one more message of `channel`.
    fn send_credit(&mut self, dir: usize, channel: Option<usize>) -> Result<(), RunError> {
        let d = self.plan.dirs[dir];
        let at = self.now + d.ack_ns;
        self.send(lp_of(d.from), Message::Credit { dir, channel, at }, at)
    }

    /// A message's transfer into this node ended.
    pub(super) fn arrive(&mut self, slot: usize) -> Result<(), RunError> {
        let m = &self.links.msgs[slot];
        let c = &self.plan.channels[m.channel];
        if m.hop == c.hops.len() {
            let ns = self.cpu_model.startup_ns();
            self.cpu(Priority::High, ns, Job::Receive(slot))
        } else {
            self.links.forwarding[c.dirs[m.hop - 1]] = Some(slot);
            self.links.forwarded += 1;
            let ns = self.cpu_model.forward_ns();
            self.cpu(Priority::High, ns, Job::Forward(slot))
        }
    }

    pub(super) fn forwarded(&mut self, slot: usize) -> Result<(), RunError> {
        let m = &mut self.links.msgs[slot];
        let (channel, hop) = (m.channel, m.hop);
        m.owner = Process::Forward(self.plan.channels[channel].dirs[hop - 1]);
        if self.links.policy == ChannelPolicy::Latest {
            // A latest message never holds its forwarder.
            self.free_forwarder(channel, hop)?;
        }
        self.offer(slot)
    }

    /// The destination's start-up on a message is done: it goes to its receiving process.
    pub(super) fn received(&mut self, slot: usize) -> Result<(), RunError> {
        let channel = self.links.msgs[slot].channel;
        let policy = self.links.policy;
        if self.links.msgs[slot].corrupt && self.plan.topology.topology.protocol.checksum {
            // Its checksum fails: the receiver drops it and waits on, so the credit it
            // used is given again (a buffer slot, or the rendezvous of a waiting input).
            self.links.free(slot);
            return match policy {
                ChannelPolicy::Latest => Ok(()),
                _ => self.give_credit(channel),
            };
        }
        let e = self.links.endpoints[channel]
            .as_mut()
            .expect("a channel that ends here");
        let waiting = e.waiting.is_some() && e.buffer.is_empty();
        match policy {
            ChannelPolicy::Sync | ChannelPolicy::Buffered { .. } if waiting => {
                self.deliver(slot)?;
            }
            ChannelPolicy::Latest if waiting => self.deliver(slot)?,
            ChannelPolicy::Latest => {
                if let Some(old) = e.buffer.pop_front() {
                    e.overwritten += 1;
                    self.links.free(old);
                }
                self.links.endpoints[channel]
                    .as_mut()
                    .expect("checked")
                    .buffer
                    .push_back(slot);
            }
            _ => e.buffer.push_back(slot),
        }
        Ok(())
    }

    fn deliver(&mut self, slot: usize) -> Result<(), RunError> {
        let now = self.now;
        let m = &self.links.msgs[slot];
        let channel = m.channel;
        let e = self.links.endpoints[channel]
            .as_mut()
            .expect("a channel that ends here");
        e.waiting = None;
        e.delivered += 1;
        e.emulated.push(now - m.sent_ns);
        let host = m.wall_arrived.saturating_sub(m.wall_sent);
        e.host.push(host);
        if self.plan.logging {
            let hops = m.hop;
            self.up.push(Message::Receipt(xpdcs_log::MessageRecord {
                channel: channel as u32,
                seq: m.seq,
                cycle: m.tick,
                sent_ns: m.sent_ns,
                delivered_ns: now,
                hops: hops as u32,
                hop_start_ns: m.hop_start,
                hop_end_ns: m.hop_end,
                host_ns: host,
                host_hop_ns: m.host_hop,
            }));
        }
        if matches!(self.links.policy, ChannelPolicy::Buffered { .. }) {
            // Its buffer slot is free again.
            self.give_credit(channel)?;
        }
        self.deferred.push_back(Callback::Input(channel, slot));
        Ok(())
    }

    /// Tell the last hop's sender of `channel` that it may send one more.
    fn give_credit(&mut self, channel: usize) -> Result<(), RunError> {
        let dir = *self.plan.channels[channel].dirs.last().expect("a hop");
        self.send_credit(dir, Some(channel))
    }

    /// `process` executes an input on `channel`; it hears back through
    /// [`Callback::Input`], at once if a message is already buffered here.
    pub fn input(&mut self, process: Process, channel: usize) -> Result<(), RunError> {
        let e = self.links.endpoints[channel]
            .as_mut()
            .expect("a channel that ends here");
        e.waiting = Some(process);
        if let Some(slot) = e.buffer.pop_front() {
            return self.deliver(slot);
        }
        if self.links.policy == ChannelPolicy::Sync {
            self.give_credit(channel)?;
        }
        Ok(())
    }
}
