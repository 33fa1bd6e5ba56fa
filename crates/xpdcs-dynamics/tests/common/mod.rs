//! Shared helpers of the dynamics tests.
#![allow(dead_code)]

use std::path::PathBuf;
use xpdcs_dynamics::Robot;

/// The repository's `configs/robots/NAME`.
pub fn robot_file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs/robots")
        .join(name)
}

pub fn load(name: &str) -> Robot {
    Robot::from_urdf_file(robot_file(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// SplitMix64: a tiny seeded generator, so every test draws the same "random" states.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn vector(&mut self, n: usize, amplitude: f64) -> Vec<f64> {
        (0..n)
            .map(|_| self.uniform(-amplitude, amplitude))
            .collect()
    }
}

pub fn assert_close(label: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{label}: lengths");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let scale = w.abs().max(1.0);
        assert!(
            (g - w).abs() <= tol * scale,
            "{label}[{i}]: got {g:.17e}, want {w:.17e} (tolerance {tol:e} x {scale})"
        );
    }
}
