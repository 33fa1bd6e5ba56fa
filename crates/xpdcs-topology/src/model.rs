//! The topology file (TOML) and the validated network it describes.
//!
//! ```toml
//! name = "star"
//! rate_hz = 800.0
//! link_mbps = 20.0
//! joints = 2
//!
//! [[node]]
//! name = "ctrl"
//! role = "controller"
//! cpu = "t800-20"
//!
//! [[node]]
//! name = "act0"
//! role = "actuator"
//! joint = 0            # chain index, or the joint's name: joint = "shoulder"
//!
//! [[link]]
//! a = "ctrl:0"
//! b = "act0:0"
//!
//! [protocol]
//! exchange = "par"     # par | seq
//! channel = "sync"     # sync | buffered | latest
//! checksum = false     # true: every message carries a CRC-16 (2 bytes more on the wire),
//!                      # and its receiver discards one that arrives corrupted
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use xpdcs_toml::{Bound, ConfigError, Source, Spanned, span_of, unspanned};

use crate::processor::Processor;
use xpdcs_time::{Clock, Ns, at_least_one, ns};

/// Bits of a T800 link acknowledge packet.
pub const ACK_BITS: f64 = 2.0;

/// An INMOS T800 has four links.
pub const PORTS_PER_NODE: usize = 4;

/// The sampling rate of a network.
pub const RATE_HZ: Bound = Bound::new(1.0, 1e5, "Hz", "the paper's network samples at 800 Hz");

/// A link's bit rate: T800 links ran at 5, 10 or 20 Mbit/s.
pub const LINK_MBPS: Bound =
    Bound::new(1e-3, 1e3, "Mbit/s", "T800 links ran at 5, 10 or 20 Mbit/s");

/// The most transputers a network may have: every actor notifies the engine's one wake-up
/// event, and iceoryx2 services are sized for this many.
pub const MAX_NODES: usize = 32;

/// The most joints a topology may drive (one actuator each, beside the controller).
pub const MAX_JOINTS: usize = MAX_NODES - 1;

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
    /// by a 2-bit acknowledge ([`crate::timing::BITS_PER_BYTE`] bit times). Never zero.
    pub fn transfer_ns(&self, bytes: usize) -> Ns {
        at_least_one(ns(
            bytes as f64 * crate::timing::BITS_PER_BYTE / (self.mbps * 1e6)
        ))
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

    /// Neighbours of `node` in port order (the stable tie-break of routing).
    pub fn neighbours(&self, node: NodeId) -> impl Iterator<Item = (LinkId, NodeId)> + '_ {
        self.nodes[node]
            .ports
            .iter()
            .flatten()
            .map(move |&l| (l, self.links[l].peer(node).node))
    }
}

// ---------------------------------------------------------------------------------------
// The file as written, with spans for every value an error may point at.

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TopologyFile {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default = "default_rate")]
    rate_hz: Spanned<f64>,
    #[serde(default = "default_mbps")]
    link_mbps: Spanned<f64>,
    joints: Option<Spanned<usize>>,
    #[serde(default)]
    node: Vec<NodeFile>,
    #[serde(default)]
    link: Vec<LinkFile>,
    #[serde(default)]
    protocol: ProtocolFile,
}

fn default_rate() -> Spanned<f64> {
    unspanned(800.0)
}

