//! Processor models: what a node's CPU costs in time.
//!
//! Floating-point rates are INMOS's sustained figures for the T800 family (1.5 Mflop/s at
//! 20 MHz, 2.25 Mflop/s at 30 MHz, IMS T800 data sheet), scaled with the clock. The
//! per-message costs are this project's assumptions, stated here so they can be argued
//! with: starting a channel communication (an `in` or `out` plus the process switch) takes
//! about 30 cycles, 1.5 us at 20 MHz; a router's software forwarding (receive, look up,
//! send) about 100 cycles, 5 us; an actuator's sampling (encoder read and velocity filter)
//! 10 us and its torque output (saturation and DAC write) 5 us. All scale with the clock.

use xpdcs_time::{Ns, at_least_one, ns};

/// The timing model of one node's CPU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Processor {
    pub name: &'static str,
    /// Sustained floating-point operations per second.
    pub flops_per_s: f64,
    /// CPU time to start sending or receiving one message, s.
    pub message_startup_s: f64,
    /// CPU time to forward one message through this node, s (store and forward).
    pub forward_s: f64,
    /// An actuator's CPU time from sampling its joint to having the state ready, s.
    pub sample_s: f64,
    /// An actuator's CPU time from receiving a torque to driving the motor, s.
    pub apply_s: f64,
}

impl Processor {
    pub const NAMES: [&'static str; 4] = ["t800-20", "t800-25", "t800-30", "modern"];

    /// An INMOS T800 at `mhz`.
    const fn t800(name: &'static str, mhz: f64) -> Processor {
        let scale = 20.0 / mhz;
        Processor {
            name,
            flops_per_s: 1.5e6 / scale,
            message_startup_s: 1.5e-6 * scale,
            forward_s: 5.0e-6 * scale,
            sample_s: 10.0e-6 * scale,
            apply_s: 5.0e-6 * scale,
        }
    }

    /// A present-day core running the same scalar code: about 1 Gflop/s, and message
    /// costs of a shared-memory queue rather than a link engine.
    const MODERN: Processor = Processor {
        name: "modern",
        flops_per_s: 1.0e9,
        message_startup_s: 0.1e-6,
        forward_s: 0.3e-6,
        sample_s: 0.5e-6,
        apply_s: 0.3e-6,
    };

    pub fn named(name: &str) -> Option<Processor> {
        Some(match name {
            "t800-20" => Self::t800("t800-20", 20.0),
            "t800-25" => Self::t800("t800-25", 25.0),
            "t800-30" => Self::t800("t800-30", 30.0),
            "modern" => Self::MODERN,
            _ => return None,
        })
    }

    /// Time to execute `flops` operations, s.
    pub fn compute_s(&self, flops: u64) -> f64 {
        flops as f64 / self.flops_per_s
    }

    /// [`Processor::compute_s`] in whole ns: what both the emulator and the static model charge.
    pub fn compute_ns(&self, flops: u64) -> Ns {
        ns(self.compute_s(flops))
    }

    /// CPU time to start one message (an `in` or an `out`), ns.
    pub fn startup_ns(&self) -> Ns {
        at_least_one(ns(self.message_startup_s))
    }

    /// CPU time to forward one message (receive, look up the route, send), ns.
    pub fn forward_ns(&self) -> Ns {
        at_least_one(ns(self.forward_s))
    }

    /// An actuator's sampling time, ns: never zero, it is the plant's lookahead to the
    /// actuator (the state of t_k is needed only once sampling is done).
    pub fn sample_ns(&self) -> Ns {
        at_least_one(ns(self.sample_s))
    }

    /// An actuator's time to drive its motor, ns: never zero, it is the actuator's
    /// lookahead to the plant.
    pub fn apply_ns(&self) -> Ns {
        at_least_one(ns(self.apply_s))
    }
}
