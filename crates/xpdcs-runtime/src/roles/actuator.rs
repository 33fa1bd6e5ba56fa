//! An actuator transputer: a sampler on its own timer and a driver, in parallel, and the
//! safety monitor of its motor.
//!
//! ```occam
//! PAR
//!   WHILE TRUE                      -- sampler (low priority)
//!     SEQ
//!       tim ? AFTER t.k             -- the next tick not yet past
//!       sample (q, qd)              -- sample_ns; the encoder is read at t.k
//!       check.limits (q, qd)        -- position or velocity out of range: safe stop
//!       state ! q; qd               -- a start-up, then the link
//!   WHILE TRUE                      -- driver (high priority)
//!     ALT
//!       torque ? tau                -- a start-up when it arrives
//!         drive (saturate (tau))    -- apply_ns; the motor holds tau from then
//!       tim ? AFTER last + watchdog -- no fresh command: hold, zero or brake
//!         act (on.watchdog)
//!   ALT i = 0 FOR n - 1             -- monitor
//!     estop.in[i] ? joint           -- another joint stopped: stop this one
//!       brake ()
//! ```
//!
//! A safe stop (a limit, or an e-stop) brakes the joint for the rest of the run and ignores
//! every later command; a joint that stops on a limit sends an e-stop to every other
//! actuator (`PAR i: estop.out[i] ! joint`). A watchdog action lasts until the next command
//! (`crate::safety`).

use iceoryx2::prelude::Service;
use xpdcs_topology::cpu::Priority;
use xpdcs_topology::{Channel, NodeId, Ns};

use super::{RoleJob, Timer, channel, next_tick};
use crate::error::RunError;
use crate::faults::{FaultKind, Target};
use crate::node::{Callback, Core, Program};
use crate::packet::Stat;
use crate::plan::{Plan, Process};
use crate::safety::{JointLimits, SafetyAction, SafetyEvent, WatchdogAction};

/// At most this many monitor actions are kept per actuator (the first ones); the rest are
/// counted. Reserved before the run, so recording never allocates.
const MAX_RECORDS: usize = 1024;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// The controller's commands drive the motor.
    Normal,
    /// The watchdog acted; the next command resumes.
    Tripped,
    /// Braking for good.
    Stopped,
}

#[derive(Debug, Clone, Copy)]
struct Record {
    at: Ns,
    event: SafetyEvent,
    action: SafetyAction,
    value: f64,
}

#[derive(Debug)]
pub struct Actuator {
    joint: usize,
    state: usize,
    torque: usize,
    /// The tick being sampled.
    sampling: u64,
    skipped: u64,
    limits: JointLimits,
    enforce_limits: bool,
    /// 0: no watchdog.
    watchdog_ns: Ns,
    on_watchdog: WatchdogAction,
    mode: Mode,
    last_command: Ns,
    /// The watchdog's timer is set (one at a time: it re-arms itself while commands come).
    watchdog_set: bool,
    saturated: u64,
    records: Vec<Record>,
    records_dropped: u64,
    /// The plan's sensor faults of this joint, and a stuck encoder's reading per fault.
    sensor_faults: Vec<(usize, Option<(f64, f64)>)>,
    /// E-stop channels to and from every other actuator (none with `estop = false`).
    estop_out: Vec<usize>,
    estop_in: Vec<usize>,
}

/// The plan's e-stop channels whose (from, to) joints satisfy `wanted`.
fn estops(plan: &Plan, wanted: impl Fn(usize, usize) -> bool) -> Vec<usize> {
    (0..plan.channels.len())
        .filter(|&c| match plan.channels[c].channel {
            Channel::EStop { from, to } => wanted(from, to),
            _ => false,
        })
        .collect()
}

impl Actuator {
    pub fn new(plan: &Plan, node: NodeId) -> Result<Self, RunError> {
        let joint = plan
            .joint_of(node)
            .ok_or_else(|| RunError::actor("an actuator without a joint"))?;
        let safety = &plan.safety;
        Ok(Actuator {
            joint,
            state: channel(plan, Channel::State(joint))?,
            torque: channel(plan, Channel::Torque(joint))?,
            sampling: 0,
            skipped: 0,
            limits: safety.limits[joint],
            enforce_limits: safety.enforce_limits,
            watchdog_ns: (safety.watchdog_periods * plan.clock.period_ns()).round() as Ns,
            on_watchdog: safety.on_watchdog,
            mode: Mode::Normal,
            last_command: 0,
            watchdog_set: false,
            saturated: 0,
            records: Vec::with_capacity(MAX_RECORDS),
            records_dropped: 0,
            sensor_faults: (0..plan.faults.len())
                .filter(|&f| plan.faults[f].target == Target::Joint(joint))
                .map(|f| (f, None))
                .collect(),
            estop_out: estops(plan, |from, _| from == joint),
            estop_in: estops(plan, |_, to| to == joint),
        })
    }

