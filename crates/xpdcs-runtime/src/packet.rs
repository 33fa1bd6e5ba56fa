//! The one payload every iceoryx2 service carries (`#[repr(C)]`, zero-copy), and the typed
//! messages it encodes. A packet is decoded once, where it is received, into a [`Message`]
//! whose every index is checked against the plan; a malformed packet is an error that names
//! the service it came in on, never a panic.

use iceoryx2::prelude::ZeroCopySend;
use xpdcs_topology::time::Ns;

use crate::error::RunError;
use crate::plan::{Lp, MAX_HOPS, MAX_VALUES, Plan, Process};

/// "No channel": a credit for a forwarder's slot.
const SLOT: u32 = u32::MAX;

/// The tick of a drive the safety monitor gave, not the controller.
pub const MONITOR: u64 = u64::MAX;

mod kind {
    pub const DATA: u32 = 1;
    pub const CREDIT: u32 = 2;
    pub const SENSE: u32 = 3;
    pub const DRIVE: u32 = 4;
    pub const GRANT: u32 = 5;
    pub const DONE: u32 = 6;
    pub const STOP: u32 = 7;
    pub const READY: u32 = 8;
    pub const RECEIPT: u32 = 9;
    pub const ESTIMATES: u32 = 10;
    pub const STAT: u32 = 11;
    pub const BLOCKED: u32 = 12;
    pub const FAILED: u32 = 13;
}

/// The wire format. Its fields mean what each kind's encoder below says.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("xpdcs::Packet")]
#[repr(C)]
pub struct Packet {
    kind: u32,
    a: u32,
    b: u32,
    c: u32,
    /// The sender's sequence number of inter-process messages: orders simultaneous ones.
    order: u64,
    t: [u64; 4],
    wall: u64,
    hops: u32,
    len: u32,
    /// Per hop, or a list: what the kind says.
    aux: [u64; MAX_HOPS],
    hop_end: [u64; MAX_HOPS],
    hop_wall: [u32; MAX_HOPS],
    values: [f64; MAX_VALUES],
}

impl Packet {
    fn new(kind: u32) -> Packet {
        Packet {
            kind,
            a: 0,
            b: 0,
            c: 0,
            order: 0,
            t: [0; 4],
            wall: 0,
            hops: 0,
            len: 0,
            aux: [0; MAX_HOPS],
            hop_end: [0; MAX_HOPS],
            hop_wall: [0; MAX_HOPS],
            values: [0.0; MAX_VALUES],
        }
    }

    fn with_values(mut self, values: &[f64]) -> Packet {
        let n = values.len().min(MAX_VALUES);
        self.values[..n].copy_from_slice(&values[..n]);
        self.len = n as u32;
        self
    }

    fn values(&self) -> &[f64] {
        &self.values[..(self.len as usize).min(MAX_VALUES)]
    }
}

/// One part of a message of a logical channel, crossing one hop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Data {
    pub channel: usize,
    /// The channel's message number at its source.
    pub seq: u64,
    /// The cycle whose sample (or reference) it carries.
    pub tick: u64,
    pub part: usize,
    /// When the source process output it (after its start-up), virtual ns.
    pub sent_ns: Ns,
    /// Hops crossed, this one included, and when each one's transfer ended (virtual ns;
    /// it began the hop's transfer time before).
    pub hops: usize,
    pub hop_end: [Ns; MAX_HOPS],
    /// Wall clock: when the source sent it, when this hop began, and each earlier hop's
    /// wall-clock time through the transport (iceoryx2, or inline the thread's queues), ns.
    pub wall_sent: u64,
    pub wall_hop: u64,
    pub host_hop: [u32; MAX_HOPS],
    pub len: usize,
    pub values: [f64; MAX_VALUES],
    /// A link fault flipped a bit of it (what a receiver's checksum would detect).
    pub corrupt: bool,
}

impl Data {
    /// When this hop's transfer ends: the message is at the hop's receiver.
    pub fn arrival(&self) -> Ns {
        self.hop_end[self.hops - 1]
    }

    pub fn values(&self) -> &[f64] {
        &self.values[..self.len]
    }
}

/// What one logical process reports after a grant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Done {
    /// Its next event, [`xpdcs_topology::NEVER`] if none.
    pub next: Ns,
    /// Its last event processed.
    pub last: Ns,
    /// The earliest message it sent to each LP during the grant: (lp, time).
    pub sent: [(Lp, Ns); MAX_HOPS],
    pub sent_len: usize,
    /// The LPs it sent anything to, events or data, as bits (bit 63: any LP from 63 on),
    /// so that the others need not look at their inputs.
    pub mailed: u64,
}

