//! A closed loop of plant and controller with the paper's timing (sample at t_k, command
//! applied at once and held for the period), for the plant tests.
#![allow(dead_code)]

use std::path::PathBuf;

use xpdcs_control::reference::PaperJoints;
use xpdcs_control::{ControlInput, Controller, ErrorNorms, Gains, Reference, Setpoint};
use xpdcs_dynamics::Robot;
use xpdcs_plant::{ArmModel, Plant, PlantSettings};

pub const RATE_HZ: f64 = 800.0;
pub const SCARA: PaperJoints = PaperJoints { link0: 1, link1: 0 };

pub fn robot(name: &str) -> Robot {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs/robots")
        .join(name);
    Robot::from_urdf_file(path).unwrap_or_else(|e| panic!("{e}"))
}

/// The gains of configs/fig4.toml.
pub fn scara_gains() -> Gains {
    Gains::diagonal(&[2500.0, 500.0], &[200.0, 30.0])
}

pub fn settings(model: ArmModel, substeps: usize) -> PlantSettings {
    PlantSettings {
        model,
        substeps,
        ..PlantSettings::ideal(2)
    }
}

/// Run and return the norms after `skip` s, the trajectory of true positions, and the max
/// error after `skip`.
#[derive(Debug)]
pub struct Run {
    pub norms: ErrorNorms,
    pub max_after: f64,
    pub trajectory: Vec<f64>,
}

pub fn closed_loop(
    plant: &mut Plant,
    controller: &mut Controller,
    reference: &Reference,
    duration: f64,
    skip: f64,
) -> Run {
    let n = controller.dof();
    let dt = 1.0 / RATE_HZ;
    let mut sp = vec![Setpoint::default(); n];
    let (mut q, mut qd, mut tau, mut e) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut norms = ErrorNorms::new(n);
    let mut max_after: f64 = 0.0;
    let mut trajectory = Vec::new();
    for k in 0..(duration * RATE_HZ).round() as usize {
        let t = k as f64 * dt;
        reference.sample(t, &mut sp);
        for j in 0..n {
            (q[j], qd[j]) = plant.sample(j);
            e[j] = plant.true_position()[j] - sp[j].position;
        }
        if t >= skip {
            norms.add(&e, dt);
            max_after = e.iter().fold(max_after, |m, x| m.max(x.abs()));
        }
        trajectory.extend_from_slice(plant.true_position());
        controller.update(
            &ControlInput {
                q: &q,
                qd: &qd,
                reference: &sp,
                dt,
            },
            &mut tau,
        );
        for (j, t_j) in tau.iter().enumerate() {
            plant.command(j, *t_j);
        }
        plant.advance_period();
    }
    Run {
        norms,
        max_after,
        trajectory,
    }
}
