//! One transputer as a logical process: its CPU, its link engines, its forwarding
//! processes, and its program's processes, in virtual time.
//!
//! An actor only acts when the engine grants it time: [`Transputer::advance`] handles every
//! event before the horizon, in the order (time, class, origin, sequence), and reports its
//! next event. Events of one instant come as: messages from other actors (by sender, then in
//! the order sent), link transfers ending, the CPU's job ending, timers. A [`Program`] (the
//! built-in ones are `crate::roles`) sees only [`Core`]'s occam-like primitives: compute, wait for a timer,
//! output on a channel, input from a channel.

mod links;
mod program;

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};

use iceoryx2::prelude::Service;
use xpdcs_topology::cpu::{Cpu, Priority, Started};
use xpdcs_topology::{NEVER, NodeId, Ns, Processor};

use crate::error::RunError;
use crate::faults::{FaultKind, Target};
use crate::packet::{Blocked, Done, MONITOR, Message, Stat, wall_ns};
use crate::plan::{Lp, MAX_HOPS, MAX_VALUES, PLANT, Plan, lp_of};
use crate::transport::{Fabric, Input, Outlet, Ports, Qos};

pub(crate) use program::{Callback, Program, RoleJob, Timer};

/// A CPU job: what happens when it ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Job {
    Role(RoleJob),
    /// The start-up of an output of the message in the slot.
    Startup(usize),
    /// The destination's start-up on receiving the message in the slot.
    Receive(usize),
    /// Forwarding the message in the slot.
    Forward(usize),
    /// Driving the motor: the plant is told when the job starts, since it ends then plus
    /// `apply_ns` for certain (high priority is never preempted). `tick` is
    /// [`MONITOR`] for the safety monitor's own actions, `brake` > 0 for dynamic braking.
    Apply {
        joint: usize,
        torque: f64,
        brake: f64,
        tick: u64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum EventKind {
    /// A message's last part arrived: it is at this hop's receiver.
    Arrive(usize),
    Credit {
        dir: usize,
        channel: Option<usize>,
    },
    LinkFree(usize),
    /// A link-down fault on this direction ended.
    LinkUp(usize),
    CpuDone(u64),
    Timer(Timer),
}

impl EventKind {
    fn class(&self) -> u8 {
        match self {
            EventKind::Arrive(_) | EventKind::Credit { .. } => 0,
            EventKind::LinkFree(_) | EventKind::LinkUp(_) => 1,
            EventKind::CpuDone(_) => 2,
            EventKind::Timer(_) => 3,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Event {
    key: (Ns, u8, Lp, u64),
    kind: EventKind,
}

impl PartialEq for Event {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key
    }
}
impl Eq for Event {}
impl PartialOrd for Event {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Event {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.key.cmp(&other.key)
    }
}

/// A sample of the plant an actuator's sampler reads: (tick, q, qd).
type Sense = (u64, f64, f64);

/// Everything of a transputer but its program: what the program's processes act through.
pub(crate) struct Core<S: Service> {
    pub plan: std::sync::Arc<Plan>,
    pub id: NodeId,
    lp: Lp,
    pub cpu_model: Processor,
    now: Ns,
    events: BinaryHeap<Reverse<Event>>,
    local_seq: u64,
    send_seq: u64,
    cpu: Cpu<Job>,
    cpu_generation: u64,
    links: links::Links,
    /// Callbacks for the program, in order, handed over after each event.
    deferred: VecDeque<Callback>,
    senses: VecDeque<Sense>,
    /// The earliest message sent to each LP since the last grant, and to whom anything was.
    sent_min: Vec<Ns>,
    mailed: u64,
    /// Log records for the engine: `Message::Receipt` and `Message::Estimates`.
    pub up: Vec<Message>,
    inputs: Vec<(Lp, Input<S>)>,
    /// Outlets to each neighbour (by node id) and, for an actuator, the drive wire.
    outlets: Vec<Option<Outlet<S>>>,
    drive: Option<Outlet<S>>,
    /// Each input's message being assembled from its parts.
    assembling: Vec<Option<usize>>,
    started: bool,
    /// Per fault of the plan: messages, samples or events it struck here.
    fault_hits: Vec<u64>,
    /// The plan's faults of this node (crash, stall).
    node_faults: Vec<usize>,
}

/// A transputer: its program and everything else.
pub struct Transputer<S: Service> {
    program: Box<dyn Program<S>>,
    core: Core<S>,
    ports: Ports<S>,
}

impl<S: Service> std::fmt::Debug for Transputer<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Transputer")
            .field("node", &self.core.plan.node_name(self.core.id))
            .finish_non_exhaustive()
    }
}

impl<S: Service> Transputer<S> {
    pub(crate) fn new(
        fabric: Fabric,
        plan: std::sync::Arc<Plan>,
        id: NodeId,
        program: Box<dyn Program<S>>,
    ) -> Result<Self, RunError> {
        let lp = lp_of(id);
        let ports = Ports::<S>::new(fabric, &plan.actor_name(lp))?;
        let mut inputs = Vec::new();
        let mut outlets: Vec<Option<Outlet<S>>> = (0..plan.topology.topology.nodes.len())
            .map(|_| None)
            .collect();
        for nb in plan.neighbours(id) {
            inputs.push((
                lp_of(nb),
                ports.listen(&plan.link_service(nb, id), Qos::Data)?,
            ));
            outlets[nb] = Some(ports.outlet(
                &plan.link_service(id, nb),
                &plan.actor_name(lp_of(nb)),
                Qos::Data,
            )?);
        }
        let mut drive = None;
        if let Some(j) = plan.joint_of(id) {
            inputs.push((PLANT, ports.listen(&Plan::sense_service(j), Qos::Sense)?));
            drive =
                Some(ports.outlet(&Plan::drive_service(j), &plan.actor_name(PLANT), Qos::Data)?);
        }
        let assembling = vec![None; inputs.len()];
        let cpu_model = plan.topology.topology.nodes[id].cpu;
        let core = Core {
            links: links::Links::new(&plan, id),
            cpu_model,
            now: 0,
            events: BinaryHeap::with_capacity(64),
            local_seq: 0,
            send_seq: 0,
            cpu: Cpu::with_capacity(16),
            cpu_generation: 0,
            deferred: VecDeque::with_capacity(16),
            senses: VecDeque::with_capacity(8),
            sent_min: vec![NEVER; plan.lps()],
            mailed: 0,
            up: Vec::with_capacity(64),
            inputs,
            outlets,
            drive,
            assembling,
            started: false,
            fault_hits: vec![0; plan.faults.len()],
            node_faults: (0..plan.faults.len())
                .filter(|&f| plan.faults[f].target == Target::Node(id))
                .collect(),
            lp,
            id,
            plan,
        };
        Ok(Transputer {
            program,
            core,
            ports,
        })
    }

    pub fn ports(&self) -> &Ports<S> {
        &self.ports
    }

    /// Whether every outlet has its receiver (the handshake before the run).
    pub fn connected(&self) -> bool {
        self.core.outlets.iter().flatten().all(Outlet::connected)
            && self.core.drive.as_ref().is_none_or(Outlet::connected)
    }

    pub fn lp(&self) -> Lp {
        self.core.lp
    }

    /// Handle every event before `horizon`; report the next one and what was sent. Only
    /// the inputs from the LPs in `mail` (`crate::packet::mail_bit`s) are read: nothing
    /// else can be in them.
    pub fn advance(&mut self, horizon: Ns, mail: u64) -> Result<Done, RunError> {
        self.core.sent_min.fill(NEVER);
        self.core.mailed = 0;
        if !self.core.started {
            self.core.started = true;
            self.program.start(&mut self.core)?;
            self.dispatch()?;
        }
        if mail != 0 {
            self.core.drain(mail)?;
        }
        while let Some(Reverse(e)) = self.core.events.peek().copied() {
            if e.key.0 >= horizon {
                break;
            }
            self.core.events.pop();
            if self.core.struck(e) {
                continue;
            }
            self.core.now = e.key.0;
            self.core.handle(e.kind)?;
            self.dispatch()?;
        }
        let mut done = Done {
            next: self.core.next_event(),
            last: self.core.now,
            sent: [(0, 0); MAX_HOPS],
            sent_len: 0,
            mailed: self.core.mailed,
        };
        for (lp, &at) in self.core.sent_min.iter().enumerate() {
            if at != NEVER && done.sent_len < MAX_HOPS {
                done.sent[done.sent_len] = (lp, at);
                done.sent_len += 1;
            }
        }
        Ok(done)
    }

    /// Hand the program what happened, until nothing more follows at this instant.
    fn dispatch(&mut self) -> Result<(), RunError> {
        while let Some(cb) = self.core.deferred.pop_front() {
            self.program.on(cb, &mut self.core)?;
            if let Callback::Input(_, slot) = cb {
                self.core.links.free(slot);
            }
        }
        Ok(())
    }

    /// The log records made since the last call.
    pub fn take_up(&mut self) -> std::vec::Drain<'_, Message> {
        self.core.up.drain(..)
    }

    /// End-of-run statistics.
    pub fn stats(&self) -> Vec<Stat> {
        let mut out = self.core.links.stats(&self.core.plan, self.core.id);
        for (fault, &affected) in self.core.fault_hits.iter().enumerate() {
            if affected > 0 {
                out.push(Stat::Fault { fault, affected });
            }
        }
        out.push(Stat::Node {
            busy_ns: self.core.cpu.busy_until(self.core.plan.end_ns),
            blocked_ns: self.core.links.blocked_ns,
            forwarded: self.core.links.forwarded,
        });
        out.extend(self.program.stats());
        out
    }

    /// The processes that wait on a channel, and for whom (a deadlock's report).
    pub fn blocked(&self) -> Vec<Blocked> {
        self.core.links.blocked(&self.core.plan, self.core.id)
    }
}

