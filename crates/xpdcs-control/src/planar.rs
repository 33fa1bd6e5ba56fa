//! The exact factorization M(q) = M^ M~(q), C(q,qd)qd = C^ C~(q,qd) qd of a planar chain of
//! revolute joints with parallel axes (paper eq. 4-5), for any number of links.
//!
//! In absolute link angles theta = L q (L lower-triangular ones) the kinetic energy of such
//! a chain is
//!
//! ```text
//! T = 1/2 sum_a D_a thetad_a^2 + sum_{a<c} K_ac cos(theta_c - theta_a) thetad_a thetad_c
//! ```
//!
//! with constants D_a and K_ac (the "base parameters"). Hence
//!
//! ```text
//! M(q)      = L^T [diag(D) + sum_p K_p cos(phi_p) (e_a e_c^T + e_c e_a^T)] L
//! C(q,qd)qd = L^T sum_p K_p sin(phi_p) (thetad_a^2 e_c - thetad_c^2 e_a),  phi_p = theta_c - theta_a
//! ```
//!
//! over the P = n(n-1)/2 pairs p = (a, c). So, with blocks of n x n,
//!
//! ```text
//! M~(q) = [I; cos(phi_1) I; ...; cos(phi_P) I]                       ((P+1)n x n)
//! M^    = [L^T diag(D) L, K_1 L^T (e_a e_c^T + e_c e_a^T) L, ...]      (n x (P+1)n)
//! C~_p(q,qd) = sin(phi_p) L^T (thetad_a e_c l_a^T - thetad_c e_a l_c^T)  (l_a = row a of L)
//! C^    = [K_1 I, ..., K_P I]                                        (n x nP)
//! ```
//!
//! For two links this is DESIGN.md's factorization: M^ = [a1 a3 2a2 a2; a3 a3 a2 0],
//! C~ = sin(q2) [-qd2 -(qd1+qd2); qd1 0], C^ = a2 I.

use xpdcs_dynamics::Robot;
use xpdcs_dynamics::nalgebra::DMatrix;

/// Why a robot has no planar factorization.
#[derive(Debug, Clone, PartialEq)]
pub struct NotPlanar(pub String);

impl std::fmt::Display for NotPlanar {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// The structure (pairs) and the true base parameters of a planar chain.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarChain {
    dof: usize,
    /// (a, c) with a < c, in a fixed order.
    pairs: Vec<(usize, usize)>,
    /// D_a: the absolute-angle inertia of each link.
    pub diagonal: Vec<f64>,
    /// K_ac per pair.
    pub coupling: Vec<f64>,
}

impl PlanarChain {
    /// Identify D and K from the robot's mass matrix at q = 0 (where every cosine is 1), then
    /// verify the factorization at other states; a robot whose dynamics it does not
    /// reproduce (non-parallel axes, offset centres of mass, gravity in the plane) is refused.
    pub fn from_robot(robot: &Robot) -> Result<Self, NotPlanar> {
        let n = robot.dof();
        if robot.joints.iter().any(|j| !j.kind.is_rotational()) {
            return Err(NotPlanar(format!(
                "robot '{}' has a prismatic joint",
                robot.name
            )));
        }
        let mut ws = robot.workspace();
        let mut m = DMatrix::zeros(n, n);
        robot.mass_matrix(&mut ws, &vec![0.0; n], &mut m);
        // H = L^-T M L^-1; L^-1 is the first-difference matrix.
        let mut l_inv = DMatrix::<f64>::identity(n, n);
        for i in 1..n {
            l_inv[(i, i - 1)] = -1.0;
        }
        let h = l_inv.transpose() * &m * &l_inv;
        let pairs: Vec<(usize, usize)> = (0..n)
            .flat_map(|a| (a + 1..n).map(move |c| (a, c)))
            .collect();
        let chain = PlanarChain {
            dof: n,
            diagonal: (0..n).map(|a| h[(a, a)]).collect(),
            coupling: pairs.iter().map(|&(a, c)| h[(a, c)]).collect(),
            pairs,
        };
        chain.verify(robot)?;
        Ok(chain)
    }

