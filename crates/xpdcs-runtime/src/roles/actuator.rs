//! An actuator transputer: a sampler on its own timer and a driver, in parallel.
//!
//! ```occam
//! PAR
//!   WHILE TRUE                      -- sampler (low priority)
//!     SEQ
//!       tim ? AFTER t.k             -- the next tick not yet past
//!       sample (q, qd)              -- sample_ns; the encoder is read at t.k
//!       state ! q; qd               -- a start-up, then the link
//!   WHILE TRUE                      -- driver (high priority)
//!     SEQ
//!       torque ? tau                -- a start-up when it arrives
//!       drive (tau)                 -- apply_ns; the motor holds tau from then
//! ```

use iceoryx2::prelude::Service;
use xpdcs_topology::cpu::Priority;
use xpdcs_topology::{Channel, NodeId};

use super::{RoleJob, Timer, channel, next_tick};
use crate::error::RunError;
use crate::node::{Callback, Core};
use crate::packet::Stat;
use crate::plan::{Plan, Process};

#[derive(Debug)]
pub struct Actuator {
    joint: usize,
    state: usize,
    torque: usize,
    /// The tick being sampled.
    sampling: u64,
    skipped: u64,
}

impl Actuator {
    pub fn new(plan: &Plan, node: NodeId) -> Result<Self, RunError> {
        let joint = plan
            .joint_of(node)
            .ok_or_else(|| RunError::actor("an actuator without a joint"))?;
        Ok(Actuator {
            joint,
            state: channel(plan, Channel::State(joint))?,
            torque: channel(plan, Channel::Torque(joint))?,
            sampling: 0,
            skipped: 0,
        })
    }

    pub fn start<S: Service>(&mut self, core: &mut Core<S>) -> Result<(), RunError> {
        core.timer(0, Timer::Sampler(0));
        core.input(Process::Driver, self.torque)
    }

    pub fn on<S: Service>(&mut self, cb: Callback, core: &mut Core<S>) -> Result<(), RunError> {
        match cb {
            Callback::Timer(Timer::Sampler(k)) => {
                self.sampling = k;
                let ns = core.cpu_model.sample_ns();
                core.compute(Priority::Low, ns, RoleJob::Sample)
            }
            Callback::Cpu(RoleJob::Sample) => {
                let k = self.sampling;
                let (q, qd) = core.sense(k).ok_or_else(|| {
                    RunError::actor(format!(
                        "{}: the plant's sample of cycle {k} did not arrive",
                        core.plan.node_name(core.id)
                    ))
                })?;
                core.output(Process::Sampler, self.state, k, &[q, qd])
            }
            Callback::Output(_) => {
                let (next, skipped) = next_tick(&core.plan, core.now(), self.sampling);
                self.skipped += skipped;
                // Set even past the run's end: a process waiting on a timer is not blocked.
                core.timer(core.plan.clock.tick_ns(next), Timer::Sampler(next));
                Ok(())
            }
            Callback::Input(_, slot) => {
                let torque = core.values(slot)[0];
                let tick = core.tick_of(slot);
                core.drive(self.joint, torque, tick)
            }
            Callback::Cpu(RoleJob::Drive) => core.input(Process::Driver, self.torque),
            other => Err(RunError::actor(format!("an actuator got {other:?}"))),
        }
    }

    pub fn stat(&self) -> Stat {
        Stat::Sampler {
            joint: self.joint,
            skipped: self.skipped,
        }
    }
}
