//! The host transputer (the lab computer's side): it streams each cycle's reference to the
//! controller on its own timer, and collects the controller's log records.
//!
//! ```occam
//! PAR
//!   WHILE TRUE                      -- stream
//!     SEQ
//!       tim ? AFTER t.k
//!       reference ! r(t.k)          -- q_d, qd_d, qdd_d of every joint
//!   WHILE TRUE                      -- collect
//!     log ? record
//! ```

use iceoryx2::prelude::Service;
use xpdcs_control::{Reference, Setpoint};
use xpdcs_topology::Channel;

use super::{Timer, channel, next_tick};
use crate::error::RunError;
use crate::node::{Callback, Core, Program};
use crate::plan::{Plan, Process};

#[derive(Debug)]
pub struct Host {
    reference: Reference,
    stream: usize,
    log: usize,
    setpoints: Vec<Setpoint>,
    values: Vec<f64>,
    streaming: u64,
}

impl Host {
    pub fn new(plan: &Plan, reference: &Reference) -> Result<Self, RunError> {
        let n = plan.dof();
        Ok(Host {
            reference: reference.clone(),
            stream: channel(plan, Channel::HostReference)?,
            log: channel(plan, Channel::HostLog)?,
            setpoints: vec![Setpoint::default(); n],
            values: vec![0.0; 3 * n],
            streaming: 0,
        })
    }
}

impl<S: Service> Program<S> for Host {
    fn start(&mut self, core: &mut Core<S>) -> Result<(), RunError> {
        core.timer(0, Timer::Stream(0));
        core.input(Process::Collect, self.log)
    }

    fn on(&mut self, cb: Callback, core: &mut Core<S>) -> Result<(), RunError> {
        match cb {
            Callback::Timer(Timer::Stream(k)) => {
                self.streaming = k;
                let t = core.plan.clock.tick_ns(k) as f64 * 1e-9;
                self.reference.sample(t, &mut self.setpoints);
                let n = self.setpoints.len();
                for (j, s) in self.setpoints.iter().enumerate() {
                    self.values[j] = s.position;
                    self.values[n + j] = s.velocity;
                    self.values[2 * n + j] = s.acceleration;
                }
                core.output(Process::Stream, self.stream, k, &self.values)
            }
            Callback::Output(_) => {
                let (next, _) = next_tick(&core.plan, core.now(), self.streaming);
                // Set even past the run's end: a process waiting on a timer is not blocked.
                core.timer(core.plan.clock.tick_ns(next), Timer::Stream(next));
                Ok(())
            }
            // A log record needs nothing more than its arrival.
            Callback::Input(..) => core.input(Process::Collect, self.log),
            other => Err(RunError::actor(format!("the host got {other:?}"))),
        }
    }
}
