//! The actors. Transputers (controller, actuators, routers, host) see only their links;
//! the plant is the physical arm and the clock of the lockstep.

use std::time::{Duration, Instant};

use iceoryx2::prelude::Service;
use xpdcs_control::{ControlInput, Controller, ErrorNorms, Reference, Setpoint};
use xpdcs_plant::Plant;
use xpdcs_topology::{Channel, NodeId, Role};

use xpdcs_log::{CycleRecord, Logger};

use crate::RunError;
use crate::messages::{Packet, kind, wall_ns};
use crate::plan::Plan;
use crate::transport::{Isolation, Outlet, Ports};

/// Wall-clock latency samples of the messages that ended at an actor, per channel.
#[derive(Debug, Clone, Default)]
pub struct LatencyLog {
    /// (channel index, ns) per message.
    pub samples: Vec<(u32, u64)>,
}

/// What a transputer actor hands back at the end of a run.
#[derive(Debug, Clone, Default)]
pub struct NodeReport {
    /// The transputer this is from.
    pub node: NodeId,
    pub latencies: LatencyLog,
    /// (sending node, ns) of every hop that ended here: the incoming links' latency.
    pub hop_samples: Vec<(u32, u64)>,
    pub forwarded: u64,
}

/// Measured wall latency of one channel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChannelStats {
    pub messages: usize,
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub max_ns: u64,
}

impl ChannelStats {
    pub fn of(mut samples: Vec<u64>) -> Self {
        samples.sort_unstable();
        ChannelStats {
            messages: samples.len(),
            p50_ns: crate::summary::quantile(&samples, 0.5),
            p99_ns: crate::summary::quantile(&samples, 0.99),
            max_ns: samples.last().copied().unwrap_or(0),
        }
    }
}

/// Statistics of the samples keyed `0..keys`, by key.
fn stats_by_key(samples: &[(u32, u64)], keys: usize) -> Vec<Option<ChannelStats>> {
    (0..keys)
        .map(|key| {
            // Sized once: the statistics cost the same allocations however long the run.
            let mut of_key = Vec::with_capacity(samples.len());
            of_key.extend(
                samples
                    .iter()
                    .filter(|(k, _)| *k as usize == key)
                    .map(|(_, ns)| *ns),
            );
            (!of_key.is_empty()).then(|| ChannelStats::of(of_key))
        })
        .collect()
}

impl NodeReport {
    /// Latency statistics of the channels that end at this node, by channel index.
    pub fn stats(&self, channels: usize) -> Vec<Option<ChannelStats>> {
        stats_by_key(&self.latencies.samples, channels)
    }

    /// Latency statistics of the links into this node, by sending node.
    pub fn link_stats(&self, nodes: usize) -> Vec<Option<ChannelStats>> {
        stats_by_key(&self.hop_samples, nodes)
    }
}

/// The role-specific state of a transputer.
#[derive(Debug)]
enum Job {
    Controller {
        controller: Box<Controller>,
        reference: Reference,
        q: Vec<f64>,
        qd: Vec<f64>,
        have: Vec<bool>,
        /// The host's reference of this cycle (3n values), when it has arrived.
        host_reference: Vec<f64>,
        have_host_reference: bool,
        uses_host: bool,
        setpoints: Vec<Setpoint>,
        tau: Vec<f64>,
        cycle: u64,
        /// When logging: ANLCT's estimates.
        estimates: Vec<f64>,
        /// Split controller: the estimates the adaptation node returned, how many of their
        /// packets have arrived, and the cycle they are for (computed after the previous).
        split: Option<Split>,
    },
    Adaptation {
        controller: Box<Controller>,
        q: Vec<f64>,
        qd: Vec<f64>,
        setpoints: Vec<Setpoint>,
        tau: Vec<f64>,
        estimates: Vec<f64>,
    },
    Actuator {
        joint: usize,
    },
    Host {
        reference: Reference,
        setpoints: Vec<Setpoint>,
        values: Vec<f64>,
    },
    Router,
}

/// A split controller's side of the estimate exchange.
#[derive(Debug)]
struct Split {
    received: Vec<f64>,
    parts: usize,
    parts_got: usize,
    /// The estimates in `received` are complete and belong before this cycle.
    ready_for: u64,
}

