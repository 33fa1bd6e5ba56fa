//! The network dimensions of a sweep: lists in `[sweep]` that override topology keys per
//! cell, and the network coordinates each cell is written up with.
//!
//! ```toml
//! [sweep]
//! rate_hz = [200.0, 800.0, 3200.0]                # the topology's rate_hz
//! link_mbps = [5.0, 10.0, 20.0]                   # every link of the topology
//! protocol.channel = ["sync", "buffered", "latest"]
//! protocol.depth = [1, 4]                         # crossed with buffered channels only
//! protocol.exchange = ["par", "seq"]
//! node.ctrl.cpu = ["t800-20", "t800-30", "modern"]
//!
//! [[sweep.variant]]
//! name = "fast links"
//! topology.link_mbps = 20.0                       # a variant may set topology keys too
//! ```

use std::collections::BTreeMap;

use serde::Deserialize;
use xpdcs_toml::{ConfigError, Source, Spanned, span_of};
use xpdcs_topology::{ChannelPolicy, Processor, Role, Topology};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum ChannelName {
    Sync,
    Buffered,
    Latest,
}

impl ChannelName {
    fn as_str(self) -> &'static str {
        match self {
            ChannelName::Sync => "sync",
            ChannelName::Buffered => "buffered",
            ChannelName::Latest => "latest",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum ExchangeName {
    Par,
    Seq,
}

impl ExchangeName {
    fn as_str(self) -> &'static str {
        match self {
            ExchangeName::Par => "par",
            ExchangeName::Seq => "seq",
        }
    }
}

/// `sweep.protocol`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ProtocolLists {
    channel: Option<Spanned<Vec<ChannelName>>>,
    depth: Option<Spanned<Vec<usize>>>,
    exchange: Option<Spanned<Vec<ExchangeName>>>,
}

/// `sweep.node.<name>`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct NodeLists {
    cpu: Spanned<Vec<String>>,
}

/// The network keys of `[sweep]`, as written.
#[derive(Debug, Default)]
pub(crate) struct NetworkLists {
    pub rate_hz: Option<Spanned<Vec<f64>>>,
    pub link_mbps: Option<Spanned<Vec<f64>>>,
    pub protocol: ProtocolLists,
    pub node: BTreeMap<String, NodeLists>,
}

/// What one cell changes in its topology file: the sweep's coordinates of the cell.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NetworkEdit {
    pub rate_hz: Option<f64>,
    pub link_mbps: Option<f64>,
    pub channel: Option<&'static str>,
    pub depth: Option<usize>,
    pub exchange: Option<&'static str>,
    /// (node name, processor name)
    pub cpus: Vec<(String, String)>,
}

/// The keys of a topology file the network dimensions set, for a variant that sets one too.
const SWEPT_KEYS: [&str; 2] = ["rate_hz", "link_mbps"];

fn list_error(src: &Source, span: Option<std::ops::Range<usize>>, key: &str) -> ConfigError {
    src.error(
        span,
        key,
        "is an empty list",
        "give one or more values, or remove the key to keep the topology's own",
    )
}

