//! The arm as a logical process: integrated from event to event in virtual time.
//!
//! Its events are the drives' commands (each applied exactly at its instant) and the
//! sampling instants t_k, at which it hands every actuator the state it reads (its sensor
//! model included). Nothing observes the arm between two samples, so it integrates a whole
//! period at each sample, with the period's commands at their instants
//! ([`Plant::advance_through`]). It never integrates past an event it has not been told
//! about: the engine's horizon guarantees that.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use iceoryx2::prelude::Service;
use xpdcs_control::{ErrorNorms, Reference, Setpoint};
use xpdcs_log::{Logger, NONE, TickRecord};
use xpdcs_plant::{Action, Plant, TimedCommand};
use xpdcs_topology::{NEVER, Ns};

use crate::error::{ErrorKind, RunError};
use crate::packet::{Done, Message};
use crate::plan::{Lp, MAX_HOPS, PLANT, Plan, lp_of};
use crate::transport::{Fabric, Input, Outlet, Ports, Qos};

/// A joint position beyond this many rad (or m) is a diverged run, not a motion.
pub const DIVERGED_POSITION: f64 = 1e6;
/// A joint velocity beyond this many rad/s (or m/s) is a diverged run.
pub const DIVERGED_VELOCITY: f64 = 1e9;

/// What the plant keeps in memory of a run, for the summary and its fingerprint (the rest
/// goes to the log).
#[derive(Debug, Clone, Default)]
pub struct PlantRecord {
    /// Per sampling instant: true joint positions, and the commanded torques held (n each).
    pub true_q: Vec<f64>,
    pub commanded: Vec<f64>,
    /// Per joint: each command's delay from its sample to its application, ns.
    pub apply_delay_ns: Vec<Vec<u64>>,
    pub commands_applied: u64,
    /// Commands applied after the sample that followed their own.
    pub late_commands: u64,
    /// Realtime pacing: release jitter per tick (ns, actual minus deadline) and overruns.
    pub jitter_ns: Vec<i64>,
    pub overruns: u64,
}

/// A drive command waiting for its instant: (at, origin, order), joint, tick, and the
/// bits of its torque and braking (ordered by the first: the sender and its order break
/// ties).
type Pending = (Reverse<(Ns, Lp, u64)>, usize, u64, u64, u64);

pub(crate) struct PlantLp<S: Service> {
    plan: std::sync::Arc<Plan>,
    plant: Plant,
    reference: Reference,
    setpoints: Vec<Setpoint>,
    error: Vec<f64>,
    pub norms: ErrorNorms,
    pub record: PlantRecord,
    drives: BinaryHeap<Pending>,
    /// The commands whose instants have passed since the last sample, in order: the plant
    /// integrates through them at the next.
    period: Vec<TimedCommand>,
    sense: Vec<Outlet<S>>,
    inputs: Vec<Input<S>>,
    /// Its iceoryx2 node, which takes over SIGINT and SIGTERM: the engine checks for them.
    _ports: Ports<S>,
    next_tick: u64,
    now: Ns,
    send_seq: u64,
    mailed: u64,
    /// Per joint: the cycle of the held command and its delay, for the log.
    command: Vec<(u64, u64)>,
    /// The record of the last tick, completed by the period that follows it.
    pending: Option<TickRecord>,
    progress: Option<crate::options::Progress>,
}

impl<S: Service> std::fmt::Debug for PlantLp<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlantLp")
            .field("next_tick", &self.next_tick)
            .finish_non_exhaustive()
    }
}

impl<S: Service> PlantLp<S> {
    pub fn new(
        fabric: Fabric,
        plan: std::sync::Arc<Plan>,
        plant: Plant,
        reference: &Reference,
        progress: Option<crate::options::Progress>,
    ) -> Result<Self, RunError> {
        let ports = Ports::<S>::with_signals(fabric, &plan.actor_name(PLANT))?;
        let n = plan.dof();
        let mut inputs = Vec::new();
        let mut sense = Vec::new();
        for j in 0..n {
            inputs.push(ports.listen(&Plan::drive_service(j), Qos::Data)?);
            sense.push(ports.outlet(
                &Plan::sense_service(j),
                &plan.actor_name(lp_of(plan.actuator(j))),
                Qos::Sense,
            )?);
        }
        let cycles = plan.cycles as usize;
        let record = PlantRecord {
            true_q: Vec::with_capacity(cycles * n),
            commanded: Vec::with_capacity(cycles * n),
            apply_delay_ns: (0..n).map(|_| Vec::with_capacity(cycles + 1)).collect(),
            jitter_ns: Vec::new(),
            ..PlantRecord::default()
        };
        Ok(PlantLp {
            pending: plan.logging.then(|| TickRecord::new(n)),
            plant,
            reference: reference.clone(),
            setpoints: vec![Setpoint::default(); n],
            error: vec![0.0; n],
            norms: ErrorNorms::new(n),
            record,
            drives: BinaryHeap::with_capacity(8 * n),
            period: Vec::with_capacity(8 * n),
            sense,
            inputs,
            _ports: ports,
            next_tick: 0,
            now: 0,
            send_seq: 0,
            mailed: 0,
            command: vec![(NONE, NONE); n],
            progress,
            plan,
        })
    }

