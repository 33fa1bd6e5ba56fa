//! What every logical process knows before the run, like the program loaded into a
//! transputer: the network, every channel's route and message size, the link directions
//! that carry traffic, the static model's prediction, and the lookahead between processes.

use xpdcs_topology::time::{NEVER, Ns, seconds};
use xpdcs_topology::{
    BoundTopology, Channel, ChannelPolicy, Clock, CycleTiming, Exchange, Hop, NodeId, Role,
    Workload,
};

use crate::error::RunError;

/// Values one packet between actors carries; longer messages travel as several parts.
pub const MAX_VALUES: usize = 24;

/// Hops a message records (the log's limit; longer routes are refused up front).
pub const MAX_HOPS: usize = xpdcs_log::MAX_HOPS;

/// A logical process: the plant, or one transputer.
pub type Lp = usize;

/// The plant's logical process; transputer `n` is LP `n + 1`.
pub const PLANT: Lp = 0;

/// The LP of transputer `node`.
pub fn lp_of(node: NodeId) -> Lp {
    node + 1
}

/// One logical channel.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelPlan {
    pub channel: Channel,
    pub from: NodeId,
    pub to: NodeId,
    pub hops: Vec<Hop>,
    /// The link direction of each hop (an index into [`Plan::dirs`]).
    pub dirs: Vec<usize>,
    pub values: usize,
    pub bytes: usize,
    /// Packets one message takes on the wire between actors.
    pub parts: usize,
    /// The transfer time of one message on each hop, ns.
    pub transfer_ns: Vec<Ns>,
    /// The process that outputs it at `from`, and the one that inputs it at `to`.
    pub producer: Process,
    pub consumer: Process,
    /// It carries a message every cycle (an e-stop does not): records are sized for it.
    pub periodic: bool,
}

/// A link direction that carries traffic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirPlan {
    pub from: NodeId,
    pub to: NodeId,
    pub link: usize,
    /// One acknowledge on this link: how long a credit takes back to `from`.
    pub ack_ns: Ns,
}

/// The wiring and timing of one run. Shared by every actor; immutable: made whole by
/// [`Plan::new`], read through its accessors outside this crate.
#[derive(Debug, Clone)]
pub struct Plan {
    pub(crate) topology: BoundTopology,
    pub(crate) clock: Clock,
    pub(crate) workload: Workload,
    pub(crate) channels: Vec<ChannelPlan>,
    pub(crate) dirs: Vec<DirPlan>,
    /// Samples in the run (t_0 .. t_{cycles-1}); nothing happens at or after `end_ns`.
    pub cycles: u64,
    pub end_ns: Ns,
    /// The static model of one cycle (`xpdcs check`): the prediction the run is compared to.
    pub predicted: CycleTiming,
    /// `lookahead[a][b]`: the least virtual time between an event at LP `a` and its earliest
    /// effect at LP `b`, over any chain of messages (a cycle through `a` for a == b).
    pub lookahead: Vec<Vec<Ns>>,
    /// The run is logged: destinations report every message, the controller its estimates.
    pub logging: bool,
    /// The experiment's faults, their targets resolved (`crate::faults`).
    pub faults: Vec<crate::faults::Fault>,
    /// The actuators' monitor and the controller's policy (`crate::safety`).
    pub safety: crate::safety::Safety,
}

/// The most memory a run may keep for its records (trajectory, commands, delays and
/// latencies, for the summary and the fingerprint), all reserved before it starts.
pub const MAX_RECORD_BYTES: u64 = 4 << 30;

/// How far, relative to the count, `duration x rate` may sit from a whole number of periods
/// and still count as one: far above a decimal spelling's rounding, far below any fraction a
/// user would mean (1e-9 of 1e12 cycles is 1000 cycles, beyond the longest run).
const WHOLE_PERIODS_TOLERANCE: f64 = 1e-9;

/// Bytes a run keeps per cycle: per joint its position, command and apply delay; per
/// channel its emulated and host latency and one host time per hop; the release jitter.
pub fn record_bytes_per_cycle(joints: usize, hops_per_channel: impl Iterator<Item = usize>) -> u64 {
    let per_channel: usize = hops_per_channel.map(|hops| 16 + 8 * hops).sum();
    (24 * joints + 8 + per_channel) as u64
}