impl NetworkLists {
    /// Every value checked (with its line) and the product of the lists: one edit per
    /// network point, the rate varying slowest. A depth is crossed only with buffered
    /// channels: a sync or latest channel has none.
    /// The network points of the lists, refused before any is built when they are more
    /// than `limit` (the lists multiply: a few long ones make millions).
    pub(crate) fn edits(
        &self,
        src: &Source,
        limit: usize,
    ) -> Result<Vec<NetworkEdit>, ConfigError> {
        let numbers = |list: &Option<Spanned<Vec<f64>>>,
                       key: &str,
                       bound: xpdcs_toml::Bound|
         -> Result<Vec<Option<f64>>, ConfigError> {
            let Some(list) = list else {
                return Ok(vec![None]);
            };
            if list.get_ref().is_empty() {
                return Err(list_error(src, span_of(list), key));
            }
            if let Some(v) = list.get_ref().iter().find(|v| !bound.admits(**v)) {
                return Err(src.error(
                    span_of(list),
                    key,
                    format!(
                        "{} is out of range: {}",
                        xpdcs_toml::readable(*v),
                        bound.describe()
                    ),
                    bound.hint,
                ));
            }
            Ok(list.get_ref().iter().copied().map(Some).collect())
        };
        let rates = numbers(&self.rate_hz, "sweep.rate_hz", xpdcs_topology::RATE_HZ)?;
        let links = numbers(
            &self.link_mbps,
            "sweep.link_mbps",
            xpdcs_topology::LINK_MBPS,
        )?;
        fn listed<T: Copy>(
            src: &Source,
            list: &Option<Spanned<Vec<T>>>,
            key: &str,
        ) -> Result<Vec<Option<T>>, ConfigError> {
            match list {
                None => Ok(vec![None]),
                Some(l) if l.get_ref().is_empty() => Err(list_error(src, span_of(l), key)),
                Some(l) => Ok(l.get_ref().iter().copied().map(Some).collect()),
            }
        }
        let channels = listed(src, &self.protocol.channel, "sweep.protocol.channel")?;
        let exchanges = listed(src, &self.protocol.exchange, "sweep.protocol.exchange")?;
        let depths = listed(src, &self.protocol.depth, "sweep.protocol.depth")?;
        let max_depth = xpdcs_topology::MAX_DEPTH;
        if let (Some(list), Some(d)) = (
            &self.protocol.depth,
            depths
                .iter()
                .flatten()
                .find(|d| !(1..=max_depth).contains(*d)),
        ) {
            return Err(src.error(
                span_of(list),
                "sweep.protocol.depth",
                format!("{d} is out of range: allowed 1 to {max_depth} messages"),
                "a buffer holds at least one message; the paper's links hold none (sync)",
            ));
        }
        if self.protocol.depth.is_some()
            && self.protocol.channel.is_some()
            && !channels.contains(&Some(ChannelName::Buffered))
        {
            return Err(src.error(
                self.protocol.depth.as_ref().and_then(span_of),
                "sweep.protocol.depth",
                "varies the depth of buffered channels, and protocol.channel lists none",
                "add \"buffered\" to sweep.protocol.channel, or remove sweep.protocol.depth",
            ));
        }
        for (node, lists) in &self.node {
            let key = format!("sweep.node.{node}.cpu");
            let cpus = lists.cpu.get_ref();
            if cpus.is_empty() {
                return Err(list_error(src, span_of(&lists.cpu), &key));
            }
            if let Some(bad) = cpus.iter().find(|c| Processor::named(c).is_none()) {
                return Err(src.error(
                    span_of(&lists.cpu),
                    &key,
                    format!("unknown processor '{bad}'"),
                    format!("use some of: {}", Processor::NAMES.join(", ")),
                ));
            }
        }
        let depths_of = |channel: &Option<ChannelName>| match channel {
            Some(ChannelName::Sync | ChannelName::Latest) => 1,
            _ => depths.len(),
        };
        let points = [
            rates.len(),
            links.len(),
            channels.iter().map(depths_of).sum(),
            exchanges.len(),
        ]
        .into_iter()
        .chain(self.node.values().map(|l| l.cpu.get_ref().len()))
        .try_fold(1usize, |product, n| product.checked_mul(n))
        .unwrap_or(usize::MAX);
        if points > limit {
            let points = if points == usize::MAX {
                "more than 2^64".to_string()
            } else {
                points.to_string()
            };
            return Err(src.error(
                None,
                "sweep",
                format!(
                    "rate_hz x link_mbps x protocol x node cpus = {points} network points, more than the {limit} cells a sweep may have"
                ),
                "split the grid into several sweeps, or shorten its lists",
            ));
        }
        // Each swept node's processors, as a product of their own.
        let mut cpu_choices: Vec<Vec<(String, String)>> = vec![Vec::new()];
        for (node, lists) in &self.node {
            let cpus = lists.cpu.get_ref();
            cpu_choices = cpu_choices
                .iter()
                .flat_map(|chosen| {
                    cpus.iter().map(move |cpu| {
                        let mut next = chosen.clone();
                        next.push((node.clone(), cpu.clone()));
                        next
                    })
                })
                .collect();
        }
        let mut edits = Vec::new();
        for &rate_hz in &rates {
            for &link_mbps in &links {
                for &channel in &channels {
                    // Depths only where the channel is (or may be, when the file's) buffered.
                    let cell_depths: &[Option<usize>] = match channel {
                        Some(ChannelName::Sync | ChannelName::Latest) => &[None],
                        _ => &depths,
                    };
                    for &depth in cell_depths {
                        for &exchange in &exchanges {
                            for cpus in &cpu_choices {
                                edits.push(NetworkEdit {
                                    rate_hz,
                                    link_mbps,
                                    channel: channel.map(ChannelName::as_str),
                                    depth,
                                    exchange: exchange.map(ExchangeName::as_str),
                                    cpus: cpus.clone(),
                                });
                            }
                        }
                    }
                }
            }
        }
        Ok(edits)
    }

    /// Whether the lists set `key` of a topology file (a variant may not set it too).
    pub(crate) fn sets(&self, key: &str) -> bool {
        match key {
            "rate_hz" => self.rate_hz.is_some(),
            "link_mbps" => self.link_mbps.is_some(),
            "protocol.channel" => self.protocol.channel.is_some(),
            "protocol.depth" => self.protocol.depth.is_some(),
            "protocol.exchange" => self.protocol.exchange.is_some(),
            _ => false,
        }
    }

