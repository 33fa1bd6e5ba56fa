//! An analytic RK4 plant of M(q) qdd + C(q,qd) qd + g(q) = tau, and a closed-loop driver with
//! the paper's timing: sample at t_k, compute, hold the torque for one period.
#![allow(dead_code)]

use std::path::PathBuf;

use xpdcs_control::{ControlInput, Controller, ErrorNorms, Reference, Setpoint};
use xpdcs_dynamics::nalgebra::{DMatrix, DVector};
use xpdcs_dynamics::{Gravity, Robot};

pub const RATE_HZ: f64 = 800.0;

pub fn robot(name: &str) -> Robot {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs/robots")
        .join(name);
    Robot::from_urdf_file(path).unwrap_or_else(|e| panic!("{e}"))
}

pub struct Rk4Plant {
    robot: Robot,
    ws: xpdcs_dynamics::Workspace,
    m: DMatrix<f64>,
    bias: Vec<f64>,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    substeps: usize,
}

impl Rk4Plant {
    pub fn new(robot: Robot, substeps: usize) -> Self {
        let n = robot.dof();
        Rk4Plant {
            ws: robot.workspace(),
            m: DMatrix::zeros(n, n),
            bias: vec![0.0; n],
            q: vec![0.0; n],
            qd: vec![0.0; n],
            substeps,
            robot,
        }
    }

    fn acceleration(&mut self, q: &[f64], qd: &[f64], tau: &[f64]) -> Vec<f64> {
        let n = q.len();
        self.robot.mass_matrix(&mut self.ws, q, &mut self.m);
        self.robot.rnea(
            &mut self.ws,
            q,
            qd,
            &vec![0.0; n],
            Gravity::On,
            &mut self.bias,
        );
        let rhs = DVector::from_iterator(n, tau.iter().zip(&self.bias).map(|(t, b)| t - b));
        self.m
            .clone()
            .cholesky()
            .expect("M is positive definite")
            .solve(&rhs)
            .as_slice()
            .to_vec()
    }

    /// Advance by `dt` under a constant torque.
    pub fn step(&mut self, tau: &[f64], dt: f64) {
        let h = dt / self.substeps as f64;
        let axpy = |x: &[f64], k: &[f64], s: f64| -> Vec<f64> {
            x.iter().zip(k).map(|(a, b)| a + s * b).collect()
        };
        for _ in 0..self.substeps {
            let (q, qd) = (self.q.clone(), self.qd.clone());
            let k1v = qd.clone();
            let k1a = self.acceleration(&q, &qd, tau);
            let (q2, qd2) = (axpy(&q, &k1v, h / 2.0), axpy(&qd, &k1a, h / 2.0));
            let k2a = self.acceleration(&q2, &qd2, tau);
            let (q3, qd3) = (axpy(&q, &qd2, h / 2.0), axpy(&qd, &k2a, h / 2.0));
            let k3a = self.acceleration(&q3, &qd3, tau);
            let (q4, qd4) = (axpy(&q, &qd3, h), axpy(&qd, &k3a, h));
            let k4a = self.acceleration(&q4, &qd4, tau);
            for i in 0..q.len() {
                self.q[i] += h / 6.0 * (k1v[i] + 2.0 * qd2[i] + 2.0 * qd3[i] + qd4[i]);
                self.qd[i] += h / 6.0 * (k1a[i] + 2.0 * k2a[i] + 2.0 * k3a[i] + k4a[i]);
            }
        }
    }
}

/// Run `controller` on `plant` for `duration` s, calling `each(t, e)` once per cycle with
/// the sampled position error. Returns the norms over the whole run.
pub fn run(
    plant: &mut Rk4Plant,
    controller: &mut Controller,
    reference: &Reference,
    duration: f64,
    mut each: impl FnMut(f64, &[f64]),
) -> ErrorNorms {
    let n = controller.dof();
    let dt = 1.0 / RATE_HZ;
    let cycles = (duration * RATE_HZ).round() as usize;
    let mut setpoints = vec![Setpoint::default(); n];
    let mut tau = vec![0.0; n];
    let mut e = vec![0.0; n];
    let mut norms = ErrorNorms::new(n);
    for k in 0..cycles {
        let t = k as f64 * dt;
        reference.sample(t, &mut setpoints);
        for i in 0..n {
            e[i] = plant.q[i] - setpoints[i].position;
        }
        norms.add(&e, dt);
        each(t, &e);
        let input = ControlInput {
            q: &plant.q,
            qd: &plant.qd,
            reference: &setpoints,
            dt,
        };
        controller.update(&input, &mut tau);
        plant.step(&tau, dt);
    }
    norms
}
