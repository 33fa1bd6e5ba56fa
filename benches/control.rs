//! Per-cycle compute of the paper's control laws (one `Controller::update`), for the 2-DoF
//! SCARA, the 3-DoF planar arm and the 6-DoF PUMA 560 (ANLCT in its regressor form there).
//! `pd_direct` and `nlct_direct` call the law's own type, without the `Box<dyn ControlLaw>`
//! that `Controller` (and so the emulator) calls through: the dispatch's cost side by side.
//!
//! `cargo bench --bench control`; the closing notes quote the medians.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use xpdcs_control::reference::PaperJoints;
use xpdcs_control::{
    Adaptation, ControlInput, ControlLaw, Controller, Gains, InitialEstimate, Nlct, Pd, Reference,
    Setpoint,
};
use xpdcs_dynamics::Robot;

fn laws(c: &mut Criterion) {
    let adaptation = Adaptation {
        gamma_m: 2.0,
        gamma_c: 2.0,
        epsilon: 5.0,
        initial: InitialEstimate::Model,
    };
    for (label, file, planar) in [
        ("2dof_scara", "configs/robots/gmf_a500.urdf", true),
        ("3dof_planar", "configs/robots/planar3.urdf", true),
        ("6dof_puma560", "configs/robots/puma560.urdf", false),
    ] {
        let robot =
            Robot::from_urdf_file(Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).unwrap();
        let n = robot.dof();
        let gains = Gains::diagonal(&vec![400.0; n], &vec![40.0; n]);
        let anlct = if planar {
            Controller::anlct_planar(&robot, gains.clone(), adaptation).unwrap()
        } else {
            Controller::anlct_regressor(robot.clone(), gains.clone(), adaptation)
        };
        let controllers = [
            ("pd", Controller::pd(gains.clone())),
            ("nlct", Controller::nlct(robot.clone(), gains.clone())),
            (
                if planar {
                    "anlct_planar"
                } else {
                    "anlct_regressor"
                },
                anlct,
            ),
        ];
        let reference = Reference::paper_fig5(n, PaperJoints { link0: 1, link1: 0 }, 8.0);
        let mut sp = vec![Setpoint::default(); n];
        reference.sample(0.37, &mut sp);
        let q: Vec<f64> = (0..n).map(|i| 0.1 + 0.2 * i as f64).collect();
        let qd: Vec<f64> = (0..n).map(|i| 0.5 - 0.1 * i as f64).collect();
        let mut tau = vec![0.0; n];
        let mut group = c.benchmark_group(label);
        let input = || ControlInput {
            q: black_box(&q),
            qd: black_box(&qd),
            reference: &sp,
            dt: 1.0 / 800.0,
        };
        for (name, mut law) in controllers {
            group.bench_function(name, |b| {
                b.iter(|| {
                    // Opaque, as the experiment's controller is to a transputer: no
                    // devirtualisation.
                    black_box(&mut law).update(&input(), &mut tau);
                    black_box(&tau);
                })
            });
        }
        let mut pd = Pd::new(gains.clone());
        group.bench_function("pd_direct", |b| {
            b.iter(|| {
                pd.update(&input(), &mut tau);
                black_box(&tau);
            })
        });
        let mut nlct = Nlct::new(robot.clone(), gains.clone());
        group.bench_function("nlct_direct", |b| {
            b.iter(|| {
                nlct.update(&input(), &mut tau);
                black_box(&tau);
            })
        });
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(50).warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = laws
}
criterion_main!(benches);
