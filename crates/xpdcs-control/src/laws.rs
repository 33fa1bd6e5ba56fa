//! The paper's three control laws (section 5.2), with positive gains:
//!
//! - PD, eq. 2:    tau = -Kd (qd - qd_d) - Kp (q - q_d)
//! - NLCT, eq. 3:  tau = C(q,qd)qd + M(q) qdd_d - Kd e' - Kp e     (+ g(q) where there is gravity)
//! - ANLCT, eq. 6: tau = C^ C~(q,qd) qd + M^ M~(q) qdd_d - Kd e' - Kp e,
//!   with eq. 7-8: dM^/dt = -G_M (eps e + e') [M~ qdd_d]^T, dC^/dt = -G_C (eps e + e') [C~ qd_d]^T.
//!
//! The paper writes K_paper = -K. Every law keeps its scratch vectors, so
//! [`Controller::update`] never allocates.

use xpdcs_dynamics::nalgebra::{DMatrix, DVector};
use xpdcs_dynamics::{Gravity, PARAMETERS_PER_BODY, Robot, Workspace, cost};

use crate::planar::{NotPlanar, PlanarChain, PlanarModel};
use crate::reference::Setpoint;

/// Position and velocity gains, diagonal or full.
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    pub kp: DMatrix<f64>,
    pub kd: DMatrix<f64>,
    diagonal: bool,
}

impl Gains {
    pub fn diagonal(kp: &[f64], kd: &[f64]) -> Self {
        assert_eq!(kp.len(), kd.len(), "one kp and one kd per joint");
        Gains {
            kp: DMatrix::from_diagonal(&DVector::from_column_slice(kp)),
            kd: DMatrix::from_diagonal(&DVector::from_column_slice(kd)),
            diagonal: true,
        }
    }

    pub fn full(kp: DMatrix<f64>, kd: DMatrix<f64>) -> Self {
        assert!(
            kp.is_square() && kp.shape() == kd.shape(),
            "gain matrices must be n x n"
        );
        let off_diagonal_zero = |m: &DMatrix<f64>| {
            (0..m.nrows()).all(|i| (0..m.ncols()).all(|j| i == j || m[(i, j)] == 0.0))
        };
        let diagonal = off_diagonal_zero(&kp) && off_diagonal_zero(&kd);
        Gains { kp, kd, diagonal }
    }

    pub fn dof(&self) -> usize {
        self.kp.nrows()
    }

    pub fn is_diagonal(&self) -> bool {
        self.diagonal
    }

    /// tau -= Kd de + Kp e.
    fn subtract_feedback(&self, e: &[f64], de: &[f64], tau: &mut [f64]) {
        let n = self.dof();
        if self.diagonal {
            for i in 0..n {
                tau[i] -= self.kd[(i, i)] * de[i] + self.kp[(i, i)] * e[i];
            }
        } else {
            for i in 0..n {
                let mut acc = 0.0;
                for j in 0..n {
                    acc += self.kd[(i, j)] * de[j] + self.kp[(i, j)] * e[j];
                }
                tau[i] -= acc;
            }
        }
    }

    fn flops(&self) -> u64 {
        let n = self.dof() as u64;
        if self.diagonal { 4 * n } else { 4 * n * n }
    }
}

/// What a control law sees each cycle.
#[derive(Debug, Clone, Copy)]
pub struct ControlInput<'a> {
    /// Measured joint positions and velocities.
    pub q: &'a [f64],
    pub qd: &'a [f64],
    /// The reference at the sampling instant.
    pub reference: &'a [Setpoint],
    /// Control period, s: the adaptive law integrates its estimates over it.
    pub dt: f64,
}

/// Where ANLCT's estimates start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitialEstimate {
    Zero,
    /// From the controller's model (which may carry a chosen error).
    Model,
}

/// Adaptation settings of ANLCT (the paper leaves them implicit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adaptation {
    /// G_M: adaptation gain of the inertia estimates.
    pub gamma_m: f64,
    /// G_C: adaptation gain of the Coriolis estimates.
    pub gamma_c: f64,
    /// eps: weight of the position error in the adaptation signal eps e + e'.
    pub epsilon: f64,
    pub initial: InitialEstimate,
}

