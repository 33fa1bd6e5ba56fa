//! The rigid arm, integrated either by rapier (a reduced-coordinate multibody) or by RK4 on
//! the dynamics crate (the accuracy oracle). Both take joint torques held over one step.
//!
//! rapier's own step is semi-implicit Euler: first order, its velocity the leapfrog's, half
//! a step behind the positions (which a controller reads as a delay), and its mass matrix
//! augmented by dt times the Coriolis and gyroscopic derivatives. By default rapier is
//! used for its dynamics only: a rapier step of 1e-12 s ([`EVALUATION_DT`])
//! computes the multibody's accelerations at the state it is given, with the dt-dependent
//! terms vanished, and the arm is integrated from those by a second-order scheme that
//! evaluates once per step (velocity Verlet with a predicted end velocity):
//!
//! ```text
//! v_half = v0 + h a0 / 2,   q1 = q0 + h v_half,   a1 = a(q1, v0 + h a0),   v1 = v_half + h a1 / 2
//! ```
//!
//! a1 is the next step's a0 (its velocity differs from v1 by O(h^2), which leaves the
//! scheme second order). When the torques change between steps (a command landed), the
//! next step's a0 moves by M^-1 (tau' - tau), solved with the LU of rapier's own mass matrix
//! from that evaluation: accelerations are affine in the torques. So a step of any length
//! costs one rapier step (EXPERIMENTS.md, "Plant accuracy and cost"), and so does a step
//! with torque changes inside it ([`RapierArm::step_folded`]).

use rapier3d_f64::math::{Matrix, Pose, Rotation, Vector};
use rapier3d_f64::prelude::{
    GenericJointBuilder, JointAxesMask, MassProperties, MultibodyLinkId, PhysicsWorld,
    RigidBodyBuilder, RigidBodyHandle,
};
use xpdcs_dynamics::nalgebra::{DMatrix, Isometry3, Matrix3, Vector3};
use xpdcs_dynamics::{Gravity, JointKind, Robot, Workspace};

/// Which integrator moves the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArmModel {
    /// rapier's multibody dynamics, integrated at second order with one evaluation a step.
    Rapier,
    /// rapier's multibody, rapier's own step (semi-implicit Euler, first order).
    RapierEuler,
    /// RK4 on the dynamics crate: the oracle.
    Analytic,
}

impl ArmModel {
    /// The name `[plant] model` gives it.
    pub fn as_str(self) -> &'static str {
        match self {
            ArmModel::Rapier => "rapier",
            ArmModel::RapierEuler => "rapier-euler",
            ArmModel::Analytic => "analytic",
        }
    }
}

