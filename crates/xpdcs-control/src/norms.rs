//! Tracking-error norms, updated in O(1) per cycle.
//!
//! Two norms that are easy to confuse, named so nobody does:
//! - [`ErrorNorms::l2_paper`] is eq. 11 of the paper exactly as printed,
//!   `L2[e] = (1/t) (integral of |e|^2 dt)^(1/2)`. It carries a 1/t outside the root, so it
//!   falls like 1/sqrt(t) for a steady error: compare it only between runs of equal length.
//! - [`ErrorNorms::rms`] is the root mean square `(integral of |e|^2 dt / t)^(1/2)`, in the
//!   error's own unit, comparable across durations.

/// Running norms of a vector error, per joint and for the whole vector.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorNorms {
    /// Integral of e_i^2 dt per joint.
    integral: Vec<f64>,
    max_abs: Vec<f64>,
    elapsed: f64,
}

impl ErrorNorms {
    pub fn new(dof: usize) -> Self {
        ErrorNorms {
            integral: vec![0.0; dof],
            max_abs: vec![0.0; dof],
            elapsed: 0.0,
        }
    }

    /// Add one control period `dt` over which the error was `e` (rectangle rule, matching a
    /// sampled controller's view of the error).
    pub fn add(&mut self, e: &[f64], dt: f64) {
        for ((acc, max), ei) in self.integral.iter_mut().zip(&mut self.max_abs).zip(e) {
            *acc += ei * ei * dt;
            *max = max.max(ei.abs());
        }
        self.elapsed += dt;
    }

    pub fn reset(&mut self) {
        self.integral.fill(0.0);
        self.max_abs.fill(0.0);
        self.elapsed = 0.0;
    }

    pub fn dof(&self) -> usize {
        self.integral.len()
    }

    /// Time covered, s.
    pub fn elapsed(&self) -> f64 {
        self.elapsed
    }

    /// Eq. 11 as printed, for joint `i`.
    pub fn l2_paper(&self, i: usize) -> f64 {
        Self::paper(self.integral[i], self.elapsed)
    }

    /// Eq. 11 as printed, for the error vector.
    pub fn l2_paper_vector(&self) -> f64 {
        Self::paper(self.integral.iter().sum(), self.elapsed)
    }

    /// Root mean square of joint `i`'s error.
    pub fn rms(&self, i: usize) -> f64 {
        Self::root_mean(self.integral[i], self.elapsed)
    }

    /// Root mean square of the error vector's norm.
    pub fn rms_vector(&self) -> f64 {
        Self::root_mean(self.integral.iter().sum(), self.elapsed)
    }

    /// Largest |e_i| seen.
    pub fn max_abs(&self, i: usize) -> f64 {
        self.max_abs[i]
    }

    fn paper(integral: f64, t: f64) -> f64 {
        if t > 0.0 { integral.sqrt() / t } else { 0.0 }
    }

    fn root_mean(integral: f64, t: f64) -> f64 {
        if t > 0.0 { (integral / t).sqrt() } else { 0.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_error_gives_textbook_values() {
        let mut n = ErrorNorms::new(2);
        for _ in 0..800 {
            n.add(&[0.5, -2.0], 1.0 / 800.0);
        }
        // After 1 s: RMS = |e|; eq. 11 = |e| sqrt(1 s) / 1 s.
        assert!((n.rms(0) - 0.5).abs() < 1e-12 && (n.rms(1) - 2.0).abs() < 1e-12);
        assert!((n.l2_paper(1) - 2.0).abs() < 1e-12);
        assert!((n.rms_vector() - (0.25f64 + 4.0).sqrt()).abs() < 1e-12);
        assert_eq!(n.max_abs(1), 2.0);
        for _ in 0..3 * 800 {
            n.add(&[0.5, -2.0], 1.0 / 800.0);
        }
        // After 4 s the RMS is unchanged but eq. 11 has halved: (1/4) sqrt(4 * 4) = 1.
        assert!((n.rms(1) - 2.0).abs() < 1e-12);
        assert!((n.l2_paper(1) - 1.0).abs() < 1e-12);
    }
}