/// One transputer: its ports, its links to each neighbour, its job.
pub struct NodeActor<S: Service> {
    id: NodeId,
    ports: Ports<S>,
    /// Outlets to neighbours, indexed like `Plan::neighbours(id)`.
    neighbours: Vec<(NodeId, Outlet<S>)>,
    /// Wires to the plant (actuators: drive) and nothing else.
    to_plant: Option<Outlet<S>>,
    /// A logged run's wire to the plant for receipts (and the controller's estimates).
    report_wire: Option<Outlet<S>>,
    ready: Outlet<S>,
    plan: Plan,
    job: Job,
    report: NodeReport,
    /// Wall latency of the routed packet being handled, ns.
    last_latency: u64,
    /// Nodes this actor sent to since the last `take_sent` (bit per node id), so the inline
    /// scheduler polls only actors that have mail.
    sent: u64,
    pub stopped: bool,
}

impl<S: Service> std::fmt::Debug for NodeActor<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NodeActor")
            .field("id", &self.id)
            .field("job", &self.job)
            .finish_non_exhaustive()
    }
}

impl<S: Service> NodeActor<S> {
    pub fn new(
        isolation: &Isolation,
        plan: &Plan,
        id: NodeId,
        controller: &Controller,
        reference: &Reference,
    ) -> Result<Self, RunError> {
        let name = plan.actor_name(id);
        let mut ports = Ports::<S>::new(isolation, &name)?;
        for &from in &plan.neighbours(id) {
            ports.listen(&plan.link_service(from, id))?;
        }
        ports.listen(&Plan::control_service())?;
        let node = &plan.topology.topology.nodes[id];
        let n = plan.dof();
        let split = plan.topology.topology.adaptation().is_some();
        if split && controller.kind() != xpdcs_control::LawKind::Anlct {
            return Err(RunError(format!(
                "a split controller's adaptation node runs ANLCT's update, but this run's law is {}: use --controller anlct",
                controller.kind().as_str()
            )));
        }
        if split && 5 * n > crate::messages::MAX_VALUES {
            return Err(RunError(format!(
                "a split controller hands its adaptation node 5 values per joint, at most {} in a packet: {n} joints are too many",
                crate::messages::MAX_VALUES
            )));
        }
        let job = match node.role {
            Role::Controller => Job::Controller {
                controller: Box::new({
                    let mut c = controller.clone();
                    if split {
                        // Its estimates come from the adaptation node.
                        c.freeze_adaptation();
                    }
                    c
                }),
                reference: reference.clone(),
                q: vec![0.0; n],
                qd: vec![0.0; n],
                have: vec![false; n],
                host_reference: vec![0.0; 3 * n],
                have_host_reference: false,
                uses_host: plan.topology.topology.host().is_some(),
                setpoints: vec![Setpoint::default(); n],
                tau: vec![0.0; n],
                cycle: 0,
                estimates: vec![0.0; controller.estimate_count()],
                split: plan.topology.topology.adaptation().map(|_| Split {
                    received: vec![0.0; controller.estimate_count()],
                    parts: controller
                        .estimate_count()
                        .div_ceil(crate::messages::MAX_VALUES),
                    parts_got: 0,
                    ready_for: 0,
                }),
            },
            Role::Actuator => {
                let joint = plan
                    .topology
                    .actuators
                    .iter()
                    .position(|&a| a == id)
                    .expect("bound actuators");
                ports.listen(&Plan::sense_service(joint))?;
                Job::Actuator { joint }
            }
            Role::Host => {
                ports.listen(&Plan::tick_service())?;
                Job::Host {
                    reference: reference.clone(),
                    setpoints: vec![Setpoint::default(); n],
                    values: vec![0.0; 3 * n],
                }
            }
            Role::Router => Job::Router,
            Role::Adaptation => Job::Adaptation {
                controller: Box::new(controller.clone()),
                q: vec![0.0; n],
                qd: vec![0.0; n],
                setpoints: vec![Setpoint::default(); n],
                tau: vec![0.0; n],
                estimates: vec![0.0; controller.estimate_count()],
            },
        };
        let neighbours = plan
            .neighbours(id)
            .into_iter()
            .map(|to| {
                Ok((
                    to,
                    ports.outlet(&plan.link_service(id, to), &plan.actor_name(to))?,
                ))
            })
            .collect::<Result<Vec<_>, RunError>>()?;
        let to_plant = match job {
            Job::Actuator { joint } => {
                Some(ports.outlet(&Plan::drive_service(joint), Plan::PLANT)?)
            }
            _ => None,
        };
        let report_wire = if plan.logging && plan.is_destination(id) {
            Some(ports.outlet(&plan.report_service(id), Plan::PLANT)?)
        } else {
            None
        };
        let ready = ports.outlet(&plan.ready_service(id), Plan::PLANT)?;
        let mut report = NodeReport {
            node: id,
            ..NodeReport::default()
        };
        let arrivals = plan.cycles as usize * plan.arrivals_per_cycle(id);
        report.latencies.samples.reserve(arrivals);
        report.hop_samples.reserve(arrivals);
        Ok(NodeActor {
            id,
            ports,
            neighbours,
            to_plant,
            report_wire,
            ready,
            plan: plan.clone(),
            job,
            report,
            last_latency: 0,
            sent: 0,
            stopped: false,
        })
    }

