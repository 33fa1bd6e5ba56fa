//! The paper's three control laws (section 5.2), with positive gains:
//!
//! - PD, eq. 2:    tau = -Kd (qd - qd_d) - Kp (q - q_d)
//! - NLCT, eq. 3:  tau = C(q,qd)qd + M(q) qdd_d - Kd e' - Kp e     (+ g(q) where there is gravity)
//! - ANLCT, eq. 6: tau = C^ C~(q,qd) qd + M^ M~(q) qdd_d - Kd e' - Kp e,
//!   with eq. 7-8: dM^/dt = -G_M (eps e + e') [M~ qdd_d]^T, dC^/dt = -G_C (eps e + e') [C~ qd_d]^T.
//!
//! The paper writes K_paper = -K. Each law is a [`ControlLaw`] like any user's, registered
//! under [`PD`], [`NLCT`] and [`ANLCT`] in [`crate::Laws::builtin`]. Every law keeps its
//! scratch vectors, so an update never allocates.

use xpdcs_dynamics::nalgebra::{DMatrix, DVector};
use xpdcs_dynamics::{Gravity, PARAMETERS_PER_BODY, Robot, Workspace, cost};

use crate::law::{ControlInput, ControlLaw, Controller};
use crate::ops::Real;
use crate::planar::{NotPlanar, PlanarChain, PlanarModel};

/// PD's registered name.
pub const PD: &str = "pd";
/// NLCT's registered name.
pub const NLCT: &str = "nlct";
/// ANLCT's registered name.
pub const ANLCT: &str = "anlct";

/// Position and velocity gains, diagonal or full.
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    /// Position gains, N m/rad, n x n.
    pub kp: DMatrix<f64>,
    /// Velocity gains, N m s/rad, n x n.
    pub kd: DMatrix<f64>,
    diagonal: bool,
}

impl Gains {
    /// One kp and one kd per joint, in chain order.
    ///
    /// # Panics
    /// If `kp` and `kd` differ in length.
    pub fn diagonal(kp: &[f64], kd: &[f64]) -> Self {
        assert_eq!(kp.len(), kd.len(), "one kp and one kd per joint");
        Gains {
            kp: DMatrix::from_diagonal(&DVector::from_column_slice(kp)),
            kd: DMatrix::from_diagonal(&DVector::from_column_slice(kd)),
            diagonal: true,
        }
    }

    /// Full gain matrices, rows and columns in chain order.
    ///
    /// # Panics
    /// If they are not both n x n.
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

    /// Joints the gains act on.
    pub fn dof(&self) -> usize {
        self.kp.nrows()
    }

    /// Whether both matrices are diagonal (the feedback then costs 4 n operations, not 4 n^2).
    pub fn is_diagonal(&self) -> bool {
        self.diagonal
    }

    /// tau -= Kd de + Kp e: the feedback every built-in law ends with.
    pub fn subtract_feedback(&self, e: &[f64], de: &[f64], tau: &mut [f64]) {
        feedback(
            self.kp.as_slice(),
            self.kd.as_slice(),
            self.diagonal,
            e,
            de,
            tau,
        );
    }

    /// Operations of [`Gains::subtract_feedback`] (`tests/ops.rs` counts them).
    pub fn ops(&self) -> u64 {
        let n = self.dof() as u64;
        if self.diagonal { 4 * n } else { 4 * n * n + n }
    }
}

/// tau -= Kd de + Kp e with column-major n x n gains, over any [`Real`]: the arithmetic of
/// [`Gains::subtract_feedback`], which `tests/ops.rs` runs on a counting scalar.
pub fn feedback<S: Real>(kp: &[S], kd: &[S], diagonal: bool, e: &[S], de: &[S], tau: &mut [S]) {
    let n = tau.len();
    if diagonal {
        // The diagonal is every (n + 1)th entry; iterators spare the bounds checks.
        let diagonal = kp.iter().step_by(n + 1).zip(kd.iter().step_by(n + 1));
        for (((t, (&p, &d)), &e), &de) in tau.iter_mut().zip(diagonal).zip(e).zip(de) {
            *t -= d * de + p * e;
        }
    } else {
        for i in 0..n {
            let mut acc = S::from(0.0);
            for j in 0..n {
                let ij = j * n + i;
                acc += kd[ij] * de[j] + kp[ij] * e[j];
            }
            tau[i] -= acc;
        }
    }
}