fn vector(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

fn pose(iso: &Isometry3<f64>) -> Pose {
    let q = iso.rotation;
    Pose::from_parts(
        vector(&iso.translation.vector),
        Rotation::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

fn matrix(m: &Matrix3<f64>) -> Matrix {
    // glam is column-major.
    Matrix::from_cols_array(&[
        m[(0, 0)],
        m[(1, 0)],
        m[(2, 0)],
        m[(0, 1)],
        m[(1, 1)],
        m[(2, 1)],
        m[(0, 2)],
        m[(1, 2)],
        m[(2, 2)],
    ])
}

/// Mass, centre of mass and inertia about it, from a body's spatial inertia.
fn mass_properties(inertia: &xpdcs_dynamics::spatial::Inertia) -> MassProperties {
    let m = inertia.mass;
    let com = inertia.first_moment / m;
    let c = xpdcs_dynamics::spatial::skew(&com);
    let about_com = inertia.rotational + c * c * m;
    MassProperties::with_inertia_matrix(vector(&com), m, matrix(&about_com))
}

/// The length of the rapier step that evaluates the accelerations: short enough that the
/// dt-scaled terms rapier adds to its mass matrix (implicit Coriolis and gyroscopic forces)
/// are about 1e-12 of it, and that rapier skips its energy guard (which needs
/// dt max|v| >= 1e-3); positive, because rapier skips the dynamics of a step of zero.
pub const EVALUATION_DT: f64 = 1e-12;

/// The arm as a rapier multibody. Joint torques become equal and opposite body torques (or
/// forces at the joint, for prismatic joints): rapier has no generalized-force input.
pub struct RapierArm {
    world: PhysicsWorld,
    base: RigidBodyHandle,
    bodies: Vec<RigidBodyHandle>,
    links: Vec<MultibodyLinkId>,
    kinds: Vec<JointKind>,
    axes: Vec<Vector>,
    /// Each joint's index in rapier's generalized coordinates.
    dofs: Vec<usize>,
    /// Take rapier's own steps (`ArmModel::RapierEuler`) instead of evaluating its dynamics.
    own_step: bool,
    /// The state (q, qd); for rapier's own steps, a copy of rapier's.
    q: Vec<f64>,
    qd: Vec<f64>,
    /// The acceleration at the state (with the predicted velocity) under `accel_tau`.
    accel: Vec<f64>,
    accel_tau: Vec<f64>,
    accel_valid: bool,
    /// Scratch: half-step velocity, the end state evaluated, M^-1 dtau in rapier's order.
    v_half: Vec<f64>,
    q_end: Vec<f64>,
    qd_end: Vec<f64>,
    dtau: rapier3d_f64::na::DVector<f64>,
    /// Scratch of a folded step: what its torque changes add to the end position, the
    /// predicted end velocity and the end velocity.
    fold_q: Vec<f64>,
    fold_v: Vec<f64>,
    fold_trapezoid: Vec<f64>,
}

impl std::fmt::Debug for RapierArm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RapierArm")
            .field("dof", &self.bodies.len())
            .finish_non_exhaustive()
    }
}

/// The multibody link of each body.
fn link_ids(world: &PhysicsWorld, bodies: &[RigidBodyHandle]) -> Vec<MultibodyLinkId> {
    bodies
        .iter()
        .map(|b| {
            *world
                .multibody_joints
                .rigid_body_link(*b)
                .expect("every body is a multibody link")
        })
        .collect()
}

impl RapierArm {
    /// `own_step`: advance with rapier's own steps of at most `substep` (semi-implicit
    /// Euler), instead of the second-order scheme on rapier's accelerations.
    pub fn new(robot: &Robot, gravity: bool, substep: f64, own_step: bool) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = if gravity {
            vector(&robot.gravity)
        } else {
            Vector::ZERO
        };
        world.integration_parameters.dt = if own_step { substep } else { EVALUATION_DT };
        // One solver pass per step: the plant's own steps set the resolution, so torques
        // can change at any step boundary.
        world.integration_parameters.num_solver_iterations = 1;
        let base = world.insert_body(RigidBodyBuilder::fixed());
        let mut parent = base;
        let mut bodies = Vec::new();
        for joint in &robot.joints {
            let body = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .additional_mass_properties(mass_properties(&joint.inertia))
                    .can_sleep(false),
            );
            // Joint frames whose x is the URDF axis: child = parent * origin * Rot(axis, q).
            let align = Rotation::from_rotation_arc(Vector::X, vector(&joint.axis));
            let origin = pose(&joint.origin);
            let frame1 = Pose::from_parts(origin.translation, origin.rotation * align);
            let frame2 = Pose::from_parts(Vector::ZERO, align);
            let locked = match joint.kind {
                JointKind::Prismatic => JointAxesMask::LOCKED_PRISMATIC_AXES,
                _ => JointAxesMask::LOCKED_REVOLUTE_AXES,
            };
            let built = GenericJointBuilder::new(locked)
                .local_frame1(frame1)
                .local_frame2(frame2)
                .contacts_enabled(false)
                .build();
            world
                .insert_multibody_joint(parent, body, built)
                .expect("a serial chain forms no loop");
            bodies.push(body);
            parent = body;
        }
        let n = robot.dof();
        let mut arm = RapierArm {
            links: Vec::new(),
            dofs: Vec::new(),
            kinds: robot.joints.iter().map(|j| j.kind).collect(),
            own_step,
            q: vec![0.0; n],
            qd: vec![0.0; n],
            accel: vec![0.0; n],
            accel_tau: vec![0.0; n],
            accel_valid: false,
            v_half: vec![0.0; n],
            q_end: vec![0.0; n],
            qd_end: vec![0.0; n],
            dtau: rapier3d_f64::na::DVector::zeros(n),
            fold_q: vec![0.0; n],
            fold_v: vec![0.0; n],
            fold_trapezoid: vec![0.0; n],
            axes: robot.joints.iter().map(|j| vector(&j.axis)).collect(),
            world,
            base,
            bodies,
        };
        arm.links = link_ids(&arm.world, &arm.bodies);
        let mb_index = arm.links[0].multibody;
        let world = &mut arm.world;
        let mb = world
            .multibody_joints
            .get_multibody_mut(mb_index)
            .expect("the arm's multibody");
        mb.forward_kinematics(&world.bodies, true);
        mb.damping_mut().fill(0.0); // rapier damps every DoF by 0.1 by default
        mb.set_self_contacts_enabled(false);
        // Collapsing the fixed root renumbers the links: look them up again.
        arm.links = link_ids(&arm.world, &arm.bodies);
        // rapier's first step after the multibody is built gets its velocity-dependent
        // accelerations wrong (measured: 0.9 % off the articulated-body algorithm for a
        // prismatic joint riding a revolute one, moving); every later step agrees. So it
        // takes that step here, at rest, where it moves nothing that `set_state` keeps.
        let dt = arm.world.integration_parameters.dt;
        arm.world.integration_parameters.dt = EVALUATION_DT;
        arm.world.step();
        arm.world.integration_parameters.dt = dt;
        let mb = &arm.world.multibody_joints[arm.links[0].multibody];
        arm.dofs = arm
            .links
            .iter()
            .map(|l| mb.link(l.id).expect("link exists").assembly_id())
            .collect();
        arm
    }

    fn coordinate(kind: JointKind) -> usize {
        // A revolute joint's free coordinate is AngX (index 3), a prismatic joint's LinX.
        if kind.is_rotational() { 3 } else { 0 }
    }

    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) {
        self.q.copy_from_slice(q);
        self.qd.copy_from_slice(qd);
        self.accel_valid = false;
        self.put_state(q, qd);
    }

    /// Give rapier's multibody the state (q, qd), with its bodies' poses.
    fn put_state(&mut self, q: &[f64], qd: &[f64]) {
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.links[0].multibody)
            .expect("the arm's multibody");
        for (i, link_id) in self.links.iter().enumerate() {
            let link = mb.link_mut(link_id.id).expect("link exists");
            let current = link.joint.coords()[Self::coordinate(self.kinds[i])];
            link.joint.apply_displacement(&[q[i] - current]);
            mb.generalized_velocity_mut()[self.dofs[i]] = qd[i];
        }
        // The world mass properties too: rapier's step reads them before it refreshes
        // them (without, a prismatic joint riding a revolute one drifts at first order).
        mb.forward_kinematics(&self.world.bodies, true);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
    }

    pub fn state(&self, q: &mut [f64], qd: &mut [f64]) {
        q.copy_from_slice(&self.q);
        qd.copy_from_slice(&self.qd);
    }

    /// rapier's state after its own step.
    fn read_state(&mut self) {
        let mb = &self.world.multibody_joints[self.links[0].multibody];
        for (i, link_id) in self.links.iter().enumerate() {
            let link = mb.link(link_id.id).expect("link exists");
            self.q[i] = link.joint.coords()[Self::coordinate(self.kinds[i])];
            self.qd[i] = mb.joint_velocity(link)[0];
        }
    }

    /// Advance `h` with the joint torques `tau` held.
    pub fn step(&mut self, tau: &[f64], h: f64) {
        if self.own_step {
            self.world.integration_parameters.dt = h;
            self.apply_torques(tau);
            self.world.step();
            self.read_state();
            return;
        }
        if !self.accel_valid {
            self.evaluate_here(tau);
        } else if self.accel_tau != tau {
            self.retorque(tau);
        }
        for i in 0..self.q.len() {
            let a0 = self.accel[i];
            self.v_half[i] = self.qd[i] + 0.5 * h * a0;
            self.q_end[i] = self.q[i] + h * self.v_half[i];
            self.qd_end[i] = self.qd[i] + h * a0;
        }
        let (q_end, qd_end) = (
            std::mem::take(&mut self.q_end),
            std::mem::take(&mut self.qd_end),
        );
        self.evaluate(&q_end, &qd_end, tau);
        for i in 0..self.q.len() {
            self.q[i] = q_end[i];
            self.qd[i] = self.v_half[i] + 0.5 * h * self.accel[i];
        }
        (self.q_end, self.qd_end) = (q_end, qd_end);
    }

    /// Whether [`RapierArm::step_folded`] takes torque changes inside a step in one
    /// evaluation: on rapier's dynamics, not on its own steps.
    pub fn folds(&self) -> bool {
        !self.own_step
    }

    /// Advance `h` under torques that change inside the step: `taus` holds one torque vector
    /// per segment (n each, in order), segment `s` starting `starts[s]` s into the step
    /// (`starts[0]` = 0). One rapier evaluation, as a step of constant torque costs.
    ///
    /// Accelerations are affine in the torques, so a change dtau at r before the step's end
    /// adds M0^-1 dtau r^2 / 2 to the end position and M0^-1 dtau r to the predicted end
    /// velocity, with M0 the mass matrix at the step's start (the LU of the last
    /// evaluation). The end velocity integrates M^-1 over the step as the trapezoid does,
    /// M^-1 linear from M0^-1 to M1^-1 (the end evaluation's): the change's share is
    /// (r^2 / 2h) M0^-1 dtau + (r - r^2 / 2h) M1^-1 dtau, of which the trapezoid's a1 (under
    /// the last torques) already holds (h / 2) M1^-1 dtau.
    ///
    /// What folding does not capture: the velocity kinks at a change, so the Coriolis terms
    /// kink too, and the trapezoid averages them across the kink (an error of about
    /// dC/dv M^-1 dtau r (h - r) / 2). For a 55 N m jump at 2 rad/s that is 1e-5 rad/s
    /// against the split step's 1.3e-6; a closed loop changes its torques by little per
    /// period, and stays within 5e-8 of the oracle's settled error (tests/plant.rs).
    pub fn step_folded(&mut self, taus: &[f64], starts: &[f64], h: f64) {
        let n = self.q.len();
        if self.own_step || starts.len() < 2 || !self.fold(taus, starts, h) {
            // rapier's own steps, no change, or a singular mass matrix: a step per segment.
            each_segment(taus, starts, h, |tau, dt| self.step(tau, dt));
            return;
        }
        for i in 0..n {
            let a0 = self.accel[i];
            self.v_half[i] = self.qd[i] + 0.5 * h * a0;
            self.q_end[i] = self.q[i] + h * self.v_half[i] + self.fold_q[i];
            self.qd_end[i] = self.qd[i] + h * a0 + self.fold_v[i];
        }
        let (q_end, qd_end) = (
            std::mem::take(&mut self.q_end),
            std::mem::take(&mut self.qd_end),
        );
        self.evaluate(&q_end, &qd_end, &taus[(starts.len() - 1) * n..]);
        self.fold_end(taus, starts, h);
        for i in 0..n {
            self.q[i] = q_end[i];
            self.qd[i] = self.v_half[i] + 0.5 * h * self.accel[i] + self.fold_trapezoid[i];
        }
        (self.q_end, self.qd_end) = (q_end, qd_end);
    }

    /// The end mass matrix's share of each change in the end velocity, into
    /// `fold_trapezoid`; under a singular M1 a change keeps its M0 share only.
    fn fold_end(&mut self, taus: &[f64], starts: &[f64], h: f64) {
        let n = self.q.len();
        let mb = &self.world.multibody_joints[self.links[0].multibody];
        for (s, &start) in starts.iter().enumerate().skip(1) {
            load_change(&mut self.dtau, &self.dofs, taus, s);
            let r = h - start;
            let share = r - r * r / (2.0 * h) - 0.5 * h;
            if !mb.inv_augmented_mass().solve_mut(&mut self.dtau) {
                continue; // this change then counts M0's share only
            }
            for i in 0..n {
                self.fold_trapezoid[i] += share * self.dtau[self.dofs[i]];
            }
        }
    }

    /// a0 under the first segment's torques, and the corrections of the later segments'
    /// changes (`fold_q`, `fold_v`, `fold_trapezoid`); false if the mass matrix is singular.
    fn fold(&mut self, taus: &[f64], starts: &[f64], h: f64) -> bool {
        let n = self.q.len();
        if !self.accel_valid {
            self.evaluate_here(&taus[..n]);
        } else if self.accel_tau != taus[..n] {
            self.retorque(&taus[..n]);
        }
        self.fold_q.fill(0.0);
        self.fold_v.fill(0.0);
        self.fold_trapezoid.fill(0.0);
        let mb = &self.world.multibody_joints[self.links[0].multibody];
        for (s, &start) in starts.iter().enumerate().skip(1) {
            load_change(&mut self.dtau, &self.dofs, taus, s);
            if !mb.inv_augmented_mass().solve_mut(&mut self.dtau) {
                return false;
            }
            let r = h - start;
            for i in 0..n {
                let da = self.dtau[self.dofs[i]];
                self.fold_q[i] += 0.5 * r * r * da;
                self.fold_v[i] += r * da;
                self.fold_trapezoid[i] += r * r / (2.0 * h) * da;
            }
        }
        true
    }

    /// rapier's accelerations at the arm's own state under `tau`, into `accel`.
    fn evaluate_here(&mut self, tau: &[f64]) {
        let (q, qd) = (std::mem::take(&mut self.q), std::mem::take(&mut self.qd));
        self.evaluate(&q, &qd, tau);
        (self.q, self.qd) = (q, qd);
    }

    /// rapier's accelerations at (q, qd) under `tau`, into `accel`.
    fn evaluate(&mut self, q: &[f64], qd: &[f64], tau: &[f64]) {
        self.put_state(q, qd);
        self.apply_torques(tau);
        self.world.step();
        let mb = &self.world.multibody_joints[self.links[0].multibody];
        let accelerations = mb.generalized_acceleration();
        for (a, &dof) in self.accel.iter_mut().zip(&self.dofs) {
            *a = accelerations[dof];
        }
        self.accel_tau.copy_from_slice(tau);
        self.accel_valid = true;
    }

    /// The torques changed at this instant: a += M^-1 (tau - accel_tau), with rapier's mass
    /// matrix of the last evaluation (at this configuration).
    fn retorque(&mut self, tau: &[f64]) {
        self.dtau.fill(0.0);
        for i in 0..tau.len() {
            self.dtau[self.dofs[i]] = tau[i] - self.accel_tau[i];
        }
        let mb = &self.world.multibody_joints[self.links[0].multibody];
        if !mb.inv_augmented_mass().solve_mut(&mut self.dtau) {
            // A singular mass matrix (no inertia on some axis): evaluate afresh instead.
            self.evaluate_here(tau);
            return;
        }
        for i in 0..tau.len() {
            self.accel[i] += self.dtau[self.dofs[i]];
        }
        self.accel_tau.copy_from_slice(tau);
    }

    /// Joint torques as equal and opposite body torques (forces, for prismatic joints), on
    /// the bodies' current poses.
    fn apply_torques(&mut self, tau: &[f64]) {
        for b in &self.bodies {
            let body = &mut self.world.bodies[*b];
            body.reset_torques(false);
            body.reset_forces(false);
        }
        for i in 0..self.bodies.len() {
            let child = self.bodies[i];
            let parent = if i == 0 {
                self.base
            } else {
                self.bodies[i - 1]
            };
            let child_pose = *self.world.bodies[child].position();
            let axis = child_pose.rotation * self.axes[i];
            match self.kinds[i] {
                JointKind::Prismatic => {
                    // Equal and opposite forces at one point: no moment on the pair.
                    let at = child_pose.translation;
                    self.world.bodies[child].add_force_at_point(axis * tau[i], at, true);
                    if i > 0 {
                        self.world.bodies[parent].add_force_at_point(-axis * tau[i], at, true);
                    }
                }
                _ => {
                    self.world.bodies[child].add_torque(axis * tau[i], true);
                    if i > 0 {
                        self.world.bodies[parent].add_torque(-axis * tau[i], true);
                    }
                }
            }
        }
    }

    /// Add a point mass rigidly to the last link, at `position` in its frame.
    pub fn attach_payload(&mut self, mass: f64, position: &Vector3<f64>, robot: &Robot) {
        let last = robot.joints.last().expect("a robot has a joint");
        let with = last
            .inertia
            .add(&xpdcs_dynamics::spatial::Inertia::from_com(
                mass,
                position,
                &Matrix3::zeros(),
            ));
        let body = *self.bodies.last().expect("a robot has a body");
        self.world.bodies[body].set_additional_mass_properties(mass_properties(&with), true);
        self.accel_valid = false;
    }
}