/// What a plan is made from besides the network.
#[derive(Debug, Clone)]
pub struct PlanSpec<'a> {
    /// What the controller computes each cycle (`crate::workload`).
    pub workload: Workload,
    /// The run's length, simulated s: a whole number of periods.
    pub duration_s: f64,
    /// The experiment's `[safety]`; its `estop` gives the actuators their e-stop channels.
    pub safety: &'a crate::safety::Safety,
    /// The experiment's `[[fault]]`s, their targets still names of the network and robot.
    pub faults: &'a [crate::faults::FaultSpec],
    /// The robot, whose joints a fault may name.
    pub robot: &'a xpdcs_dynamics::Robot,
    /// The experiment file, which locates a fault's target that names nothing.
    pub source: xpdcs_toml::Source<'a>,
    /// The run is logged.
    pub logging: bool,
}

impl Plan {
    /// The plan of a run on `topology`, in one step: routes and message sizes, the static
    /// model, the lookahead, the faults' targets resolved. Fails, before any actor exists,
    /// on what a run cannot carry: a route too long for a message's hop record, a duration
    /// that is not a whole number of periods, a run too long to keep, a fault that names
    /// nothing.
    pub fn new(topology: BoundTopology, spec: PlanSpec) -> Result<Plan, RunError> {
        let (workload, duration_s) = (&spec.workload, spec.duration_s);
        let estop = spec.safety.estop;
        let t = &topology.topology;
        let clock = t.clock();
        let mut routes = topology.routes();
        if estop {
            routes.extend(topology.estop_routes());
        }
        // Every link direction that carries traffic, ordered by its ends.
        let mut dirs: Vec<DirPlan> = routes
            .iter()
            .flat_map(|r| &r.hops)
            .map(|h| DirPlan {
                from: h.from,
                to: h.to,
                link: h.link,
                ack_ns: t.links[h.link].ack_ns(),
            })
            .collect();
        dirs.sort_by_key(|d| (d.from, d.to, d.link));
        dirs.dedup();
        let mut channels = Vec::new();
        for route in &routes {
            if route.hops.len() > MAX_HOPS {
                let escape = if matches!(route.channel, Channel::EStop { .. }) {
                    ", or turn the e-stop off ([safety] estop = false)"
                } else {
                    ""
                };
                return Err(RunError::input(format!(
                    "{}: channel {} crosses {} links; a message records at most {} hops: shorten the route (add a link){escape}",
                    t.source.display(),
                    route.channel.label(),
                    route.hops.len(),
                    MAX_HOPS
                )));
            }
            let values = workload.message_values(route.channel);
            let bytes = workload.message_bytes(route.channel, t.protocol.checksum);
            let hop_dirs: Vec<usize> = route
                .hops
                .iter()
                .map(|h| {
                    dirs.iter()
                        .position(|d| d.link == h.link && d.from == h.from)
                        .expect("every hop's direction is listed")
                })
                .collect();
            let transfer_ns = route
                .hops
                .iter()
                .map(|h| t.links[h.link].transfer_ns(bytes))
                .collect();
            channels.push(ChannelPlan {
                channel: route.channel,
                from: route.from,
                to: route.to,
                hops: route.hops.clone(),
                dirs: hop_dirs,
                values,
                bytes,
                parts: values.div_ceil(MAX_VALUES).max(1),
                transfer_ns,
                producer: Process::producer(route.channel),
                consumer: Process::consumer(route.channel),
                periodic: !matches!(route.channel, Channel::EStop { .. }),
            });
        }
        let periods = duration_s * t.rate_hz;
        let cycles = periods.round();
        if cycles.is_nan() || cycles < 1.0 {
            return Err(RunError::input(format!(
                "a run of {duration_s} s at {} Hz has no sample: make the duration at least one period ({} s)",
                t.rate_hz,
                1.0 / t.rate_hz
            )));
        }
        // A run is a whole number of cycles. Rounding a fraction away would run a different
        // length than asked, silently; decimal spellings of whole counts (0.1 s x 800 Hz is
        // 80.00000000000001) are within the tolerance.
        if (periods - cycles).abs() > WHOLE_PERIODS_TOLERANCE * cycles {
            let period = xpdcs_toml::readable(1.0 / t.rate_hz);
            let length = |n: f64| {
                let unit = if n == 1.0 { "cycle" } else { "cycles" };
                format!("{} s ({n:.0} {unit})", xpdcs_toml::readable(n / t.rate_hz))
            };
            let fix = match periods.floor() {
                shorter if shorter >= 1.0 => {
                    format!("{} or {}", length(shorter), length(periods.ceil()))
                }
                _ => length(periods.ceil()),
            };
            return Err(RunError::input(format!(
                "a run of {duration_s} s at {} Hz is {} periods, not a whole number: a run is a whole number of {period} s periods; make the duration {fix}",
                t.rate_hz,
                xpdcs_toml::readable(periods),
            )));
        }
        let per_cycle = record_bytes_per_cycle(
            topology.actuators.len(),
            channels.iter().filter(|c| c.periodic).map(|c| c.hops.len()),
        );
        let bytes = cycles * per_cycle as f64;
        if bytes > MAX_RECORD_BYTES as f64 {
            let longest = (MAX_RECORD_BYTES / per_cycle) as f64 / t.rate_hz;
            return Err(RunError::input(format!(
                "a run of {duration_s} s at {} Hz is {cycles:.0} cycles x {per_cycle} bytes of records ({} joints, {} channels) = {:.1} GiB, more than the {} GiB a run may hold: shorten the duration to at most {} s",
                t.rate_hz,
                topology.actuators.len(),
                channels.len(),
                bytes / (1u64 << 30) as f64,
                MAX_RECORD_BYTES >> 30,
                xpdcs_toml::readable(longest.floor().max(longest.min(1.0)))
            )));
        }
        let cycles = cycles as u64;
        let predicted = topology.cycle_timing(workload);
        let mut plan = Plan {
            clock,
            workload: *workload,
            end_ns: clock.tick_ns(cycles),
            channels,
            dirs,
            cycles,
            predicted,
            lookahead: Vec::new(),
            logging: spec.logging,
            faults: Vec::new(),
            safety: spec.safety.clone(),
            topology,
        };
        plan.lookahead = plan.lookahead_matrix();
        let targets = plan.fault_targets();
        let faults = crate::faults::resolve(spec.faults, &targets, spec.robot, &spec.source)?;
        plan.faults = faults;
        Ok(plan)
    }

