//! The actor runtime: every transputer of a topology is an actor, and actors meet only
//! through iceoryx2 publish-subscribe services laid out by the topology, one per link
//! direction, with messages forwarded hop by hop along the routes.
//!
//! The plant (the arm) is the clock of a lockstep: it samples every joint at t_k, waits for
//! every joint's command of that cycle, schedules each at the time the topology's timing
//! model says it lands, and advances. Results therefore come from the model alone and are
//! bit-identical across isolation modes and repeated runs; the wall clock is only measured
//! (message latency, and with realtime pacing release jitter and overruns).

pub mod actors;
pub mod config;
pub mod log;
pub mod messages;
pub mod plan;
pub mod run;
pub mod summary;
pub mod transport;

pub use config::Experiment;
pub use run::{IsolationMode, Launcher, Pacing, RunOptions, RunOutcome, run, serve_node};
pub use summary::Summary;
pub use transport::Isolation;

/// A run that could not be carried out.
#[derive(Debug, Clone, PartialEq)]
pub struct RunError(pub String);

impl RunError {
    pub(crate) fn transport(what: &str, e: impl std::fmt::Debug) -> Self {
        RunError(format!("iceoryx2: {what}: {e:?}"))
    }
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for RunError {}
