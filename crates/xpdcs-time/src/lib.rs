//! Virtual time: integer nanoseconds from the run's first sample, and the sampling clock.
//!
//! The emulator, the static model of `check` and the plant all count in whole nanoseconds,
//! so every duration (a link transfer, a start-up, a computation) is rounded once, in one
//! place, and every sampling instant is the same number wherever it is computed.

/// A virtual instant or duration, ns.
pub type Ns = u64;

/// "Never": no event is pending.
pub const NEVER: Ns = u64::MAX;

/// Seconds to whole nanoseconds (rounded; negative and NaN give 0, huge values saturate).
pub fn ns(seconds: f64) -> Ns {
    let v = (seconds * 1e9).round();
    if v.is_nan() || v <= 0.0 {
        0
    } else if v >= u64::MAX as f64 {
        u64::MAX
    } else {
        v as u64
    }
}

/// Nanoseconds to seconds.
pub fn seconds(ns: Ns) -> f64 {
    ns as f64 * 1e-9
}

/// A duration that carries an interaction from one transputer to another: never zero, so
/// that every message between actors has a strictly positive lookahead.
pub fn at_least_one(ns: Ns) -> Ns {
    ns.max(1)
}

/// The sampling clock of a run: t_k = k / rate, rounded to the ns for each k, so that a
/// period that is not a whole number of ns does not drift. Every transputer timer and the
/// plant read this one clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clock {
    pub rate_hz: f64,
}

impl Clock {
    pub fn new(rate_hz: f64) -> Self {
        Clock { rate_hz }
    }

    /// The sampling instant t_k.
    pub fn tick_ns(&self, k: u64) -> Ns {
        ns(k as f64 / self.rate_hz)
    }

    /// The first tick at or after `t`: when a timer that waits from `t` fires.
    pub fn tick_at_or_after(&self, t: Ns) -> u64 {
        let mut k = (t as f64 * 1e-9 * self.rate_hz).floor().max(0.0) as u64;
        while k > 0 && self.tick_ns(k - 1) >= t {
            k -= 1;
        }
        while self.tick_ns(k) < t {
            k += 1;
        }
        k
    }

    /// The tick whose period contains `t` (t_k <= t < t_{k+1}).
    pub fn tick_of(&self, t: Ns) -> u64 {
        let k = self.tick_at_or_after(t);
        if self.tick_ns(k) == t { k } else { k - 1 }
    }

    /// The nominal period, ns (not rounded).
    pub fn period_ns(&self) -> f64 {
        1e9 / self.rate_hz
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_rounds_each_tick_and_finds_the_next() {
        let c = Clock::new(3000.0);
        assert_eq!(c.tick_ns(1), 333_333);
        assert_eq!(c.tick_ns(2), 666_667);
        assert_eq!(c.tick_ns(3000), 1_000_000_000);
        assert_eq!(c.tick_at_or_after(333_333), 1);
        assert_eq!(c.tick_at_or_after(333_334), 2);
        assert_eq!(c.tick_of(333_334), 1);
        assert_eq!(c.tick_of(0), 0);
        let c = Clock::new(800.0);
        assert_eq!(c.tick_at_or_after(1_250_001), 2);
        assert_eq!(c.tick_of(2_499_999), 1);
    }

    #[test]
    fn conversions_round_and_saturate() {
        assert_eq!(ns(1.25e-3), 1_250_000);
        assert_eq!(ns(-1.0), 0);
        assert_eq!(ns(f64::NAN), 0);
        assert_eq!(ns(1e300), u64::MAX);
        assert_eq!(seconds(1_500), 1.5e-6);
    }
}
