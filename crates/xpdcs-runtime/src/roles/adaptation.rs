//! The adaptation node of a split controller: ANLCT's update law (eq. 7-8) on its own
//! transputer.
//!
//! ```occam
//! WHILE TRUE
//!   SEQ
//!     to.adaptation ? q; qd; r      -- this cycle's state and reference
//!     update (M^, C^)               -- adaptation_flops / rate
//!     estimates ! M^; C^            -- used by the controller's next cycle
//! ```

use iceoryx2::prelude::Service;
use xpdcs_control::{ControlInput, Controller, Setpoint};
use xpdcs_topology::Channel;
use xpdcs_topology::cpu::Priority;

use super::{RoleJob, channel};
use crate::error::RunError;
use crate::node::{Callback, Core, Program};
use crate::plan::{Plan, Process};

#[derive(Debug)]
pub struct Adaptation {
    law: Controller,
    input: usize,
    output: usize,
    q: Vec<f64>,
    qd: Vec<f64>,
    setpoints: Vec<Setpoint>,
    tau: Vec<f64>,
    estimates: Vec<f64>,
    tick: u64,
    last_tick: Option<u64>,
}

impl Adaptation {
    pub fn new(plan: &Plan, law: &Controller) -> Result<Self, RunError> {
        let n = plan.dof();
        Ok(Adaptation {
            input: channel(plan, Channel::ToAdaptation)?,
            output: channel(plan, Channel::Estimates)?,
            q: vec![0.0; n],
            qd: vec![0.0; n],
            setpoints: vec![Setpoint::default(); n],
            tau: vec![0.0; n],
            estimates: vec![0.0; law.estimate_count()],
            tick: 0,
            last_tick: None,
            law: law.clone(),
        })
    }
}

impl<S: Service> Program<S> for Adaptation {
    fn start(&mut self, core: &mut Core<S>) -> Result<(), RunError> {
        core.input(Process::Adapt, self.input)
    }

    fn on(&mut self, cb: Callback, core: &mut Core<S>) -> Result<(), RunError> {
        match cb {
            Callback::Input(_, slot) => {
                let n = self.q.len();
                let v = core.values(slot);
                for j in 0..n {
                    self.q[j] = v[j];
                    self.qd[j] = v[n + j];
                    self.setpoints[j] = Setpoint {
                        position: v[2 * n + j],
                        velocity: v[3 * n + j],
                        acceleration: v[4 * n + j],
                    };
                }
                self.tick = core.tick_of(slot);
                let dt = super::controller::step(&core.plan, self.last_tick, self.tick);
                self.last_tick = Some(self.tick);
                // The torque is the control node's business; the update of eq. 7-8 is ours.
                self.law.update(
                    &ControlInput {
                        q: &self.q,
                        qd: &self.qd,
                        reference: &self.setpoints,
                        dt,
                    },
                    &mut self.tau,
                );
                let ns = core.cpu_model.compute_ns(self.law.adaptation_ops());
                core.compute(Priority::Low, ns, RoleJob::Adapt)
            }
            Callback::Cpu(RoleJob::Adapt) => {
                self.law.write_estimates(&mut self.estimates);
                core.output(Process::Adapt, self.output, self.tick, &self.estimates)
            }
            Callback::Output(_) => core.input(Process::Adapt, self.input),
            other => Err(RunError::actor(format!(
                "the adaptation node got {other:?}"
            ))),
        }
    }
}
