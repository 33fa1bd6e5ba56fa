//! What the run hands the logger: records sized for the run's robot and network once, at the
//! start, and recycled, so the control path neither allocates nor is limited to a fixed
//! number of joints or estimates.

/// Hops of one message a record holds. Plans with a longer route are refused before a run
/// starts (a network of T800s with four links each rarely needs more than a few).
pub const MAX_HOPS: usize = 8;

/// "No value yet" for an instant or a cycle index.
pub const NONE: u64 = u64::MAX;

/// The plant at one sampling instant.
#[derive(Debug, Clone, PartialEq)]
pub struct TickRecord {
    pub cycle: u64,
    /// Virtual time of the sample, ns.
    pub t_ns: u64,
    pub true_position: Vec<f64>,
    pub true_velocity: Vec<f64>,
    pub measured_position: Vec<f64>,
    pub measured_velocity: Vec<f64>,
    pub reference_position: Vec<f64>,
    pub reference_velocity: Vec<f64>,
    /// Held by the drives at the instant, and put on the links over the last step.
    pub commanded_torque: Vec<f64>,
    pub applied_torque: Vec<f64>,
    /// Per joint: the cycle whose sample the held command was computed from, and the delay
    /// from that sample to the command's application, ns ([`NONE`] before the first).
    pub command_cycle: Vec<u64>,
    pub command_delay_ns: Vec<u64>,
    /// Commands applied during the period that ends here, and how many of them late.
    pub commands_applied: u32,
    pub late_commands: u32,
    /// Realtime pacing: release jitter, ns, and whether the period overran.
    pub jitter_ns: i64,
    pub overrun: bool,
}

impl TickRecord {
    /// A record for `joints` joints.
    pub fn new(joints: usize) -> Self {
        let v = || vec![0.0; joints];
        TickRecord {
            cycle: 0,
            t_ns: 0,
            true_position: v(),
            true_velocity: v(),
            measured_position: v(),
            measured_velocity: v(),
            reference_position: v(),
            reference_velocity: v(),
            commanded_torque: v(),
            applied_torque: v(),
            command_cycle: vec![NONE; joints],
            command_delay_ns: vec![NONE; joints],
            commands_applied: 0,
            late_commands: 0,
            jitter_ns: 0,
            overrun: false,
        }
    }
}

/// One message of a logical channel, when its receiving process took it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageRecord {
    /// Index into `LogHeader::channels`.
    pub channel: u32,
    pub seq: u64,
    /// The cycle whose sample (or reference) it carries.
    pub cycle: u64,
    pub sent_ns: u64,
    pub delivered_ns: u64,
    pub hops: u32,
    /// Each hop's transfer, virtual ns: it ends at `hop_end_ns` and lasts the link's time
    /// for the message, which the header's channel knows.
    pub hop_start_ns: [u64; MAX_HOPS],
    pub hop_end_ns: [u64; MAX_HOPS],
    /// The emulator's wall-clock transport time, end to end and per hop, ns.
    pub host_ns: u64,
    pub host_hop_ns: [u32; MAX_HOPS],
}

impl Default for MessageRecord {
    fn default() -> Self {
        MessageRecord {
            channel: 0,
            seq: 0,
            cycle: 0,
            sent_ns: 0,
            delivered_ns: 0,
            hops: 0,
            hop_start_ns: [0; MAX_HOPS],
            hop_end_ns: [0; MAX_HOPS],
            host_ns: 0,
            host_hop_ns: [0; MAX_HOPS],
        }
    }
}

/// ANLCT's estimates after one evaluation of the law.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatesRecord {
    pub t_ns: u64,
    pub cycle: u64,
    pub values: Vec<f64>,
}
