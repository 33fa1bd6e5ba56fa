//! The static model of one control cycle: what `xpdcs check` predicts.
//!
//! It follows one cycle of the network from the sample at t_k = 0, assuming the previous
//! cycle left every CPU and link idle and every receiver waiting (the steady state of a
//! network whose cycle fits in its period). The emulator (`xpdcs run`) follows every cycle
//! with nothing assumed; where the assumptions hold the two agree to the nanosecond, because
//! they share the rules below and the CPU model ([`crate::cpu`]).
//!
//! - **Processes** (ARCHITECTURE.md has them as occam): each actuator samples its joint
//!   (`sample_ns`, low priority), starts an output (`startup_ns`, low) and sends its state;
//!   the host starts and sends the cycle's reference. The controller inputs its states (and
//!   the reference, and from the second cycle the estimates) in parallel (`par`) or one
//!   after another (`seq`: estimates, states in joint order, reference), computes
//!   (`flops / rate`, low; a split controller sends state and reference to its adaptation
//!   node alongside), then starts and sends each command (and the host's log record) in
//!   parallel or one after another, and loops back to its inputs. An actuator's driver
//!   drives its motor (`apply_ns`, high priority) when its command arrives.
//! - **Receiving** a message costs its destination a start-up at high priority (the
//!   link's input handling); the receiving process holds it when that is done.
//! - **Forwarding**: a node that is not a message's destination holds it in the one slot of
//!   its forwarding process for that incoming link, spends `forward_ns` (high) on it, and
//!   sends it on.
//! - **Links**: a link direction carries one message at a time, first come first served,
//!   n bytes in n x 13 bit times ([`crate::BITS_PER_BYTE`]). The message at its head starts when
//!   it has been offered, the link is free, and its receiver accepts it (head-of-line
//!   blocking: the ones behind wait). A forwarder accepts when its slot is free; a
//!   destination by the channel's policy: `sync` when the receiving process has executed
//!   its input, `buffered` while its buffer of `depth` has room, `latest` always. That
//!   readiness reaches the sender as a credit after one acknowledge (two bit times).
//! - **Outputs** complete when the first hop's transfer ends (`sync`, `buffered`: the
//!   sending process waits for the link), or right after the start-up (`latest`: a newer
//!   message replaces one still waiting).
//! - **Order of simultaneous events** at one node: messages first (by sender, then in the
//!   order sent), then link transfers ending (by link), then the CPU's job ending.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};

use crate::cpu::{Cpu, Priority, Started};
use crate::model::{BoundTopology, ChannelPolicy, Exchange, NodeId, Role};
use crate::routes::{Channel, Hop};
use xpdcs_time::{NEVER, Ns, seconds};

/// Values travel as 32-bit floats, as on the paper's T800s.
pub const FLOAT_BYTES: usize = 4;

/// The application-level checksum of `[protocol] checksum = true`: a CRC-16 per message.
pub const CHECKSUM_BYTES: usize = 2;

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
    /// Values of one message on `channel`.
    pub fn message_values(&self, channel: Channel) -> usize {
        let n = self.dof;
        match channel {
            Channel::State(_) => 2,          // position, velocity
            Channel::Torque(_) => 1,         // torque
            Channel::HostReference => 3 * n, // q_d, qd_d, qdd_d
            Channel::HostLog => 4 * n,       // q, qd, tau, e
            Channel::ToAdaptation => 5 * n,  // q, qd and the reference
            Channel::Estimates => self.estimate_values.max(1),
            Channel::EStop { .. } => 1, // the joint that stopped
        }
    }

    /// Bytes of one message on `channel`, with a checksum or without.
    pub fn message_bytes(&self, channel: Channel, checksum: bool) -> usize {
        FLOAT_BYTES * self.message_values(channel) + if checksum { CHECKSUM_BYTES } else { 0 }
    }

    /// Flops the controller node computes per cycle (the adaptation moves off it when the
    /// network has an adaptation node).
    pub fn controller_flops(&self, split: bool) -> u64 {
        self.control_flops + if split { 0 } else { self.adaptation_flops }
    }
}

/// One hop of one message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HopTiming {
    pub hop: Hop,
    pub start_ns: Ns,
    pub end_ns: Ns,
}

