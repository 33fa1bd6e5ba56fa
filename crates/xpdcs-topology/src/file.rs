//! The topology file (TOML), as written, and its validation into a [`Topology`].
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
use std::path::Path;

use serde::Deserialize;
use xpdcs_toml::{ConfigError, Source, Spanned, span_of, unspanned};

use crate::model::{
    ChannelPolicy, Endpoint, Exchange, JointRef, LINK_MBPS, Link, MAX_DEPTH, MAX_JOINTS,
    MAX_NAME_LEN, MAX_NODES, Node, NodeId, PORTS_PER_NODE, Protocol, RATE_HZ, Role, Topology,
    check_actuators,
};
use crate::processor::Processor;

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
        let reached = t.distances(t.controller());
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
