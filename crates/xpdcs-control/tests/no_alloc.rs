//! A control cycle of every law allocates nothing (counting global allocator).

mod common;

use xpdcs_control::reference::PaperJoints;
use xpdcs_control::{
    Adaptation, ControlInput, Controller, Gains, InitialEstimate, Reference, Setpoint,
};
use xpdcs_testkit::{CountingAllocator, allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn control_cycles_do_not_allocate() {
    let adaptation = Adaptation {
        gamma_m: 1.0,
        gamma_c: 1.0,
        epsilon: 1.0,
        initial: InitialEstimate::Zero,
    };
    let scara = common::robot("gmf_a500.urdf");
    let puma = common::robot("puma560.urdf");
    let g2 = Gains::diagonal(&[1.0; 2], &[1.0; 2]);
    let g6 = Gains::diagonal(&[1.0; 6], &[1.0; 6]);
    let mut laws = vec![
        Controller::pd(g2.clone()),
        Controller::nlct(scara.clone(), g2.clone()),
        Controller::anlct_planar(&scara, g2, adaptation).unwrap(),
        Controller::anlct_regressor(puma, g6, adaptation),
    ];
    for law in &mut laws {
        let n = law.dof();
        let reference = Reference::paper_fig5(n, PaperJoints { link0: 1, link1: 0 }, 8.0);
        let mut sp = vec![Setpoint::default(); n];
        let (q, qd, mut tau) = (vec![0.1; n], vec![0.2; n], vec![0.0; n]);
        let mut estimates = vec![0.0; law.estimate_count()];
        let before = allocations();
        for k in 0..200 {
            reference.sample(k as f64 / 800.0, &mut sp);
            let input = ControlInput {
                q: &q,
                qd: &qd,
                reference: &sp,
                dt: 1.0 / 800.0,
            };
            law.update(&input, &mut tau);
            law.write_estimates(&mut estimates);
        }
        let allocated = allocations() - before;
        assert_eq!(allocated, 0, "{} allocated {allocated} times", law.name());
    }
}
