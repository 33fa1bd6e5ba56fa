//! The control-rate algorithms never allocate: a counting global allocator proves it.

mod common;

use xpdcs_dynamics::nalgebra::DMatrix;
use xpdcs_dynamics::{Gravity, PARAMETERS_PER_BODY};
use xpdcs_testkit::{CountingAllocator, allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn algorithms_do_not_allocate() {
    let robot = common::load("puma560.urdf");
    let n = robot.dof();
    let mut ws = robot.workspace();
    let mut m = DMatrix::zeros(n, n);
    let mut y = DMatrix::zeros(n, PARAMETERS_PER_BODY * n);
    let (q, qd, qdd) = ([0.1; 6], [0.2; 6], [0.3; 6]);
    let mut tau = [0.0; 6];
    let before = allocations();
    for _ in 0..100 {
        robot.rnea(&mut ws, &q, &qd, &qdd, Gravity::On, &mut tau);
        robot.mass_matrix(&mut ws, &q, &mut m);
        robot.bias_torques(&mut ws, &q, &qd, &mut tau);
        robot.gravity_torques(&mut ws, &q, &mut tau);
        robot.regressor(&mut ws, &q, &qd, &qdd, Gravity::On, &mut y);
        let mut accelerations = [0.0; 6];
        robot.forward_dynamics(&mut ws, &q, &qd, &qdd, Gravity::On, &mut accelerations);
        let poses = robot.forward_kinematics(&mut ws, &q);
        std::hint::black_box(poses);
    }
    let after = allocations();
    assert_eq!(
        after - before,
        0,
        "the algorithms allocated {} times",
        after - before
    );
}