/// The bit of `lp` in [`Done::mailed`].
pub fn mail_bit(lp: Lp) -> u64 {
    1 << lp.min(63)
}

impl Done {
    pub fn sent(&self) -> &[(Lp, Ns)] {
        &self.sent[..self.sent_len]
    }
}

/// A process of a transputer that is blocked: what it waits for (deadlock reports).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Blocked {
    pub node: usize,
    pub process: Process,
    pub waits_for_node: usize,
    pub waits_for: Process,
    /// The channel it waits on; [`None`] when it waits behind another message on a link.
    pub channel: Option<usize>,
    /// The link direction it waits on, for head-of-line blocking.
    pub dir: Option<usize>,
}

/// End-of-run numbers a transputer hands the engine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stat {
    /// A channel that ends here: messages delivered, overwritten here (`latest`), and the
    /// emulated and wall-clock latency quantiles (p50, p99, max), ns.
    Channel {
        channel: usize,
        delivered: u64,
        overwritten: u64,
        emulated: [u64; 3],
        host: [u64; 3],
    },
    /// A channel that starts here: messages replaced before they left (`latest`).
    Source { channel: usize, overwritten: u64 },
    /// A link direction this node sends on: messages, busy time.
    Sending {
        dir: usize,
        messages: u64,
        busy_ns: u64,
    },
    /// A link direction into this node: wall-clock hop time quantiles, ns.
    Receiving { dir: usize, host: [u64; 3] },
    /// The node: CPU busy time, time blocked in outputs, messages forwarded.
    Node {
        busy_ns: u64,
        blocked_ns: u64,
        forwarded: u64,
    },
    /// An actuator's sampler: samples skipped while it was blocked.
    Sampler { joint: usize, skipped: u64 },
    /// The controller: samples its law used, per joint.
    Used { joint: usize, samples: u64 },
    /// The controller: states its missing-input policy stood in for, per joint.
    Stale { joint: usize, samples: u64 },
    /// Fault `fault` of the plan struck this many messages, samples or events here.
    Fault { fault: usize, affected: u64 },
    /// An actuator's commands its monitor saturated at the effort limit.
    Saturated { joint: usize, commands: u64 },
    /// One action of an actuator's monitor (codes of `SafetyEvent::ALL`, `SafetyAction::ALL`).
    Safety {
        joint: usize,
        at: Ns,
        event: u8,
        action: u8,
        value: f64,
    },
}

/// One packet's worth of ANLCT's estimates after the law of `tick` ran at `at`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatesPart {
    pub at: Ns,
    pub tick: u64,
    /// Which packet: its values start at `part * MAX_VALUES` of the whole.
    pub part: usize,
    pub len: usize,
    pub values: [f64; MAX_VALUES],
}

impl EstimatesPart {
    pub fn values(&self) -> &[f64] {
        &self.values[..self.len]
    }
}

/// What a transputer knows at the end of a run.
#[derive(Debug, Clone, Default)]
pub(crate) struct Final {
    pub stats: Vec<Stat>,
    pub blocked: Vec<Blocked>,
}

/// Every message between actors, decoded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    Data(Data),
    /// The receiver of link direction `dir` accepts one more message: of `channel` at its
    /// destination, or (None) in its forwarder's slot, from `at`.
    Credit {
        dir: usize,
        channel: Option<usize>,
        at: Ns,
    },
    /// The plant's state of joint `joint` at tick `tick`, for a sample that completes at `at`.
    Sense {
        joint: usize,
        tick: u64,
        at: Ns,
        q: f64,
        qd: f64,
    },
    /// Joint `joint`'s motor holds `torque` from `at`; computed from the sample of `tick`
    /// ([`MONITOR`] when the actuator's safety monitor gave it). `brake` > 0: instead of a
    /// torque, dynamic braking with this damping (the torque is then its limit).
    Drive {
        joint: usize,
        tick: u64,
        at: Ns,
        torque: f64,
        brake: f64,
    },
    /// Engine to transputer: handle every event before `horizon`.
    Grant {
        horizon: Ns,
    },
    Done(Done),
    Stop,
    Ready,
    /// A destination's record of a delivered message, for the log.
    Receipt(xpdcs_log::MessageRecord),
    /// A part of the controller's estimates, for the log.
    Estimates(EstimatesPart),
    Stat(Stat),
    Blocked(Blocked),
    /// The transputer failed; the process prints why.
    Failed,
}

