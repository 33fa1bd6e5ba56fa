//! What each transputer runs: its role's occam-like processes, apart from the plumbing.
//! Each role reacts to [`Callback`]s (a computation, a timer, an output or an input
//! completed) and acts through [`Core`]'s primitives. ARCHITECTURE.md gives each role's
//! process structure in occam.

mod actuator;
mod adaptation;
mod controller;
mod host;

use iceoryx2::prelude::Service;
use xpdcs_control::{Controller, Reference};
use xpdcs_topology::{NodeId, Role as Kind};

use crate::error::RunError;
use crate::node::{Callback, Core};
use crate::packet::Stat;
use crate::plan::Plan;

pub(crate) use actuator::Actuator;
pub(crate) use adaptation::Adaptation;
pub(crate) use controller::Control;
pub(crate) use host::Host;

/// A computation of a role's process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RoleJob {
    /// An actuator reads its encoder and filters the velocity.
    Sample,
    /// The control law.
    Compute,
    /// ANLCT's update on the adaptation node.
    Adapt,
    /// An actuator has driven its motor.
    Drive,
}

/// A process waiting for its timer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Timer {
    /// An actuator's sampler, for the sample of this tick.
    Sampler(u64),
    /// The host's reference stream, for this tick.
    Stream(u64),
    /// An actuator's command watchdog.
    Watchdog,
    /// The controller's wait for the inputs of this cycle is over.
    InputTimeout(u64),
}

/// One transputer's processes.
#[derive(Debug)]
pub enum Role {
    Actuator(Actuator),
    Controller(Box<Control>),
    Host(Host),
    Adaptation(Box<Adaptation>),
    /// A router runs only forwarding processes, which are the node's plumbing.
    Router,
}

impl Role {
    pub fn new(
        plan: &Plan,
        node: NodeId,
        controller: &Controller,
        reference: &Reference,
    ) -> Result<Role, RunError> {
        Ok(match plan.role(node) {
            Kind::Actuator => Role::Actuator(Actuator::new(plan, node)?),
            Kind::Controller => {
                Role::Controller(Box::new(Control::new(plan, controller, reference)?))
            }
            Kind::Host => Role::Host(Host::new(plan, reference)?),
            Kind::Adaptation => Role::Adaptation(Box::new(Adaptation::new(plan, controller)?)),
            Kind::Router => Role::Router,
        })
    }

    pub fn start<S: Service>(&mut self, core: &mut Core<S>) -> Result<(), RunError> {
        match self {
            Role::Actuator(a) => a.start(core),
            Role::Controller(c) => c.start(core),
            Role::Host(h) => h.start(core),
            Role::Adaptation(a) => a.start(core),
            Role::Router => Ok(()),
        }
    }

    pub fn on<S: Service>(&mut self, cb: Callback, core: &mut Core<S>) -> Result<(), RunError> {
        match self {
            Role::Actuator(a) => a.on(cb, core),
            Role::Controller(c) => c.on(cb, core),
            Role::Host(h) => h.on(cb, core),
            Role::Adaptation(a) => a.on(cb, core),
            Role::Router => Ok(()),
        }
    }

    pub fn stats(&self) -> Vec<Stat> {
        match self {
            Role::Actuator(a) => a.stats(),
            Role::Controller(c) => c.stats(),
            Role::Host(_) | Role::Adaptation(_) | Role::Router => Vec::new(),
        }
    }
}

/// The channel a role needs, which the plan must have.
fn channel(plan: &Plan, c: xpdcs_topology::Channel) -> Result<usize, RunError> {
    plan.channel_index(c)
        .ok_or_else(|| RunError::actor(format!("the plan has no channel {}", c.label())))
}

/// A timer process that has just finished an output at `now` waits for the next tick not
/// yet past: returns that tick and how many ticks it skipped since `last`.
fn next_tick(plan: &Plan, now: xpdcs_topology::Ns, last: u64) -> (u64, u64) {
    let next = plan.clock.tick_at_or_after(now).max(last + 1);
    (next, next - last - 1)
}