    fn verify(&self, robot: &Robot) -> Result<(), NotPlanar> {
        let n = self.dof;
        let mut ws = robot.workspace();
        let (mut m, mut m_tilde) = (DMatrix::zeros(n, n), DMatrix::zeros(self.m_rows(), n));
        let m_hat = self.m_hat();
        let (mut bias, mut g, mut v) = (vec![0.0; n], vec![0.0; n], vec![0.0; self.c_rows()]);
        let c_hat = self.c_hat();
        let mut scratch = self.scratch();
        // Fixed, irregular states: the check must not depend on a random seed.
        for k in 1..=7 {
            let q: Vec<f64> = (0..n)
                .map(|i| (1.3 * k as f64 + 0.7 * i as f64).sin() * 2.5)
                .collect();
            let qd: Vec<f64> = (0..n)
                .map(|i| (0.9 * k as f64 - 1.1 * i as f64).cos() * 3.0)
                .collect();
            robot.mass_matrix(&mut ws, &q, &mut m);
            self.m_tilde(&q, &mut m_tilde);
            let scale = m.norm().max(1e-12);
            if (&m_hat * &m_tilde - &m).norm() > 1e-9 * scale {
                return Err(NotPlanar(format!(
                    "robot '{}' is not a planar revolute chain with centres of mass on its links: \
                     M(q) is not of the form M^ M~(q)",
                    robot.name
                )));
            }
            robot.bias_torques(&mut ws, &q, &qd, &mut bias);
            self.prepare(&q, &qd, &mut scratch);
            self.c_tilde_times(&scratch, &qd, &mut v);
            let cv = &c_hat * xpdcs_dynamics::nalgebra::DVector::from_column_slice(&v);
            let err: f64 = (0..n)
                .map(|i| (cv[i] - bias[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            if err > 1e-9 * scale * (1.0 + qd.iter().map(|x| x * x).sum::<f64>()) {
                return Err(NotPlanar(format!(
                    "robot '{}': C(q,qd)qd is not of the form C^ C~(q,qd) qd",
                    robot.name
                )));
            }
            robot.gravity_torques(&mut ws, &q, &mut g);
            if g.iter().any(|x| x.abs() > 1e-9 * scale) {
                return Err(NotPlanar(format!(
                    "robot '{}' feels gravity in its plane, which eq. 1 of the paper leaves out",
                    robot.name
                )));
            }
        }
        Ok(())
    }

    pub fn dof(&self) -> usize {
        self.dof
    }

    /// Number of cosine blocks, P + 1.
    pub fn m_blocks(&self) -> usize {
        self.pairs.len() + 1
    }

    /// Rows of M~ ((P+1) n), the columns of M^.
    pub fn m_rows(&self) -> usize {
        self.m_blocks() * self.dof
    }

    /// Rows of C~ (P n), the columns of C^.
    pub fn c_rows(&self) -> usize {
        self.pairs.len() * self.dof
    }

    /// theta_c - theta_a = q_{a+1} + ... + q_c.
    fn relative_angle(q: &[f64], (a, c): (usize, usize)) -> f64 {
        q[a + 1..=c].iter().sum()
    }

    /// The true M^ (n x (P+1)n).
    pub fn m_hat(&self) -> DMatrix<f64> {
        let n = self.dof;
        let l = DMatrix::from_fn(n, n, |i, j| if j <= i { 1.0 } else { 0.0 });
        let mut out = DMatrix::zeros(n, self.m_rows());
        let d = DMatrix::from_diagonal(&xpdcs_dynamics::nalgebra::DVector::from_vec(
            self.diagonal.clone(),
        ));
        out.view_mut((0, 0), (n, n))
            .copy_from(&(l.transpose() * d * &l));
        for (p, (&(a, c), k)) in self.pairs.iter().zip(&self.coupling).enumerate() {
            let mut pattern = DMatrix::zeros(n, n);
            pattern[(a, c)] = 1.0;
            pattern[(c, a)] = 1.0;
            out.view_mut((0, (p + 1) * n), (n, n))
                .copy_from(&(l.transpose() * pattern * &l * *k));
        }
        out
    }

    /// The true C^ (n x Pn).
    pub fn c_hat(&self) -> DMatrix<f64> {
        let n = self.dof;
        let mut out = DMatrix::zeros(n, self.c_rows());
        for (p, k) in self.coupling.iter().enumerate() {
            for i in 0..n {
                out[(i, p * n + i)] = *k;
            }
        }
        out
    }

    /// M~(q) as a matrix ((P+1)n x n).
    pub fn m_tilde(&self, q: &[f64], out: &mut DMatrix<f64>) {
        let n = self.dof;
        out.fill(0.0);
        for i in 0..n {
            out[(i, i)] = 1.0;
        }
        for (p, &pair) in self.pairs.iter().enumerate() {
            let c = Self::relative_angle(q, pair).cos();
            for i in 0..n {
                out[((p + 1) * n + i, i)] = c;
            }
        }
    }

    /// Scratch memory for [`PlanarChain::prepare`].
    pub fn scratch(&self) -> PlanarScratch {
        PlanarScratch {
            cos: vec![0.0; self.pairs.len()],
            sin: vec![0.0; self.pairs.len()],
            absolute_qd: vec![0.0; self.dof],
        }
    }

    /// Everything M~ and C~ need at (q, qd), computed once per cycle: one sine and cosine
    /// per pair and the absolute link velocities.
    pub fn prepare(&self, q: &[f64], qd: &[f64], s: &mut PlanarScratch) {
        for (p, &pair) in self.pairs.iter().enumerate() {
            (s.sin[p], s.cos[p]) = Self::relative_angle(q, pair).sin_cos();
        }
        let mut sum = 0.0;
        for (a, v) in s.absolute_qd.iter_mut().zip(qd) {
            sum += v;
            *a = sum;
        }
    }

    /// M~(q) x without forming M~: the stacked blocks cos(phi_p) x.
    pub fn m_tilde_times(&self, s: &PlanarScratch, x: &[f64], out: &mut [f64]) {
        let n = self.dof;
        out[..n].copy_from_slice(x);
        for (block, c) in out[n..].chunks_exact_mut(n).zip(&s.cos) {
            for (o, xi) in block.iter_mut().zip(x) {
                *o = c * xi;
            }
        }
    }

    /// C~(q, qd) x without forming C~: block p is
    /// sin(phi_p) L^T (thetad_a (L x)_a e_c - thetad_c (L x)_c e_a), thetad = L qd.
    pub fn c_tilde_times(&self, s: &PlanarScratch, x: &[f64], out: &mut [f64]) {
        let n = self.dof;
        let absolute_x = |k: usize| -> f64 { x[..=k].iter().sum() };
        for (p, (&(a, c), block)) in self.pairs.iter().zip(out.chunks_exact_mut(n)).enumerate() {
            let at_c = s.sin[p] * s.absolute_qd[a] * absolute_x(a);
            let at_a = -s.sin[p] * s.absolute_qd[c] * absolute_x(c);
            // L^T y: (L^T y)_i = sum_{k >= i} y_k, with y nonzero at a and c only (a < c).
            for (i, b) in block.iter_mut().enumerate() {
                *b = if i <= a {
                    at_a + at_c
                } else if i <= c {
                    at_c
                } else {
                    0.0
                };
            }
        }
    }
}

/// Per-cycle values shared by M~ and C~ (see [`PlanarChain::prepare`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarScratch {
    cos: Vec<f64>,
    sin: Vec<f64>,
    absolute_qd: Vec<f64>,
}

/// A planar chain with a current M^ and C^ (exact, or estimates being adapted), and the
/// scratch of one control cycle: evaluates eq. 6's feed-forward and eq. 7-8's updates.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarModel {
    pub chain: PlanarChain,
    pub m_hat: DMatrix<f64>,
    pub c_hat: DMatrix<f64>,
    scratch: PlanarScratch,
    /// M~(q) qdd_d, C~(q,qd) qd and C~(q,qd) qd_d of the current cycle.
    w_m: Vec<f64>,
    v_c: Vec<f64>,
    u_c: Vec<f64>,
}

impl PlanarModel {
    /// With the chain's true parameters (`exact`) or zero estimates.
    pub fn new(chain: PlanarChain, exact: bool) -> Self {
        let (m_hat, c_hat) = if exact {
            (chain.m_hat(), chain.c_hat())
        } else {
            (
                DMatrix::zeros(chain.dof(), chain.m_rows()),
                DMatrix::zeros(chain.dof(), chain.c_rows()),
            )
        };
        PlanarModel {
            scratch: chain.scratch(),
            w_m: vec![0.0; chain.m_rows()],
            v_c: vec![0.0; chain.c_rows()],
            u_c: vec![0.0; chain.c_rows()],
            chain,
            m_hat,
            c_hat,
        }
    }

