//! The control transputer: inputs, the law, outputs, and again.
//!
//! ```occam
//! WHILE TRUE                                  -- exchange = par
//!   SEQ
//!     PAR
//!       PAR j = 0 FOR n
//!         state[j] ? x[j]
//!       reference ? r                         -- with a host
//!       estimates ? theta                     -- split: from the second cycle on
//!     PAR
//!       to.adaptation ! x; r                  -- split
//!       compute (tau)                         -- flops / rate, low priority
//!     PAR
//!       PAR j = 0 FOR n
//!         torque[j] ! tau[j]
//!       log ! x; tau; e                       -- with a host
//! ```
//!
//! With `exchange = "seq"` each PAR of inputs and of outputs is a SEQ in the same order
//! (estimates first among the inputs).
//!
//! With `[safety] missing_state` other than `wait`, the inputs are an ALT with a timer:
//! `state_timeout_periods` after they began, the cycle goes on without what has not come,
//! using the last values (`last`), the last state moved on by its velocity
//! (`extrapolate`), or computing nothing (`skip`). An input left waiting stays executed:
//! its message, when it comes, is taken, and counts as the next cycle's.
//!
//! The law uses the reference of its newest sample's tick (the host's, when there is a
//! host), and integrates ANLCT over the ticks since its last evaluation, so a controller
//! that falls behind still adapts at the right rate.

use std::collections::VecDeque;

use iceoryx2::prelude::Service;
use xpdcs_control::{ControlInput, Controller, Reference, Setpoint};
use xpdcs_topology::cpu::Priority;
use xpdcs_topology::{Channel, Exchange};

use super::{RoleJob, Timer, channel};
use crate::error::RunError;
use crate::node::{Callback, Core, Program};
use crate::packet::Stat;
use crate::plan::{Plan, Process};
use crate::safety::MissingState;
use xpdcs_topology::Ns;

/// Where the controller is in its cycle: the occam sketch's three stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    /// Before the first cycle.
    Idle,
    /// Taking this cycle's inputs (`missing`: what has not come).
    Gathering,
    /// The law computes on the CPU; a split controller also hands the adaptation node the
    /// state. The outputs start when both are done.
    Computing { law_done: bool, handing_over: bool },
    /// The torques, and the host's log record, go out (`queued`, `running`); the next
    /// cycle's inputs begin when the last is done.
    Sending,
}

#[derive(Debug)]
pub struct Control {
    law: Controller,
    reference: Reference,
    seq: bool,
    states: Vec<usize>,
    torques: Vec<usize>,
    host_reference: Option<usize>,
    host_log: Option<usize>,
    to_adaptation: Option<usize>,
    estimates_in: Option<usize>,
    q: Vec<f64>,
    qd: Vec<f64>,
    ticks: Vec<u64>,
    host_values: Vec<f64>,
    setpoints: Vec<Setpoint>,
    tau: Vec<f64>,
    estimates: Vec<f64>,
    out: Vec<f64>,
    /// This cycle's inputs still to come, in input order.
    missing: Vec<usize>,
    /// `seq`: the outputs still to start; `par`: how many are running.
    queued: VecDeque<usize>,
    running: usize,
    stage: Stage,
    cycle: u64,
    law_tick: u64,
    last_tick: Option<u64>,
    used: Vec<u64>,
    policy: MissingState,
    timeout_ns: Ns,
    /// When the inputs of this cycle stop waiting, and whether a timer is out (one at a
    /// time, re-armed when it fires for a cycle that completed: the event queue stays small
    /// whatever the timeout).
    deadline: Ns,
    timer_out: bool,
    /// Per channel: an input executed and not yet taken; a message taken while the
    /// controller was busy, which is the next cycle's.
    pending: Vec<bool>,
    early: Vec<bool>,
    /// Per joint: this cycle's state came; states the policy stood in for.
    fresh: Vec<bool>,
    stale: Vec<u64>,
}