/// The arm integrated by classical RK4 on M(q) qdd + C(q,qd) qd + g(q) = tau: exact up to
/// the integrator, with no solver in the loop. Allocation-free after construction.
#[derive(Debug, Clone)]
pub struct AnalyticArm {
    robot: Robot,
    gravity: Gravity,
    ws: Workspace,
    m: DMatrix<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    /// RK4 stage buffers: positions, velocities, accelerations, right-hand side.
    stage_q: Vec<f64>,
    stage_qd: Vec<f64>,
    k_v: [Vec<f64>; 4],
    k_a: [Vec<f64>; 4],
    rhs: Vec<f64>,
    zeros: Vec<f64>,
}

impl AnalyticArm {
    pub fn new(robot: &Robot, gravity: bool) -> Self {
        let n = robot.dof();
        let v = || vec![0.0; n];
        AnalyticArm {
            robot: robot.clone(),
            gravity: if gravity { Gravity::On } else { Gravity::Off },
            ws: robot.workspace(),
            m: DMatrix::zeros(n, n),
            q: v(),
            qd: v(),
            stage_q: v(),
            stage_qd: v(),
            k_v: [v(), v(), v(), v()],
            k_a: [v(), v(), v(), v()],
            rhs: v(),
            zeros: v(),
        }
    }

    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) {
        self.q.copy_from_slice(q);
        self.qd.copy_from_slice(qd);
    }

    pub fn state(&self, q: &mut [f64], qd: &mut [f64]) {
        q.copy_from_slice(&self.q);
        qd.copy_from_slice(&self.qd);
    }

    /// qdd = M(q)^-1 (tau - C qd - g) into `out`, by an in-place Cholesky solve.
    fn acceleration(&mut self, stage: usize, tau: &[f64]) {
        let n = self.q.len();
        self.robot
            .mass_matrix(&mut self.ws, &self.stage_q, &mut self.m);
        self.robot.rnea(
            &mut self.ws,
            &self.stage_q,
            &self.stage_qd,
            &self.zeros,
            self.gravity,
            &mut self.rhs,
        );
        for i in 0..n {
            self.rhs[i] = tau[i] - self.rhs[i];
        }
        cholesky_solve(&mut self.m, &mut self.rhs);
        self.k_a[stage].copy_from_slice(&self.rhs);
        self.k_v[stage].copy_from_slice(&self.stage_qd);
    }

    pub fn step(&mut self, tau: &[f64], h: f64) {
        let n = self.q.len();
        for (stage, weight) in [(0, 0.0), (1, 0.5), (2, 0.5), (3, 1.0)] {
            for i in 0..n {
                let (dq, dqd) = if stage == 0 {
                    (0.0, 0.0)
                } else {
                    (self.k_v[stage - 1][i], self.k_a[stage - 1][i])
                };
                self.stage_q[i] = self.q[i] + weight * h * dq;
                self.stage_qd[i] = self.qd[i] + weight * h * dqd;
            }
            self.acceleration(stage, tau);
        }
        for i in 0..n {
            self.q[i] += h / 6.0
                * (self.k_v[0][i] + 2.0 * self.k_v[1][i] + 2.0 * self.k_v[2][i] + self.k_v[3][i]);
            self.qd[i] += h / 6.0
                * (self.k_a[0][i] + 2.0 * self.k_a[1][i] + 2.0 * self.k_a[2][i] + self.k_a[3][i]);
        }
    }

    pub fn attach_payload(&mut self, mass: f64, position: &Vector3<f64>) {
        self.robot = self.robot.with_payload(mass, position);
    }
}