/// Where ANLCT's estimates start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitialEstimate {
    /// At zero: the controller knows nothing of the inertias.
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
    /// Where the estimates start.
    pub initial: InitialEstimate,
}

/// The tracking errors and the reference's derivatives of one cycle, kept by a law so that
/// its update does not allocate.
#[derive(Debug, Clone)]
pub struct Tracking {
    /// e = q - q_d.
    pub e: Vec<f64>,
    /// e' = qd - qd_d.
    pub de: Vec<f64>,
    /// The reference's velocity.
    pub qd_d: Vec<f64>,
    /// The reference's acceleration.
    pub qdd_d: Vec<f64>,
}

impl Tracking {
    /// Room for `dof` joints.
    pub fn new(dof: usize) -> Self {
        Tracking {
            e: vec![0.0; dof],
            de: vec![0.0; dof],
            qd_d: vec![0.0; dof],
            qdd_d: vec![0.0; dof],
        }
    }

    /// This cycle's errors and reference derivatives.
    #[inline]
    pub fn measure(&mut self, input: &ControlInput) {
        let n = self.e.len();
        debug_assert!(input.q.len() == n && input.qd.len() == n && input.reference.len() == n);
        for i in 0..n {
            let r = &input.reference[i];
            self.e[i] = input.q[i] - r.position;
            self.de[i] = input.qd[i] - r.velocity;
            self.qd_d[i] = r.velocity;
            self.qdd_d[i] = r.acceleration;
        }
    }

    /// Operations of [`Tracking::measure`]: two subtractions a joint.
    pub fn ops(&self) -> u64 {
        2 * self.e.len() as u64
    }
}

/// PD, eq. 2: tau = -Kd (qd - qd_d) - Kp (q - q_d). NLCT and ANLCT are PD with a
/// feedforward added: they hold one for their feedback.
#[derive(Debug, Clone)]
pub struct Pd {
    gains: Gains,
    tracking: Tracking,
}

impl Pd {
    /// PD with these gains.
    pub fn new(gains: Gains) -> Self {
        Pd {
            tracking: Tracking::new(gains.dof()),
            gains,
        }
    }

    /// tau -= Kd e' + Kp e, with this cycle's errors (measured first).
    fn feed_back(&self, tau: &mut [f64]) {
        self.gains
            .subtract_feedback(&self.tracking.e, &self.tracking.de, tau);
    }
}

impl ControlLaw for Pd {
    fn dof(&self) -> usize {
        self.gains.dof()
    }

    fn update(&mut self, input: &ControlInput, tau: &mut [f64]) {
        self.tracking.measure(input);
        tau.fill(0.0);
        self.feed_back(tau);
    }

    fn ops(&self) -> u64 {
        self.tracking.ops() + self.gains.ops()
    }
}

/// How NLCT evaluates M(q) qdd_d + C(q,qd) qd + g(q) from its model: the exact closed form
/// where the model is a planar chain (as the paper did on its T800), RNEA otherwise. Both
/// give the same torques to rounding; the closed form costs a third of the flops.
// One per controller, a few hundred bytes: stored inline, the cycle needs no indirection.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
enum InverseDynamics {
    Planar(PlanarModel),
    Rnea { model: Robot, ws: Workspace },
}

/// NLCT, eq. 3: tau = C(q,qd)qd + M(q) qdd_d - Kd e' - Kp e (+ g(q) where there is gravity),
/// with the controller's own model of the arm (which may differ from the plant).
#[derive(Debug, Clone)]
pub struct Nlct {
    dynamics: InverseDynamics,
    pd: Pd,
}

impl Nlct {
    /// NLCT in the cheapest exact form for `model`.
    ///
    /// # Panics
    /// If `model` and `gains` disagree on the joint count.
    pub fn new(model: Robot, gains: Gains) -> Self {
        match PlanarChain::from_robot(&model) {
            Ok(chain) => {
                assert_eq!(
                    chain.dof(),
                    gains.dof(),
                    "model and gains disagree on the joint count"
                );
                Self::with(
                    InverseDynamics::Planar(PlanarModel::new(chain, true)),
                    gains,
                )
            }
            Err(_) => Self::rnea(model, gains),
        }
    }