/// ANLCT's integration step for a law evaluated at `tick` after one at `last`: the ticks
/// between them (one period when it keeps up).
pub(super) fn step(plan: &Plan, last: Option<u64>, tick: u64) -> f64 {
    let ticks = last.map_or(1, |l| tick.saturating_sub(l).max(1));
    ticks as f64 * plan.period()
}

impl Control {
    pub fn new(plan: &Plan, law: &Controller, reference: &Reference) -> Result<Self, RunError> {
        let n = plan.dof();
        let mut law = law.clone();
        let split = plan.split();
        if split {
            // Its estimates come from the adaptation node (`run::plan` refuses a split
            // controller whose law adapts nothing, before any actor exists).
            debug_assert!(law.splits(), "run::plan checks the split");
            law.freeze_adaptation();
        }
        let all = |c: fn(usize) -> Channel| -> Result<Vec<usize>, RunError> {
            (0..n).map(|j| channel(plan, c(j))).collect()
        };
        let states = all(Channel::State)?;
        let torques = all(Channel::Torque)?;
        let estimates = vec![0.0; law.estimate_count()];
        Ok(Control {
            seq: plan.exchange() == Exchange::Seq,
            states,
            torques,
            host_reference: plan.channel_index(Channel::HostReference),
            host_log: plan.channel_index(Channel::HostLog),
            to_adaptation: plan.channel_index(Channel::ToAdaptation),
            estimates_in: plan.channel_index(Channel::Estimates),
            q: vec![0.0; n],
            qd: vec![0.0; n],
            ticks: vec![0; n],
            host_values: vec![0.0; 3 * n],
            setpoints: vec![Setpoint::default(); n],
            tau: vec![0.0; n],
            estimates,
            out: vec![0.0; 5 * n],
            missing: Vec::with_capacity(n + 2),
            queued: VecDeque::with_capacity(n + 1),
            running: 0,
            stage: Stage::Idle,
            cycle: 0,
            law_tick: 0,
            last_tick: None,
            used: vec![0; n],
            policy: plan.safety.missing_state,
            timeout_ns: (plan.safety.state_timeout_periods * plan.clock.period_ns()).round() as Ns,
            deadline: 0,
            timer_out: false,
            pending: vec![false; plan.channels.len()],
            early: vec![false; plan.channels.len()],
            fresh: vec![false; n],
            stale: vec![0; n],
            reference: reference.clone(),
            law,
        })
    }

    fn begin_inputs<S: Service>(&mut self, core: &mut Core<S>) -> Result<(), RunError> {
        self.stage = Stage::Gathering;
        self.fresh.fill(false);
        self.missing.clear();
        let estimates = if self.cycle > 0 {
            self.estimates_in
        } else {
            None
        };
        let wanted = estimates
            .into_iter()
            .chain(self.states.iter().copied())
            .chain(self.host_reference);
        for c in wanted {
            if std::mem::take(&mut self.early[c]) {
                // Taken while the last cycle was busy: this cycle's already.
                if let Some(j) = self.states.iter().position(|&s| s == c) {
                    self.fresh[j] = true;
                }
            } else {
                self.missing.push(c);
            }
        }
        if self.missing.is_empty() {
            return self.compute(core);
        }
        if self.policy != MissingState::Wait {
            self.deadline = core.now() + self.timeout_ns;
            self.arm(core);
        }
        if self.seq {
            return self.input(self.missing[0], core);
        }
        for i in 0..self.missing.len() {
            self.input(self.missing[i], core)?;
        }
        Ok(())
    }

    /// Execute an input on `c`, unless one is still waiting there from an earlier cycle.
    fn input<S: Service>(&mut self, c: usize, core: &mut Core<S>) -> Result<(), RunError> {
        if std::mem::replace(&mut self.pending[c], true) {
            return Ok(());
        }
        core.input(Process::Control, c)
    }

