//! Forward dynamics by the articulated-body algorithm (Featherstone, RBDA table 7.1): O(n),
//! on the same [`Workspace`] as RNEA and CRBA, without allocation. Articulated inertias are
//! general symmetric spatial inertias (a rigid body's minus what the joints below it let
//! move), kept in 3x3 blocks, where RNEA uses the ten-parameter form.

use nalgebra::Vector3;

use crate::algorithms::{Gravity, Workspace};
use crate::model::Robot;
use crate::spatial::{ArticulatedInertia, Force, Motion};

impl Robot {
    /// Forward dynamics by ABA: the accelerations `qdd` the torques `tau` give at (q, qd),
    /// with gravity if it is on, i.e. the solution of `M(q) qdd = tau - C(q, qd) qd (- g(q))`.
    pub fn forward_dynamics(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        gravity: Gravity,
        qdd: &mut [f64],
    ) {
        self.check(ws, &[q, qd, tau, qdd]);
        self.update_transforms(ws, q);
        let n = self.dof();
        // Out along the chain: velocities, velocity-product accelerations c, and each body's
        // own inertia and bias force as the start of its articulated ones.
        for (i, joint) in self.joints.iter().enumerate() {
            let v_parent = if i == 0 {
                Motion::ZERO
            } else {
                ws.velocities[i - 1]
            };
            let joint_velocity = joint.subspace.scale(qd[i]);
            let v = ws.transforms[i]
                .apply_motion(&v_parent)
                .add(&joint_velocity);
            ws.velocities[i] = v;
            ws.accelerations[i] = v.cross_motion(&joint_velocity);
            ws.articulated[i] = ArticulatedInertia::rigid(&joint.inertia);
            ws.forces[i] = v.cross_force(&joint.inertia.mul_motion(&v));
        }
        // Back to the base: what each joint's subtree resists, passed on to its parent.
        for i in (0..n).rev() {
            let joint = &self.joints[i];
            let u_force = ws.articulated[i].mul_motion(&joint.subspace);
            let d = joint.project(&u_force);
            let u = tau[i] - joint.project(&ws.forces[i]);
            ws.aba_u[i] = u_force;
            ws.aba_d[i] = d;
            ws.aba_tau[i] = u;
            if i > 0 {
                let ia = ws.articulated[i].minus_outer(&u_force, d);
                let k = u / d;
                let pa = ws.forces[i]
                    .add(&ia.mul_motion(&ws.accelerations[i]))
                    .add(&Force::new(u_force.moment * k, u_force.force * k));
                let moved = ia.in_parent(&ws.transforms[i]);
                ws.articulated[i - 1] = ws.articulated[i - 1].add(&moved);
                let pa = ws.transforms[i].apply_transpose_force(&pa);
                ws.forces[i - 1] = ws.forces[i - 1].add(&pa);
            }
        }
        // Out again: each joint's acceleration from its parent's (the base's is -g).
        let base = match gravity {
            Gravity::On => Motion::new(Vector3::zeros(), -self.gravity),
            Gravity::Off => Motion::ZERO,
        };
        for i in 0..n {
            let parent = if i == 0 {
                base
            } else {
                ws.accelerations[i - 1]
            };
            let a = ws.transforms[i]
                .apply_motion(&parent)
                .add(&ws.accelerations[i]);
            qdd[i] = (ws.aba_tau[i] - a.dot(&ws.aba_u[i])) / ws.aba_d[i];
            ws.accelerations[i] = a.add(&self.joints[i].subspace.scale(qdd[i]));
        }
    }
}