impl<S: Service> Core<S> {
    pub fn now(&self) -> Ns {
        self.now
    }

    fn next_event(&self) -> Ns {
        if !self.started {
            return 0;
        }
        self.events.peek().map_or(NEVER, |Reverse(e)| e.key.0)
    }

    /// Whether a node fault takes event `e`: a crashed node drops it, a stalled one handles
    /// it when the stall ends (in the order it would have had).
    fn struck(&mut self, e: Event) -> bool {
        let at = e.key.0;
        for i in 0..self.node_faults.len() {
            let f = self.node_faults[i];
            let fault = &self.plan.faults[f];
            if !fault.active(at) {
                continue;
            }
            self.fault_hits[f] += 1;
            if fault.spec.kind == FaultKind::NodeStall {
                let mut deferred = e;
                deferred.key.0 = fault.spec.until_ns;
                self.events.push(Reverse(deferred));
            }
            return true;
        }
        false
    }

    /// Count a strike of fault `fault` here.
    pub fn hit(&mut self, fault: usize) {
        self.fault_hits[fault] += 1;
    }

    fn push_local(&mut self, at: Ns, kind: EventKind) {
        self.local_seq += 1;
        self.events.push(Reverse(Event {
            key: (at, kind.class(), self.lp, self.local_seq),
            kind,
        }));
    }