/// Solve `a x = b` for symmetric positive definite `a` in place (`a` is overwritten by its
/// Cholesky factor, `b` by x). Small n, no allocation.
fn cholesky_solve(a: &mut DMatrix<f64>, b: &mut [f64]) {
    let n = b.len();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        for i in j + 1..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[(i, k)] * b[k];
        }
        b[i] = s / a[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[(k, i)] * b[k];
        }
        b[i] = s / a[(i, i)];
    }
}

/// Call `step(tau, dt)` for each segment of a step of `h` (see [`RapierArm::step_folded`]).
fn each_segment(taus: &[f64], starts: &[f64], h: f64, mut step: impl FnMut(&[f64], f64)) {
    let n = taus.len() / starts.len();
    for (s, &start) in starts.iter().enumerate() {
        let end = starts.get(s + 1).copied().unwrap_or(h);
        step(&taus[s * n..(s + 1) * n], end - start);
    }
}

/// The change of segment `s`'s torques from the one before, into `dtau` in rapier's order.
fn load_change(dtau: &mut rapier3d_f64::na::DVector<f64>, dofs: &[usize], taus: &[f64], s: usize) {
    let n = dofs.len();
    dtau.fill(0.0);
    for i in 0..n {
        dtau[dofs[i]] = taus[s * n + i] - taus[(s - 1) * n + i];
    }
}