/// A packet and the sender's `order` of inter-process messages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Received {
    pub message: Message,
    pub order: u64,
}

impl Message {
    /// The wire form; `order` is the sender's sequence number.
    pub fn encode(&self, order: u64) -> Packet {
        let mut p = match *self {
            Message::Data(d) => {
                let mut p = Packet::new(kind::DATA).with_values(d.values());
                p.a = d.channel as u32;
                p.b = d.part as u32;
                p.t = [d.seq, d.tick, d.sent_ns, d.wall_sent];
                p.wall = d.wall_hop;
                p.hops = d.hops as u32;
                p.hop_end = d.hop_end;
                p.hop_wall = d.host_hop;
                p.c = u32::from(d.corrupt);
                p
            }
            Message::Credit { dir, channel, at } => {
                let mut p = Packet::new(kind::CREDIT);
                p.a = dir as u32;
                p.b = channel.map_or(SLOT, |c| c as u32);
                p.t[0] = at;
                p
            }
            Message::Sense {
                joint,
                tick,
                at,
                q,
                qd,
            } => {
                let mut p = Packet::new(kind::SENSE).with_values(&[q, qd]);
                p.a = joint as u32;
                p.t[0] = tick;
                p.t[1] = at;
                p
            }
            Message::Drive {
                joint,
                tick,
                at,
                torque,
                brake,
            } => {
                let mut p = Packet::new(kind::DRIVE).with_values(&[torque, brake]);
                p.a = joint as u32;
                p.t[0] = tick;
                p.t[1] = at;
                p
            }
            Message::Grant { horizon } => {
                let mut p = Packet::new(kind::GRANT);
                p.t[0] = horizon;
                p
            }
            Message::Done(d) => {
                let mut p = Packet::new(kind::DONE);
                p.t[0] = d.next;
                p.t[1] = d.last;
                p.t[2] = d.mailed;
                p.a = d.sent_len as u32;
                for (i, (lp, at)) in d.sent().iter().enumerate() {
                    p.aux[i] = *lp as u64;
                    p.hop_end[i] = *at;
                }
                p
            }
            Message::Stop => Packet::new(kind::STOP),
            Message::Ready => Packet::new(kind::READY),
            Message::Receipt(r) => {
                let mut p = Packet::new(kind::RECEIPT);
                p.a = r.channel;
                p.t = [r.seq, r.cycle, r.sent_ns, r.delivered_ns];
                p.wall = r.host_ns;
                p.hops = r.hops;
                p.aux = r.hop_start_ns;
                p.hop_end = r.hop_end_ns;
                p.hop_wall = r.host_hop_ns;
                p
            }
            Message::Estimates(e) => {
                let mut p = Packet::new(kind::ESTIMATES).with_values(e.values());
                p.a = e.part as u32;
                p.t[0] = e.at;
                p.t[1] = e.tick;
                p
            }
            Message::Stat(s) => encode_stat(&s),
            Message::Blocked(b) => {
                let mut p = Packet::new(kind::BLOCKED);
                p.a = b.process.code();
                p.b = b.waits_for.code();
                p.t = [
                    b.node as u64,
                    b.waits_for_node as u64,
                    b.channel.map_or(u64::MAX, |c| c as u64),
                    b.dir.map_or(u64::MAX, |d| d as u64),
                ];
                p
            }
            Message::Failed => Packet::new(kind::FAILED),
        };
        p.order = order;
        p
    }

