//! Rigid-body algorithms on a preallocated [`Workspace`]: none of them allocates.
//!
//! Recursions follow Featherstone's RBDA (2008): RNEA (table 5.1) with the base accelerating
//! at -g instead of adding gravity per body, CRBA (table 6.2), ABA (table 7.1, in
//! [`crate::aba`]), and the inertial-parameter
//! regressor obtained by running the Newton-Euler body forces of ten unit inertias per body
//! back up the chain.

use nalgebra::{DMatrix, Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::model::{JointKind, Robot};
use crate::spatial::{Force, Inertia, Motion, Transform};

/// Whether an algorithm includes the gravity of [`Robot::gravity`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gravity {
    On,
    Off,
}

/// Number of inertial parameters per body in the regressor.
pub const PARAMETERS_PER_BODY: usize = 10;

/// Scratch memory for one robot (Pinocchio's `Data`): make it once with
/// [`Robot::workspace`], reuse it for every call.
#[derive(Debug, Clone)]
pub struct Workspace {
    dof: usize,
    /// Parent-to-child transform of each body at the current q.
    pub(crate) transforms: Vec<Transform>,
    pub(crate) velocities: Vec<Motion>,
    pub(crate) accelerations: Vec<Motion>,
    pub(crate) forces: Vec<Force>,
    /// Regressor columns of one body as they travel up the chain.
    unit_forces: [Force; PARAMETERS_PER_BODY],
    /// World pose of every moving body frame.
    body_poses: Vec<Isometry3<f64>>,
    /// World pose of every URDF link, in [`Robot::links`] order.
    link_poses: Vec<Isometry3<f64>>,
    /// ABA ([`crate::aba`]): articulated inertias, and per joint U = I^A S, D = S^T U and
    /// u = tau - S^T p^A.
    pub(crate) articulated: Vec<crate::spatial::ArticulatedInertia>,
    pub(crate) aba_u: Vec<Force>,
    pub(crate) aba_d: Vec<f64>,
    pub(crate) aba_tau: Vec<f64>,
}

impl Robot {
    /// Scratch memory sized for this robot.
    pub fn workspace(&self) -> Workspace {
        let n = self.dof();
        Workspace {
            dof: n,
            transforms: vec![Transform::IDENTITY; n],
            velocities: vec![Motion::ZERO; n],
            accelerations: vec![Motion::ZERO; n],
            forces: vec![Force::ZERO; n],
            unit_forces: [Force::ZERO; PARAMETERS_PER_BODY],
            body_poses: vec![Isometry3::identity(); n],
            link_poses: vec![Isometry3::identity(); self.links.len()],
            articulated: vec![crate::spatial::ArticulatedInertia::ZERO; n],
            aba_u: vec![Force::ZERO; n],
            aba_d: vec![0.0; n],
            aba_tau: vec![0.0; n],
        }
    }

    /// The inertial parameter vector theta (10 per body, [`Inertia::parameters`] order) such
    /// that `tau = Y(q, qd, qdd) theta`.
    pub fn inertial_parameters(&self, theta: &mut [f64]) {
        assert_eq!(
            theta.len(),
            PARAMETERS_PER_BODY * self.dof(),
            "theta length"
        );
        for (i, joint) in self.joints.iter().enumerate() {
            theta[PARAMETERS_PER_BODY * i..PARAMETERS_PER_BODY * (i + 1)]
                .copy_from_slice(&joint.inertia.parameters());
        }
    }

    pub(crate) fn check(&self, ws: &Workspace, vectors: &[&[f64]]) {
        let n = self.dof();
        assert_eq!(ws.dof, n, "workspace was made for another robot");
        for v in vectors {
            assert_eq!(
                v.len(),
                n,
                "joint vector length must equal the robot's {n} DoF"
            );
        }
    }