/// How ANLCT factors the dynamics.
// One per controller, a few hundred bytes: stored inline, the cycle needs no indirection.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
enum Factorization {
    /// The paper's form: M^ M~(q) and C^ C~(q, qd), every entry of M^ and C^ adapted.
    Planar(PlanarModel),
    /// Any URDF arm: tau = Y(q, qd, qdd_d) theta^ with the inertial-parameter regressor, and
    /// dtheta^/dt = -G Y^T (eps e + e'). This generalises the paper's eq. 6-8: the regressor
    /// is the factorization of M, C and g together, and one gain G = G_M adapts it.
    Regressor {
        model: Robot,
        ws: Workspace,
        theta: Vec<f64>,
        y: DMatrix<f64>,
    },
}

/// How NLCT evaluates M(q) qdd_d + C(q,qd) qd + g(q) from its model: the exact closed form
/// where the model is a planar chain (as the paper did on its T800), RNEA otherwise. Both
/// give the same torques to rounding; the closed form costs a third of the flops.
#[allow(clippy::large_enum_variant)] // as for Factorization
#[derive(Debug, Clone)]
enum InverseDynamics {
    Planar(PlanarModel),
    Rnea { model: Robot, ws: Workspace },
}

/// Which control law, with its state.
#[derive(Debug, Clone)]
enum Law {
    Pd,
    Nlct(InverseDynamics),
    Anlct {
        adaptation: Adaptation,
        form: Factorization,
    },
}

/// A control law ready to run: gains, model, estimates and scratch memory.
#[derive(Debug, Clone)]
pub struct Controller {
    law: Law,
    gains: Gains,
    /// ANLCT adapts its estimates each cycle unless frozen (a split controller's control node
    /// takes them from its adaptation node instead).
    adapting: bool,
    e: Vec<f64>,
    de: Vec<f64>,
    qd_d: Vec<f64>,
    qdd_d: Vec<f64>,
    signal: Vec<f64>,
}

/// The name a law goes by in configs and logs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum LawKind {
    Pd,
    Nlct,
    Anlct,
}

impl LawKind {
    pub fn as_str(self) -> &'static str {
        match self {
            LawKind::Pd => "pd",
            LawKind::Nlct => "nlct",
            LawKind::Anlct => "anlct",
        }
    }
}

impl Controller {
    fn with_law(law: Law, gains: Gains) -> Self {
        let n = gains.dof();
        Controller {
            law,
            gains,
            adapting: true,
            e: vec![0.0; n],
            de: vec![0.0; n],
            qd_d: vec![0.0; n],
            qdd_d: vec![0.0; n],
            signal: vec![0.0; n],
        }
    }

    pub fn pd(gains: Gains) -> Self {
        Self::with_law(Law::Pd, gains)
    }

    /// NLCT with the controller's own model of the arm (which may differ from the plant),
    /// in the cheapest exact form for that model.
    pub fn nlct(model: Robot, gains: Gains) -> Self {
        match PlanarChain::from_robot(&model) {
            Ok(chain) => {
                assert_eq!(
                    chain.dof(),
                    gains.dof(),
                    "model and gains disagree on the joint count"
                );
                Self::with_law(
                    Law::Nlct(InverseDynamics::Planar(PlanarModel::new(chain, true))),
                    gains,
                )
            }
            Err(_) => Self::nlct_rnea(model, gains),
        }
    }

    /// NLCT evaluated by RNEA whatever the model.
    pub fn nlct_rnea(model: Robot, gains: Gains) -> Self {
        assert_eq!(
            model.dof(),
            gains.dof(),
            "model and gains disagree on the joint count"
        );
        let ws = model.workspace();
        Self::with_law(Law::Nlct(InverseDynamics::Rnea { model, ws }), gains)
    }

    /// ANLCT in the paper's planar form; fails for a robot that is not a planar chain.
    pub fn anlct_planar(
        model: &Robot,
        gains: Gains,
        adaptation: Adaptation,
    ) -> Result<Self, NotPlanar> {
        let chain = PlanarChain::from_robot(model)?;
        let exact = adaptation.initial == InitialEstimate::Model;
        let form = Factorization::Planar(PlanarModel::new(chain, exact));
        Ok(Self::with_law(Law::Anlct { adaptation, form }, gains))
    }