    /// Decode a packet that came in on `service`, checking every index against `plan`.
    pub fn decode(p: &Packet, plan: &Plan, service: &str) -> Result<Received, RunError> {
        let bad = |what: &str| {
            RunError::actor(format!(
                "a malformed packet on '{service}': {what} (kind {}); the sender is not an xpdcs transputer of this run",
                p.kind
            ))
        };
        let index = |v: u64, len: usize, what: &str| {
            usize::try_from(v)
                .ok()
                .filter(|i| *i < len)
                .ok_or_else(|| bad(&format!("{what} {v} is not below {len}")))
        };
        if p.len as usize > MAX_VALUES {
            return Err(bad("more values than a packet holds"));
        }
        let message = match p.kind {
            kind::DATA => {
                let channel = index(u64::from(p.a), plan.channels.len(), "channel")?;
                let c = &plan.channels[channel];
                let part = index(u64::from(p.b), c.parts, "part")?;
                let hops = index(u64::from(p.hops), c.hops.len() + 1, "hop count")?;
                if hops == 0 {
                    return Err(bad("a message that crossed no link"));
                }
                let expected = if part + 1 == c.parts {
                    c.values - part * MAX_VALUES
                } else {
                    MAX_VALUES
                };
                if p.len as usize != expected {
                    return Err(bad("a part of the wrong length"));
                }
                Message::Data(Data {
                    channel,
                    seq: p.t[0],
                    tick: p.t[1],
                    part,
                    sent_ns: p.t[2],
                    hops,
                    hop_end: p.hop_end,
                    wall_sent: p.t[3],
                    wall_hop: p.wall,
                    host_hop: p.hop_wall,
                    len: p.len as usize,
                    values: p.values,
                    corrupt: p.c != 0,
                })
            }
            kind::CREDIT => Message::Credit {
                dir: index(u64::from(p.a), plan.dirs.len(), "link direction")?,
                channel: if p.b == SLOT {
                    None
                } else {
                    Some(index(u64::from(p.b), plan.channels.len(), "channel")?)
                },
                at: p.t[0],
            },
            kind::SENSE | kind::DRIVE => {
                let joint = index(u64::from(p.a), plan.dof(), "joint")?;
                let v = p.values();
                if p.kind == kind::SENSE {
                    let [q, qd] = v else {
                        return Err(bad("a sense without position and velocity"));
                    };
                    Message::Sense {
                        joint,
                        tick: p.t[0],
                        at: p.t[1],
                        q: *q,
                        qd: *qd,
                    }
                } else {
                    let [torque, brake] = v else {
                        return Err(bad("a drive without its torque and braking"));
                    };
                    Message::Drive {
                        joint,
                        tick: p.t[0],
                        at: p.t[1],
                        torque: *torque,
                        brake: *brake,
                    }
                }
            }
            kind::GRANT => Message::Grant { horizon: p.t[0] },
            kind::DONE => {
                let sent_len = index(u64::from(p.a), MAX_HOPS + 1, "destination count")?;
                let mut sent = [(0, 0); MAX_HOPS];
                for (i, slot) in sent.iter_mut().enumerate().take(sent_len) {
                    *slot = (index(p.aux[i], plan.lps(), "destination")?, p.hop_end[i]);
                }
                Message::Done(Done {
                    next: p.t[0],
                    last: p.t[1],
                    sent,
                    sent_len,
                    mailed: p.t[2],
                })
            }
            kind::STOP => Message::Stop,
            kind::READY => Message::Ready,
            kind::RECEIPT => {
                let channel = index(u64::from(p.a), plan.channels.len(), "channel")?;
                index(u64::from(p.hops), MAX_HOPS + 1, "hop count")?;
                Message::Receipt(xpdcs_log::MessageRecord {
                    channel: channel as u32,
                    seq: p.t[0],
                    cycle: p.t[1],
                    sent_ns: p.t[2],
                    delivered_ns: p.t[3],
                    hops: p.hops,
                    hop_start_ns: p.aux,
                    hop_end_ns: p.hop_end,
                    host_ns: p.wall,
                    host_hop_ns: p.hop_wall,
                })
            }
            kind::ESTIMATES => Message::Estimates(EstimatesPart {
                at: p.t[0],
                tick: p.t[1],
                part: p.a as usize,
                len: p.len as usize,
                values: p.values,
            }),
            kind::STAT => Message::Stat(decode_stat(p, plan, &bad)?),
            kind::BLOCKED => {
                let process = Process::from_code(p.a, plan).ok_or_else(|| bad("a process"))?;
                let waits_for = Process::from_code(p.b, plan).ok_or_else(|| bad("a process"))?;
                let nodes = plan.topology.topology.nodes.len();
                Message::Blocked(Blocked {
                    node: index(p.t[0], nodes, "node")?,
                    process,
                    waits_for_node: index(p.t[1], nodes, "node")?,
                    waits_for,
                    channel: (p.t[2] != u64::MAX)
                        .then(|| index(p.t[2], plan.channels.len(), "channel"))
                        .transpose()?,
                    dir: (p.t[3] != u64::MAX)
                        .then(|| index(p.t[3], plan.dirs.len(), "link direction"))
                        .transpose()?,
                })
            }
            kind::FAILED => Message::Failed,
            _ => return Err(bad("an unknown kind")),
        };
        Ok(Received {
            message,
            order: p.order,
        })
    }
}

mod stat {
    pub const CHANNEL: u32 = 0;
    pub const SOURCE: u32 = 1;
    pub const SENDING: u32 = 2;
    pub const RECEIVING: u32 = 3;
    pub const NODE: u32 = 4;
    pub const SAMPLER: u32 = 5;
    pub const USED: u32 = 6;
    pub const FAULT: u32 = 7;
    pub const SATURATED: u32 = 8;
    pub const SAFETY: u32 = 9;
    pub const STALE: u32 = 10;
}