    /// The first key of a variant's `topology` table that the lists also set.
    pub(crate) fn conflict(&self, variant_topology: &toml::Table) -> Option<String> {
        let protocol = variant_topology
            .get("protocol")
            .and_then(toml::Value::as_table);
        SWEPT_KEYS
            .iter()
            .map(|k| k.to_string())
            .filter(|k| variant_topology.contains_key(k))
            .chain(
                protocol
                    .into_iter()
                    .flat_map(|p| p.keys().map(|k| format!("protocol.{k}"))),
            )
            .find(|k| self.sets(k))
    }

    /// The nodes whose processor the sweep varies.
    pub(crate) fn swept_nodes(&self) -> impl Iterator<Item = &str> {
        self.node.keys().map(String::as_str)
    }
}

impl NetworkEdit {
    /// Apply the edit to a topology file's table.
    pub(crate) fn apply(&self, table: &mut toml::Table) {
        if let Some(r) = self.rate_hz {
            table.insert("rate_hz".into(), r.into());
        }
        if let Some(m) = self.link_mbps {
            // The sweep's link rate is every link's: a link's own mbps would escape it.
            table.insert("link_mbps".into(), m.into());
            if let Some(toml::Value::Array(links)) = table.get_mut("link") {
                for link in links.iter_mut().filter_map(toml::Value::as_table_mut) {
                    link.remove("mbps");
                }
            }
        }
        if self.channel.is_some() || self.depth.is_some() || self.exchange.is_some() {
            let protocol = table
                .entry("protocol")
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            if let Some(p) = protocol.as_table_mut() {
                if let Some(c) = self.channel {
                    p.insert("channel".into(), c.into());
                    if c != "buffered" {
                        p.remove("depth");
                    }
                }
                if let Some(d) = self.depth {
                    p.insert("depth".into(), (d as i64).into());
                }
                if let Some(e) = self.exchange {
                    p.insert("exchange".into(), e.into());
                }
            }
        }
        if let Some(toml::Value::Array(nodes)) = table.get_mut("node") {
            for node in nodes.iter_mut().filter_map(toml::Value::as_table_mut) {
                let name = node.get("name").and_then(toml::Value::as_str);
                if let Some((_, cpu)) = self.cpus.iter().find(|(n, _)| Some(n.as_str()) == name) {
                    node.insert("cpu".into(), cpu.clone().into());
                }
            }
        }
    }

    /// The edit in a cell's label: "400Hz 5Mbps buffered-4 seq ctrl=modern".
    pub fn label(&self) -> String {
        let mut parts = Vec::new();
        if let Some(r) = self.rate_hz {
            parts.push(format!("{r}Hz"));
        }
        if let Some(m) = self.link_mbps {
            parts.push(format!("{m}Mbps"));
        }
        match (self.channel, self.depth) {
            (Some(c), Some(d)) => parts.push(format!("{c}-{d}")),
            (Some(c), None) => parts.push(c.to_string()),
            (None, Some(d)) => parts.push(format!("depth-{d}")),
            (None, None) => {}
        }
        if let Some(e) = self.exchange {
            parts.push(e.to_string());
        }
        for (node, cpu) in &self.cpus {
            parts.push(format!("{node}={cpu}"));
        }
        parts.join(" ")
    }
}

/// Where a cell sits in network space, read from its validated topology.
#[derive(Debug, Clone, PartialEq)]
pub struct Coordinates {
    pub rate_hz: f64,
    /// The slowest link's rate, Mbit/s.
    pub link_mbps: f64,
    pub channel: &'static str,
    pub depth: Option<usize>,
    pub exchange: &'static str,
    /// The processor of the controller.
    pub controller_cpu: &'static str,
    /// The processor of each node the sweep varies, by name, in the sweep's order.
    pub swept_cpus: Vec<(String, &'static str)>,
}

impl Coordinates {
    pub(crate) fn of(topology: &Topology, swept: &[&str]) -> Coordinates {
        let (channel, depth) = match topology.protocol.channel {
            ChannelPolicy::Buffered { depth } => ("buffered", Some(depth)),
            other => (other.as_str(), None),
        };
        let cpu_of = |name: &str| {
            topology
                .node_id(name)
                .map_or("", |n| topology.nodes[n].cpu.name)
        };
        let controller = topology
            .with_role(Role::Controller)
            .next()
            .map_or("", |n| topology.nodes[n].cpu.name);
        Coordinates {
            rate_hz: topology.rate_hz,
            link_mbps: topology
                .links
                .iter()
                .map(|l| l.mbps)
                .fold(f64::INFINITY, f64::min),
            channel,
            depth,
            exchange: topology.protocol.exchange.as_str(),
            controller_cpu: controller,
            swept_cpus: swept.iter().map(|n| (n.to_string(), cpu_of(n))).collect(),
        }
    }

    /// The channel policy in words: "sync", "buffered-4", "latest".
    pub fn channel_label(&self) -> String {
        match self.depth {
            Some(d) => format!("{}-{d}", self.channel),
            None => self.channel.to_string(),
        }
    }
}
