//! What a transputer runs besides its plumbing: a [`Program`], told what its processes
//! wait for ([`Callback`]) and acting through [`Core`]'s occam-like primitives. The node
//! holds one and knows no program: the built-in ones are `crate::roles`.

use iceoryx2::prelude::Service;

use super::Core;
use crate::error::RunError;
use crate::packet::Stat;

/// A transputer's own processes. The node calls [`Program::start`] once, at t = 0, then
/// [`Program::on`] for every computation, timer, output and input that completes, in the
/// order they complete; within one call the program only starts what happens next.
pub(crate) trait Program<S: Service> {
    /// Start the processes (their first timers, inputs or computations).
    fn start(&mut self, core: &mut Core<S>) -> Result<(), RunError>;

    /// One of the processes' waits is over.
    fn on(&mut self, cb: Callback, core: &mut Core<S>) -> Result<(), RunError>;

    /// End-of-run statistics of the processes (the plumbing reports its own).
    fn stats(&self) -> Vec<Stat> {
        Vec::new()
    }
}

/// What a program's process is told.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Callback {
    Cpu(RoleJob),
    Timer(Timer),
    /// An output on the channel completed.
    Output(usize),
    /// An input on the channel completed: the message is in the slot until the callback
    /// returns.
    Input(usize, usize),
}

/// A computation of a program's process.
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