    fn took<S: Service>(
        &mut self,
        c: usize,
        slot: usize,
        core: &mut Core<S>,
    ) -> Result<(), RunError> {
        self.pending[c] = false;
        let v = core.values(slot);
        if let Some(j) = self.states.iter().position(|&s| s == c) {
            self.q[j] = v[0];
            self.qd[j] = v[1];
            self.ticks[j] = core.tick_of(slot);
            self.fresh[j] = true;
        } else if Some(c) == self.host_reference {
            self.host_values.copy_from_slice(v);
        } else if Some(c) == self.estimates_in {
            self.law.set_estimates(v);
        }
        if self.stage != Stage::Gathering {
            // Late for its cycle, which went on without it: the next one's.
            self.early[c] = true;
            return Ok(());
        }
        if let Some(i) = self.missing.iter().position(|&m| m == c) {
            self.missing.remove(i);
        }
        if self.missing.is_empty() {
            return self.compute(core);
        }
        if self.seq {
            return self.input(self.missing[0], core);
        }
        Ok(())
    }

    /// The inputs of `cycle` have waited `state_timeout_periods`: go on without what has
    /// not come, as the policy says.
    fn timed_out<S: Service>(&mut self, cycle: u64, core: &mut Core<S>) -> Result<(), RunError> {
        self.timer_out = false;
        if self.stage != Stage::Gathering {
            return Ok(()); // the next cycle's inputs arm it again
        }
        if cycle != self.cycle {
            // That cycle completed in time; this one waits until its own deadline.
            self.arm(core);
            return Ok(());
        }
        for j in 0..self.fresh.len() {
            if !self.fresh[j] {
                self.stale[j] += 1;
            }
        }
        self.missing.clear();
        if self.policy == MissingState::Skip {
            // No law, no commands: the motors hold theirs.
            self.cycle += 1;
            return self.begin_inputs(core);
        }
        self.compute(core)
    }

    fn compute<S: Service>(&mut self, core: &mut Core<S>) -> Result<(), RunError> {
        self.stage = Stage::Computing {
            law_done: false,
            handing_over: self.to_adaptation.is_some(),
        };
        let plan = core.plan.clone();
        let tick = self.law_tick_now();
        for (u, fresh) in self.used.iter_mut().zip(&self.fresh) {
            *u += u64::from(*fresh);
        }
        if self.policy == MissingState::Extrapolate {
            for j in 0..self.q.len() {
                if !self.fresh[j] {
                    let ahead = tick.saturating_sub(self.ticks[j]) as f64 * plan.period();
                    self.q[j] += self.qd[j] * ahead;
                    self.ticks[j] = tick;
                }
            }
        }
        let n = self.q.len();
        if self.host_reference.is_some() {
            for (j, s) in self.setpoints.iter_mut().enumerate() {
                *s = Setpoint {
                    position: self.host_values[j],
                    velocity: self.host_values[n + j],
                    acceleration: self.host_values[2 * n + j],
                };
            }
        } else {
            let t = plan.clock.tick_ns(tick) as f64 * 1e-9;
            self.reference.sample(t, &mut self.setpoints);
        }
        let dt = step(&plan, self.last_tick, tick);
        self.last_tick = Some(tick);
        self.law_tick = tick;
        self.law.update(
            &ControlInput {
                q: &self.q,
                qd: &self.qd,
                reference: &self.setpoints,
                dt,
            },
            &mut self.tau,
        );
        if let Some(c) = self.to_adaptation {
            // Hand the adaptation node this cycle's state and reference (5n values), while
            // the law computes.
            for j in 0..n {
                self.out[j] = self.q[j];
                self.out[n + j] = self.qd[j];
                self.out[2 * n + j] = self.setpoints[j].position;
                self.out[3 * n + j] = self.setpoints[j].velocity;
                self.out[4 * n + j] = self.setpoints[j].acceleration;
            }
            core.output(Process::Control, c, tick, &self.out[..5 * n])?;
        }
        let flops = plan.workload.controller_flops(plan.split());
        let ns = core.cpu_model.compute_ns(flops);
        core.compute(Priority::Low, ns, RoleJob::Compute)
    }