    /// ANLCT in the regressor form, for any URDF arm.
    pub fn anlct_regressor(model: Robot, gains: Gains, adaptation: Adaptation) -> Self {
        let n = model.dof();
        let mut theta = vec![0.0; PARAMETERS_PER_BODY * n];
        if adaptation.initial == InitialEstimate::Model {
            model.inertial_parameters(&mut theta);
        }
        let form = Factorization::Regressor {
            ws: model.workspace(),
            y: DMatrix::zeros(n, PARAMETERS_PER_BODY * n),
            theta,
            model,
        };
        Self::with_law(Law::Anlct { adaptation, form }, gains)
    }

    pub fn kind(&self) -> LawKind {
        match self.law {
            Law::Pd => LawKind::Pd,
            Law::Nlct(_) => LawKind::Nlct,
            Law::Anlct { .. } => LawKind::Anlct,
        }
    }

    pub fn dof(&self) -> usize {
        self.gains.dof()
    }

    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// Copy ANLCT's current parameter estimates into `out` (length
    /// [`Controller::estimate_count`]): M^ then C^, column-major, in the planar form; theta^ in
    /// the regressor form. PD and NLCT have none.
    pub fn write_estimates(&self, out: &mut [f64]) {
        match &self.law {
            Law::Anlct {
                form: Factorization::Planar(p),
                ..
            } => {
                let (head, tail) = out.split_at_mut(p.m_hat.len());
                head.copy_from_slice(p.m_hat.as_slice());
                tail.copy_from_slice(p.c_hat.as_slice());
            }
            Law::Anlct {
                form: Factorization::Regressor { theta, .. },
                ..
            } => out.copy_from_slice(theta),
            _ => {}
        }
    }

    /// Replace ANLCT's estimates (the layout of [`Controller::write_estimates`]).
    pub fn set_estimates(&mut self, values: &[f64]) {
        match &mut self.law {
            Law::Anlct {
                form: Factorization::Planar(p),
                ..
            } => {
                let (head, tail) = values.split_at(p.m_hat.len());
                p.m_hat.as_mut_slice().copy_from_slice(head);
                p.c_hat.as_mut_slice().copy_from_slice(tail);
            }
            Law::Anlct {
                form: Factorization::Regressor { theta, .. },
                ..
            } => theta.copy_from_slice(values),
            _ => {}
        }
    }

    /// Stop adapting: `update` computes the torque from the current estimates only.
    pub fn freeze_adaptation(&mut self) {
        self.adapting = false;
    }

