//! The validated network: nodes with their roles and CPUs, links with their bit rates, the
//! protocol, and a topology bound to a robot's joints. `file.rs` reads it from TOML.

use std::path::PathBuf;

use serde::Deserialize;
use xpdcs_toml::{Bound, ConfigError};

use crate::processor::Processor;
use xpdcs_time::{Clock, Ns, at_least_one, ns};

/// Bits of a T800 link acknowledge packet.
pub const ACK_BITS: f64 = 2.0;

/// Bit times per byte on a T800 link: an 11-bit data packet and a 2-bit acknowledge.
pub const BITS_PER_BYTE: f64 = 13.0;

/// An INMOS T800 has four links.
pub const PORTS_PER_NODE: usize = 4;

/// The sampling rate of a network.
pub const RATE_HZ: Bound = Bound::new(1.0, 1e5, "Hz", "the paper's network samples at 800 Hz");

/// A link's bit rate: T800 links ran at 5, 10 or 20 Mbit/s.
pub const LINK_MBPS: Bound =
    Bound::new(1e-3, 1e3, "Mbit/s", "T800 links ran at 5, 10 or 20 Mbit/s");

/// The most transputers a network may have. The runtime sizes its iceoryx2 services from
/// the plan (the engine's wake-up event has a notifier per actor); this is the size tested
/// in every isolation mode (`tests/process.rs`: a thread and a process per transputer).
pub const MAX_NODES: usize = 256;

/// The most joints a topology may drive (one actuator each, beside the controller), and so
/// the most moving joints a robot file may have (`xpdcs_dynamics::MAX_DOF`).
pub const MAX_JOINTS: usize = 31;

/// The longest node name (names become iceoryx2 service names).
pub const MAX_NAME_LEN: usize = 32;

/// The deepest buffered channel.
pub const MAX_DEPTH: usize = 1024;

/// What a transputer does in the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Runs the control law.
    Controller,
    /// Runs ANLCT's adaptation law beside the controller (a split controller).
    Adaptation,
    /// Samples one joint and drives its motor.
    Actuator,
    /// Only forwards messages.
    Router,
    /// The lab computer's side: streams the reference, collects logs.
    Host,
}

impl Role {
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Controller => "controller",
            Role::Adaptation => "adaptation",
            Role::Actuator => "actuator",
            Role::Router => "router",
            Role::Host => "host",
        }
    }
}

/// How the controller exchanges with the actuators in a cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Exchange {
    /// occam PAR: all states in flight at once, all commands sent at once.
    #[default]
    Par,
    /// occam SEQ: one joint after another.
    Seq,
}

impl Exchange {
    pub fn as_str(self) -> &'static str {
        match self {
            Exchange::Par => "par",
            Exchange::Seq => "seq",
        }
    }
}

/// The connection policy of every channel (after Orocos RTT's data/buffer ports).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelPolicy {
    /// occam rendezvous: the sender blocks until the receiver takes the message.
    Sync,
    /// A bounded queue of `depth` messages; the sender never blocks while there is room.
    Buffered { depth: usize },
    /// The receiver sees only the newest message (an Orocos data port).
    Latest,
}

impl ChannelPolicy {
    pub fn as_str(&self) -> &'static str {
        match self {
            ChannelPolicy::Sync => "sync",
            ChannelPolicy::Buffered { .. } => "buffered",
            ChannelPolicy::Latest => "latest",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Protocol {
    pub exchange: Exchange,
    pub channel: ChannelPolicy,
    /// An application-level CRC-16 in every message ([`crate::timing::CHECKSUM_BYTES`]).
    pub checksum: bool,
}

/// Which joint an actuator drives: a chain index or a URDF joint name.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(
    untagged,
    expecting = "a joint: its chain index (0, 1, ..) or its URDF joint name (\"elbow\")"
)]
pub enum JointRef {
    Index(usize),
    Name(String),
}

impl std::fmt::Display for JointRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            JointRef::Index(i) => write!(f, "{i}"),
            JointRef::Name(n) => write!(f, "'{n}'"),
        }
    }
}

pub type NodeId = usize;
pub type LinkId = usize;

/// One end of a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Endpoint {
    pub node: NodeId,
    pub port: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    pub name: String,
    pub role: Role,
    pub cpu: Processor,
    /// Actuators only: the joint as written in the file.
    pub joint: Option<JointRef>,
    /// The link on each of the four ports.
    pub ports: [Option<LinkId>; PORTS_PER_NODE],
}

#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    pub a: Endpoint,
    pub b: Endpoint,
    pub mbps: f64,
}

impl Link {
    /// Time for `bytes` to cross this link, ns: each byte is an 11-bit data packet answered
    /// by a 2-bit acknowledge ([`BITS_PER_BYTE`] bit times). Never zero.
    pub fn transfer_ns(&self, bytes: usize) -> Ns {
        at_least_one(ns(bytes as f64 * BITS_PER_BYTE / (self.mbps * 1e6)))
    }

    /// Time for a receiver's readiness to reach the sender, ns: one 2-bit acknowledge.
    /// Never zero: it is the lookahead of a credit between two transputers.
    pub fn ack_ns(&self) -> Ns {
        at_least_one(ns(ACK_BITS / (self.mbps * 1e6)))
    }

    /// The other end, seen from `node`.
    pub fn peer(&self, node: NodeId) -> Endpoint {
        if self.a.node == node { self.b } else { self.a }
    }
}

