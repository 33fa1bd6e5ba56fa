//! The built-in programs: what each role's transputer runs, apart from the plumbing. Each
//! is a [`Program`]: it reacts to [`Callback`]s (a computation, a timer, an output or an
//! input completed) and acts through [`Core`]'s primitives. The node holds its program
//! without knowing which ([`program`] makes it). ARCHITECTURE.md gives each role's process
//! structure in occam.

mod actuator;
mod adaptation;
mod controller;
mod host;

use iceoryx2::prelude::Service;
use xpdcs_control::{Controller, Reference};
use xpdcs_topology::{NodeId, Role as Kind};

use crate::error::RunError;
use crate::node::{Callback, Core, Program, RoleJob, Timer};
use crate::plan::Plan;

use actuator::Actuator;
use adaptation::Adaptation;
use controller::Control;
use host::Host;

/// The built-in program of `node`'s role.
pub(crate) fn program<S: Service>(
    plan: &Plan,
    node: NodeId,
    controller: &Controller,
    reference: &Reference,
) -> Result<Box<dyn Program<S>>, RunError> {
    Ok(match plan.role(node) {
        Kind::Actuator => Box::new(Actuator::new(plan, node)?),
        Kind::Controller => Box::new(Control::new(plan, controller, reference)?),
        Kind::Host => Box::new(Host::new(plan, reference)?),
        Kind::Adaptation => Box::new(Adaptation::new(plan, controller)?),
        Kind::Router => Box::new(Router),
    })
}

/// A router runs only forwarding processes, which are the node's plumbing.
struct Router;

impl<S: Service> Program<S> for Router {
    fn start(&mut self, _: &mut Core<S>) -> Result<(), RunError> {
        Ok(())
    }

    fn on(&mut self, _: Callback, _: &mut Core<S>) -> Result<(), RunError> {
        Ok(())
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