/// One message of the cycle. Times are ns from t_k; [`NEVER`] if it never got there.
#[derive(Debug, Clone, PartialEq)]
pub struct MessageTiming {
    pub channel: Channel,
    pub bytes: usize,
    /// When the sender offered it (after its start-up).
    pub sent_ns: Ns,
    /// When its last byte reached the destination.
    pub arrived_ns: Ns,
    /// When the receiving process held it (after the destination's start-up).
    pub delivered_ns: Ns,
    pub hops: Vec<HopTiming>,
}

impl MessageTiming {
    /// Modeled latency, from the sender's output to the receiver's input, ns.
    pub fn latency_ns(&self) -> Ns {
        if self.delivered_ns == NEVER {
            return NEVER;
        }
        self.delivered_ns.saturating_sub(self.sent_ns)
    }

    pub fn sent(&self) -> f64 {
        seconds(self.sent_ns)
    }

    pub fn arrived(&self) -> f64 {
        seconds(self.arrived_ns)
    }

    pub fn delivered(&self) -> f64 {
        seconds(self.delivered_ns)
    }

    /// Modeled latency, s.
    pub fn latency(&self) -> f64 {
        seconds(self.latency_ns())
    }
}

/// The timeline of one cycle, ns from the sampling instant t_k.
#[derive(Debug, Clone, PartialEq)]
pub struct CycleTiming {
    pub period_ns: Ns,
    /// Every channel's message, in channel order.
    pub messages: Vec<MessageTiming>,
    /// When the controller starts and finishes the control law.
    pub compute_start_ns: Ns,
    pub compute_end_ns: Ns,
    /// When each joint's command is applied at its motor (chain order).
    pub apply_ns: Vec<Ns>,
    /// When the controller's last output of the cycle completes and it loops back.
    pub loop_ns: Ns,
    /// When the last activity of the cycle (a CPU job, a transfer) ends.
    pub busy_until_ns: Ns,
    /// Processes of the cycle that never finished: the cycle deadlocks.
    pub stuck: Vec<String>,
}

impl CycleTiming {
    pub fn period(&self) -> f64 {
        seconds(self.period_ns)
    }

    /// Period minus the last application: negative means commands miss the next sample.
    pub fn slack(&self) -> f64 {
        let last = self.apply_ns.iter().copied().max().unwrap_or(0);
        if last == NEVER {
            return f64::NEG_INFINITY;
        }
        self.period_ns as f64 * 1e-9 - seconds(last)
    }

    /// Whether the whole cycle is over before the next one starts: the static model's
    /// assumption, and the condition for the emulation to repeat it exactly.
    pub fn fits(&self) -> bool {
        self.stuck.is_empty() && self.busy_until_ns <= self.period_ns
    }

    pub fn message(&self, channel: Channel) -> Option<&MessageTiming> {
        self.messages.iter().find(|m| m.channel == channel)
    }

    /// When joint `joint`'s command is applied, s from t_k.
    pub fn apply(&self, joint: usize) -> f64 {
        seconds(self.apply_ns[joint])
    }

    pub fn compute_start(&self) -> f64 {
        seconds(self.compute_start_ns)
    }

    pub fn compute_end(&self) -> f64 {
        seconds(self.compute_end_ns)
    }
}

/// A CPU job of the cycle: what happens when it ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Task {
    Sample(usize),
    /// The start-up of an output of message `m`.
    Startup(usize),
    /// The destination's start-up on receiving message `m`.
    Receive(usize),
    /// A forwarder's work on message `m`.
    Forward(usize),
    Compute,
    Adapt,
    Apply(usize),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Event {
    /// Message `m`'s transfer on its hop `hop` ended: it is at the hop's receiver.
    Arrive {
        m: usize,
        hop: usize,
    },
    /// A credit for the head of link direction `dir` (a forwarder's slot, or a channel's
    /// receiver at its destination).
    Credit {
        dir: usize,
        channel: Option<usize>,
    },
    /// The sender's side of link direction `dir` is free again.
    LinkFree {
        dir: usize,
    },
    CpuDone,
}