    pub fn connected(&self) -> bool {
        self.sense.iter().all(Outlet::connected)
    }

    /// Ticks sampled so far.
    pub fn ticks(&self) -> u64 {
        self.next_tick
    }

    fn next_event(&self) -> Ns {
        let tick = if self.next_tick < self.plan.cycles {
            self.plan.clock.tick_ns(self.next_tick)
        } else {
            NEVER
        };
        let drive = self.drives.peek().map_or(NEVER, |p| p.0.0.0);
        tick.min(drive)
    }

    /// Realtime pacing: tick `k` is released `jitter_ns` after its deadline; the period
    /// before it overran.
    pub fn release(&mut self, jitter_ns: i64, overran: bool) {
        self.record.jitter_ns.push(jitter_ns);
        if overran {
            self.record.overruns += 1;
            if let Some(p) = &mut self.pending {
                p.overrun = true;
            }
        }
    }

    /// Read the drive wires of the actuators in `mail` (`crate::packet::mail_bit`s).
    fn drain(&mut self, mail: u64) -> Result<(), RunError> {
        let plan = self.plan.clone();
        let inputs = std::mem::take(&mut self.inputs);
        let wires = inputs
            .iter()
            .enumerate()
            .map(|(j, input)| (lp_of(plan.actuator(j)), input));
        let result =
            crate::transport::take_mail(wires, mail, &plan, |j, from, r, name| match r.message {
                Message::Drive {
                    joint,
                    tick,
                    at,
                    torque,
                    brake,
                } if joint == j => {
                    let key = Reverse((at, from, r.order));
                    let bits = (torque.to_bits(), brake.to_bits());
                    self.drives.push((key, joint, tick, bits.0, bits.1));
                    Ok(())
                }
                other => Err(RunError::actor(format!("'{name}' carried {other:?}"))),
            });
        self.inputs = inputs;
        result
    }

    /// Handle every event before `horizon` (reading the drive wires of the actuators
    /// `mail` says may have sent a command).
    pub fn advance(
        &mut self,
        horizon: Ns,
        log: Option<&Logger>,
        mail: u64,
    ) -> Result<Done, RunError> {
        if mail != 0 {
            self.drain(mail)?;
        }
        self.mailed = 0;
        loop {
            let at = self.next_event();
            if at >= horizon {
                break;
            }
            self.now = at;
            // A command of this instant before its sample: drives are messages, and a
            // process's own timer comes after the messages of its instant.
            if self.drives.peek().is_some_and(|p| p.0.0.0 == at) {
                let (Reverse((at, _, _)), joint, tick, torque, brake) =
                    self.drives.pop().expect("peeked");
                self.drive(
                    at,
                    joint,
                    tick,
                    f64::from_bits(torque),
                    f64::from_bits(brake),
                );
            } else {
                self.plant.advance_through(at, &self.period);
                self.period.clear();
                self.tick(log)?;
            }
        }
        Ok(Done {
            next: self.next_event(),
            last: self.now,
            // The plant's samples are data the actuators read, never an event of theirs.
            sent: [(0, 0); MAX_HOPS],
            sent_len: 0,
            mailed: self.mailed,
        })
    }

    fn drive(&mut self, at: Ns, joint: usize, tick: u64, torque: f64, brake: f64) {
        let action = if brake > 0.0 {
            Action::Brake {
                damping: brake,
                limit: torque,
            }
        } else {
            Action::Torque(torque)
        };
        self.period.push(TimedCommand { at, joint, action });
        if tick == crate::packet::MONITOR {
            return; // the safety monitor's, not a command of the controller
        }
        let clock = self.plan.clock;
        let delay = at.saturating_sub(clock.tick_ns(tick));
        let late = at > clock.tick_ns(tick + 1);
        let r = &mut self.record;
        r.commands_applied += 1;
        r.late_commands += u64::from(late);
        r.apply_delay_ns[joint].push(delay);
        self.command[joint] = (tick, delay);
        if let Some(p) = &mut self.pending {
            p.commands_applied += 1;
            p.late_commands += u32::from(late);
        }
    }

