//! PID with gravity feedforward: a control law written outside xpdcs, on its public API.
//!
//! ```text
//! tau = s g^(q) - Kp e - Kd e' - Ki I,    I = integral of e dt, each |I_j| <= I_max,j
//! ```
//!
//! with e = q - q_d. NLCT cancels gravity exactly, but evaluates the whole inverse dynamics
//! every cycle: for the PUMA 560 that is RNEA over six bodies, 2748 operations, more than a
//! T800-20 computes in the 1250 us of an 800 Hz period. PD costs 36 operations, and gravity
//! pulls the shoulder and elbow off their references. This law keeps PD's cost near its own:
//! g^ is a closed form in the shoulder and elbow angles, fitted to the controller's model
//! once when the law is built, and the integral action removes what the fit leaves out
//! (the wrist's small share).
//!
//! The cycle's arithmetic is written once, generic over [`Real`], so that a test runs it on
//! [`xpdcs::ops::Counted`] and checks the operation count the law declares.

use xpdcs::nalgebra::{DMatrix, DVector};
use xpdcs::ops::{Real, TRIG};
use xpdcs::{Bound, ConfigError, ControlInput, ControlLaw, LawSetup};

/// `controller.params.ki`: integral gain per joint, N m/(rad s).
pub const KI: Bound = Bound::new(0.0, 1e6, "N m/(rad s)", "0 turns the integral off");
/// `controller.params.integral_limit`: the largest |integral of e| per joint, rad s.
pub const INTEGRAL_LIMIT: Bound = Bound::new(
    1e-9,
    1e3,
    "rad s",
    "anti-windup: Ki times it is the most torque the integral may add",
);
/// `controller.params.gravity`: scale of the gravity feedforward.
pub const GRAVITY: Bound = Bound::new(0.0, 2.0, "", "1 is the model's gravity, 0 none");

/// The joints whose angles the gravity fit depends on.
const SHOULDER: &str = "shoulder";
const ELBOW: &str = "elbow";

/// Functions of the shoulder angle a and the elbow's absolute angle a + b that g^ sums.
const BASIS: usize = 4;

/// PID with a fitted gravity feedforward, over the scalar `S` (`f64` in a run).
#[derive(Debug, Clone)]
pub struct PidGravity<S = f64> {
    kp: Vec<S>,
    kd: Vec<S>,
    ki: Vec<S>,
    limit: Vec<S>,
    /// Per joint, the coefficients of [cos a, sin a, cos(a+b), sin(a+b)], times the scale.
    gravity: Vec<[S; BASIS]>,
    shoulder: usize,
    elbow: usize,
    integral: Vec<S>,
    /// The reference's positions and velocities, copied out each cycle.
    q_d: Vec<S>,
    qd_d: Vec<S>,
}

impl PidGravity {
    /// The law from `[controller]`: diagonal gains, and `params.ki`, `params.integral_limit`
    /// (default 0.05 rad s) and `params.gravity` (default 1).
    pub fn from_config(setup: &LawSetup) -> Result<Self, ConfigError> {
        let n = setup.dof();
        let gains = setup.gains();
        if !gains.is_diagonal() {
            return Err(setup.error(
                "kp_matrix",
                "pid-gravity takes one kp and one kd per joint",
                "give gains.<joint> = { kp, kd } instead of gain matrices",
            ));
        }
        let params = setup.params();
        let ki = params.per_joint("ki", &KI)?;
        let limit = params.per_joint_or("integral_limit", 0.05, &INTEGRAL_LIMIT)?;
        let scale = params.number_or("gravity", 1.0, &GRAVITY)?;
        let joint = |name: &str| {
            setup.model().joint_index(name).ok_or_else(|| {
                setup.error(
                    "law",
                    format!("pid-gravity fits gravity in the angles of joints '{SHOULDER}' and '{ELBOW}'; this robot has no '{name}'"),
                    "use it on an arm with a shoulder and an elbow, such as configs/robots/puma560.urdf",
                )
            })
        };
        let (shoulder, elbow) = (joint(SHOULDER)?, joint(ELBOW)?);
        let fit = fit_gravity(setup.model(), shoulder, elbow);
        Ok(PidGravity {
            kp: (0..n).map(|i| gains.kp[(i, i)]).collect(),
            kd: (0..n).map(|i| gains.kd[(i, i)]).collect(),
            ki,
            limit,
            gravity: fit.iter().map(|c| c.map(|v| scale * v)).collect(),
            shoulder,
            elbow,
            integral: vec![0.0; n],
            q_d: vec![0.0; n],
            qd_d: vec![0.0; n],
        })
    }