    /// Fill in the parent-to-child transforms at `q`.
    pub(crate) fn update_transforms(&self, ws: &mut Workspace, q: &[f64]) {
        for (i, joint) in self.joints.iter().enumerate() {
            let p0 = &joint.origin.translation.vector;
            ws.transforms[i] = match joint.kind {
                JointKind::Revolute | JointKind::Continuous => {
                    let rotation = match &joint.origin_rotation {
                        Some(r0) => joint.axis_kind.rotate(r0, &joint.axis, q[i]),
                        None => joint.axis_kind.rotation(&joint.axis, q[i]),
                    };
                    Transform::from_pose(&rotation, p0)
                }
                JointKind::Prismatic => {
                    let r0 = joint.origin_rotation.unwrap_or_else(Matrix3::identity);
                    Transform::from_pose(&r0, &(p0 + r0 * joint.axis * q[i]))
                }
            };
        }
    }

    /// Inverse dynamics by RNEA: `tau = M(q) qdd + C(q, qd) qd (+ g(q) if gravity is on)`.
    pub fn rnea(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        gravity: Gravity,
        tau: &mut [f64],
    ) {
        self.check(ws, &[q, qd, qdd, tau]);
        self.update_transforms(ws, q);
        self.forward_pass(ws, Some(qd), Some(qdd), gravity);
        self.backward_pass(ws, tau);
    }

    /// Velocity-product torques C(q, qd) qd (Coriolis and centripetal, no gravity).
    pub fn bias_torques(&self, ws: &mut Workspace, q: &[f64], qd: &[f64], out: &mut [f64]) {
        self.check(ws, &[q, qd, out]);
        self.update_transforms(ws, q);
        self.forward_pass(ws, Some(qd), None, Gravity::Off);
        self.backward_pass(ws, out);
    }

    /// Gravity torques g(q): what the joints must exert to hold the arm still.
    pub fn gravity_torques(&self, ws: &mut Workspace, q: &[f64], out: &mut [f64]) {
        self.check(ws, &[q, out]);
        self.update_transforms(ws, q);
        self.forward_pass(ws, None, None, Gravity::On);
        self.backward_pass(ws, out);
    }

    /// Body velocities and accelerations from up-to-date transforms; `None` rates are zero.
    fn forward_pass(
        &self,
        ws: &mut Workspace,
        qd: Option<&[f64]>,
        qdd: Option<&[f64]>,
        gravity: Gravity,
    ) {
        // Accelerating the base at -g gives every body the effect of gravity at no cost.
        let base_acceleration = match gravity {
            Gravity::On => Motion::new(Vector3::zeros(), -self.gravity),
            Gravity::Off => Motion::ZERO,
        };
        for (i, joint) in self.joints.iter().enumerate() {
            let x = &ws.transforms[i];
            let s = &joint.subspace;
            let (v_parent, a_parent) = if i == 0 {
                (Motion::ZERO, base_acceleration)
            } else {
                (ws.velocities[i - 1], ws.accelerations[i - 1])
            };
            let mut v = x.apply_motion(&v_parent);
            let mut a = x.apply_motion(&a_parent);
            if let Some(qd) = qd {
                let joint_velocity = s.scale(qd[i]);
                v = v.add(&joint_velocity);
                a = a.add(&v.cross_motion(&joint_velocity));
            }
            if let Some(qdd) = qdd {
                a = a.add(&s.scale(qdd[i]));
            }
            ws.velocities[i] = v;
            ws.accelerations[i] = a;
        }
    }

    /// Body forces from the forward pass, summed down the chain and projected on the axes.
    fn backward_pass(&self, ws: &mut Workspace, tau: &mut [f64]) {
        for (i, joint) in self.joints.iter().enumerate() {
            ws.forces[i] = joint
                .inertia
                .body_force(&ws.velocities[i], &ws.accelerations[i]);
        }
        for i in (0..self.dof()).rev() {
            tau[i] = self.joints[i].project(&ws.forces[i]);
            if i > 0 {
                let to_parent = ws.transforms[i].apply_transpose_force(&ws.forces[i]);
                ws.forces[i - 1] = ws.forces[i - 1].add(&to_parent);
            }
        }
    }