    pub fn outlets_connected(&self) -> bool {
        self.neighbours.iter().all(|(_, o)| o.connected())
            && self.to_plant.as_ref().is_none_or(Outlet::connected)
            && self.report_wire.as_ref().is_none_or(Outlet::connected)
            && self.ready.connected()
    }

    /// Tell the plant this transputer can run: call once every outlet is connected.
    pub fn announce_ready(&self) -> Result<(), RunError> {
        self.ready.send(Packet::new(kind::READY, self.id as u32, 0))
    }

    /// Send the plant this transputer's latency statistics (process mode: the numbers
    /// cannot leave a process any other way).
    pub fn send_report(&self) -> Result<(), RunError> {
        for (c, stats) in self
            .report
            .stats(self.plan.channels.len())
            .into_iter()
            .enumerate()
        {
            if let Some(st) = stats {
                let values = [
                    st.messages as f64,
                    st.p50_ns as f64,
                    st.p99_ns as f64,
                    st.max_ns as f64,
                    self.report.forwarded as f64,
                ];
                self.ready
                    .send(Packet::new(kind::REPORT, c as u32, 0).with_values(&values))?;
            }
        }
        let nodes = self.plan.topology.topology.nodes.len();
        for (from, stats) in self.report.link_stats(nodes).into_iter().enumerate() {
            if let Some(st) = stats {
                let values = [
                    st.messages as f64,
                    st.p50_ns as f64,
                    st.p99_ns as f64,
                    st.max_ns as f64,
                ];
                let mut p = Packet::new(kind::LINK_REPORT, from as u32, 0).with_values(&values);
                p.part = self.id as u32;
                self.ready.send(p)?;
            }
        }
        Ok(())
    }

    /// Send a routed packet one hop along its route from here.
    fn route(&mut self, packet: Packet) -> Result<(), RunError> {
        let next = self
            .plan
            .next_hop(self.id, packet.channel as usize)
            .expect("routes cover every channel");
        let (_, outlet) = self
            .neighbours
            .iter()
            .find(|(n, _)| *n == next)
            .expect("next hop is a neighbour");
        outlet.send(packet)?;
        self.sent |= 1 << next;
        Ok(())
    }

    /// The nodes sent to since the last call, as a bit set.
    pub fn take_sent(&mut self) -> u64 {
        std::mem::take(&mut self.sent)
    }

    /// A packet for channel `channel` of cycle `cycle`, stamped with its modeled times.
    fn originate(&self, channel: usize, cycle: u64, values: &[f64]) -> Packet {
        let mut p = Packet::new(kind::ROUTED, channel as u32, cycle).with_values(values);
        let (sent, arrived) = self.plan.modeled(channel);
        let t_k = cycle * self.plan.period_ns;
        p.sent_virtual_ns = t_k + sent;
        p.arrive_virtual_ns = t_k + arrived;
        p
    }

    /// Handle whatever has arrived; returns whether anything did.
    pub fn poll(&mut self) -> Result<bool, RunError> {
        let mut inbox: [Option<Packet>; 32] = [None; 32];
        let mut count = 0;
        // Drain first, then act: handling may send, and sends must not interleave with
        // the receive loop's borrow of the ports.
        loop {
            let mut full = false;
            let got = self.ports.drain(|p| {
                if count < inbox.len() {
                    inbox[count] = Some(*p);
                    count += 1;
                    Ok(())
                } else {
                    full = true;
                    Err(RunError("inbox overflow".into()))
                }
            });
            match got {
                Err(_) if full => {}
                Err(e) => return Err(e),
                Ok(_) => {}
            }
            for packet in inbox.iter_mut().take(count).filter_map(Option::take) {
                self.handle(packet)?;
            }
            let progressed = count > 0;
            count = 0;
            if !full {
                return Ok(progressed);
            }
        }
    }

