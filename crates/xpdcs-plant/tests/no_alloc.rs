//! A control period of the plant (commands, steps, samples) allocates nothing of its
//! own. rapier 0.36's `step` rebuilds its modified-body list from empty every step (8 small
//! allocations per substep for the 2-DoF arm): that is upstream bookkeeping, bounded here so
//! that any allocation of ours still fails the test; the RK4 plant allocates nothing at all.

mod common;

use xpdcs_plant::{ArmModel, DriveParams, Plant, PlantSettings, SensorParams};
use xpdcs_testkit::{CountingAllocator, allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn plant_periods_do_not_allocate() {
    let scara = common::robot("gmf_a500.urdf");
    for model in [ArmModel::Analytic, ArmModel::Rapier, ArmModel::RapierEuler] {
        let s = PlantSettings {
            model,
            drives: vec![DriveParams::NSK_DIRECT, DriveParams::FANUC_47],
            sensors: vec![
                SensorParams {
                    counts_per_rev: 1e5,
                    velocity_cutoff_hz: 200.0,
                    delay_s: 0.0025
                };
                2
            ],
            ..PlantSettings::ideal(2)
        };
        let mut plant = Plant::new(&scara, &s, 800.0).unwrap();
        // Warm up: rapier sizes its internal buffers on the first steps.
        for _ in 0..10 {
            plant.command(0, 1.0);
            plant.advance_period();
        }
        let before = allocations();
        let steps_before = plant.steps();
        for k in 10..810u64 {
            let t = k * 1_250_000;
            let _ = plant.sample(0);
            let _ = plant.sample(1);
            plant.advance_to(t + 100_000);
            plant.command(0, 3.0);
            plant.advance_to(t + 200_000);
            plant.command(1, -2.0);
            plant.advance_period();
        }
        let allocated = allocations() - before;
        let substeps = (plant.steps() - steps_before) as usize;
        // rapier's pipeline allocates per step; either rapier arm takes one a substep.
        let rapier_bookkeeping = match model {
            ArmModel::Rapier | ArmModel::RapierEuler => 4 * (scara.dof() + 2) * substeps,
            ArmModel::Analytic => 0,
        };
        assert!(
            allocated <= rapier_bookkeeping,
            "{model:?} allocated {allocated} times in {substeps} substeps"
        );
    }
}
