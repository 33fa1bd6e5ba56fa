//! Every seed of every fuzz target, and every input that ever crashed one (kept under
//! `tests/fixtures/fuzz/<target>/`), goes through its target without a panic. A hang
//! would stop this test; the fuzzer's own watchdog reports those.

use xpdcs_fuzz::{Target, exec};

#[test]
fn every_seed_and_every_past_crash_is_handled() {
    for target in Target::ALL {
        let seeds = target.seeds();
        assert!(!seeds.is_empty(), "{} has no seeds", target.name());
        for (i, seed) in seeds.iter().enumerate() {
            let outcome = std::panic::catch_unwind(|| exec(target, seed));
            assert!(
                outcome.is_ok(),
                "{} seed {i} ({} bytes) panicked",
                target.name(),
                seed.len()
            );
        }
    }
    xpdcs_fuzz::targets::remove_scratch();
}
