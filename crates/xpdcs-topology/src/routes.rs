//! Logical channels and their routes through the network.
//!
//! A route is a shortest path in hops, found by breadth-first search that visits a node's
//! neighbours in port order: of several shortest paths the one leaving by the lowest ports
//! wins, so routes never depend on anything but the file.

use std::collections::VecDeque;

use crate::model::{BoundTopology, LinkId, NodeId, Topology};

/// A logical channel of one control cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Channel {
    /// Joint j's position and velocity, actuator to controller.
    State(usize),
    /// Joint j's torque command, controller to actuator.
    Torque(usize),
    /// The reference of this cycle, host to controller.
    HostReference,
    /// The cycle's log record, controller to host.
    HostLog,
    /// State and reference, controller to the adaptation node (split controller).
    ToAdaptation,
    /// New parameter estimates, adaptation node to controller.
    Estimates,
    /// An e-stop from joint `from`'s actuator to joint `to`'s: its safety monitor stopped
    /// its joint. Not part of a cycle: sent at most once per run.
    EStop { from: usize, to: usize },
}

impl Channel {
    /// A short stable name, used for services and log topics.
    pub fn label(&self) -> String {
        match self {
            Channel::State(j) => format!("state{j}"),
            Channel::Torque(j) => format!("torque{j}"),
            Channel::HostReference => "host_reference".into(),
            Channel::HostLog => "host_log".into(),
            Channel::ToAdaptation => "to_adaptation".into(),
            Channel::Estimates => "estimates".into(),
            Channel::EStop { from, to } => format!("estop{from}_{to}"),
        }
    }
}

/// One hop: a link crossed in one direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Hop {
    pub link: LinkId,
    pub from: NodeId,
    pub to: NodeId,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Route {
    pub channel: Channel,
    pub from: NodeId,
    pub to: NodeId,
    pub hops: Vec<Hop>,
}

impl Route {
    /// The nodes passed, both ends included.
    pub fn nodes(&self) -> Vec<NodeId> {
        std::iter::once(self.from)
            .chain(self.hops.iter().map(|h| h.to))
            .collect()
    }

    /// Nodes that forward this message (neither end).
    pub fn forwarders(&self) -> impl Iterator<Item = NodeId> + '_ {
        self.hops[..self.hops.len().saturating_sub(1)]
            .iter()
            .map(|h| h.to)
    }
}

/// The shortest path from `from` to `to` with the port-order tie-break.
pub fn shortest_path(t: &Topology, from: NodeId, to: NodeId) -> Option<Vec<Hop>> {
    let mut parent: Vec<Option<Hop>> = vec![None; t.nodes.len()];
    let mut seen = vec![false; t.nodes.len()];
    seen[from] = true;
    let mut queue = VecDeque::from([from]);
    while let Some(n) = queue.pop_front() {
        if n == to {
            break;
        }
        for (link, next) in t.neighbours(n) {
            if !seen[next] {
                seen[next] = true;
                parent[next] = Some(Hop {
                    link,
                    from: n,
                    to: next,
                });
                queue.push_back(next);
            }
        }
    }
    if !seen[to] {
        return None;
    }
    let mut hops = Vec::new();
    let mut at = to;
    while let Some(h) = parent[at] {
        hops.push(h);
        at = h.from;
    }
    hops.reverse();
    Some(hops)
}

impl BoundTopology {
    /// The logical channels of one cycle, in a fixed order: states, torques, host traffic,
    /// the split controller's exchange.
    pub fn channels(&self) -> Vec<(Channel, NodeId, NodeId)> {
        let t = &self.topology;
        let ctrl = t.controller();
        let mut out: Vec<(Channel, NodeId, NodeId)> = Vec::new();
        for (j, &act) in self.actuators.iter().enumerate() {
            out.push((Channel::State(j), act, ctrl));
        }
        for (j, &act) in self.actuators.iter().enumerate() {
            out.push((Channel::Torque(j), ctrl, act));
        }
        if let Some(host) = t.host() {
            out.push((Channel::HostReference, host, ctrl));
            out.push((Channel::HostLog, ctrl, host));
        }
        if let Some(adapt) = t.adaptation() {
            out.push((Channel::ToAdaptation, ctrl, adapt));
            out.push((Channel::Estimates, adapt, ctrl));
        }
        out
    }

    /// The actuators' e-stop channels, every actuator to every other, in a fixed order. A
    /// monitor sends on them only when it stops its joint, so the one-cycle model
    /// (`cycle_timing`) leaves them out; the emulator routes them like any channel.
    pub fn estop_routes(&self) -> Vec<Route> {
        let acts = &self.actuators;
        let mut out = Vec::new();
        for (from, &a) in acts.iter().enumerate() {
            for (to, &b) in acts.iter().enumerate() {
                if from != to {
                    out.push(Route {
                        channel: Channel::EStop { from, to },
                        from: a,
                        to: b,
                        hops: shortest_path(&self.topology, a, b)
                            .expect("validated: the network is connected"),
                    });
                }
            }
        }
        out
    }

    /// A route for every logical channel (the network is connected, so all exist).
    pub fn routes(&self) -> Vec<Route> {
        self.channels()
            .into_iter()
            .map(|(channel, from, to)| Route {
                channel,
                from,
                to,
                hops: shortest_path(&self.topology, from, to)
                    .expect("validated: the network is connected"),
            })
            .collect()
    }
}