    /// A command came: the monitor checks it, then the driver applies it.
    fn command<S: Service>(
        &mut self,
        core: &mut Core<S>,
        torque: f64,
        tick: u64,
    ) -> Result<(), RunError> {
        let now = core.now();
        if self.mode == Mode::Stopped {
            return core.input(Process::Driver, self.torque);
        }
        if !torque.is_finite() {
            self.record(now, SafetyEvent::InvalidCommand, SafetyAction::Hold, torque);
            return core.input(Process::Driver, self.torque);
        }
        if self.mode == Mode::Tripped {
            let age = (now - self.last_command) as f64 * 1e-9;
            self.record(now, SafetyEvent::CommandResumed, SafetyAction::Resume, age);
            self.mode = Mode::Normal;
        }
        self.last_command = now;
        self.arm_watchdog(core, now);
        let effort = self.limits.effort;
        let torque = if self.enforce_limits && torque.abs() > effort {
            self.saturated += 1;
            torque.clamp(-effort, effort)
        } else {
            torque
        };
        core.drive(self.joint, torque, tick)
    }

    fn arm_watchdog<S: Service>(&mut self, core: &mut Core<S>, from: Ns) {
        if self.watchdog_ns > 0 && !self.watchdog_set {
            self.watchdog_set = true;
            core.timer(from + self.watchdog_ns, Timer::Watchdog);
        }
    }

    /// The watchdog's timer: trip if the last command is too old, else wait for the time
    /// it would be.
    fn watchdog<S: Service>(&mut self, core: &mut Core<S>) -> Result<(), RunError> {
        self.watchdog_set = false;
        let now = core.now();
        let due = self.last_command + self.watchdog_ns;
        match self.mode {
            Mode::Normal if now < due => {
                self.arm_watchdog(core, self.last_command);
                Ok(())
            }
            Mode::Normal => {
                self.mode = Mode::Tripped;
                let age = (now - self.last_command) as f64 * 1e-9;
                let action = self.on_watchdog;
                self.record(now, SafetyEvent::Watchdog, action.into(), age);
                match action {
                    WatchdogAction::Hold => Ok(()),
                    WatchdogAction::Zero => core.monitor_drive(self.joint, 0.0, 0.0),
                    WatchdogAction::Brake => self.brake(core),
                }
            }
            // Tripped: the next command re-arms it. Stopped: it has nothing left to watch.
            Mode::Tripped | Mode::Stopped => Ok(()),
        }
    }

    fn brake<S: Service>(&mut self, core: &mut Core<S>) -> Result<(), RunError> {
        let l = self.limits;
        let limit = if l.effort.is_finite() {
            l.effort
        } else {
            f64::MAX
        };
        core.monitor_drive(self.joint, limit, l.brake_damping)
    }

    /// A measured position or velocity out of its URDF range stops the joint for good.
    fn check_limits<S: Service>(
        &mut self,
        core: &mut Core<S>,
        q: f64,
        qd: f64,
    ) -> Result<(), RunError> {
        if !self.enforce_limits || self.mode == Mode::Stopped {
            return Ok(());
        }
        let l = self.limits;
        let (event, value) = if !(l.lower..=l.upper).contains(&q) {
            (SafetyEvent::PositionLimit, q)
        } else if qd.is_nan() || qd.abs() > l.velocity {
            (SafetyEvent::VelocityLimit, qd)
        } else {
            return Ok(());
        };
        self.mode = Mode::Stopped;
        self.record(core.now(), event, SafetyAction::SafeStop, value);
        self.brake(core)?;
        let k = self.sampling;
        for i in 0..self.estop_out.len() {
            core.output(Process::Monitor, self.estop_out[i], k, &[self.joint as f64])?;
        }
        Ok(())
    }

