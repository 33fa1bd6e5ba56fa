//! Plant cost per 800 Hz control period (all its substeps): rapier's dynamics at second
//! order (the default), rapier's own step and the RK4 oracle, at several substep counts,
//! for the 2-DoF SCARA and the 6-DoF PUMA 560, and a run's period with its commands inside
//! it, split at them and folded. `cargo bench --bench plant`.

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use xpdcs_dynamics::Robot;
use xpdcs_plant::{Action, ArmModel, Plant, PlantSettings, TimedCommand};

fn plant(c: &mut Criterion) {
    for (label, file) in [
        ("2dof_scara", "configs/robots/gmf_a500.urdf"),
        ("6dof_puma560", "configs/robots/puma560.urdf"),
    ] {
        let robot =
            Robot::from_urdf_file(Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).unwrap();
        let n = robot.dof();
        let mut group = c.benchmark_group(label);
        // The rows of EXPERIMENTS.md's accuracy-versus-cost table.
        for (name, model, substeps) in [
            ("rapier_1", ArmModel::Rapier, 1),
            ("rapier_2", ArmModel::Rapier, 2),
            ("rapier_4", ArmModel::Rapier, 4),
            ("rapier_euler_4", ArmModel::RapierEuler, 4),
            ("rapier_euler_8", ArmModel::RapierEuler, 8),
            ("rapier_euler_16", ArmModel::RapierEuler, 16),
            ("rapier_euler_32", ArmModel::RapierEuler, 32),
            ("rapier_euler_64", ArmModel::RapierEuler, 64),
            ("analytic_4", ArmModel::Analytic, 4),
            ("analytic_64", ArmModel::Analytic, 64),
        ] {
            let settings = PlantSettings {
                model,
                substeps,
                gravity: false,
                ..PlantSettings::ideal(n)
            };
            let mut plant = Plant::new(&robot, &settings, 800.0).unwrap();
            plant.set_state(&vec![0.1; n], &vec![0.5; n]);
            let mut k = 0u64;
            group.bench_function(name, |b| {
                b.iter(|| {
                    let t = k as f64 / 800.0;
                    for j in 0..n {
                        plant.command(j, (t * 3.0 + j as f64).sin());
                    }
                    plant.advance_period();
                    k += 1;
                })
            });
        }
        // A period as a run has it: each joint's command lands at its own instant after the
        // sample (93 us, then 1.5 us apart, as on the star). Split: advanced to each
        // instant, a step each (the plant before commands were folded); folded: integrated
        // through them, one evaluation ([`Plant::advance_through`]).
        for (name, folded) in [("rapier_1_run_split", false), ("rapier_1_run_folded", true)] {
            let settings = PlantSettings {
                gravity: false,
                ..PlantSettings::ideal(n)
            };
            let mut plant = Plant::new(&robot, &settings, 800.0).unwrap();
            plant.set_state(&vec![0.1; n], &vec![0.5; n]);
            let mut k = 0u64;
            let mut commands = Vec::with_capacity(n);
            group.bench_function(name, |b| {
                b.iter(|| {
                    let start = plant.time_ns();
                    let t = k as f64 / 800.0;
                    commands.clear();
                    commands.extend((0..n).map(|j| TimedCommand {
                        at: start + 93_000 + 1_500 * j as u64,
                        joint: j,
                        action: Action::Torque((t * 3.0 + j as f64).sin()),
                    }));
                    let end = start + 1_250_000;
                    if folded {
                        plant.advance_through(end, &commands);
                    } else {
                        for c in &commands {
                            plant.advance_to(c.at);
                            plant.apply(c);
                        }
                        plant.advance_to(end);
                    }
                    k += 1;
                })
            });
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = plant
}
criterion_main!(benches);