    /// NLCT evaluated by RNEA whatever the model.
    ///
    /// # Panics
    /// If `model` and `gains` disagree on the joint count.
    pub fn rnea(model: Robot, gains: Gains) -> Self {
        assert_eq!(
            model.dof(),
            gains.dof(),
            "model and gains disagree on the joint count"
        );
        let ws = model.workspace();
        Self::with(InverseDynamics::Rnea { model, ws }, gains)
    }

    fn with(dynamics: InverseDynamics, gains: Gains) -> Self {
        Nlct {
            dynamics,
            pd: Pd::new(gains),
        }
    }
}

impl ControlLaw for Nlct {
    fn dof(&self) -> usize {
        self.pd.dof()
    }

    fn update(&mut self, input: &ControlInput, tau: &mut [f64]) {
        self.pd.tracking.measure(input);
        let qdd_d = &self.pd.tracking.qdd_d;
        match &mut self.dynamics {
            InverseDynamics::Planar(planar) => planar.feedforward(input.q, input.qd, qdd_d, tau),
            InverseDynamics::Rnea { model, ws } => {
                model.rnea(ws, input.q, input.qd, qdd_d, Gravity::On, tau)
            }
        }
        self.pd.feed_back(tau);
    }

    fn ops(&self) -> u64 {
        let law = match &self.dynamics {
            InverseDynamics::Planar(planar) => planar.flops(false),
            InverseDynamics::Rnea { model, .. } => cost::rnea(model.dof()),
        };
        law + self.pd.ops()
    }
}

/// How ANLCT factors the dynamics.
#[allow(clippy::large_enum_variant)] // as for InverseDynamics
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

/// ANLCT, eq. 6-8: tau = C^ C~(q,qd) qd + M^ M~(q) qdd_d - Kd e' - Kp e, with
/// dM^/dt = -G_M (eps e + e') [M~ qdd_d]^T and dC^/dt = -G_C (eps e + e') [C~ qd_d]^T.
#[derive(Debug, Clone)]
pub struct Anlct {
    form: Factorization,
    adaptation: Adaptation,
    /// Adapts each cycle unless frozen (a split controller's control node takes its
    /// estimates from its adaptation node instead).
    adapting: bool,
    pd: Pd,
    signal: Vec<f64>,
}

impl Anlct {
    /// ANLCT in the paper's planar form; fails for a robot that is not a planar chain.
    pub fn planar(model: &Robot, gains: Gains, adaptation: Adaptation) -> Result<Self, NotPlanar> {
        let chain = PlanarChain::from_robot(model)?;
        let exact = adaptation.initial == InitialEstimate::Model;
        let form = Factorization::Planar(PlanarModel::new(chain, exact));
        Ok(Self::with(form, gains, adaptation))
    }

    /// ANLCT in the regressor form, for any URDF arm.
    pub fn regressor(model: Robot, gains: Gains, adaptation: Adaptation) -> Self {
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
        Self::with(form, gains, adaptation)
    }

    fn with(form: Factorization, gains: Gains, adaptation: Adaptation) -> Self {
        let n = gains.dof();
        Anlct {
            form,
            adaptation,
            adapting: true,
            pd: Pd::new(gains),
            signal: vec![0.0; n],
        }
    }

    /// The torque from the estimates, then (when adapting) eq. 7-8, so that the command
    /// uses the estimates of this sample.
    fn feedforward_and_adapt(&mut self, input: &ControlInput, tau: &mut [f64]) {
        let n = tau.len();
        let Tracking { qd_d, qdd_d, .. } = &self.pd.tracking;
        match &mut self.form {
            Factorization::Planar(planar) => {
                planar.feedforward(input.q, input.qd, qdd_d, tau);
                if self.adapting {
                    planar.adapt(
                        qd_d,
                        &self.signal,
                        self.adaptation.gamma_m * input.dt,
                        self.adaptation.gamma_c * input.dt,
                    );
                }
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
                if self.adapting {
                    let k = self.adaptation.gamma_m * input.dt;
                    for (col, t) in theta.iter_mut().enumerate() {
                        let mut acc = 0.0;
                        for i in 0..n {
                            acc += y[(i, col)] * self.signal[i];
                        }
                        *t -= k * acc;
                    }
                }
            }
        }
    }
}

impl ControlLaw for Anlct {
    fn dof(&self) -> usize {
        self.pd.dof()
    }