    fn handle(&mut self, mut packet: Packet) -> Result<(), RunError> {
        match packet.kind {
            kind::STOP => {
                self.stopped = true;
                return Ok(());
            }
            kind::ROUTED => {
                let channel = packet.channel as usize;
                let now = wall_ns();
                let hop = packet.end_hop(now);
                let from = self
                    .plan
                    .previous_hop(self.id, channel)
                    .expect("packets arrive along their route");
                self.report.hop_samples.push((from as u32, hop));
                if self.plan.destination(channel) != self.id {
                    self.report.forwarded += 1;
                    return self.route(packet);
                }
                self.last_latency = now.saturating_sub(packet.sent_wall_ns);
                self.report
                    .latencies
                    .samples
                    .push((packet.channel, self.last_latency));
                // One receipt per message: a message in parts is complete with its last.
                if let Some(wire) = &self.report_wire
                    && packet.part as usize + 1 == self.plan.parts(channel)
                {
                    let mut receipt = Packet::new(kind::RECEIPT, packet.channel, packet.cycle)
                        .with_values(&[self.last_latency as f64]);
                    receipt.hop_ns = packet.hop_ns;
                    receipt.hops = packet.hops;
                    wire.send(receipt)?;
                }
            }
            _ => {}
        }
        let plan = &self.plan;
        match &mut self.job {
            Job::Actuator { joint } => {
                let joint = *joint;
                match packet.kind {
                    kind::SENSE => {
                        let p = self.originate(
                            plan.channel_index(Channel::State(joint)),
                            packet.cycle,
                            packet.values(),
                        );
                        self.route(p)?;
                    }
                    kind::ROUTED => {
                        // A torque command: drive the motor from its modeled application time.
                        let mut drive = Packet::new(kind::DRIVE, joint as u32, packet.cycle)
                            .with_values(&packet.values[..1]);
                        drive.sent_virtual_ns = packet.arrive_virtual_ns;
                        drive.arrive_virtual_ns =
                            packet.cycle * plan.period_ns + plan.apply_ns[joint];
                        drive.sent_wall_ns = packet.sent_wall_ns;
                        self.to_plant
                            .as_ref()
                            .expect("actuators have a drive wire")
                            .send(drive)?;
                    }
                    _ => {}
                }
            }
            Job::Host {
                reference,
                setpoints,
                values,
            } => {
                if packet.kind == kind::TICK {
                    let n = setpoints.len();
                    reference.sample(packet.cycle as f64 * plan.period(), setpoints);
                    let mut out = [0.0; crate::messages::MAX_VALUES];
                    for (j, s) in setpoints.iter().enumerate() {
                        values[j] = s.position;
                        values[n + j] = s.velocity;
                        values[2 * n + j] = s.acceleration;
                    }
                    out[..3 * n].copy_from_slice(values);
                    let p = self.originate(
                        self.plan.channel_index(Channel::HostReference),
                        packet.cycle,
                        &out[..3 * n],
                    );
                    self.route(p)?;
                }
                // A host-log record needs nothing more: its latency sample above is kept.
            }
            Job::Controller { .. } => self.controller(packet)?,
            Job::Adaptation { .. } => self.adaptation(packet)?,
            Job::Router => {}
        }
        Ok(())
    }

