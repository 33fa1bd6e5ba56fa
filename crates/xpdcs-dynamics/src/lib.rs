//! Rigid-body dynamics of fixed-base serial arms loaded from URDF.
//!
//! A [`Robot`] is immutable after [`Robot::from_urdf_file`]; every algorithm writes into a
//! [`Workspace`] made once by [`Robot::workspace`], so calls at the control rate never
//! allocate (Pinocchio's model/data split):
//!
//! - [`Robot::rnea`]: inverse dynamics `M(q) qdd + C(q, qd) qd (+ g(q))`,
//! - [`Robot::mass_matrix`]: `M(q)` by the composite-rigid-body algorithm,
//! - [`Robot::bias_torques`] and [`Robot::gravity_torques`],
//! - [`Robot::regressor`]: `Y(q, qd, qdd)` with `tau = Y theta` and theta from
//!   [`Robot::inertial_parameters`] (what adaptive control estimates),
//! - [`Robot::forward_kinematics`]: the world pose of every URDF link.
//!
//! ```
//! use xpdcs_dynamics::{Gravity, Robot};
//! let urdf = r#"<robot name="pendulum">
//!   <link name="base"/>
//!   <link name="bob"><inertial><origin xyz="1 0 0"/><mass value="2"/>
//!     <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
//!   <joint name="hinge" type="continuous"><parent link="base"/><child link="bob"/>
//!     <axis xyz="0 1 0"/></joint>
//! </robot>"#;
//! let robot = Robot::from_urdf_str(urdf, "pendulum.urdf").unwrap();
//! let mut ws = robot.workspace();
//! let mut tau = [0.0];
//! robot.rnea(&mut ws, &[0.0], &[0.0], &[1.0], Gravity::Off, &mut tau);
//! assert!((tau[0] - (2.0 * 1.0 + 0.01)).abs() < 1e-12); // m l^2 + I about the hinge
//! ```

mod aba;
mod algorithms;
pub mod cost;
mod error;
mod model;
pub mod spatial;
mod urdf;

pub use algorithms::{Gravity, PARAMETERS_PER_BODY, Workspace};
pub use error::{UrdfError, UrdfErrorKind};
pub use model::{Joint, JointKind, Limits, LinkFrame, Robot};
/// The nalgebra the model speaks, so dependents use the same version.
pub use nalgebra;