    fn update(&mut self, input: &ControlInput, tau: &mut [f64]) {
        self.pd.tracking.measure(input);
        let Tracking { e, de, .. } = &self.pd.tracking;
        for i in 0..e.len() {
            self.signal[i] = self.adaptation.epsilon * e[i] + de[i];
        }
        self.feedforward_and_adapt(input, tau);
        self.pd.feed_back(tau);
    }

    fn ops(&self) -> u64 {
        let n = self.dof() as u64;
        let law = match &self.form {
            Factorization::Planar(planar) => planar.flops(true) + 2 * n,
            Factorization::Regressor { model, .. } => {
                let cols = (PARAMETERS_PER_BODY * model.dof()) as u64;
                cost::regressor(model.dof()) + 2 * n * cols + 3 * n * cols + 2 * n
            }
        };
        law + self.pd.ops()
    }

    /// What updates the estimates; the regressor form must evaluate the regressor there too.
    fn adaptation_ops(&self) -> u64 {
        let n = self.dof() as u64;
        match &self.form {
            Factorization::Planar(planar) => planar.flops(true) - planar.flops(false) + 2 * n,
            Factorization::Regressor { model, .. } => {
                let cols = (PARAMETERS_PER_BODY * model.dof()) as u64;
                cost::regressor(model.dof()) + 3 * n * cols + 2 * n
            }
        }
    }

    /// M^ then C^, column-major, in the planar form; theta^ in the regressor form.
    fn estimate_count(&self) -> usize {
        match &self.form {
            Factorization::Planar(p) => p.m_hat.len() + p.c_hat.len(),
            Factorization::Regressor { theta, .. } => theta.len(),
        }
    }

    fn write_estimates(&self, out: &mut [f64]) {
        match &self.form {
            Factorization::Planar(p) => {
                let (head, tail) = out.split_at_mut(p.m_hat.len());
                head.copy_from_slice(p.m_hat.as_slice());
                tail.copy_from_slice(p.c_hat.as_slice());
            }
            Factorization::Regressor { theta, .. } => out.copy_from_slice(theta),
        }
    }

    fn estimate_layout(&self) -> &str {
        match &self.form {
            Factorization::Planar(_) => {
                "planar: M^ (n x (P+1)n) then C^ (n x Pn), each column-major (paper eq. 4-8)"
            }
            Factorization::Regressor { .. } => {
                "regressor: per body [m, m c_x, m c_y, m c_z, Ixx, Ixy, Ixz, Iyy, Iyz, Izz] about the body frame"
            }
        }
    }

    fn freeze_adaptation(&mut self) {
        self.adapting = false;
    }

    fn set_estimates(&mut self, values: &[f64]) {
        match &mut self.form {
            Factorization::Planar(p) => {
                let (head, tail) = values.split_at(p.m_hat.len());
                p.m_hat.as_mut_slice().copy_from_slice(head);
                p.c_hat.as_mut_slice().copy_from_slice(tail);
            }
            Factorization::Regressor { theta, .. } => theta.copy_from_slice(values),
        }
    }
}

/// The paper's laws by name, for code that builds them directly (tests, benches).
impl Controller {
    /// PD, named [`PD`].
    pub fn pd(gains: Gains) -> Self {
        Controller::new(PD, Box::new(Pd::new(gains)))
    }

    /// NLCT, named [`NLCT`], in the cheapest exact form for `model` ([`Nlct::new`]).
    pub fn nlct(model: Robot, gains: Gains) -> Self {
        Controller::new(NLCT, Box::new(Nlct::new(model, gains)))
    }

    /// NLCT by RNEA whatever the model ([`Nlct::rnea`]).
    pub fn nlct_rnea(model: Robot, gains: Gains) -> Self {
        Controller::new(NLCT, Box::new(Nlct::rnea(model, gains)))
    }

    /// ANLCT in the paper's planar form ([`Anlct::planar`]).
    pub fn anlct_planar(
        model: &Robot,
        gains: Gains,
        adaptation: Adaptation,
    ) -> Result<Self, NotPlanar> {
        Ok(Controller::new(
            ANLCT,
            Box::new(Anlct::planar(model, gains, adaptation)?),
        ))
    }

    /// ANLCT in the regressor form ([`Anlct::regressor`]).
    pub fn anlct_regressor(model: Robot, gains: Gains, adaptation: Adaptation) -> Self {
        Controller::new(ANLCT, Box::new(Anlct::regressor(model, gains, adaptation)))
    }
}