    fn controller(&mut self, packet: Packet) -> Result<(), RunError> {
        let plan = &self.plan;
        let Job::Controller {
            controller,
            reference,
            q,
            qd,
            have,
            host_reference,
            have_host_reference,
            uses_host,
            setpoints,
            tau,
            cycle,
            estimates,
            split,
        } = &mut self.job
        else {
            unreachable!("called for the controller only");
        };
        match plan.channels[packet.channel as usize].0 {
            Channel::State(j) => {
                if packet.cycle != *cycle {
                    return Err(RunError(format!(
                        "controller got cycle {} while in cycle {cycle}",
                        packet.cycle
                    )));
                }
                q[j] = packet.values[0];
                qd[j] = packet.values[1];
                have[j] = true;
            }
            Channel::HostReference => {
                host_reference.copy_from_slice(packet.values());
                *have_host_reference = true;
            }
            Channel::Estimates => {
                let sp = split
                    .as_mut()
                    .expect("estimates come to a split controller");
                let at = packet.part as usize * crate::messages::MAX_VALUES;
                sp.received[at..at + packet.len as usize].copy_from_slice(packet.values());
                sp.parts_got += 1;
                if sp.parts_got == sp.parts {
                    controller.set_estimates(&sp.received);
                    sp.parts_got = 0;
                    sp.ready_for = packet.cycle + 1;
                }
            }
            _ => return Ok(()),
        }
        // A split controller computes cycle k with the estimates of cycle k - 1: the same
        // numbers a single node's ANLCT would use, whatever the scheduling.
        let estimates_in = split.as_ref().is_none_or(|sp| sp.ready_for >= *cycle);
        if !have.iter().all(|h| *h) || (*uses_host && !*have_host_reference) || !estimates_in {
            return Ok(());
        }
        let n = q.len();
        if *uses_host {
            for (j, s) in setpoints.iter_mut().enumerate() {
                *s = Setpoint {
                    position: host_reference[j],
                    velocity: host_reference[n + j],
                    acceleration: host_reference[2 * n + j],
                };
            }
            *have_host_reference = false;
        } else {
            reference.sample(*cycle as f64 * plan.period(), setpoints);
        }
        controller.update(
            &ControlInput {
                q,
                qd,
                reference: setpoints,
                dt: plan.period(),
            },
            tau,
        );
        let k = *cycle;
        have.fill(false);
        *cycle += 1;
        let mut torques = [0.0; crate::messages::MAX_VALUES];
        torques[..n].copy_from_slice(tau);
        let uses_host = *uses_host;
        if plan.logging {
            // The run is logged: the plant waits for these before it closes the cycle.
            controller.write_estimates(estimates);
            let wire = self
                .report_wire
                .as_ref()
                .expect("a logged controller has a report wire");
            for (i, chunk) in estimates.chunks(crate::messages::MAX_VALUES).enumerate() {
                let mut p = Packet::new(kind::CONTROL, 0, k).with_values(chunk);
                p.part = i as u32;
                wire.send(p)?;
            }
        }
        for (j, torque) in torques.iter().take(n).enumerate() {
            let p = self.originate(self.plan.channel_index(Channel::Torque(j)), k, &[*torque]);
            self.route(p)?;
        }
        if uses_host {
            let log = self.originate(self.plan.channel_index(Channel::HostLog), k, &[]);
            self.route(log)?;
        }
        if let Job::Controller {
            split: Some(_),
            q,
            qd,
            setpoints,
            ..
        } = &self.job
        {
            // Hand the adaptation node this cycle's state and reference (5n values).
            let n = q.len();
            let mut values = [0.0; crate::messages::MAX_VALUES];
            for j in 0..n {
                values[j] = q[j];
                values[n + j] = qd[j];
                values[2 * n + j] = setpoints[j].position;
                values[3 * n + j] = setpoints[j].velocity;
                values[4 * n + j] = setpoints[j].acceleration;
            }
            let p = self.originate(
                self.plan.channel_index(Channel::ToAdaptation),
                k,
                &values[..5 * n],
            );
            self.route(p)?;
        }
        Ok(())
    }

    /// The adaptation node: one ANLCT update per cycle's state, estimates back.
    fn adaptation(&mut self, packet: Packet) -> Result<(), RunError> {
        if packet.kind != kind::ROUTED
            || self.plan.channels[packet.channel as usize].0 != Channel::ToAdaptation
        {
            return Ok(());
        }
        let plan = &self.plan;
        let Job::Adaptation {
            controller,
            q,
            qd,
            setpoints,
            tau,
            estimates,
        } = &mut self.job
        else {
            unreachable!("called for the adaptation node only");
        };
        let n = q.len();
        let v = packet.values();
        for j in 0..n {
            q[j] = v[j];
            qd[j] = v[n + j];
            setpoints[j] = Setpoint {
                position: v[2 * n + j],
                velocity: v[3 * n + j],
                acceleration: v[4 * n + j],
            };
        }
        // The torque is the control node's business; the update of eq. 7-8 is ours.
        controller.update(
            &ControlInput {
                q,
                qd,
                reference: setpoints,
                dt: plan.period(),
            },
            tau,
        );
        controller.write_estimates(estimates);
        // Out of the job while sending (sending borrows the actor), back in afterwards.
        let estimates = std::mem::take(estimates);
        let channel = self.plan.channel_index(Channel::Estimates);
        let sent = estimates
            .chunks(crate::messages::MAX_VALUES)
            .enumerate()
            .try_for_each(|(part, values)| {
                let mut p = self.originate(channel, packet.cycle, values);
                p.part = part as u32;
                self.route(p)
            });
        if let Job::Adaptation {
            estimates: slot, ..
        } = &mut self.job
        {
            *slot = estimates;
        }
        sent
    }

    pub fn wait(&self, timeout: Duration) -> Result<(), RunError> {
        self.ports.wait(timeout)
    }

    pub fn into_report(self) -> NodeReport {
        self.report
    }
}

