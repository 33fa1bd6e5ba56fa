//! What every actor knows before the run, like the program loaded into a transputer: the
//! network, the route of every channel, and the modeled timeline of a cycle.

use xpdcs_topology::{BoundTopology, Channel, CycleTiming, NodeId, Route, Workload};

/// The wiring and timing of one run. Cloned into every actor; immutable.
#[derive(Debug, Clone)]
pub struct Plan {
    pub topology: BoundTopology,
    pub channels: Vec<(Channel, NodeId, NodeId)>,
    pub routes: Vec<Route>,
    pub timing: CycleTiming,
    pub period_ns: u64,
    /// Per channel: modeled (sent, arrived) offsets from t_k, ns.
    modeled_ns: Vec<(u64, u64)>,
    /// Per channel, per hop: (from, to, modeled latency ns), from the previous hop's arrival
    /// (or the send) to this hop's, so a channel's hops sum to its latency.
    modeled_hops_ns: Vec<Vec<(NodeId, NodeId, u64)>>,
    /// Per channel: packets of one message (ANLCT's estimates may need several).
    parts: Vec<usize>,
    /// Per joint: when its command is applied, ns from t_k.
    pub apply_ns: Vec<u64>,
    /// next_hop[node][channel]
    next: Vec<Vec<Option<NodeId>>>,
    pub cycles: u64,
    /// The run is logged: the controller reports its estimates and latencies to the plant,
    /// which waits for them before closing a cycle.
    pub logging: bool,
}

fn ns(seconds: f64) -> u64 {
    (seconds * 1e9).round().max(0.0) as u64
}

impl Plan {
    pub const PLANT: &'static str = "plant";

    pub fn new(topology: BoundTopology, workload: &Workload, duration_s: f64) -> Plan {
        let channels = topology.channels();
        let routes = topology.routes();
        let timing = topology.cycle_timing(workload);
        let period_ns = ns(topology.topology.period());
        let modeled_ns = channels
            .iter()
            .map(|(c, _, _)| {
                let m = timing.message(*c).expect("every channel is timed");
                (ns(m.sent), ns(m.arrived))
            })
            .collect();
        let modeled_hops_ns = channels
            .iter()
            .map(|(c, _, _)| {
                let m = timing.message(*c).expect("every channel is timed");
                let mut previous = m.sent;
                m.hops
                    .iter()
                    .map(|h| {
                        let latency = ns(h.end) - ns(previous);
                        previous = h.end;
                        (h.hop.from, h.hop.to, latency)
                    })
                    .collect()
            })
            .collect();
        let parts = channels
            .iter()
            .map(|(c, _, _)| match c {
                Channel::Estimates => workload
                    .estimate_values
                    .div_ceil(crate::messages::MAX_VALUES)
                    .max(1),
                _ => 1,
            })
            .collect();
        let nodes = topology.topology.nodes.len();
        let mut next = vec![vec![None; channels.len()]; nodes];
        for (i, route) in routes.iter().enumerate() {
            for hop in &route.hops {
                next[hop.from][i] = Some(hop.to);
            }
        }
        let apply_ns = timing.apply.iter().map(|a| ns(*a)).collect();
        let cycles = (duration_s * topology.topology.rate_hz).round() as u64;
        Plan {
            logging: false,
            topology,
            channels,
            routes,
            timing,
            period_ns,
            modeled_ns,
            modeled_hops_ns,
            parts,
            apply_ns,
            next,
            cycles,
        }
    }

    pub fn with_logging(mut self, logging: bool) -> Self {
        self.logging = logging;
        self
    }

    /// Packets of the controller's report per cycle: the estimate chunks.
    pub fn control_packets(&self, estimates: usize) -> usize {
        estimates.div_ceil(crate::messages::MAX_VALUES)
    }

    pub fn control_service() -> String {
        "control".into()
    }