    /// Take in everything the inputs hold: messages become events at their times.
    fn drain(&mut self, mail: u64) -> Result<(), RunError> {
        let plan = self.plan.clone();
        // Out of `self` while draining: taking a message changes the rest of it.
        let inputs = std::mem::take(&mut self.inputs);
        let senders = inputs.iter().map(|(from, input)| (*from, input));
        let result = crate::transport::take_mail(senders, mail, &plan, |i, from, r, _| {
            self.take(i, from, r.message, r.order)
        });
        self.inputs = inputs;
        result
    }

    fn take(&mut self, input: usize, from: Lp, m: Message, order: u64) -> Result<(), RunError> {
        let event = |kind: EventKind, at: Ns| Event {
            key: (at, kind.class(), from, order),
            kind,
        };
        match m {
            Message::Data(d) => {
                let plan = self.plan.clone();
                let assembling = &mut self.assembling[input];
                if let Some(slot) = self.links.assemble(&plan, assembling, &d, wall_ns())? {
                    self.events
                        .push(Reverse(event(EventKind::Arrive(slot), d.arrival())));
                }
            }
            Message::Credit { dir, channel, at } => {
                self.events
                    .push(Reverse(event(EventKind::Credit { dir, channel }, at)));
            }
            Message::Sense { tick, q, qd, .. } => {
                if self.senses.len() == self.senses.capacity() {
                    self.senses.pop_front();
                }
                self.senses.push_back((tick, q, qd));
            }
            other => {
                return Err(RunError::actor(format!(
                    "{}: unexpected {other:?} on a link",
                    self.plan.node_name(self.id)
                )));
            }
        }
        Ok(())
    }

    fn handle(&mut self, kind: EventKind) -> Result<(), RunError> {
        match kind {
            EventKind::Arrive(slot) => self.arrive(slot),
            EventKind::Credit { dir, channel } => {
                self.links.credit(dir, channel);
                self.try_start(dir)
            }
            EventKind::LinkFree(dir) => self.link_free(dir),
            EventKind::LinkUp(dir) => self.try_start(dir),
            EventKind::CpuDone(generation) => {
                if generation != self.cpu_generation {
                    return Ok(()); // the job it was for was preempted
                }
                let (job, next) = self.cpu.complete().expect("a job runs");
                self.started_job(next)?;
                self.job_done(job)
            }
            EventKind::Timer(t) => {
                self.deferred.push_back(Callback::Timer(t));
                Ok(())
            }
        }
    }

    /// Queue a CPU job.
    pub(crate) fn cpu(&mut self, priority: Priority, ns: Ns, job: Job) -> Result<(), RunError> {
        let started = self.cpu.submit(self.now, priority, ns, job);
        self.started_job(started)
    }

    /// A program's computation of `ns`.
    pub fn compute(&mut self, priority: Priority, ns: Ns, job: RoleJob) -> Result<(), RunError> {
        self.cpu(priority, ns, Job::Role(job))
    }