    /// The encoder's reading under this joint's sensor faults at tick `k`.
    fn sensor_faults<S: Service>(
        &mut self,
        core: &mut Core<S>,
        k: u64,
        mut q: f64,
        mut qd: f64,
    ) -> (f64, f64) {
        let at = core.plan.clock.tick_ns(k);
        for i in 0..self.sensor_faults.len() {
            let f = self.sensor_faults[i].0;
            let fault = &core.plan.faults[f];
            if !fault.active(at) {
                continue;
            }
            match fault.spec.kind {
                FaultKind::SensorStuck => {
                    // The first reading in the fault stays; a stuck encoder shows no motion.
                    let (sq, _) = *self.sensor_faults[i].1.get_or_insert((q, qd));
                    (q, qd) = (sq, 0.0);
                }
                FaultKind::SensorNoise => {
                    q += fault.spec.noise_rad * fault.normal(self.joint as u64, k);
                }
                _ => continue,
            }
            core.hit(f);
        }
        (q, qd)
    }

    fn record(&mut self, at: Ns, event: SafetyEvent, action: SafetyAction, value: f64) {
        // A NaN or infinite reading (a corrupted message) is recorded as 0: the event names it.
        let value = if value.is_finite() { value } else { 0.0 };
        if self.records.len() < MAX_RECORDS {
            self.records.push(Record {
                at,
                event,
                action,
                value,
            });
        } else {
            self.records_dropped += 1;
        }
    }
}

impl<S: Service> Program<S> for Actuator {
    fn start(&mut self, core: &mut Core<S>) -> Result<(), RunError> {
        core.timer(0, Timer::Sampler(0));
        self.arm_watchdog(core, 0);
        for &c in &self.estop_in {
            core.input(Process::Monitor, c)?;
        }
        core.input(Process::Driver, self.torque)
    }

    fn on(&mut self, cb: Callback, core: &mut Core<S>) -> Result<(), RunError> {
        match cb {
            Callback::Timer(Timer::Sampler(k)) => {
                self.sampling = k;
                let ns = core.cpu_model.sample_ns();
                core.compute(Priority::Low, ns, RoleJob::Sample)
            }
            Callback::Cpu(RoleJob::Sample) => {
                let (k, q, qd) = core.sense(self.sampling).ok_or_else(|| {
                    RunError::actor(format!(
                        "{}: the plant's sample of cycle {} did not arrive",
                        core.plan.node_name(core.id),
                        self.sampling
                    ))
                })?;
                self.sampling = k;
                let (q, qd) = self.sensor_faults(core, k, q, qd);
                self.check_limits(core, q, qd)?;
                core.output(Process::Sampler, self.state, k, &[q, qd])
            }
            Callback::Output(c) if c != self.state => Ok(()), // an e-stop went out
            Callback::Output(_) => {
                let (next, skipped) = next_tick(&core.plan, core.now(), self.sampling);
                self.skipped += skipped;
                // Set even past the run's end: a process waiting on a timer is not blocked.
                core.timer(core.plan.clock.tick_ns(next), Timer::Sampler(next));
                Ok(())
            }
            Callback::Input(c, slot) if c != self.torque => {
                let from = core.values(slot)[0];
                if self.mode != Mode::Stopped {
                    self.mode = Mode::Stopped;
                    self.record(core.now(), SafetyEvent::EStop, SafetyAction::SafeStop, from);
                    self.brake(core)?;
                }
                Ok(())
            }
            Callback::Input(_, slot) => {
                let torque = core.values(slot)[0];
                let tick = core.tick_of(slot);
                self.command(core, torque, tick)
            }
            Callback::Cpu(RoleJob::Drive) => core.input(Process::Driver, self.torque),
            Callback::Timer(Timer::Watchdog) => self.watchdog(core),
            other => Err(RunError::actor(format!("an actuator got {other:?}"))),
        }
    }

    fn stats(&self) -> Vec<Stat> {
        let code_of = |e: SafetyEvent| SafetyEvent::ALL.iter().position(|x| *x == e);
        let action_of = |a: SafetyAction| SafetyAction::ALL.iter().position(|x| *x == a);
        let mut out = vec![
            Stat::Sampler {
                joint: self.joint,
                skipped: self.skipped,
            },
            Stat::Saturated {
                joint: self.joint,
                commands: self.saturated,
            },
        ];
        out.extend(self.records.iter().map(|r| Stat::Safety {
            joint: self.joint,
            at: r.at,
            event: code_of(r.event).unwrap_or(0) as u8,
            action: action_of(r.action).unwrap_or(0) as u8,
            value: r.value,
        }));
        out
    }
}