    /// A logged run's wire from a transputer to the plant: its receipts (and the
    /// controller's estimates).
    pub fn report_service(&self, node: NodeId) -> String {
        format!("wire/report/{}", self.topology.topology.nodes[node].name)
    }

    /// Whether some channel ends at `node` (it sends receipts when the run is logged).
    pub fn is_destination(&self, node: NodeId) -> bool {
        self.channels.iter().any(|(_, _, to)| *to == node)
    }

    /// Packets of one message on `channel`.
    pub fn parts(&self, channel: usize) -> usize {
        self.parts[channel]
    }

    /// The node a packet of `channel` arriving at `node` came from.
    pub fn previous_hop(&self, node: NodeId, channel: usize) -> Option<NodeId> {
        self.routes[channel]
            .hops
            .iter()
            .find(|h| h.to == node)
            .map(|h| h.from)
    }

    /// Modeled per-hop latencies of `channel`: (from, to, ns).
    pub fn modeled_hops(&self, channel: usize) -> &[(NodeId, NodeId, u64)] {
        &self.modeled_hops_ns[channel]
    }

    /// Every link direction that carries traffic, with the modeled latency of each packet
    /// that crosses it in one cycle (ns), ordered by (from, to).
    pub fn link_traffic(&self) -> Vec<((NodeId, NodeId), Vec<u64>)> {
        let mut links: std::collections::BTreeMap<(NodeId, NodeId), Vec<u64>> =
            std::collections::BTreeMap::new();
        for (c, hops) in self.modeled_hops_ns.iter().enumerate() {
            for &(from, to, latency) in hops {
                let crossings = links.entry((from, to)).or_default();
                crossings.extend(std::iter::repeat_n(latency, self.parts[c]));
            }
        }
        links.into_iter().collect()
    }

    /// Packets that arrive at `node` over links in one cycle.
    pub fn arrivals_per_cycle(&self, node: NodeId) -> usize {
        self.link_traffic()
            .iter()
            .filter(|((_, to), _)| *to == node)
            .map(|(_, crossings)| crossings.len())
            .sum()
    }

    /// "from->to" by node names.
    pub fn link_label(&self, from: NodeId, to: NodeId) -> String {
        let t = &self.topology.topology;
        format!("{}->{}", t.nodes[from].name, t.nodes[to].name)
    }

    pub fn dof(&self) -> usize {
        self.topology.actuators.len()
    }

    pub fn period(&self) -> f64 {
        self.period_ns as f64 * 1e-9
    }

    pub fn channel_index(&self, c: Channel) -> usize {
        self.channels
            .iter()
            .position(|(x, _, _)| *x == c)
            .expect("the plan has every channel")
    }

    pub fn destination(&self, channel: usize) -> NodeId {
        self.channels[channel].2
    }

    pub fn next_hop(&self, node: NodeId, channel: usize) -> Option<NodeId> {
        self.next[node][channel]
    }

    pub fn modeled(&self, channel: usize) -> (u64, u64) {
        self.modeled_ns[channel]
    }

    pub fn neighbours(&self, node: NodeId) -> Vec<NodeId> {
        self.topology
            .topology
            .neighbours(node)
            .map(|(_, n)| n)
            .collect()
    }

    pub fn actor_name(&self, node: NodeId) -> String {
        format!("node/{}", self.topology.topology.nodes[node].name)
    }

    /// The service of the link direction from `from` to `to`.
    pub fn link_service(&self, from: NodeId, to: NodeId) -> String {
        let t = &self.topology.topology;
        format!("link/{}/{}", t.nodes[from].name, t.nodes[to].name)
    }

    pub fn sense_service(joint: usize) -> String {
        format!("wire/sense{joint}")
    }

    pub fn drive_service(joint: usize) -> String {
        format!("wire/drive{joint}")
    }

    pub fn ready_service(&self, node: NodeId) -> String {
        format!("wire/ready/{}", self.topology.topology.nodes[node].name)
    }

    pub fn tick_service() -> String {
        "wire/tick".into()
    }
}