/// Either arm behind one interface.
#[derive(Debug)]
pub enum Arm {
    Rapier(Box<RapierArm>),
    Analytic(Box<AnalyticArm>),
}

impl Arm {
    pub fn new(model: ArmModel, robot: &Robot, gravity: bool, substep: f64) -> Self {
        match model {
            ArmModel::Rapier | ArmModel::RapierEuler => Arm::Rapier(Box::new(RapierArm::new(
                robot,
                gravity,
                substep,
                model == ArmModel::RapierEuler,
            ))),
            ArmModel::Analytic => Arm::Analytic(Box::new(AnalyticArm::new(robot, gravity))),
        }
    }

    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) {
        match self {
            Arm::Rapier(a) => a.set_state(q, qd),
            Arm::Analytic(a) => a.set_state(q, qd),
        }
    }

    pub fn state(&self, q: &mut [f64], qd: &mut [f64]) {
        match self {
            Arm::Rapier(a) => a.state(q, qd),
            Arm::Analytic(a) => a.state(q, qd),
        }
    }

    /// Advance by `h` seconds with the joint torques `tau` held.
    pub fn step(&mut self, tau: &[f64], h: f64) {
        match self {
            Arm::Rapier(a) => a.step(tau, h),
            Arm::Analytic(a) => a.step(tau, h),
        }
    }

    /// Whether a step may hold torque changes ([`RapierArm::step_folded`]): only rapier's
    /// dynamics fold them; the others split their steps at each change.
    pub fn folds(&self) -> bool {
        matches!(self, Arm::Rapier(a) if a.folds())
    }

    /// Advance by `h` seconds under torques that change inside the step (see
    /// [`RapierArm::step_folded`]); an arm that does not fold takes a step per segment.
    pub fn step_folded(&mut self, taus: &[f64], starts: &[f64], h: f64) {
        match self {
            Arm::Rapier(a) => a.step_folded(taus, starts, h),
            Arm::Analytic(a) => each_segment(taus, starts, h, |tau, dt| a.step(tau, dt)),
        }
    }

    pub fn attach_payload(&mut self, mass: f64, position: &Vector3<f64>, robot: &Robot) {
        match self {
            Arm::Rapier(a) => a.attach_payload(mass, position, robot),
            Arm::Analytic(a) => a.attach_payload(mass, position),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves() {
        let mut a = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0]);
        let orig = a.clone();
        let mut b = [1.0, -2.0, 0.5];
        cholesky_solve(&mut a, &mut b);
        let back = &orig * xpdcs_dynamics::nalgebra::DVector::from_column_slice(&b);
        assert!(
            (back[0] - 1.0).abs() < 1e-14
                && (back[1] + 2.0).abs() < 1e-14
                && (back[2] - 0.5).abs() < 1e-14
        );
    }
}