    /// tau = C^ C~(q,qd) qd + M^ M~(q) qdd_d.
    pub fn feedforward(&mut self, q: &[f64], qd: &[f64], qdd_d: &[f64], tau: &mut [f64]) {
        let n = self.chain.dof();
        self.chain.prepare(q, qd, &mut self.scratch);
        self.chain
            .m_tilde_times(&self.scratch, qdd_d, &mut self.w_m);
        self.chain.c_tilde_times(&self.scratch, qd, &mut self.v_c);
        tau.fill(0.0);
        let columns = self.m_hat.as_slice().chunks_exact(n).zip(&self.w_m);
        for (column, w) in columns.chain(self.c_hat.as_slice().chunks_exact(n).zip(&self.v_c)) {
            for (t, m) in tau.iter_mut().zip(column) {
                *t += m * w;
            }
        }
    }

    /// Eq. 7-8 over one period, after [`PlanarModel::feedforward`] of the same cycle:
    /// M^ -= k_m s (M~ qdd_d)^T, C^ -= k_c s (C~ qd_d)^T with s = eps e + e'.
    pub fn adapt(&mut self, qd_d: &[f64], signal: &[f64], k_m: f64, k_c: f64) {
        let n = self.chain.dof();
        self.chain.c_tilde_times(&self.scratch, qd_d, &mut self.u_c);
        let update = |matrix: &mut DMatrix<f64>, regressors: &[f64], k: f64| {
            for (column, w) in matrix.as_mut_slice().chunks_exact_mut(n).zip(regressors) {
                let kw = k * w;
                for (m, s) in column.iter_mut().zip(signal) {
                    *m -= kw * s;
                }
            }
        };
        update(&mut self.m_hat, &self.w_m, k_m);
        update(&mut self.c_hat, &self.u_c, k_c);
    }

    /// Flops of one feed-forward (and, with `adapting`, one update).
    pub fn flops(&self, adapting: bool) -> u64 {
        let n = self.chain.dof() as u64;
        let pairs = (self.chain.m_blocks() - 1) as u64;
        let columns = (self.m_hat.ncols() + self.c_hat.ncols()) as u64;
        // Angle sums and sin/cos per pair, absolute velocities, M~ qdd_d, C~ qd (about 6n
        // per pair), and the product with [M^ C^].
        let feedforward = pairs * (n + 2 * xpdcs_dynamics::cost::TRIG)
            + n
            + pairs * n
            + pairs * 6 * n
            + 2 * n * columns;
        // C~ qd_d and the two rank-one updates.
        let update = pairs * 6 * n + 2 * n * columns + n;
        feedforward + if adapting { update } else { 0 }
    }
}