    /// Least lookahead of every direct interaction, closed over chains (Floyd-Warshall).
    fn lookahead_matrix(&self) -> Vec<Vec<Ns>> {
        let n = self.lps();
        let mut d = vec![vec![NEVER; n]; n];
        let mut edge = |a: Lp, b: Lp, ns: Ns| d[a][b] = d[a][b].min(ns);
        for (i, dir) in self.dirs.iter().enumerate() {
            let data = self
                .channels
                .iter()
                .flat_map(|c| c.dirs.iter().zip(&c.transfer_ns))
                .filter(|(d, _)| **d == i)
                .map(|(_, ns)| *ns)
                .min()
                .unwrap_or(NEVER);
            // Data from the sender; credits back from the receiver.
            edge(lp_of(dir.from), lp_of(dir.to), data);
            edge(lp_of(dir.to), lp_of(dir.from), dir.ack_ns);
        }
        for &act in &self.topology.actuators {
            let cpu = self.topology.topology.nodes[act].cpu;
            edge(PLANT, lp_of(act), cpu.sample_ns());
            edge(lp_of(act), PLANT, cpu.apply_ns());
        }
        for k in 0..n {
            for i in 0..n {
                for j in 0..n {
                    let via = d[i][k].saturating_add(d[k][j]);
                    if via < d[i][j] {
                        d[i][j] = via;
                    }
                }
            }
        }
        d
    }

    /// Every logical channel: its route, message size and processes.
    pub fn channels(&self) -> &[ChannelPlan] {
        &self.channels
    }

    /// The static model of one cycle (`xpdcs check`'s prediction).
    pub fn predicted(&self) -> &CycleTiming {
        &self.predicted
    }

    /// Logical processes: the plant and every transputer.
    pub fn lps(&self) -> usize {
        self.topology.topology.nodes.len() + 1
    }

    pub fn dof(&self) -> usize {
        self.topology.actuators.len()
    }

    pub fn policy(&self) -> ChannelPolicy {
        self.topology.topology.protocol.channel
    }

    pub fn exchange(&self) -> Exchange {
        self.topology.topology.protocol.exchange
    }

    pub fn period(&self) -> f64 {
        1.0 / self.clock.rate_hz
    }

    pub fn channel_index(&self, c: Channel) -> Option<usize> {
        self.channels.iter().position(|x| x.channel == c)
    }

    pub fn node_name(&self, node: NodeId) -> &str {
        &self.topology.topology.nodes[node].name
    }