/// What the plant keeps in memory of a run, for the summary and its fingerprint (the rest
/// of each cycle goes to the log).
#[derive(Debug, Clone, Default)]
pub struct PlantRecord {
    /// Per cycle: true joint positions and commanded torques (n each).
    pub true_q: Vec<f64>,
    pub commanded: Vec<f64>,
    pub late_commands: u64,
    /// Realtime pacing: release jitter per cycle (ns, actual minus deadline) and overruns.
    pub jitter_ns: Vec<i64>,
    pub overruns: u64,
}

/// The arm and the clock: releases each cycle by sampling every joint, waits for every
/// joint's command of that cycle, schedules it at its modeled time, and advances.
pub struct PlantActor<S: Service> {
    ports: Ports<S>,
    sense: Vec<Outlet<S>>,
    tick: Option<Outlet<S>>,
    control: Outlet<S>,
    plant: Plant,
    plan: Plan,
    reference: Reference,
    setpoints: Vec<Setpoint>,
    error: Vec<f64>,
    pub norms: ErrorNorms,
    pub record: PlantRecord,
    got: Vec<bool>,
    ready: Vec<bool>,
    /// Logged runs: the controller's report packets of this cycle received, and expected;
    /// receipts received (one per channel is expected).
    control_got: usize,
    control_expected: usize,
    receipts_got: usize,
    /// The run's log, and the record of the cycle in progress.
    logger: Option<Logger>,
    pending: CycleRecord,
    /// Latency statistics reported by transputer processes, by channel, and by link
    /// direction (index from * nodes + to).
    pub reported: Vec<Option<ChannelStats>>,
    pub reported_links: Vec<Option<ChannelStats>>,
    pub reported_forwarded: u64,
    progress: Option<crate::run::Progress>,
    cycle: u64,
}

impl<S: Service> std::fmt::Debug for PlantActor<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlantActor")
            .field("cycle", &self.cycle)
            .finish_non_exhaustive()
    }
}

