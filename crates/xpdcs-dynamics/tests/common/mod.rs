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