    /// What the experiment's faults may name: this plan's link directions and transputers.
    fn fault_targets(&self) -> crate::faults::Targets<'_> {
        crate::faults::Targets {
            topology_file: &self.topology.topology.source,
            links: (0..self.dirs.len()).map(|d| self.dir_label(d)).collect(),
            nodes: (0..self.topology.topology.nodes.len())
                .map(|n| self.node_name(n))
                .collect(),
        }
    }

    /// "from->to" by node names.
    pub fn dir_label(&self, dir: usize) -> String {
        let d = &self.dirs[dir];
        format!("{}->{}", self.node_name(d.from), self.node_name(d.to))
    }

    /// The actuator node of each joint.
    pub fn actuator(&self, joint: usize) -> NodeId {
        self.topology.actuators[joint]
    }

    pub fn joint_of(&self, node: NodeId) -> Option<usize> {
        self.topology.actuators.iter().position(|&a| a == node)
    }

    pub fn role(&self, node: NodeId) -> Role {
        self.topology.topology.nodes[node].role
    }

    /// The network has an adaptation node: the controller's ANLCT runs split.
    pub fn split(&self) -> bool {
        self.topology.topology.adaptation().is_some()
    }

    pub fn neighbours(&self, node: NodeId) -> Vec<NodeId> {
        let mut n: Vec<NodeId> = self
            .topology
            .topology
            .neighbours(node)
            .map(|(_, n)| n)
            .collect();
        n.sort_unstable();
        n.dedup();
        n
    }

    /// The predicted latency of channel `c`, s.
    /// The static model's latency of channel `c`; 0 for an e-stop, which no cycle carries.
    pub fn predicted_latency(&self, c: usize) -> f64 {
        self.predicted
            .messages
            .get(c)
            .map_or(0.0, |m| seconds(m.latency_ns()))
    }

    // Service names: one publish-subscribe service per link (both directions' traffic
    // from `from` to `to`: data, and credits for the other direction), per plant wire, and
    // per transputer for the engine's grants and the transputer's reports.

    pub fn actor_name(&self, lp: Lp) -> String {
        if lp == PLANT {
            "plant".into()
        } else {
            format!("node/{}", self.node_name(lp - 1))
        }
    }

    pub fn link_service(&self, from: NodeId, to: NodeId) -> String {
        format!("link/{}/{}", self.node_name(from), self.node_name(to))
    }

    pub fn sense_service(joint: usize) -> String {
        format!("wire/sense/{joint}")
    }

    pub fn drive_service(joint: usize) -> String {
        format!("wire/drive/{joint}")
    }

    /// Engine to transputer: grants and the stop.
    pub fn grant_service(&self, node: NodeId) -> String {
        format!("ctl/{}", self.node_name(node))
    }

    /// Transputer to engine: reports, log records, statistics.
    pub fn report_service(&self, node: NodeId) -> String {
        format!("up/{}", self.node_name(node))
    }
}

/// The processes of a transputer (ARCHITECTURE.md has their occam).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Process {
    Control,
    Sampler,
    Driver,
    Stream,
    Collect,
    Adapt,
    /// An actuator's safety monitor: it sends and listens for e-stops.
    Monitor,
    /// The forwarding process of the link direction into its node (a [`Plan::dirs`] index).
    Forward(usize),
}

impl Process {
    /// Who outputs a channel's messages.
    pub fn producer(c: Channel) -> Process {
        match c {
            Channel::State(_) => Process::Sampler,
            Channel::Torque(_) | Channel::HostLog | Channel::ToAdaptation => Process::Control,
            Channel::HostReference => Process::Stream,
            Channel::Estimates => Process::Adapt,
            Channel::EStop { .. } => Process::Monitor,
        }
    }

    /// Who inputs them.
    pub fn consumer(c: Channel) -> Process {
        match c {
            Channel::State(_) | Channel::HostReference | Channel::Estimates => Process::Control,
            Channel::Torque(_) => Process::Driver,
            Channel::HostLog => Process::Collect,
            Channel::ToAdaptation => Process::Adapt,
            Channel::EStop { .. } => Process::Monitor,
        }
    }

    pub(crate) fn code(self) -> u32 {
        match self {
            Process::Control => 0,
            Process::Sampler => 1,
            Process::Driver => 2,
            Process::Stream => 3,
            Process::Collect => 4,
            Process::Adapt => 5,
            Process::Monitor => 6,
            Process::Forward(d) => 1000 + d as u32,
        }
    }

    pub(crate) fn from_code(code: u32, plan: &Plan) -> Option<Process> {
        Some(match code {
            0 => Process::Control,
            1 => Process::Sampler,
            2 => Process::Driver,
            3 => Process::Stream,
            4 => Process::Collect,
            5 => Process::Adapt,
            6 => Process::Monitor,
            c if c >= 1000 && ((c - 1000) as usize) < plan.dirs.len() => {
                Process::Forward((c - 1000) as usize)
            }
            _ => return None,
        })
    }

    /// "control", "forward(act0->act1)", ...
    pub fn label(self, plan: &Plan) -> String {
        match self {
            Process::Control => "control".into(),
            Process::Sampler => "sampler".into(),
            Process::Driver => "driver".into(),
            Process::Stream => "stream".into(),
            Process::Collect => "collect".into(),
            Process::Adapt => "adapt".into(),
            Process::Monitor => "monitor".into(),
            Process::Forward(d) => format!("forward({})", plan.dir_label(d)),
        }
    }
}
