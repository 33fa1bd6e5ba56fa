//! The 800 Hz path allocates nothing of ours. iceoryx2 0.10 allocates a 48-byte `Rc` for
//! every sample it loans or hands out (its single-threaded ArcSyncPolicy; every allocation
//! sampled in a steady-state cycle was one): those are counted apart, and every other
//! allocation must not grow with the run's length. (The RK4 plant is used: rapier 0.36
//! allocates inside its own step, see xpdcs-plant.)

use std::path::PathBuf;

use xpdcs_control::{ANLCT, Laws, NLCT, PD};
use xpdcs_plant::ArmModel;
use xpdcs_runtime::{Experiment, IsolationMode, Pacing, RunOptions};
use xpdcs_testkit::{
    CountingAllocator, allocations, allocations_not_of_excluded_size, exclude_size,
};
use xpdcs_topology::Topology;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// iceoryx2 0.10's per-sample `Rc`, in bytes.
const ICEORYX2_SAMPLE_RC: usize = 48;

/// Allocations of a run: all, and all but iceoryx2's per-sample ones.
fn allocations_of_a_run(seconds: f64, law: &str) -> (usize, usize) {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut e = Experiment::load(
        &repo.join("configs/fig4.toml"),
        None,
        Some(law),
        &Laws::builtin(),
    )
    .unwrap();
    e.plant.model = ArmModel::Analytic;
    let t = Topology::load(&repo.join("topologies/star-host.toml")).unwrap();
    let names: Vec<&str> = e.robot.joint_names().collect();
    let bound = t.bind(&names).unwrap();
    let options = RunOptions {
        isolation: IsolationMode::Inline,
        pacing: Pacing::Fast,
        duration_s: Some(seconds),
        log: None,
        launcher: None,
        stall: xpdcs_runtime::DEFAULT_STALL,
        log_selection: Default::default(),
        log_encoding: Default::default(),
        live: None,
        progress: None,
    };
    exclude_size(ICEORYX2_SAMPLE_RC);
    let (before, ours_before) = (allocations(), allocations_not_of_excluded_size());
    let out = xpdcs_runtime::run(bound, &e, options).unwrap();
    let (used, ours) = (
        allocations() - before,
        allocations_not_of_excluded_size() - ours_before,
    );
    drop(out);
    (used, ours)
}

/// Setting up iceoryx2 nodes is not perfectly repeatable: runs of equal length differ by
/// up to a few hundred allocations, and up to about 2000 on a loaded machine, out of
/// ~136 000. So the bound is per cycle, over 15 600 extra cycles: one allocation of ours per
/// cycle would add 15 600, against a threshold of 7800.
/// (Sampling every allocation of steady-state cycles found only iceoryx2's.)
#[test]
fn cycles_do_not_allocate() {
    for law in [PD, NLCT, ANLCT] {
        let (_, ours_short) = allocations_of_a_run(0.5, law);
        let (_, ours_long) = allocations_of_a_run(20.0, law);
        let extra_cycles = 15_600;
        let grown = ours_long.saturating_sub(ours_short);
        assert!(
            grown < extra_cycles / 2,
            "{law:?}: {extra_cycles} more cycles allocated {grown} more times"
        );
    }
}
