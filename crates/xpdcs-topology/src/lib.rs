//! Transputer networks as topology files: the model, its validation, the route of every
//! logical channel, and the modeled timeline of one control cycle. Pure: no I/O beyond
//! reading the file, no threads, no knowledge of iceoryx2.
//!
//! ```no_run
//! use xpdcs_topology::{Topology, Workload};
//! let topology = Topology::load("topologies/star.toml".as_ref()).unwrap();
//! let bound = topology.bind(&["shoulder", "elbow"]).unwrap();
//! let timing = bound.cycle_timing(&Workload { dof: 2, control_flops: 94, adaptation_flops: 0, estimate_values: 0 });
//! println!("slack {:.1} us", timing.slack() * 1e6);
//! ```

pub mod cpu;
mod file;
mod model;
mod processor;
pub mod routes;
pub mod timing;

pub use model::{
    ACK_BITS, BITS_PER_BYTE, BoundTopology, ChannelPolicy, Endpoint, Exchange, JointRef, LINK_MBPS,
    Link, LinkId, MAX_DEPTH, MAX_JOINTS, MAX_NAME_LEN, MAX_NODES, Node, NodeId, PORTS_PER_NODE,
    Protocol, RATE_HZ, Role, Topology,
};
pub use processor::Processor;
pub use routes::{Channel, Hop, Route};
pub use timing::{CycleTiming, MessageTiming, Workload};
pub use xpdcs_time::{self as time, Clock, NEVER, Ns};
pub use xpdcs_toml::ConfigError;
