//! The rigid arm, integrated either by rapier (a reduced-coordinate multibody) or by RK4 on
//! the dynamics crate (the accuracy oracle). Both take joint torques held over one step.
//!
//! rapier's step is semi-implicit Euler: first order, and its velocity is the leapfrog's,
//! half a step behind the positions, which a controller reads as a delay. By default each
//! step is therefore extrapolated (local Richardson extrapolation): one rapier step of h
//! and two of h/2 from the same state, combined as 2 x(h/2) - x(h). Every evaluation of
//! the dynamics is still rapier's; the combination cancels the first-order error
//! (EXPERIMENTS.md, "Plant accuracy and cost").
//!
//! A step much shorter than the substep (the stretch between the sample and a command
//! landing just after it) is not worth three of rapier's: it takes one, with its position
//! update made trapezoidal, q1 = q0 + h (v0 + v1) / 2 instead of rapier's q0 + h v1. That
//! removes the error that dominates a short step (h^2 a / 2 in position); what is left, in
//! the velocity, is of order h^2 times the change of the acceleration, small at that h.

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
    /// rapier's multibody, each step extrapolated from three of rapier's (second order); a
    /// short step takes one, trapezoidal in position.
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

/// The arm as a rapier multibody. Joint torques become equal and opposite body torques (or
/// forces at the joint, for prismatic joints): rapier has no generalized-force input.
pub struct RapierArm {
    world: PhysicsWorld,
    base: RigidBodyHandle,
    bodies: Vec<RigidBodyHandle>,
    links: Vec<MultibodyLinkId>,
    kinds: Vec<JointKind>,
    axes: Vec<Vector>,
    /// Extrapolate each step from three of rapier's (see the module's comment).
    extrapolate: bool,
    /// Steps shorter than this take one rapier step, trapezoidal in position.
    short_step: f64,
    /// The state before a step and after its full rapier step, (q, qd) each.
    start: (Vec<f64>, Vec<f64>),
    full: (Vec<f64>, Vec<f64>),
}

impl std::fmt::Debug for RapierArm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RapierArm")
            .field("dof", &self.bodies.len())
            .finish_non_exhaustive()
    }
}

/// A step shorter than this fraction of the substep is a short step (see the module's
/// comment). On the star at 800 Hz the commands land 93-123 us after the sample, 0.07-0.10
/// of the period. Measured, taking them this way moved the settled gaps to the oracle on
/// figures 4 and 5 from 0.00017 and 0.019 % to 0.00015 and 0.017 %, and a run takes five
/// rapier steps a period instead of nine.
const SHORT_STEP_FRACTION: f64 = 0.2;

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
    pub fn new(robot: &Robot, gravity: bool, substep: f64, extrapolate: bool) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = if gravity {
            vector(&robot.gravity)
        } else {
            Vector::ZERO
        };
        world.integration_parameters.dt = substep;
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
        let mut arm = RapierArm {
            links: Vec::new(),
            kinds: robot.joints.iter().map(|j| j.kind).collect(),
            extrapolate,
            short_step: substep * SHORT_STEP_FRACTION,
            start: (vec![0.0; robot.dof()], vec![0.0; robot.dof()]),
            full: (vec![0.0; robot.dof()], vec![0.0; robot.dof()]),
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
        arm
    }

    fn coordinate(kind: JointKind) -> usize {
        // A revolute joint's free coordinate is AngX (index 3), a prismatic joint's LinX.
        if kind.is_rotational() { 3 } else { 0 }
    }

    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) {
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.links[0].multibody)
            .expect("the arm's multibody");
        for (i, link_id) in self.links.iter().enumerate() {
            let link = mb.link_mut(link_id.id).expect("link exists");
            let current = link.joint.coords()[Self::coordinate(self.kinds[i])];
            link.joint.apply_displacement(&[q[i] - current]);
            let dof = link.assembly_id();
            mb.generalized_velocity_mut()[dof] = qd[i];
        }
        mb.forward_kinematics(&self.world.bodies, true);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
    }

    pub fn state(&self, q: &mut [f64], qd: &mut [f64]) {
        let mb = &self.world.multibody_joints[self.links[0].multibody];
        for (i, link_id) in self.links.iter().enumerate() {
            let link = mb.link(link_id.id).expect("link exists");
            q[i] = link.joint.coords()[Self::coordinate(self.kinds[i])];
            qd[i] = mb.joint_velocity(link)[0];
        }
    }

    /// Advance `h` with the joint torques `tau` held.
    pub fn step(&mut self, tau: &[f64], h: f64) {
        if !self.extrapolate {
            self.rapier_step(tau, h);
            return;
        }
        let (mut start, mut full) = (
            std::mem::take(&mut self.start),
            std::mem::take(&mut self.full),
        );
        self.state(&mut start.0, &mut start.1);
        self.rapier_step(tau, h);
        self.state(&mut full.0, &mut full.1);
        if h < self.short_step {
            for ((q, q0), (v, v0)) in full
                .0
                .iter_mut()
                .zip(&start.0)
                .zip(full.1.iter().zip(&start.1))
            {
                *q = q0 + 0.5 * h * (v0 + v);
            }
            self.set_state(&full.0, &full.1);
            (self.start, self.full) = (start, full);
            return;
        }
        self.set_state(&start.0, &start.1);
        self.rapier_step(tau, 0.5 * h);
        self.rapier_step(tau, 0.5 * h);
        // start := 2 x(h/2) - x(h), reusing its buffers.
        self.state(&mut start.0, &mut start.1);
        for (x, f) in start.0.iter_mut().zip(&full.0) {
            *x = 2.0 * *x - f;
        }
        for (v, f) in start.1.iter_mut().zip(&full.1) {
            *v = 2.0 * *v - f;
        }
        self.set_state(&start.0, &start.1);
        (self.start, self.full) = (start, full);
    }

    /// One step of rapier's pipeline.
    fn rapier_step(&mut self, tau: &[f64], h: f64) {
        self.world.integration_parameters.dt = h;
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
        self.world.step();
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
                model == ArmModel::Rapier,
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