    /// The same law over another scalar, e.g. [`xpdcs::ops::Counted`] to count its cycle.
    pub fn to_scalar<T: Real>(&self) -> PidGravity<T> {
        let v = |x: &[f64]| x.iter().map(|&x| T::from(x)).collect();
        PidGravity {
            kp: v(&self.kp),
            kd: v(&self.kd),
            ki: v(&self.ki),
            limit: v(&self.limit),
            gravity: self.gravity.iter().map(|c| c.map(T::from)).collect(),
            shoulder: self.shoulder,
            elbow: self.elbow,
            integral: v(&self.integral),
            q_d: v(&self.q_d),
            qd_d: v(&self.qd_d),
        }
    }
}

impl<S: Real> PidGravity<S> {
    /// One cycle: `q`, `qd` measured, `q_d`, `qd_d` the reference, `dt` since the last.
    pub fn cycle(&mut self, q: &[S], qd: &[S], q_d: &[S], qd_d: &[S], dt: S, tau: &mut [S]) {
        let a = q[self.shoulder];
        let (sin_a, cos_a) = a.sin_cos();
        let (sin_ab, cos_ab) = (a + q[self.elbow]).sin_cos();
        let basis = [cos_a, sin_a, cos_ab, sin_ab];
        for j in 0..tau.len() {
            let e = q[j] - q_d[j];
            let de = qd[j] - qd_d[j];
            // Anti-windup: the integral stops growing at its limit.
            let mut integral = self.integral[j] + e * dt;
            let low = -self.limit[j];
            if integral > self.limit[j] {
                integral = self.limit[j];
            } else if integral < low {
                integral = low;
            }
            self.integral[j] = integral;
            let c = &self.gravity[j];
            let g = c[0] * basis[0] + c[1] * basis[1] + c[2] * basis[2] + c[3] * basis[3];
            tau[j] = g - (self.kp[j] * e + self.kd[j] * de + self.ki[j] * integral);
        }
    }
}

/// Operations of [`PidGravity::cycle`] for `dof` joints: the elbow's absolute angle (1),
/// four sines and cosines, and per joint the errors (2), the integral and its lower limit
/// (3), g^ (7) and the feedback (6).
pub fn cycle_ops(dof: usize) -> u64 {
    1 + 4 * TRIG + dof as u64 * (2 + 2 + 1 + 7 + 6)
}

impl ControlLaw for PidGravity {
    fn dof(&self) -> usize {
        self.kp.len()
    }

    fn update(&mut self, input: &ControlInput, tau: &mut [f64]) {
        // Scratch sized when the law was built: the 800 Hz path allocates nothing.
        let (mut q_d, mut qd_d) = (
            std::mem::take(&mut self.q_d),
            std::mem::take(&mut self.qd_d),
        );
        for (j, r) in input.reference.iter().enumerate() {
            q_d[j] = r.position;
            qd_d[j] = r.velocity;
        }
        self.cycle(input.q, input.qd, &q_d, &qd_d, input.dt, tau);
        (self.q_d, self.qd_d) = (q_d, qd_d);
    }

    fn ops(&self) -> u64 {
        cycle_ops(self.dof())
    }
}

/// Least squares of the model's gravity torques over a grid of shoulder and elbow angles
/// (the other joints at 0) on the basis [cos a, sin a, cos(a+b), sin(a+b)]: exact for the
/// upper arm and forearm, which gravity turns about parallel axes.
fn fit_gravity(model: &xpdcs::Robot, shoulder: usize, elbow: usize) -> Vec<[f64; BASIS]> {
    let n = model.dof();
    let mut ws = model.workspace();
    let steps = 24;
    let angle =
        |k: usize| -std::f64::consts::PI + 2.0 * std::f64::consts::PI * k as f64 / steps as f64;
    let mut rows = Vec::new();
    let mut torques = Vec::new();
    let (mut q, mut g) = (vec![0.0; n], vec![0.0; n]);
    for i in 0..steps {
        for k in 0..steps {
            let (a, b) = (angle(i), angle(k));
            q[shoulder] = a;
            q[elbow] = b;
            model.gravity_torques(&mut ws, &q, &mut g);
            rows.push([a.cos(), a.sin(), (a + b).cos(), (a + b).sin()]);
            torques.push(g.clone());
        }
    }
    let a = DMatrix::from_fn(rows.len(), BASIS, |r, c| rows[r][c]);
    let svd = a.svd(true, true);
    (0..n)
        .map(|j| {
            let b = DVector::from_iterator(torques.len(), torques.iter().map(|t| t[j]));
            let x = svd
                .solve(&b, 1e-12)
                .expect("the SVD was computed with U and V");
            [x[0], x[1], x[2], x[3]]
        })
        .collect()
}
