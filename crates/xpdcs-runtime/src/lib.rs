//! The emulator: every transputer of a topology is a logical process of a discrete-event
//! emulation in virtual time, and an actor that meets the others only through channels laid
//! out by the topology, one per link direction: iceoryx2 publish-subscribe services between
//! threads and processes, the thread's own queues between the actors of one thread.
//!
//! Each transputer emulates its T800: its role's occam-like processes on a CPU with two
//! priority levels, its link engines (a message of n bytes occupies a link direction for
//! n x 13 bit times), and the channel semantics of the topology's protocol (`sync`
//! rendezvous, `buffered` with a depth, `latest` overwriting). The arm is a logical process
//! too, integrated from event to event and applying each command exactly when it lands.
//! Nothing about the network's timing is computed ahead of the run: queues, blocked
//! senders, stretched cycles, skipped samples and deadlocks come out of the emulation.
//!
//! The engine (`engine`) decides which logical process may advance how far: one global
//! event queue inline, conservative synchronisation across threads and processes; both give
//! the same result to the bit. ARCHITECTURE.md explains it.

mod config;
mod engine;
mod error;
mod faults;
mod lifeline;
mod log;
mod node;
mod options;
mod packet;
mod plan;
mod plant;
mod priority;
mod report;
mod roles;
mod run;
mod safety;
mod stats;
mod summary;
mod transport;
mod wire;

pub use config::{DURATION_S, Experiment, PlantConfig, default_robot_file};
pub use error::{Cause, ErrorKind, RunError, panic_message};
pub use lifeline::exit_with_launcher;
pub use options::{DEFAULT_STALL, IsolationMode, Launcher, Pacing, Progress, RunOptions};
pub use plan::{Plan, PlanSpec};
pub use plant::PlantRecord;
pub use report::{from_log_bytes as summarize_log_bytes, summarize as summarize_log};
pub use run::{RunOutcome, plan, run, run_planned, serve_node, workload};
pub use safety::Safety;
pub use stats::quantile;
pub use summary::{
    ChannelSummary, Deadlock, FaultRecord, JointSummary, LinkSummary, NodeSummary, Outcome, RunEnd,
    SafetyRecord, Summary, Wait,
};
pub use transport::{Isolation, catch_termination, termination_requested};