    /// The joint-space mass matrix M(q) by CRBA. `m` must be dof x dof; it is fully written.
    pub fn mass_matrix(&self, ws: &mut Workspace, q: &[f64], m: &mut DMatrix<f64>) {
        self.check(ws, &[q]);
        let n = self.dof();
        assert_eq!(m.shape(), (n, n), "mass matrix must be {n}x{n}");
        self.update_transforms(ws, q);
        // One backward pass, as Pinocchio's: body i's composite inertia is complete once the
        // bodies beyond it are folded in, so its column of M is taken right away, while the
        // composite is still in registers.
        let mut composite = Inertia::ZERO;
        for i in (0..n).rev() {
            composite = if i + 1 < n {
                let beyond =
                    self.joints[i + 1].inertia_to_parent(&ws.transforms[i + 1], &composite);
                self.joints[i].inertia.add(&beyond)
            } else {
                self.joints[i].inertia
            };
            let mut f = self.joints[i].inertia_along(&composite);
            m[(i, i)] = self.joints[i].project(&f);
            for j in (0..i).rev() {
                f = self.joints[j + 1].force_to_parent(&ws.transforms[j + 1], &f);
                let mij = self.joints[j].project(&f);
                m[(i, j)] = mij;
                m[(j, i)] = mij;
            }
        }
    }

    /// The joint-torque regressor Y(q, qd, qdd), dof x (10 dof), such that
    /// `rnea(q, qd, qdd, gravity) = Y theta` with theta from [`Robot::inertial_parameters`].
    pub fn regressor(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        gravity: Gravity,
        y: &mut DMatrix<f64>,
    ) {
        self.check(ws, &[q, qd, qdd]);
        let n = self.dof();
        assert_eq!(y.shape(), (n, PARAMETERS_PER_BODY * n), "regressor shape");
        self.update_transforms(ws, q);
        self.forward_pass(ws, Some(qd), Some(qdd), gravity);
        y.fill(0.0);
        for i in 0..n {
            // Body i's force is linear in its parameters: column k is the force of a unit
            // body k; it reaches joint j <= i through the transforms in between.
            for (k, f) in ws.unit_forces.iter_mut().enumerate() {
                *f = Inertia::unit_parameter(k).body_force(&ws.velocities[i], &ws.accelerations[i]);
            }
            for j in (0..=i).rev() {
                for k in 0..PARAMETERS_PER_BODY {
                    y[(j, PARAMETERS_PER_BODY * i + k)] =
                        self.joints[j].project(&ws.unit_forces[k]);
                    if j > 0 {
                        ws.unit_forces[k] =
                            ws.transforms[j].apply_transpose_force(&ws.unit_forces[k]);
                    }
                }
            }
        }
    }

    /// World poses of every URDF link at `q`, in [`Robot::links`] order.
    pub fn forward_kinematics<'w>(&self, ws: &'w mut Workspace, q: &[f64]) -> &'w [Isometry3<f64>] {
        self.check(ws, &[q]);
        let mut parent = Isometry3::identity();
        for (i, joint) in self.joints.iter().enumerate() {
            let motion = match joint.kind {
                JointKind::Revolute | JointKind::Continuous => Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_axis_angle(&Unit::new_unchecked(joint.axis), q[i]),
                ),
                JointKind::Prismatic => Isometry3::from_parts(
                    Translation3::from(joint.axis * q[i]),
                    UnitQuaternion::identity(),
                ),
            };
            parent = parent * joint.origin * motion;
            ws.body_poses[i] = parent;
        }
        for (pose, link) in ws.link_poses.iter_mut().zip(&self.links) {
            let body = link
                .body
                .map_or(Isometry3::identity(), |b| ws.body_poses[b]);
            *pose = body * link.offset;
        }
        &ws.link_poses
    }
}