    fn tick(&mut self, log: Option<&Logger>) -> Result<(), RunError> {
        let k = self.next_tick;
        let t = self.now;
        if let (Some(p), Some(log)) = (&self.pending, log)
            && k > 0
        {
            log.tick(|r| r.clone_from(p)).map_err(RunError::log)?;
        }
        self.check_state(k)?;
        self.reference.sample(t as f64 * 1e-9, &mut self.setpoints);
        let q = self.plant.true_position();
        for j in 0..self.error.len() {
            self.error[j] = q[j] - self.setpoints[j].position;
        }
        self.check_error(k)?;
        self.norms.add(&self.error, self.plan.period());
        self.record
            .true_q
            .extend_from_slice(self.plant.true_position());
        self.record
            .commanded
            .extend_from_slice(self.plant.commanded_torque());
        for j in 0..self.sense.len() {
            let (mq, mqd) = self.plant.sample(j);
            let act = self.plan.actuator(j);
            let at = t + self.plan.topology.topology.nodes[act].cpu.sample_ns();
            self.send_seq += 1;
            let packet = Message::Sense {
                joint: j,
                tick: k,
                at,
                q: mq,
                qd: mqd,
            }
            .encode(self.send_seq);
            self.sense[j].send(packet)?;
            self.mailed |= crate::packet::mail_bit(lp_of(act));
            if let Some(p) = &mut self.pending {
                p.measured_position[j] = mq;
                p.measured_velocity[j] = mqd;
            }
        }
        if let Some(p) = &mut self.pending {
            p.cycle = k;
            p.t_ns = t;
            p.true_position.copy_from_slice(self.plant.true_position());
            p.true_velocity.copy_from_slice(self.plant.true_velocity());
            for (j, s) in self.setpoints.iter().enumerate() {
                p.reference_position[j] = s.position;
                p.reference_velocity[j] = s.velocity;
            }
            p.commanded_torque
                .copy_from_slice(self.plant.commanded_torque());
            p.applied_torque
                .copy_from_slice(self.plant.applied_torque());
            for (j, &(cycle, delay)) in self.command.iter().enumerate() {
                p.command_cycle[j] = cycle;
                p.command_delay_ns[j] = delay;
            }
            p.commands_applied = 0;
            p.late_commands = 0;
            p.jitter_ns = self.record.jitter_ns.last().copied().unwrap_or(0);
            p.overrun = false;
        }
        self.next_tick += 1;
        if let Some(progress) = &self.progress
            && (self.next_tick.is_multiple_of(64) || self.next_tick == self.plan.cycles)
        {
            progress.store(self.next_tick, std::sync::atomic::Ordering::Relaxed);
        }
        Ok(())
    }

    /// Stop the run when the arm's state is no longer physical: an unstable loop grows
    /// without bound, and nothing after that point means anything (or stays finite).
    fn check_state(&self, tick: u64) -> Result<(), RunError> {
        let (q, qd) = (self.plant.true_position(), self.plant.true_velocity());
        let bad = (0..q.len())
            .find(|&j| !(q[j].abs() <= DIVERGED_POSITION && qd[j].abs() <= DIVERGED_VELOCITY));
        match bad {
            None => Ok(()),
            Some(j) => Err(RunError::new(
                ErrorKind::Diverged,
                format!(
                    "diverged at cycle {tick} (t = {:.6} s): joint '{}' has q = {:e}, qd = {:e}; the loop is unstable at these gains and this rate (lower the gains, or raise rate_hz); the log holds the cycles before",
                    self.now as f64 * 1e-9,
                    self.plant.robot().joints[j].name,
                    q[j],
                    qd[j]
                ),
            )),
        }
    }

    /// A tracking error beyond `safety.max_error_rad` is a diverged run.
    fn check_error(&self, tick: u64) -> Result<(), RunError> {
        let bound = self.plan.safety.max_error_rad;
        // NaN is beyond every bound.
        let beyond = |e: f64| e.is_nan() || e.abs() > bound;
        let Some(j) = (0..self.error.len()).find(|&j| beyond(self.error[j])) else {
            return Ok(());
        };
        Err(RunError::new(
            ErrorKind::Diverged,
            format!(
                "diverged at cycle {tick} (t = {:.6} s): {} |e| = {:.3e} rad, beyond safety.max_error_rad = {}; the loop is unstable at these gains and this rate (lower the controller's gains, or raise rate_hz); the log holds the cycles before",
                self.now as f64 * 1e-9,
                self.plant.robot().joints[j].name,
                self.error[j].abs(),
                xpdcs_toml::readable(bound)
            ),
        ))
    }

    /// Log the last tick's record (its period is over: the run ended).
    pub fn finish(&mut self, log: Option<&Logger>) -> Result<(), RunError> {
        if let (Some(p), Some(log)) = (&self.pending, log)
            && self.next_tick > 0
        {
            log.tick(|r| r.clone_from(p)).map_err(RunError::log)?;
        }
        self.pending = None;
        Ok(())
    }
}