    /// How [`Controller::write_estimates`] lays its values out, for logs.
    pub fn estimate_layout(&self) -> &'static str {
        match &self.law {
            Law::Anlct {
                form: Factorization::Planar(_),
                ..
            } => "planar: M^ (n x (P+1)n) then C^ (n x Pn), each column-major (paper eq. 4-8)",
            Law::Anlct {
                form: Factorization::Regressor { .. },
                ..
            } => {
                "regressor: per body [m, m c_x, m c_y, m c_z, Ixx, Ixy, Ixz, Iyy, Iyz, Izz] about the body frame"
            }
            _ => "none",
        }
    }

    /// Number of values [`Controller::write_estimates`] writes.
    pub fn estimate_count(&self) -> usize {
        match &self.law {
            Law::Anlct {
                form: Factorization::Planar(p),
                ..
            } => p.m_hat.len() + p.c_hat.len(),
            Law::Anlct {
                form: Factorization::Regressor { theta, .. },
                ..
            } => theta.len(),
            _ => 0,
        }
    }

    /// Compute the torque command for this cycle; ANLCT also advances its estimates by
    /// one period (explicit Euler at the control rate, as a transputer would).
    pub fn update(&mut self, input: &ControlInput, tau: &mut [f64]) {
        let n = self.dof();
        debug_assert!(input.q.len() == n && input.qd.len() == n && input.reference.len() == n);
        for i in 0..n {
            let r = &input.reference[i];
            self.e[i] = input.q[i] - r.position;
            self.de[i] = input.qd[i] - r.velocity;
            self.qd_d[i] = r.velocity;
            self.qdd_d[i] = r.acceleration;
        }
        match &mut self.law {
            Law::Pd => tau.fill(0.0),
            Law::Nlct(InverseDynamics::Planar(planar)) => {
                planar.feedforward(input.q, input.qd, &self.qdd_d, tau);
            }
            Law::Nlct(InverseDynamics::Rnea { model, ws }) => {
                model.rnea(ws, input.q, input.qd, &self.qdd_d, Gravity::On, tau);
            }
            Law::Anlct { adaptation, form } => {
                for i in 0..n {
                    self.signal[i] = adaptation.epsilon * self.e[i] + self.de[i];
                }
                anlct(
                    form,
                    adaptation,
                    self.adapting,
                    input,
                    &self.qd_d,
                    &self.qdd_d,
                    &self.signal,
                    tau,
                );
            }
        }
        self.gains.subtract_feedback(&self.e, &self.de, tau);
    }

    /// The part of [`Controller::flops`] that updates ANLCT's estimates (0 for PD and NLCT):
    /// what a split controller's adaptation node computes. The regressor form must evaluate
    /// the regressor there too.
    pub fn adaptation_flops(&self) -> u64 {
        let n = self.dof() as u64;
        match &self.law {
            Law::Anlct {
                form: Factorization::Planar(planar),
                ..
            } => planar.flops(true) - planar.flops(false) + 2 * n,
            Law::Anlct {
                form: Factorization::Regressor { model, .. },
                ..
            } => {
                let cols = (PARAMETERS_PER_BODY * model.dof()) as u64;
                cost::regressor(model.dof()) + 3 * n * cols + 2 * n
            }
            _ => 0,
        }
    }

    /// Floating-point operations per cycle, for the transputer compute-time model.
    pub fn flops(&self) -> u64 {
        let n = self.dof() as u64;
        let errors = 2 * n;
        let law = match &self.law {
            Law::Pd => 0,
            Law::Nlct(InverseDynamics::Planar(planar)) => planar.flops(false),
            Law::Nlct(InverseDynamics::Rnea { model, .. }) => cost::rnea(model.dof()),
            Law::Anlct {
                form: Factorization::Planar(planar),
                ..
            } => planar.flops(true) + 2 * n,
            Law::Anlct {
                form: Factorization::Regressor { model, .. },
                ..
            } => {
                let cols = (PARAMETERS_PER_BODY * model.dof()) as u64;
                cost::regressor(model.dof()) + 2 * n * cols + 3 * n * cols + 2 * n
            }
        };
        errors + law + self.gains.flops()
    }
}

#[allow(clippy::too_many_arguments)]
fn anlct(
    form: &mut Factorization,
    adaptation: &Adaptation,
    adapting: bool,
    input: &ControlInput,
    qd_d: &[f64],
    qdd_d: &[f64],
    signal: &[f64],
    tau: &mut [f64],
) {
    let n = tau.len();
    match form {
        Factorization::Planar(planar) => {
            planar.feedforward(input.q, input.qd, qdd_d, tau);
            if !adapting {
                return;
            }
            // Eq. 7-8 after the torque, so the command uses the estimates of this sample.
            planar.adapt(
                qd_d,
                signal,
                adaptation.gamma_m * input.dt,
                adaptation.gamma_c * input.dt,
            );
        }
        Factorization::Regressor {
            model,
            ws,
            theta,
            y,
        } => {
            model.regressor(ws, input.q, input.qd, qdd_d, Gravity::On, y);
            for i in 0..n {
                tau[i] = (0..theta.len()).map(|k| y[(i, k)] * theta[k]).sum();
            }
            if !adapting {
                return;
            }
            let k = adaptation.gamma_m * input.dt;
            for (col, t) in theta.iter_mut().enumerate() {
                let mut acc = 0.0;
                for i in 0..n {
                    acc += y[(i, col)] * signal[i];
                }
                *t -= k * acc;
            }
        }
    }
}
