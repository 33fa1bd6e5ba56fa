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
//! (estimates first among the inputs). The law uses the reference of its newest sample's
//! tick (the host's, when there is a host), and integrates ANLCT over the ticks since its
//! last evaluation, so a controller that falls behind still adapts at the right rate.

use std::collections::VecDeque;

use iceoryx2::prelude::Service;
use xpdcs_control::{ControlInput, Controller, LawKind, Reference, Setpoint};
use xpdcs_topology::cpu::Priority;
use xpdcs_topology::{Channel, Exchange};

use super::{RoleJob, channel};
use crate::error::RunError;
use crate::node::{Callback, Core};
use crate::packet::Stat;
use crate::plan::{Plan, Process};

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
    adapting: bool,
    computed: bool,
    cycle: u64,
    law_tick: u64,
    last_tick: Option<u64>,
    used: Vec<u64>,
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
            if law.kind() != LawKind::Anlct {
                return Err(RunError::input(format!(
                    "a split controller's adaptation node runs ANLCT's update, but this run's law is {}: use --controller anlct",
                    law.kind().as_str()
                )));
            }
            // Its estimates come from the adaptation node.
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
            adapting: false,
            computed: false,
            cycle: 0,
            law_tick: 0,
            last_tick: None,
            used: vec![0; n],
            reference: reference.clone(),
            law,
        })
    }

    pub fn start<S: Service>(&mut self, core: &mut Core<S>) -> Result<(), RunError> {
        self.begin_inputs(core)
    }

    fn begin_inputs<S: Service>(&mut self, core: &mut Core<S>) -> Result<(), RunError> {
        self.missing.clear();
        if self.cycle > 0 {
            self.missing.extend(self.estimates_in);
        }
        self.missing.extend(&self.states);
        self.missing.extend(self.host_reference);
        if self.seq {
            return core.input(Process::Control, self.missing[0]);
        }
        for i in 0..self.missing.len() {
            core.input(Process::Control, self.missing[i])?;
        }
        Ok(())
    }

    pub fn on<S: Service>(&mut self, cb: Callback, core: &mut Core<S>) -> Result<(), RunError> {
        match cb {
            Callback::Input(c, slot) => self.took(c, slot, core),
            Callback::Cpu(RoleJob::Compute) => {
                if self.law.estimate_count() > 0 {
                    self.law.write_estimates(&mut self.estimates);
                    core.log_estimates(self.law_tick, &self.estimates);
                }
                self.computed = true;
                self.outputs(core)
            }
            Callback::Output(c) if Some(c) == self.to_adaptation => {
                self.adapting = false;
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
            other => Err(RunError::actor(format!("the controller got {other:?}"))),
        }
    }

    fn took<S: Service>(
        &mut self,
        c: usize,
        slot: usize,
        core: &mut Core<S>,
    ) -> Result<(), RunError> {
        let v = core.values(slot);
        if let Some(j) = self.states.iter().position(|&s| s == c) {
            self.q[j] = v[0];
            self.qd[j] = v[1];
            self.ticks[j] = core.tick_of(slot);
        } else if Some(c) == self.host_reference {
            self.host_values.copy_from_slice(v);
        } else if Some(c) == self.estimates_in {
            self.law.set_estimates(v);
        }
        if let Some(i) = self.missing.iter().position(|&m| m == c) {
            self.missing.remove(i);
        }
        if self.missing.is_empty() {
            return self.compute(core);
        }
        if self.seq {
            return core.input(Process::Control, self.missing[0]);
        }
        Ok(())
    }

    fn compute<S: Service>(&mut self, core: &mut Core<S>) -> Result<(), RunError> {
        let plan = core.plan.clone();
        let tick = self.ticks.iter().copied().max().unwrap_or(0);
        for u in &mut self.used {
            *u += 1;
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
            self.adapting = true;
            core.output(Process::Control, c, tick, &self.out[..5 * n])?;
        }
        let flops = plan.workload.controller_flops(plan.split());
        let ns = core.cpu_model.compute_ns(flops);
        core.compute(Priority::Low, ns, RoleJob::Compute)
    }

    fn outputs<S: Service>(&mut self, core: &mut Core<S>) -> Result<(), RunError> {
        if !self.computed || self.adapting {
            return Ok(());
        }
        self.computed = false;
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

    pub fn stats(&self) -> Vec<Stat> {
        self.used
            .iter()
            .enumerate()
            .map(|(joint, &samples)| Stat::Used { joint, samples })
            .collect()
    }
}