    fn started_job(&mut self, started: Option<Started<Job>>) -> Result<(), RunError> {
        if let Some(s) = started {
            self.cpu_generation += 1;
            let generation = self.cpu_generation;
            self.push_local(s.end, EventKind::CpuDone(generation));
            if let Job::Apply {
                joint,
                torque,
                brake,
                tick,
            } = s.tag
            {
                // Sent when the job starts, so the plant learns it `apply_ns` ahead.
                self.send_plant(Message::Drive {
                    joint,
                    tick,
                    at: s.end,
                    torque,
                    brake,
                })?;
            }
        }
        Ok(())
    }

    fn job_done(&mut self, job: Job) -> Result<(), RunError> {
        match job {
            Job::Role(r) => {
                self.deferred.push_back(Callback::Cpu(r));
                Ok(())
            }
            Job::Startup(slot) => self.offer_output(slot),
            Job::Receive(slot) => self.received(slot),
            Job::Forward(slot) => self.forwarded(slot),
            // The monitor's own actions are not the driver process's.
            Job::Apply { tick: MONITOR, .. } => Ok(()),
            Job::Apply { .. } => {
                self.deferred.push_back(Callback::Cpu(RoleJob::Drive));
                Ok(())
            }
        }
    }

    /// Fire the program's timer at `at`.
    pub fn timer(&mut self, at: Ns, timer: Timer) {
        self.push_local(at, EventKind::Timer(timer));
    }

    /// The plant's sample of tick `tick`, if it came (it always has once the sample's CPU
    /// time is over: it is the plant's lookahead to the actuator). A sampler that a stall
    /// held past its tick, whose sample is gone from the last eight kept, reads the oldest
    /// one still kept: the returned tick says which.
    pub fn sense(&mut self, tick: u64) -> Option<(u64, f64, f64)> {
        while self.senses.front().is_some_and(|s| s.0 < tick) && self.senses.len() > 1 {
            self.senses.pop_front();
        }
        self.senses.front().copied().filter(|s| s.0 >= tick)
    }

    /// Drive the motor: `apply_ns` of high-priority CPU, then the motor holds `torque`.
    pub fn drive(&mut self, joint: usize, torque: f64, tick: u64) -> Result<(), RunError> {
        self.apply(joint, torque, 0.0, tick)
    }

    /// The safety monitor's own drive: a torque, or (`brake` > 0) dynamic braking with
    /// that damping and `torque` as its limit. It costs what a command costs.
    pub fn monitor_drive(&mut self, joint: usize, torque: f64, brake: f64) -> Result<(), RunError> {
        self.apply(joint, torque, brake, MONITOR)
    }

    fn apply(&mut self, joint: usize, torque: f64, brake: f64, tick: u64) -> Result<(), RunError> {
        let ns = self.cpu_model.apply_ns();
        let job = Job::Apply {
            joint,
            torque,
            brake,
            tick,
        };
        self.cpu(Priority::High, ns, job)
    }

    fn send(&mut self, to: Lp, message: Message, at: Ns) -> Result<(), RunError> {
        self.send_seq += 1;
        let packet = message.encode(self.send_seq);
        let outlet = if to == PLANT {
            self.drive.as_ref()
        } else {
            self.outlets[to - 1].as_ref()
        };
        outlet
            .ok_or_else(|| RunError::actor(format!("no outlet to LP {to}")))?
            .send(packet)?;
        self.sent_min[to] = self.sent_min[to].min(at);
        self.mailed |= crate::packet::mail_bit(to);
        Ok(())
    }

    fn send_plant(&mut self, message: Message) -> Result<(), RunError> {
        let at = match message {
            Message::Drive { at, .. } => at,
            _ => self.now,
        };
        self.send(PLANT, message, at)
    }

    /// Record ANLCT's estimates for the log (a logged run only).
    pub fn log_estimates(&mut self, tick: u64, estimates: &[f64]) {
        if !self.plan.logging {
            return;
        }
        for (part, chunk) in estimates.chunks(MAX_VALUES).enumerate() {
            let mut values = [0.0; MAX_VALUES];
            values[..chunk.len()].copy_from_slice(chunk);
            self.up
                .push(Message::Estimates(crate::packet::EstimatesPart {
                    at: self.now,
                    tick,
                    part,
                    len: chunk.len(),
                    values,
                }));
        }
    }

    /// The values of the message in `slot` (during its input callback).
    pub fn values(&self, slot: usize) -> &[f64] {
        self.links.values(slot)
    }

    /// The tick of the message in `slot`.
    pub fn tick_of(&self, slot: usize) -> u64 {
        self.links.tick(slot)
    }
}
