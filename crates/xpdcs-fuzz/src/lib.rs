//! Seeded mutation fuzzing of xpdcs's inputs: URDF, topology and experiment files, and run
//! logs. A deterministic harness rather than cargo-fuzz, which needs a nightly toolchain:
//! the same seed replays the same inputs anywhere, and `tests/regressions.rs` replays every
//! input that ever crashed a target (`tests/fixtures/fuzz/<target>/`).
//!
//! `cargo run --release -p xpdcs-fuzz -- --seconds 600` fuzzes every target for ten
//! minutes; each runs in its own process, so that an abort or a hang is caught and its
//! input saved, not lost with the fuzzer.

pub mod mutate;
pub mod targets;

pub use targets::{Target, exec};