fn default_mbps() -> Spanned<f64> {
    unspanned(20.0)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct NodeFile {
    name: Spanned<String>,
    role: Spanned<Role>,
    #[serde(default = "default_cpu")]
    cpu: Spanned<String>,
    joint: Option<Spanned<JointRef>>,
}

fn default_cpu() -> Spanned<String> {
    unspanned("t800-20".into())
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LinkFile {
    a: Spanned<String>,
    b: Spanned<String>,
    mbps: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "lowercase")]
enum ChannelName {
    Sync,
    Buffered,
    Latest,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ProtocolFile {
    #[serde(default)]
    exchange: Exchange,
    #[serde(default = "default_channel")]
    channel: Spanned<ChannelName>,
    depth: Option<Spanned<usize>>,
    #[serde(default)]
    checksum: bool,
}

fn default_channel() -> Spanned<ChannelName> {
    unspanned(ChannelName::Sync)
}

impl Default for ProtocolFile {
    fn default() -> Self {
        ProtocolFile {
            exchange: Exchange::Par,
            channel: default_channel(),
            depth: None,
            checksum: false,
        }
    }
}

impl Topology {
    /// Read and validate a topology file.
    pub fn load(path: &Path) -> Result<Topology, ConfigError> {
        let text = xpdcs_toml::read(path, "topology files ship in topologies/")?;
        Topology::from_str(&text, path)
    }

    /// Validate topology text; `path` names it in errors.
    pub fn from_str(text: &str, path: &Path) -> Result<Topology, ConfigError> {
        let src = Source { path, text };
        let file: TopologyFile = src.parse().map_err(|e| {
            if src.has_top_level(&["controller", "reference", "plant"]) {
                src.error(
                    None,
                    "",
                    "this is an experiment config, not a topology",
                    "pass it with --config FILE, and give a topology file (see topologies/) as the first argument",
                )
            } else {
                e
            }
        })?;
        Validator { src }.topology(file)
    }
}

struct Validator<'a> {
    src: Source<'a>,
}

impl Validator<'_> {
    fn topology(&self, file: TopologyFile) -> Result<Topology, ConfigError> {
        let src = &self.src;
        let rate_hz = src.within("rate_hz", &file.rate_hz, &RATE_HZ)?;
        let default_mbps = src.within("link_mbps", &file.link_mbps, &LINK_MBPS)?;
        if let Some(extra) = file.node.get(MAX_NODES) {
            return Err(src.error(
                span_of(&extra.name),
                "node",
                format!(
                    "{} nodes, more than the {MAX_NODES} a network may have",
                    file.node.len()
                ),
                "remove nodes; the paper's networks have a handful of transputers",
            ));
        }
        let mut nodes: Vec<Node> = Vec::with_capacity(file.node.len());
        let mut by_name: BTreeMap<String, NodeId> = BTreeMap::new();
        for n in &file.node {
            let name = n.name.get_ref();
            let usable = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
            if name.is_empty() || name.len() > MAX_NAME_LEN || !name.chars().all(usable) {
                return Err(src.error(
                    span_of(&n.name),
                    "node.name",
                    format!("{name:?} is not a usable node name"),
                    format!("use 1 to {MAX_NAME_LEN} ASCII letters, digits, '_' or '-' (':' separates node and port in links)"),
                ));
            }
            if let Some(&first) = by_name.get(name) {
                let first_line = span_of(&file.node[first].name).map(|s| src.position(s.start).0);
                return Err(src.error(
                    span_of(&n.name),
                    "node.name",
                    format!(
                        "a second node named '{name}' (the first is on line {})",
                        first_line.unwrap_or(0)
                    ),
                    "node names must be unique: rename one",
                ));
            }
            let role = *n.role.get_ref();
            let cpu = Processor::named(n.cpu.get_ref()).ok_or_else(|| {
                src.error(
                    span_of(&n.cpu),
                    "node.cpu",
                    format!("unknown processor '{}'", n.cpu.get_ref()),
                    format!("use one of: {}", Processor::NAMES.join(", ")),
                )
            })?;
            let joint = match (role, &n.joint) {
                (Role::Actuator, Some(j)) => Some(j.get_ref().clone()),
                (Role::Actuator, None) => {
                    return Err(src.error(
                        span_of(&n.name),
                        "node.joint",
                        format!("actuator '{name}' drives no joint"),
                        "add joint = <chain index> or joint = \"<joint name>\"",
                    ));
                }
                (_, Some(j)) => {
                    return Err(src.error(
                        span_of(j),
                        "node.joint",
                        format!(
                            "only actuators drive joints, and '{name}' is a {}",
                            role.as_str()
                        ),
                        "remove joint, or make the node role = \"actuator\"",
                    ));
                }
                (_, None) => None,
            };
            by_name.insert(name.clone(), nodes.len());
            nodes.push(Node {
                name: name.clone(),
                role,
                cpu,
                joint,
                ports: [None; PORTS_PER_NODE],
            });
        }
        for (role, what) in [
            (Role::Controller, "controller"),
            (Role::Host, "host"),
            (Role::Adaptation, "adaptation node"),
        ] {
            let count = nodes.iter().filter(|n| n.role == role).count();
            if count > 1 {
                let second = file
                    .node
                    .iter()
                    .filter(|n| *n.role.get_ref() == role)
                    .nth(1)
                    .unwrap();
                return Err(src.error(
                    span_of(&second.role),
                    "node.role",
                    format!("a second {what}: a network has at most one"),
                    format!("make '{}' a router or remove it", second.name.get_ref()),
                ));
            }
        }
        if !nodes.iter().any(|n| n.role == Role::Controller) {
            return Err(src.error(
                None,
                "node",
                "no node has role = \"controller\"",
                "add a [[node]] with role = \"controller\" to run the control law",
            ));
        }

        let links = self.links(&file, &by_name, &mut nodes, default_mbps)?;
        let joints = file.joints.as_ref().map(|j| *j.get_ref());
        let protocol = self.protocol(&file.protocol)?;
        let topology = Topology {
            name: file.name.clone(),
            description: file.description.clone(),
            source: src.path.to_path_buf(),
            rate_hz,
            joints,
            nodes,
            links,
            protocol,
        };
        self.connected(&topology, &file)?;
        if let Some(j) = &file.joints {
            if !(1..=MAX_JOINTS).contains(j.get_ref()) {
                return Err(src.error(
                    span_of(j),
                    "joints",
                    format!("{} is out of range: allowed 1 to {MAX_JOINTS}", j.get_ref()),
                    "the robot's joint count; each joint has an actuator node",
                ));
            }
            let names: Vec<String> = (0..*j.get_ref()).map(|i| i.to_string()).collect();
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            check_actuators(&topology, &names, false)
                .map_err(|e| src.error(span_of(j), "joints", e.0, e.1))?;
        }
        Ok(topology)
    }

    fn endpoint(
        &self,
        key: &str,
        text: &Spanned<String>,
        by_name: &BTreeMap<String, NodeId>,
    ) -> Result<Endpoint, ConfigError> {
        let src = &self.src;
        let raw = text.get_ref();
        let (node, port) = raw.split_once(':').ok_or_else(|| {
            src.error(
                span_of(text),
                key,
                format!("'{raw}' is not node:port"),
                "write the node's name and a port 0-3, e.g. \"ctrl:0\"",
            )
        })?;
        let id = *by_name.get(node).ok_or_else(|| {
            let known: Vec<&str> = by_name.keys().map(String::as_str).collect();
            src.error(
                span_of(text),
                key,
                format!("unknown node '{node}'"),
                format!(
                    "declare it with [[node]] name = \"{node}\", or use one of: {}",
                    known.join(", ")
                ),
            )
        })?;
        let port: usize = port
            .parse()
            .ok()
            .filter(|p| *p < PORTS_PER_NODE)
            .ok_or_else(|| {
                src.error(
                    span_of(text),
                    key,
                    format!("port '{port}' of node '{node}' is not 0, 1, 2 or 3"),
                    "an INMOS T800 has four links, numbered 0 to 3",
                )
            })?;
        Ok(Endpoint { node: id, port })
    }

    fn links(
        &self,
        file: &TopologyFile,
        by_name: &BTreeMap<String, NodeId>,
        nodes: &mut [Node],
        default_mbps: f64,
    ) -> Result<Vec<Link>, ConfigError> {
        let src = &self.src;
        let mut links: Vec<Link> = Vec::with_capacity(file.link.len());
        let mut count = vec![0usize; nodes.len()];
        for l in &file.link {
            let a = self.endpoint("link.a", &l.a, by_name)?;
            let b = self.endpoint("link.b", &l.b, by_name)?;
            if a.node == b.node {
                return Err(src.error(
                    span_of(&l.b),
                    "link.b",
                    format!("links node '{}' to itself", nodes[a.node].name),
                    "a link joins two different transputers",
                ));
            }
            for (end, text) in [(a, &l.a), (b, &l.b)] {
                count[end.node] += 1;
                if count[end.node] > PORTS_PER_NODE {
                    return Err(src.error(span_of(text), "link", format!("node '{}' has more than {PORTS_PER_NODE} links", nodes[end.node].name), "an INMOS T800 has four links: move a connection through a router transputer"));
                }
                if let Some(other) = nodes[end.node].ports[end.port] {
                    let first = &file.link[other];
                    let line = span_of(&first.a).map_or(0, |s| src.position(s.start).0);
                    return Err(src.error(
                        span_of(text),
                        "link",
                        format!(
                            "port {} of node '{}' is already used by the link on line {line}",
                            end.port, nodes[end.node].name
                        ),
                        "each port carries one link: pick a free port 0-3",
                    ));
                }
                nodes[end.node].ports[end.port] = Some(links.len());
            }
            let mbps = match &l.mbps {
                Some(m) => src.within("link.mbps", m, &LINK_MBPS)?,
                None => default_mbps,
            };
            links.push(Link { a, b, mbps });
        }
        Ok(links)
    }

    fn protocol(&self, p: &ProtocolFile) -> Result<Protocol, ConfigError> {
        let src = &self.src;
        let channel = match (p.channel.get_ref(), &p.depth) {
            (ChannelName::Buffered, Some(d)) if (1..=MAX_DEPTH).contains(d.get_ref()) => {
                ChannelPolicy::Buffered {
                    depth: *d.get_ref(),
                }
            }
            (ChannelName::Buffered, Some(d)) => {
                return Err(src.error(
                    span_of(d),
                    "protocol.depth",
                    format!(
                        "{} is out of range: allowed 1 to {MAX_DEPTH} messages",
                        d.get_ref()
                    ),
                    "a buffer holds at least one message; the paper's links hold none (sync)",
                ));
            }
            (ChannelName::Buffered, None) => {
                return Err(src.error(
                    span_of(&p.channel),
                    "protocol.channel",
                    "channel = \"buffered\" needs a depth",
                    "add depth = <messages>, e.g. depth = 2",
                ));
            }
            (_, Some(d)) => {
                return Err(src.error(
                    span_of(d),
                    "protocol.depth",
                    "only buffered channels have a depth",
                    "remove depth, or use channel = \"buffered\"",
                ));
            }
            (ChannelName::Sync, None) => ChannelPolicy::Sync,
            (ChannelName::Latest, None) => ChannelPolicy::Latest,
        };
        Ok(Protocol {
            exchange: p.exchange,
            channel,
            checksum: p.checksum,
        })
    }

    /// Every node must be reachable from the controller.
    fn connected(&self, t: &Topology, file: &TopologyFile) -> Result<(), ConfigError> {
        let reached = crate::routes::distances(t, t.controller());
        if let Some(lost) = reached.iter().position(Option::is_none) {
            return Err(self.src.error(
                span_of(&file.node[lost].name),
                "link",
                format!(
                    "node '{}' is not connected to controller '{}'",
                    t.nodes[lost].name,
                    t.nodes[t.controller()].name
                ),
                "add a [[link]] that joins it to the network, or remove the node",
            ));
        }
        Ok(())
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