impl<S: Service> PlantActor<S> {
    pub fn new(
        isolation: &Isolation,
        plan: &Plan,
        plant: Plant,
        reference: &Reference,
        logger: Option<Logger>,
        estimate_count: usize,
    ) -> Result<Self, RunError> {
        let mut ports = Ports::<S>::with_signals(
            isolation,
            Plan::PLANT,
            iceoryx2::prelude::SignalHandlingMode::HandleTerminationRequests,
        )?;
        let n = plan.dof();
        for j in 0..n {
            ports.listen(&Plan::drive_service(j))?;
        }
        for node in 0..plan.topology.topology.nodes.len() {
            ports.listen(&plan.ready_service(node))?;
        }
        if plan.logging {
            for node in (0..plan.topology.topology.nodes.len()).filter(|&n| plan.is_destination(n))
            {
                ports.listen(&plan.report_service(node))?;
            }
        }
        let sense = (0..n)
            .map(|j| {
                ports.outlet(
                    &Plan::sense_service(j),
                    &plan.actor_name(plan.topology.actuators[j]),
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let tick = match plan.topology.topology.host() {
            Some(h) => Some(ports.outlet(&Plan::tick_service(), &plan.actor_name(h))?),
            None => None,
        };
        // One broadcast service stops everyone; its notifier wakes the controller, the
        // others see the STOP within their idle timeout.
        let control = ports.outlet(
            &Plan::control_service(),
            &plan.actor_name(plan.topology.topology.controller()),
        )?;
        let cycles = plan.cycles as usize;
        let record = PlantRecord {
            true_q: Vec::with_capacity(cycles * n),
            commanded: Vec::with_capacity(cycles * n),
            jitter_ns: Vec::with_capacity(cycles),
            ..PlantRecord::default()
        };
        Ok(PlantActor {
            ports,
            sense,
            tick,
            control,
            plant,
            plan: plan.clone(),
            reference: reference.clone(),
            setpoints: vec![Setpoint::default(); n],
            error: vec![0.0; n],
            norms: ErrorNorms::new(n),
            record,
            got: vec![false; n],
            ready: vec![false; plan.topology.topology.nodes.len()],
            logger,
            pending: CycleRecord::default(),
            control_got: 0,
            receipts_got: 0,
            control_expected: if plan.logging {
                plan.control_packets(estimate_count)
            } else {
                0
            },
            reported: vec![None; plan.channels.len()],
            reported_links: vec![None; plan.topology.topology.nodes.len().pow(2)],
            reported_forwarded: 0,
            progress: None,
            cycle: 0,
        })
    }

    /// Publish the completed cycles here (every 64) for a progress display.
    pub fn with_progress(mut self, progress: Option<crate::run::Progress>) -> Self {
        self.progress = progress;
        self
    }

    pub fn outlets_connected(&self) -> bool {
        self.sense.iter().all(Outlet::connected)
            && self.tick.as_ref().is_none_or(Outlet::connected)
            && self.control.connected()
    }

    pub fn cycle(&self) -> u64 {
        self.cycle
    }

    /// Whether every transputer has announced itself (handshake before cycle 0).
    pub fn all_ready(&mut self) -> Result<bool, RunError> {
        self.poll()?;
        Ok(self.ready.iter().all(|r| *r) && self.outlets_connected())
    }

    /// Names of the transputers that have not announced themselves.
    pub fn not_ready(&self) -> Vec<String> {
        (0..self.ready.len())
            .filter(|&i| !self.ready[i])
            .map(|i| self.plan.actor_name(i))
            .collect()
    }

    /// Sample every joint at t_k and release the cycle. A SIGINT or SIGTERM (checked every
    /// 64 cycles) ends the run here with an error; the log is finished on the way out.
    pub fn release(&mut self) -> Result<(), RunError> {
        let k = self.cycle;
        if k.is_multiple_of(64) {
            self.check_signals()?;
        }
        let t = k as f64 * self.plan.period();
        let n = self.plan.dof();
        self.reference.sample(t, &mut self.setpoints);
        for j in 0..n {
            self.error[j] = self.plant.true_position()[j] - self.setpoints[j].position;
        }
        self.norms.add(&self.error, self.plan.period());
        let r = &mut self.record;
        r.true_q.extend_from_slice(self.plant.true_position());
        let rec = &mut self.pending;
        rec.cycle = k;
        rec.t_ns = k * self.plan.period_ns;
        rec.late_commands = 0;
        for j in 0..n {
            rec.true_position[j] = self.plant.true_position()[j];
            rec.true_velocity[j] = self.plant.true_velocity()[j];
            rec.reference_position[j] = self.setpoints[j].position;
            rec.reference_velocity[j] = self.setpoints[j].velocity;
        }
        for j in 0..n {
            let (q, qd) = self.plant.sample(j);
            self.pending.measured_position[j] = q;
            self.pending.measured_velocity[j] = qd;
            let mut p = Packet::new(kind::SENSE, j as u32, k).with_values(&[q, qd]);
            p.sent_virtual_ns = k * self.plan.period_ns;
            p.arrive_virtual_ns = p.sent_virtual_ns;
            self.sense[j].send(p)?;
        }
        if let Some(tick) = &self.tick {
            tick.send(Packet::new(kind::TICK, 0, k))?;
        }
        Ok(())
    }

    /// An error if SIGINT or SIGTERM arrived.
    pub fn check_signals(&self) -> Result<(), RunError> {
        if crate::transport::termination_requested() {
            return Err(RunError(format!(
                "interrupted by a signal during cycle {}; the run stopped and its log was finished",
                self.cycle
            )));
        }
        Ok(())
    }

    /// Take the commands that have arrived; true once every joint's command of the cycle is in.
    pub fn poll(&mut self) -> Result<bool, RunError> {
        let (plant, got, record, plan, cycle) = (
            &mut self.plant,
            &mut self.got,
            &mut self.record,
            &self.plan,
            self.cycle,
        );
        let pending = &mut self.pending;
        let ready = &mut self.ready;
        let (control_got, receipts_got) = (&mut self.control_got, &mut self.receipts_got);
        let (reported, forwarded) = (&mut self.reported, &mut self.reported_forwarded);
        let reported_links = &mut self.reported_links;
        let nodes = plan.topology.topology.nodes.len();
        self.ports.drain(|p| {
            if matches!(p.kind, kind::CONTROL | kind::RECEIPT) && p.cycle != cycle {
                return Err(RunError(format!(
                    "a transputer's report of cycle {} arrived in cycle {cycle}",
                    p.cycle
                )));
            }
            if p.kind == kind::CONTROL {
                let v = p.values();
                let at = p.part as usize * crate::messages::MAX_VALUES;
                pending.estimates[at..at + v.len()].copy_from_slice(v);
                *control_got += 1;
                return Ok(());
            }
            if p.kind == kind::RECEIPT {
                let m = &mut pending.messages[p.channel as usize];
                m.measured_ns = p.values[0] as u64;
                m.hops = p.hops;
                m.hop_ns = p.hop_ns;
                *receipts_got += 1;
                return Ok(());
            }
            if p.kind == kind::LINK_REPORT {
                let v = p.values();
                reported_links[p.channel as usize * nodes + p.part as usize] = Some(ChannelStats {
                    messages: v[0] as usize,
                    p50_ns: v[1] as u64,
                    p99_ns: v[2] as u64,
                    max_ns: v[3] as u64,
                });
                return Ok(());
            }
            if p.kind == kind::READY {
                ready[p.channel as usize] = true;
                return Ok(());
            }
            if p.kind == kind::REPORT {
                let v = p.values();
                reported[p.channel as usize] = Some(ChannelStats {
                    messages: v[0] as usize,
                    p50_ns: v[1] as u64,
                    p99_ns: v[2] as u64,
                    max_ns: v[3] as u64,
                });
                *forwarded = (*forwarded).max(v[4] as u64);
                return Ok(());
            }
            if p.kind != kind::DRIVE {
                return Ok(());
            }
            if p.cycle != cycle {
                return Err(RunError(format!(
                    "command of cycle {} arrived in cycle {cycle}",
                    p.cycle
                )));
            }
            let j = p.channel as usize;
            got[j] = true;
            let at = p.arrive_virtual_ns as f64 * 1e-9;
            pending.apply_ns[j] = p.arrive_virtual_ns;
            if p.arrive_virtual_ns > (cycle + 1) * plan.period_ns {
                record.late_commands += 1;
                pending.late_commands += 1;
            }
            plant.command(j, p.values[0], at);
            Ok(())
        })?;
        let receipts = if plan.logging { plan.channels.len() } else { 0 };
        Ok(self.got.iter().all(|g| *g)
            && self.control_got >= self.control_expected
            && self.receipts_got >= receipts)
    }

    /// A transputer died: zero every drive's command, as a power stage does when its
    /// controller goes silent.
    pub fn zero_torques(&mut self) {
        let t = self.cycle as f64 * self.plan.period();
        for j in 0..self.plan.dof() {
            self.plant.command(j, 0.0, t);
        }
    }

    /// Advance the arm to the next control instant.
    /// Advance the arm to the next control instant, and hand the cycle to the log.
    pub fn finish_cycle(&mut self) -> Result<(), RunError> {
        self.plant.advance_period();
        self.record
            .commanded
            .extend_from_slice(self.plant.commanded_torque());
        if let Some(logger) = &self.logger {
            let n = self.plan.dof();
            self.pending.commanded_torque[..n].copy_from_slice(self.plant.commanded_torque());
            self.pending.applied_torque[..n].copy_from_slice(self.plant.applied_torque());
            logger
                .record(&self.pending)
                .map_err(|e| RunError(e.to_string()))?;
        }
        self.pending.overrun = false;
        self.control_got = 0;
        self.receipts_got = 0;
        self.got.fill(false);
        self.cycle += 1;
        if let Some(progress) = &self.progress
            && (self.cycle.is_multiple_of(64) || self.cycle == self.plan.cycles)
        {
            progress.store(self.cycle, std::sync::atomic::Ordering::Relaxed);
        }
        Ok(())
    }

    /// The log, to finish it (`None` without `--out`).
    pub fn take_logger(&mut self) -> Option<Logger> {
        self.logger.take()
    }

    pub fn wait(&self, timeout: Duration) -> Result<(), RunError> {
        self.ports.wait(timeout)
    }

    /// Tell every actor to return.
    pub fn stop(&self) -> Result<(), RunError> {
        self.control.send(Packet::new(kind::STOP, 0, self.cycle))
    }

    /// Which joints' commands are missing in this cycle (for a clear error).
    pub fn missing(&self) -> Vec<usize> {
        (0..self.got.len()).filter(|&j| !self.got[j]).collect()
    }

    /// Realtime pacing: sleep to the cycle's absolute deadline and record the jitter.
    pub fn pace(&mut self, start: Instant) {
        let deadline = start + Duration::from_nanos(self.cycle * self.plan.period_ns);
        let now = Instant::now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        }
        let late = Instant::now()
            .saturating_duration_since(deadline)
            .as_nanos() as i64;
        self.record.jitter_ns.push(late);
        self.pending.jitter_ns = late;
    }

    /// Realtime pacing: a cycle whose commands came in after the next deadline overran.
    pub fn check_overrun(&mut self, start: Instant) {
        let next = start + Duration::from_nanos((self.cycle + 1) * self.plan.period_ns);
        if Instant::now() > next {
            self.record.overruns += 1;
            self.pending.overrun = true;
        }
    }
}