fn encode_stat(s: &Stat) -> Packet {
    let mut p = Packet::new(kind::STAT);
    let (which, index, numbers): (u32, usize, Vec<u64>) = match *s {
        Stat::Channel {
            channel,
            delivered,
            overwritten,
            emulated,
            host,
        } => (
            stat::CHANNEL,
            channel,
            [delivered, overwritten]
                .into_iter()
                .chain(emulated)
                .chain(host)
                .collect(),
        ),
        Stat::Source {
            channel,
            overwritten,
        } => (stat::SOURCE, channel, vec![overwritten]),
        Stat::Sending {
            dir,
            messages,
            busy_ns,
        } => (stat::SENDING, dir, vec![messages, busy_ns]),
        Stat::Receiving { dir, host } => (stat::RECEIVING, dir, host.to_vec()),
        Stat::Node {
            busy_ns,
            blocked_ns,
            forwarded,
        } => (stat::NODE, 0, vec![busy_ns, blocked_ns, forwarded]),
        Stat::Sampler { joint, skipped } => (stat::SAMPLER, joint, vec![skipped]),
        Stat::Used { joint, samples } => (stat::USED, joint, vec![samples]),
        Stat::Stale { joint, samples } => (stat::STALE, joint, vec![samples]),
        Stat::Fault { fault, affected } => (stat::FAULT, fault, vec![affected]),
        Stat::Saturated { joint, commands } => (stat::SATURATED, joint, vec![commands]),
        Stat::Safety {
            joint,
            at,
            event,
            action,
            value,
        } => (
            stat::SAFETY,
            joint,
            vec![at, u64::from(event), u64::from(action), value.to_bits()],
        ),
    };
    p.a = which;
    p.b = index as u32;
    // Counters and ns travel exactly in the integer fields.
    for (i, n) in numbers.iter().enumerate() {
        p.aux[i] = *n;
    }
    p.hops = numbers.len() as u32;
    p
}

fn decode_stat(p: &Packet, plan: &Plan, bad: &dyn Fn(&str) -> RunError) -> Result<Stat, RunError> {
    let n = &p.aux;
    let index = |len: usize| {
        let i = p.b as usize;
        if i < len {
            Ok(i)
        } else {
            Err(bad("a statistic's index"))
        }
    };
    Ok(match p.a {
        stat::CHANNEL => Stat::Channel {
            channel: index(plan.channels.len())?,
            delivered: n[0],
            overwritten: n[1],
            emulated: [n[2], n[3], n[4]],
            host: [n[5], n[6], n[7]],
        },
        stat::SOURCE => Stat::Source {
            channel: index(plan.channels.len())?,
            overwritten: n[0],
        },
        stat::SENDING => Stat::Sending {
            dir: index(plan.dirs.len())?,
            messages: n[0],
            busy_ns: n[1],
        },
        stat::RECEIVING => Stat::Receiving {
            dir: index(plan.dirs.len())?,
            host: [n[0], n[1], n[2]],
        },
        stat::NODE => Stat::Node {
            busy_ns: n[0],
            blocked_ns: n[1],
            forwarded: n[2],
        },
        stat::SAMPLER => Stat::Sampler {
            joint: index(plan.dof())?,
            skipped: n[0],
        },
        stat::USED => Stat::Used {
            joint: index(plan.dof())?,
            samples: n[0],
        },
        stat::STALE => Stat::Stale {
            joint: index(plan.dof())?,
            samples: n[0],
        },
        stat::FAULT => Stat::Fault {
            fault: index(plan.faults.len())?,
            affected: n[0],
        },
        stat::SATURATED => Stat::Saturated {
            joint: index(plan.dof())?,
            commands: n[0],
        },
        stat::SAFETY => {
            let code = |v: u64, len: usize| {
                u8::try_from(v)
                    .ok()
                    .filter(|c| usize::from(*c) < len)
                    .ok_or_else(|| bad("a safety event's code"))
            };
            Stat::Safety {
                joint: index(plan.dof())?,
                at: n[0],
                event: code(n[1], crate::safety::SafetyEvent::ALL.len())?,
                action: code(n[2], crate::safety::SafetyAction::ALL.len())?,
                value: f64::from_bits(n[3]),
            }
        }
        _ => return Err(bad("an unknown statistic")),
    })
}

/// Wall clock in ns since the Unix epoch: comparable across processes on one machine.
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}