impl Event {
    /// Messages from other nodes first, then transfers ending, then the CPU.
    fn class(&self) -> u8 {
        match self {
            Event::Arrive { .. } | Event::Credit { .. } => 0,
            Event::LinkFree { .. } => 1,
            Event::CpuDone => 2,
        }
    }
}

/// (time, node, class, origin, origin's sequence, event)
type Key = (Ns, NodeId, u8, usize, u64, Event);

/// One link direction seen from its sender.
#[derive(Debug, Default)]
struct Direction {
    from: NodeId,
    to: NodeId,
    link: usize,
    queue: VecDeque<usize>,
    /// The message crossing it now.
    crossing: Option<usize>,
    /// Credits of the forwarder at `to` (one slot).
    slot_credits: u32,
}

struct Sim<'a> {
    bound: &'a BoundTopology,
    policy: ChannelPolicy,
    queue: BinaryHeap<Reverse<Key>>,
    sent: Vec<u64>,
    cpus: Vec<Cpu<Task>>,
    dirs: Vec<Direction>,
    /// Per channel: credits the last-hop sender holds for the channel's receiver.
    channel_credits: Vec<u32>,
    messages: Vec<MessageTiming>,
    routes: Vec<Vec<Hop>>,
    /// Per message: the next hop to cross.
    at_hop: Vec<usize>,
    apply: Vec<Ns>,
    compute: (Ns, Ns),
    loop_ns: Ns,
    busy_until: Ns,
    /// The controller's inputs still missing this cycle, and its outputs still running.
    inputs_missing: Vec<usize>,
    outputs: Vec<usize>,
    outputs_running: usize,
    /// A split controller's state and reference output, still running.
    to_adaptation_running: bool,
    computed: bool,
    done: Vec<bool>,
    workload: Workload,
}

impl BoundTopology {
    /// The modeled timeline of one cycle under `workload`.
    pub fn cycle_timing(&self, workload: &Workload) -> CycleTiming {
        let t = &self.topology;
        let channels = self.channels();
        let routes: Vec<Vec<Hop>> = self.routes().into_iter().map(|r| r.hops).collect();
        let mut dirs: Vec<Direction> = Vec::new();
        for hops in &routes {
            for h in hops {
                if !dirs.iter().any(|d| d.link == h.link && d.from == h.from) {
                    dirs.push(Direction {
                        from: h.from,
                        to: h.to,
                        link: h.link,
                        slot_credits: 1,
                        ..Direction::default()
                    });
                }
            }
        }
        dirs.sort_by_key(|d| (d.from, d.to));
        let messages = channels
            .iter()
            .map(|(c, _, _)| MessageTiming {
                channel: *c,
                bytes: workload.message_bytes(*c, t.protocol.checksum),
                sent_ns: NEVER,
                arrived_ns: NEVER,
                delivered_ns: NEVER,
                hops: Vec::new(),
            })
            .collect();
        let policy = t.protocol.channel;
        let mut sim = Sim {
            bound: self,
            policy,
            queue: BinaryHeap::new(),
            sent: vec![0; t.nodes.len()],
            cpus: (0..t.nodes.len()).map(|_| Cpu::default()).collect(),
            dirs,
            channel_credits: vec![0; channels.len()],
            messages,
            at_hop: vec![0; channels.len()],
            routes,
            apply: vec![NEVER; self.actuators.len()],
            compute: (NEVER, NEVER),
            loop_ns: NEVER,
            busy_until: 0,
            inputs_missing: Vec::new(),
            outputs: Vec::new(),
            outputs_running: 0,
            to_adaptation_running: false,
            computed: false,
            done: vec![false; channels.len()],
            workload: *workload,
        };
        sim.run();
        sim.finish()
    }
}

