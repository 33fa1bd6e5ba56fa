//! The one payload every service carries: a fixed-size packet, `#[repr(C)]` and zero-copy.

use iceoryx2::prelude::ZeroCopySend;

/// Values one packet carries: enough for a 6-DoF host reference (18) or the estimates of
/// a two-link ANLCT (12).
pub const MAX_VALUES: usize = 24;

/// Hops a packet records its measured latency for (the log's limit); a longer route keeps
/// the first ones.
pub const MAX_HOPS: usize = xpdcs_log::MAX_HOPS;

/// What a packet is, besides a routed logical channel.
pub mod kind {
    /// A logical channel of the topology; `channel` indexes the plan's channel list.
    pub const ROUTED: u32 = 0;
    /// The plant's sample of one joint, to its actuator (a wire, not a link).
    pub const SENSE: u32 = 1;
    /// An actuator's torque for the plant, with its apply time.
    pub const DRIVE: u32 = 2;
    /// The clock's cycle release to the host.
    pub const TICK: u32 = 3;
    /// End of run: every actor returns.
    pub const STOP: u32 = 4;
    /// A transputer's ports are connected: the handshake before cycle 0.
    pub const READY: u32 = 5;
    /// A transputer's measured latency of one channel at the end of a run (process mode):
    /// values are [messages, p50 ns, p99 ns, max ns, forwarded].
    pub const REPORT: u32 = 6;
    /// The controller's per-cycle report to the plant when the run is logged: ANLCT's
    /// estimates, one packet per `part` of `MAX_VALUES`.
    pub const CONTROL: u32 = 7;
    /// When the run is logged, a message's destination tells the plant what it measured:
    /// `channel` and `cycle` are the message's, `hop_ns` and `hops` its per-hop latency, and
    /// the value its end-to-end latency (ns).
    pub const RECEIPT: u32 = 8;
    /// A transputer's measured latency of one incoming link at the end of a run (process
    /// mode): `channel` is the sending node, `part` the receiving one, values as REPORT's.
    pub const LINK_REPORT: u32 = 9;
}

/// A message between actors. Times are virtual (the model's) except `sent_wall_ns`, the
/// sender's wall clock for measured latency.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("xpdcs::Packet")]
#[repr(C)]
pub struct Packet {
    pub cycle: u64,
    pub kind: u32,
    /// Channel index (routed) or joint index (sense, drive).
    pub channel: u32,
    /// Virtual send time and the modeled arrival (or, for DRIVE, application) time, ns.
    pub sent_virtual_ns: u64,
    pub arrive_virtual_ns: u64,
    /// Wall clock at the original send, ns since the Unix epoch.
    pub sent_wall_ns: u64,
    /// Wall clock when the current hop began: the send, or the previous node's receipt.
    pub hop_wall_ns: u64,
    /// Measured wall latency of each hop so far (receipt minus the previous receipt, so the
    /// hops sum to the end-to-end latency), ns.
    pub hop_ns: [u32; MAX_HOPS],
    pub hops: u32,
    pub len: u32,
    /// Which part of a message split over several packets (ANLCT's estimates).
    pub part: u32,
    pub values: [f64; MAX_VALUES],
}

impl Packet {
    pub fn new(kind: u32, channel: u32, cycle: u64) -> Self {
        let now = wall_ns();
        Packet {
            cycle,
            kind,
            channel,
            sent_virtual_ns: 0,
            arrive_virtual_ns: 0,
            sent_wall_ns: now,
            hop_wall_ns: now,
            hop_ns: [0; MAX_HOPS],
            hops: 0,
            len: 0,
            part: 0,
            values: [0.0; MAX_VALUES],
        }
    }

    pub fn with_values(mut self, values: &[f64]) -> Self {
        assert!(
            values.len() <= MAX_VALUES,
            "a packet holds {MAX_VALUES} values"
        );
        self.values[..values.len()].copy_from_slice(values);
        self.len = values.len() as u32;
        self
    }

    pub fn values(&self) -> &[f64] {
        &self.values[..self.len as usize]
    }

    /// The hop that ends here, at wall time `now`: records its latency and starts the next.
    pub fn end_hop(&mut self, now: u64) -> u64 {
        let ns = now.saturating_sub(self.hop_wall_ns);
        if let Some(slot) = self.hop_ns.get_mut(self.hops as usize) {
            *slot = u32::try_from(ns).unwrap_or(u32::MAX);
            self.hops += 1;
        }
        self.hop_wall_ns = now;
        ns
    }

    /// The per-hop latencies recorded so far, ns.
    pub fn hop_latencies(&self) -> &[u32] {
        &self.hop_ns[..self.hops as usize]
    }
}

/// Wall clock in ns since the Unix epoch: comparable across processes on one machine.
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}
