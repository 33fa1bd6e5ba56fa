//! Per-call cost of the rigid-body algorithms on the shipped robots (2, 3 and 6 DoF), and
//! the cost of loading a URDF of many links.
//!
//! `cargo bench --bench dynamics`; the closing notes quote the medians.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use xpdcs_dynamics::nalgebra::DMatrix;
use xpdcs_dynamics::{Gravity, PARAMETERS_PER_BODY, Robot};

const ROBOTS: [(&str, &str); 3] = [
    ("2dof_scara", "configs/robots/gmf_a500.urdf"),
    ("3dof_planar", "configs/robots/planar3.urdf"),
    ("6dof_puma560", "configs/robots/puma560.urdf"),
];

fn state(n: usize, phase: f64) -> Vec<f64> {
    (0..n).map(|i| (phase + 0.37 * i as f64).sin()).collect()
}

fn dynamics(c: &mut Criterion) {
    for (label, file) in ROBOTS {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
        let robot = Robot::from_urdf_file(&path).unwrap_or_else(|e| panic!("{e}"));
        let n = robot.dof();
        let mut ws = robot.workspace();
        let (q, qd, qdd) = (state(n, 0.1), state(n, 0.7), state(n, 1.3));
        let mut tau = vec![0.0; n];
        let mut m = DMatrix::zeros(n, n);
        let mut y = DMatrix::zeros(n, PARAMETERS_PER_BODY * n);
        let mut group = c.benchmark_group(label);
        group.bench_function("rnea", |b| {
            b.iter(|| {
                robot.rnea(
                    &mut ws,
                    black_box(&q),
                    black_box(&qd),
                    black_box(&qdd),
                    Gravity::On,
                    &mut tau,
                )
            })
        });
        group.bench_function("crba", |b| {
            b.iter(|| robot.mass_matrix(&mut ws, black_box(&q), &mut m))
        });
        // Forward dynamics by O(n) ABA; against CRBA plus RNEA's bias (and a small Cholesky
        // solve), the RK4 plant's other way, measured in the plant bench.
        let mut qdd_out = vec![0.0; n];
        group.bench_function("aba", |b| {
            b.iter(|| {
                robot.forward_dynamics(
                    &mut ws,
                    black_box(&q),
                    black_box(&qd),
                    black_box(&qdd),
                    Gravity::On,
                    &mut qdd_out,
                )
            })
        });
        group.bench_function("bias", |b| {
            b.iter(|| robot.bias_torques(&mut ws, black_box(&q), black_box(&qd), &mut tau))
        });
        group.bench_function("regressor", |b| {
            b.iter(|| {
                robot.regressor(
                    &mut ws,
                    black_box(&q),
                    black_box(&qd),
                    black_box(&qdd),
                    Gravity::On,
                    &mut y,
                )
            })
        });
        group.finish();
    }
}

/// One moving link followed by `fixed` links welded to it: the shape that made loading
/// quadratic in links (line lookup and link lookup each scanned the file).
fn fixed_links_urdf(fixed: usize) -> String {
    let inertial = "<inertial><origin xyz=\"0.1 0 0\" rpy=\"0 0 0\"/><mass value=\"1\"/>\
        <inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial>";
    let mut s = format!(
        "<robot name=\"long\"><link name=\"base\"/><joint name=\"j0\" type=\"continuous\">\
         <parent link=\"base\"/><child link=\"l0\"/><axis xyz=\"0 0 1\"/></joint>\n\
         <link name=\"l0\">{inertial}</link>\n"
    );
    for i in 1..=fixed {
        s.push_str(&format!(
            "<joint name=\"f{i}\" type=\"fixed\"><parent link=\"l{}\"/><child link=\"l{i}\"/>\
             <origin xyz=\"0.001 0 0\" rpy=\"0 0 0\"/></joint>\n<link name=\"l{i}\"/>\n",
            i - 1
        ));
    }
    s.push_str("</robot>\n");
    s
}

/// Loading is linear in links: 20,000 fixed links take twice as long as 10,000.
fn loading(c: &mut Criterion) {
    let mut group = c.benchmark_group("urdf_load");
    for fixed in [10_000, 20_000] {
        let text = fixed_links_urdf(fixed);
        group.bench_function(format!("{fixed}_fixed_links"), |b| {
            b.iter(|| Robot::from_urdf_str(black_box(&text), "long.urdf").expect("valid"))
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(50).warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = dynamics
}
criterion_group! {
    name = load;
    config = Criterion::default().sample_size(10).warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(5));
    targets = loading
}
criterion_main!(benches, load);