impl Sim<'_> {
    fn channel(&self, c: Channel) -> Option<usize> {
        self.messages.iter().position(|m| m.channel == c)
    }

    fn node_of(&self, role: Role) -> Option<NodeId> {
        self.bound.topology.with_role(role).next()
    }

    fn cpu_of(&self, node: NodeId) -> crate::Processor {
        self.bound.topology.nodes[node].cpu
    }

    fn push(&mut self, at: Ns, node: NodeId, origin: NodeId, event: Event) {
        let seq = self.sent[origin];
        self.sent[origin] += 1;
        self.queue
            .push(Reverse((at, node, event.class(), origin, seq, event)));
    }

    fn submit(&mut self, now: Ns, node: NodeId, priority: Priority, duration: Ns, task: Task) {
        let started = self.cpus[node].submit(now, priority, duration, task);
        self.started(now, node, started);
    }

    fn started(&mut self, now: Ns, node: NodeId, started: Option<Started<Task>>) {
        if let Some(s) = started {
            if s.tag == Task::Compute && self.compute.0 == NEVER {
                self.compute.0 = now;
            }
            // The CPU's completion is one event per node, rescheduled when a job starts.
            self.push(s.end, node, node, Event::CpuDone);
        }
    }

    fn run(&mut self) {
        let t = &self.bound.topology;
        // Steady state: every receiver waits, so the credits of its input are at the
        // sender: a `sync` receiver's one, a buffer's `depth`. Exceptions under `sync`: with
        // `seq` the controller has executed only its first input, and it inputs the
        // estimates only when it loops back at the end of this cycle.
        let seq = t.protocol.exchange == Exchange::Seq;
        let mut inputs: Vec<usize> = (0..self.bound.actuators.len())
            .filter_map(|j| self.channel(Channel::State(j)))
            .collect();
        inputs.extend(self.channel(Channel::HostReference));
        let initial = self.initial_credits();
        self.channel_credits.fill(initial);
        if self.policy == ChannelPolicy::Sync {
            let not_yet = if seq { &inputs[1..] } else { &[][..] };
            for &c in not_yet.iter().chain(&self.channel(Channel::Estimates)) {
                self.channel_credits[c] = 0;
            }
        }
        self.inputs_missing = inputs;
        for j in 0..self.bound.actuators.len() {
            let act = self.bound.actuators[j];
            let ns = self.cpu_of(act).sample_ns();
            self.submit(0, act, Priority::Low, ns, Task::Sample(j));
        }
        if let Some(host) = self.node_of(Role::Host)
            && let Some(c) = self.channel(Channel::HostReference)
        {
            let ns = self.cpu_of(host).startup_ns();
            self.submit(0, host, Priority::Low, ns, Task::Startup(c));
        }
        while let Some(Reverse((now, node, _, _, _, event))) = self.queue.pop() {
            match event {
                Event::CpuDone => {
                    if self.cpus[node].next_completion() != Some(now) {
                        continue; // rescheduled: the job was preempted
                    }
                    self.busy_until = self.busy_until.max(now);
                    let (task, next) = self.cpus[node].complete().expect("a job runs");
                    self.started(now, node, next);
                    self.task_done(now, node, task);
                }
                Event::Arrive { m, hop } => self.arrive(now, node, m, hop),
                Event::Credit { dir, channel } => {
                    match channel {
                        Some(c) => self.channel_credits[c] += 1,
                        None => self.dirs[dir].slot_credits += 1,
                    }
                    self.try_start(now, dir);
                }
                Event::LinkFree { dir } => {
                    self.busy_until = self.busy_until.max(now);
                    self.link_free(now, dir);
                }
            }
        }
    }

    fn initial_credits(&self) -> u32 {
        match self.policy {
            ChannelPolicy::Sync => 1,
            ChannelPolicy::Buffered { depth } => depth as u32,
            ChannelPolicy::Latest => u32::MAX,
        }
    }

    fn dir_of(&self, hop: &Hop) -> usize {
        self.dirs
            .iter()
            .position(|d| d.link == hop.link && d.from == hop.from)
            .expect("every hop's direction is known")
    }

    /// Message `m` is offered on its next hop at `now`.
    fn offer(&mut self, now: Ns, m: usize) {
        let hop = self.routes[m][self.at_hop[m]];
        let dir = self.dir_of(&hop);
        self.dirs[dir].queue.push_back(m);
        if self.at_hop[m] == 0 && self.policy == ChannelPolicy::Latest {
            // A latest output never waits for the link.
            self.output_done(now, m);
        }
        self.try_start(now, dir);
    }

    fn try_start(&mut self, now: Ns, dir: usize) {
        let d = &self.dirs[dir];
        let Some(&m) = d.queue.front() else { return };
        if d.crossing.is_some() {
            return;
        }
        let last = self.at_hop[m] + 1 == self.routes[m].len();
        let credit = if last {
            self.channel_credits[m] > 0
        } else {
            d.slot_credits > 0
        };
        if !credit {
            return;
        }
        if last {
            if self.policy != ChannelPolicy::Latest {
                self.channel_credits[m] -= 1;
            }
        } else {
            self.dirs[dir].slot_credits -= 1;
        }
        let d = &mut self.dirs[dir];
        d.queue.pop_front();
        d.crossing = Some(m);
        let (from, to) = (d.from, d.to);
        let hop = self.routes[m][self.at_hop[m]];
        let end = now + self.bound.topology.links[hop.link].transfer_ns(self.messages[m].bytes);
        self.messages[m].hops.push(HopTiming {
            hop,
            start_ns: now,
            end_ns: end,
        });
        let h = self.at_hop[m];
        self.push(end, from, from, Event::LinkFree { dir });
        self.push(end, to, from, Event::Arrive { m, hop: h });
    }

    fn link_free(&mut self, now: Ns, dir: usize) {
        let m = self.dirs[dir]
            .crossing
            .take()
            .expect("a message was crossing");
        let hop = self.messages[m].hops.len() - 1;
        if self.policy != ChannelPolicy::Latest {
            if hop == 0 {
                self.output_done(now, m);
            } else {
                self.free_slot(now, m, hop);
            }
        }
        self.try_start(now, dir);
    }

    /// The forwarder that sent message `m` on over its hop `hop` frees its slot: a credit
    /// goes back over the hop before it.
    fn free_slot(&mut self, now: Ns, m: usize, hop: usize) {
        let upstream = self.routes[m][hop - 1];
        let dir = self.dir_of(&upstream);
        let ack = self.bound.topology.links[upstream.link].ack_ns();
        self.push(
            now + ack,
            upstream.from,
            upstream.to,
            Event::Credit { dir, channel: None },
        );
    }

    fn arrive(&mut self, now: Ns, node: NodeId, m: usize, hop: usize) {
        self.at_hop[m] = hop + 1;
        if hop + 1 == self.routes[m].len() {
            self.messages[m].arrived_ns = now;
            let ns = self.cpu_of(node).startup_ns();
            self.submit(now, node, Priority::High, ns, Task::Receive(m));
        } else {
            let ns = self.cpu_of(node).forward_ns();
            self.submit(now, node, Priority::High, ns, Task::Forward(m));
        }
    }

    fn task_done(&mut self, now: Ns, node: NodeId, task: Task) {
        match task {
            Task::Sample(j) => {
                let c = self.channel(Channel::State(j)).expect("a state channel");
                let ns = self.cpu_of(node).startup_ns();
                self.submit(now, node, Priority::Low, ns, Task::Startup(c));
            }
            Task::Startup(m) => {
                self.messages[m].sent_ns = now;
                self.offer(now, m);
            }
            Task::Forward(m) => {
                if self.policy == ChannelPolicy::Latest {
                    // The forwarder hands a latest message on without waiting.
                    let hop = self.at_hop[m];
                    self.free_slot(now, m, hop);
                }
                self.offer(now, m);
            }
            Task::Receive(m) => {
                self.messages[m].delivered_ns = now;
                self.delivered(now, node, m);
            }
            Task::Apply(j) => self.apply[j] = now,
            Task::Compute => {
                self.compute.1 = now;
                self.computed = true;
                self.maybe_outputs(now);
            }
            Task::Adapt => {
                let c = self
                    .channel(Channel::Estimates)
                    .expect("an estimates channel");
                let ns = self.cpu_of(node).startup_ns();
                self.submit(now, node, Priority::Low, ns, Task::Startup(c));
            }
        }
    }

    /// Message `m` reached its receiving process at `now`.
    fn delivered(&mut self, now: Ns, node: NodeId, m: usize) {
        self.done[m] = true;
        match self.messages[m].channel {
            Channel::Torque(j) => {
                let ns = self.cpu_of(node).apply_ns();
                self.submit(now, node, Priority::High, ns, Task::Apply(j));
            }
            Channel::ToAdaptation => {
                let flops = self.workload.adaptation_flops;
                let ns = self.cpu_of(node).compute_ns(flops);
                self.submit(now, node, Priority::Low, ns, Task::Adapt);
            }
            Channel::State(_) | Channel::HostReference => {
                let seq = self.bound.topology.protocol.exchange == Exchange::Seq;
                self.inputs_missing.retain(|&c| c != m);
                if seq && let Some(&next) = self.inputs_missing.first() {
                    self.input(now, next);
                }
                if self.inputs_missing.is_empty() {
                    self.compute(now, node);
                }
            }
            Channel::HostLog | Channel::Estimates | Channel::EStop { .. } => {}
        }
    }

    /// The controller executes its input on channel `c` at `now`: under `sync` its credit
    /// reaches the last hop's sender one acknowledge later.
    fn input(&mut self, now: Ns, c: usize) {
        if self.policy != ChannelPolicy::Sync {
            return; // buffered and latest receivers already accept
        }
        let last = *self.routes[c].last().expect("a route has a hop");
        let dir = self.dir_of(&last);
        let ack = self.bound.topology.links[last.link].ack_ns();
        self.push(
            now + ack,
            last.from,
            last.to,
            Event::Credit {
                dir,
                channel: Some(c),
            },
        );
    }

    fn compute(&mut self, now: Ns, ctrl: NodeId) {
        let split = self.node_of(Role::Adaptation).is_some();
        if let Some(c) = self.channel(Channel::ToAdaptation) {
            self.to_adaptation_running = true;
            let ns = self.cpu_of(ctrl).startup_ns();
            self.submit(now, ctrl, Priority::Low, ns, Task::Startup(c));
        }
        let flops = self.workload.controller_flops(split);
        let ns = self.cpu_of(ctrl).compute_ns(flops);
        self.submit(now, ctrl, Priority::Low, ns, Task::Compute);
    }

    fn output_done(&mut self, now: Ns, m: usize) {
        let channel = self.messages[m].channel;
        if channel == Channel::ToAdaptation {
            self.to_adaptation_running = false;
            self.maybe_outputs(now);
            return;
        }
        if !matches!(channel, Channel::Torque(_) | Channel::HostLog) {
            return;
        }
        self.outputs_running -= 1;
        let seq = self.bound.topology.protocol.exchange == Exchange::Seq;
        if seq && !self.outputs.is_empty() {
            let next = self.outputs.remove(0);
            self.start_output(now, next);
        } else if self.outputs_running == 0 && self.outputs.is_empty() {
            self.loop_ns = now;
            // Looping back, the controller inputs the estimates of this cycle.
            if let Some(c) = self.channel(Channel::Estimates) {
                self.input(now, c);
            }
        }
    }

    /// After the law (and a split controller's exchange) the commands go out.
    fn maybe_outputs(&mut self, now: Ns) {
        if !self.computed || self.to_adaptation_running || !self.outputs.is_empty() {
            return;
        }
        self.computed = false;
        let mut outputs: Vec<usize> = (0..self.bound.actuators.len())
            .filter_map(|j| self.channel(Channel::Torque(j)))
            .collect();
        outputs.extend(self.channel(Channel::HostLog));
        let seq = self.bound.topology.protocol.exchange == Exchange::Seq;
        if seq {
            let first = outputs.remove(0);
            self.outputs = outputs;
            self.start_output(now, first);
        } else {
            for m in outputs {
                self.start_output(now, m);
            }
        }
    }

    fn start_output(&mut self, now: Ns, m: usize) {
        let ctrl = self.bound.topology.controller();
        self.outputs_running += 1;
        let ns = self.cpu_of(ctrl).startup_ns();
        self.submit(now, ctrl, Priority::Low, ns, Task::Startup(m));
    }

    fn finish(self) -> CycleTiming {
        let t = &self.bound.topology;
        let mut stuck = Vec::new();
        for (m, msg) in self.messages.iter().enumerate() {
            if !self.done[m] {
                stuck.push(format!("{} never delivered", msg.channel.label()));
            }
        }
        CycleTiming {
            period_ns: t.clock().tick_ns(1),
            compute_start_ns: self.compute.0,
            compute_end_ns: self.compute.1,
            messages: self.messages,
            apply_ns: self.apply,
            loop_ns: self.loop_ns,
            busy_until_ns: self.busy_until,
            stuck,
        }
    }
}