    /// Set the input timer for this cycle's deadline, unless one is out (it is for an
    /// earlier deadline, and re-arms when it fires).
    fn arm<S: Service>(&mut self, core: &mut Core<S>) {
        if !self.timer_out {
            self.timer_out = true;
            core.timer(self.deadline, Timer::InputTimeout(self.cycle));
        }
    }

    /// The tick the law computes for: its newest sample's; when no state of this cycle has
    /// come (a timed-out cycle), the one after the last law's.
    fn law_tick_now(&self) -> u64 {
        let newest = (0..self.ticks.len())
            .filter(|&j| self.fresh[j])
            .map(|j| self.ticks[j])
            .max();
        match (newest, self.last_tick) {
            (Some(t), _) => t,
            (None, Some(last)) => last + 1,
            (None, None) => 0,
        }
    }

    fn outputs<S: Service>(&mut self, core: &mut Core<S>) -> Result<(), RunError> {
        let ready = Stage::Computing {
            law_done: true,
            handing_over: false,
        };
        if self.stage != ready {
            return Ok(());
        }
        self.stage = Stage::Sending;
        self.queued.clear();
        self.queued.extend(&self.torques);
        self.queued.extend(self.host_log);
        self.running = 1;
        if self.seq {
            let first = self.queued.pop_front().expect("a torque per joint");
            return self.send(first, core);
        }
        self.running = self.queued.len();
        while let Some(c) = self.queued.pop_front() {
            self.send(c, core)?;
        }
        Ok(())
    }

    fn send<S: Service>(&mut self, c: usize, core: &mut Core<S>) -> Result<(), RunError> {
        let tick = self.law_tick;
        if let Some(j) = self.torques.iter().position(|&t| t == c) {
            return core.output(Process::Control, c, tick, &[self.tau[j]]);
        }
        // The host's log record: q, qd, tau and the error, per joint.
        let n = self.q.len();
        for j in 0..n {
            self.out[j] = self.q[j];
            self.out[n + j] = self.qd[j];
            self.out[2 * n + j] = self.tau[j];
            self.out[3 * n + j] = self.q[j] - self.setpoints[j].position;
        }
        core.output(Process::Control, c, tick, &self.out[..4 * n])
    }
}

impl<S: Service> Program<S> for Control {
    fn start(&mut self, core: &mut Core<S>) -> Result<(), RunError> {
        self.begin_inputs(core)
    }

    fn on(&mut self, cb: Callback, core: &mut Core<S>) -> Result<(), RunError> {
        match cb {
            Callback::Input(c, slot) => self.took(c, slot, core),
            Callback::Cpu(RoleJob::Compute) => {
                if self.law.estimate_count() > 0 {
                    self.law.write_estimates(&mut self.estimates);
                    core.log_estimates(self.law_tick, &self.estimates);
                }
                if let Stage::Computing { law_done, .. } = &mut self.stage {
                    *law_done = true;
                }
                self.outputs(core)
            }
            Callback::Output(c) if Some(c) == self.to_adaptation => {
                if let Stage::Computing { handing_over, .. } = &mut self.stage {
                    *handing_over = false;
                }
                self.outputs(core)
            }
            Callback::Output(_) => {
                if let Some(next) = self.queued.pop_front() {
                    return self.send(next, core);
                }
                self.running -= 1;
                if self.running == 0 {
                    self.cycle += 1;
                    return self.begin_inputs(core);
                }
                Ok(())
            }
            Callback::Timer(Timer::InputTimeout(cycle)) => self.timed_out(cycle, core),
            other => Err(RunError::actor(format!("the controller got {other:?}"))),
        }
    }

    fn stats(&self) -> Vec<Stat> {
        let used = self
            .used
            .iter()
            .enumerate()
            .map(|(joint, &samples)| Stat::Used { joint, samples });
        let stale = self
            .stale
            .iter()
            .enumerate()
            .map(|(joint, &samples)| Stat::Stale { joint, samples });
        used.chain(stale).collect()
    }
}