/// A validated transputer network.
#[derive(Debug, Clone, PartialEq)]
pub struct Topology {
    pub name: String,
    pub description: String,
    pub source: PathBuf,
    pub rate_hz: f64,
    /// The robot's joint count, when the file states it.
    pub joints: Option<usize>,
    pub nodes: Vec<Node>,
    pub links: Vec<Link>,
    pub protocol: Protocol,
}

impl Topology {
    pub fn period(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// The network's sampling clock (every transputer's timer).
    pub fn clock(&self) -> Clock {
        Clock::new(self.rate_hz)
    }

    pub fn node_id(&self, name: &str) -> Option<NodeId> {
        self.nodes.iter().position(|n| n.name == name)
    }

    pub fn with_role(&self, role: Role) -> impl Iterator<Item = NodeId> + '_ {
        (0..self.nodes.len()).filter(move |&i| self.nodes[i].role == role)
    }

    /// The node that runs the control law.
    pub fn controller(&self) -> NodeId {
        self.with_role(Role::Controller)
            .next()
            .expect("validated: one controller")
    }

    pub fn host(&self) -> Option<NodeId> {
        self.with_role(Role::Host).next()
    }

    pub fn adaptation(&self) -> Option<NodeId> {
        self.with_role(Role::Adaptation).next()
    }

    /// Hop counts from `from` to every node (`None` where unreachable).
    pub fn distances(&self, from: NodeId) -> Vec<Option<usize>> {
        let mut dist = vec![None; self.nodes.len()];
        dist[from] = Some(0);
        let mut queue = std::collections::VecDeque::from([from]);
        while let Some(n) = queue.pop_front() {
            let d = dist[n].expect("queued nodes have a distance");
            for (_, next) in self.neighbours(n) {
                if dist[next].is_none() {
                    dist[next] = Some(d + 1);
                    queue.push_back(next);
                }
            }
        }
        dist
    }

    /// Neighbours of `node` in port order (the stable tie-break of routing).
    pub fn neighbours(&self, node: NodeId) -> impl Iterator<Item = (LinkId, NodeId)> + '_ {
        self.nodes[node]
            .ports
            .iter()
            .flatten()
            .map(move |&l| (l, self.links[l].peer(node).node))
    }
}

/// Check that each of `joint_names` (chain order) has exactly one actuator; `by_name` also
/// resolves actuators that name their joint. Returns the actuator of each joint.
pub(crate) fn check_actuators(
    t: &Topology,
    joint_names: &[&str],
    by_name: bool,
) -> Result<Vec<NodeId>, (String, String)> {
    let mut owner: Vec<Option<NodeId>> = vec![None; joint_names.len()];
    for id in t.with_role(Role::Actuator) {
        let node = &t.nodes[id];
        let joint = match node
            .joint
            .as_ref()
            .expect("validated: actuators have a joint")
        {
            JointRef::Index(i) => Some(*i).filter(|i| *i < joint_names.len()),
            JointRef::Name(n) if by_name => joint_names.iter().position(|j| j == n),
            // Names wait for the robot; the joint count alone cannot resolve them.
            JointRef::Name(_) => continue,
        };
        let j = joint.ok_or_else(|| {
            (
                format!(
                    "actuator '{}' drives joint {}, which the robot does not have",
                    node.name,
                    node.joint.as_ref().unwrap()
                ),
                format!("the robot's joints are {}", joint_names.join(", ")),
            )
        })?;
        if let Some(first) = owner[j] {
            return Err((
                format!(
                    "joint {} has two actuators, '{}' and '{}'",
                    joint_names[j], t.nodes[first].name, node.name
                ),
                "each joint has exactly one actuator transputer".into(),
            ));
        }
        owner[j] = Some(id);
    }
    let by_index = t
        .with_role(Role::Actuator)
        .all(|id| matches!(t.nodes[id].joint, Some(JointRef::Index(_))));
    if (by_name || by_index)
        && let Some(j) = owner.iter().position(Option::is_none)
    {
        return Err((
            format!("joint {} has no actuator", joint_names[j]),
            format!("add a [[node]] with role = \"actuator\" and joint = {j}"),
        ));
    }
    Ok(owner.into_iter().map(|o| o.unwrap_or(usize::MAX)).collect())
}

/// A topology whose actuators are resolved against a robot's joints.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundTopology {
    pub topology: Topology,
    /// The actuator node of each joint, in chain order.
    pub actuators: Vec<NodeId>,
}

impl Topology {
    /// Resolve every actuator's joint against the robot's joint names (chain order) and check
    /// that each joint has exactly one actuator.
    pub fn bind(self, joint_names: &[&str]) -> Result<BoundTopology, ConfigError> {
        if let Some(n) = self.joints
            && n != joint_names.len()
        {
            return Err(ConfigError {
                file: self.source.clone(),
                position: None,
                key: "joints".into(),
                message: format!(
                    "the topology is for {n} joints, the robot has {} ({})",
                    joint_names.len(),
                    joint_names.join(", ")
                ),
                hint: "use a topology made for this robot (puma-tree.toml for the PUMA 560)".into(),
            });
        }
        match check_actuators(&self, joint_names, true) {
            Ok(actuators) => Ok(BoundTopology {
                topology: self,
                actuators,
            }),
            Err((message, hint)) => Err(ConfigError {
                file: self.source.clone(),
                position: None,
                key: "node.joint".into(),
                message,
                hint,
            }),
        }
    }
}
