//! The algorithms against closed forms, the paper's appendix, and each other.

mod common;

use common::{assert_close, load};
use xpdcs_dynamics::nalgebra::{DMatrix, DVector};
use xpdcs_dynamics::{Gravity, PARAMETERS_PER_BODY, Robot};
use xpdcs_testkit::Rng;

const ROBOTS: [&str; 3] = ["gmf_a500.urdf", "planar3.urdf", "puma560.urdf"];

/// A planar two-link arm about z with the centres of mass on the links' x axes.
struct TwoLink {
    m1: f64,
    m2: f64,
    l1: f64,
    lc1: f64,
    lc2: f64,
    i1: f64,
    i2: f64,
}

impl TwoLink {
    fn random(rng: &mut Rng) -> Self {
        let l1 = rng.uniform(0.2, 1.0);
        TwoLink {
            m1: rng.uniform(1.0, 30.0),
            m2: rng.uniform(1.0, 20.0),
            l1,
            lc1: rng.uniform(0.05, l1),
            lc2: rng.uniform(0.05, 0.6),
            i1: rng.uniform(0.01, 1.0),
            i2: rng.uniform(0.01, 0.5),
        }
    }

    fn urdf(&self) -> String {
        // A body of revolution about x with moment izz = iyy = I and ixx = I / 4 (a rod).
        let inertia = |i: f64| {
            format!(
                r#"<inertia ixx="{}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/>"#,
                i / 4.0
            )
        };
        format!(
            r#"<robot name="two_link">
              <link name="base"/>
              <link name="a"><inertial><origin xyz="{lc1} 0 0"/><mass value="{m1}"/>{i1}</inertial></link>
              <link name="b"><inertial><origin xyz="{lc2} 0 0"/><mass value="{m2}"/>{i2}</inertial></link>
              <joint name="j1" type="continuous"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/></joint>
              <joint name="j2" type="continuous"><parent link="a"/><child link="b"/>
                <origin xyz="{l1} 0 0"/><axis xyz="0 0 1"/></joint>
            </robot>"#,
            lc1 = self.lc1,
            lc2 = self.lc2,
            m1 = self.m1,
            m2 = self.m2,
            l1 = self.l1,
            i1 = inertia(self.i1),
            i2 = inertia(self.i2),
        )
    }

    /// DESIGN.md's constants: M = [a1 + 2 a2 c2, a3 + a2 c2; a3 + a2 c2, a3].
    fn constants(&self) -> (f64, f64, f64) {
        let a1 = self.i1
            + self.i2
            + self.m1 * self.lc1.powi(2)
            + self.m2 * (self.l1.powi(2) + self.lc2.powi(2));
        let a2 = self.m2 * self.l1 * self.lc2;
        let a3 = self.i2 + self.m2 * self.lc2.powi(2);
        (a1, a2, a3)
    }

    fn mass_matrix(&self, q: &[f64]) -> [[f64; 2]; 2] {
        let (a1, a2, a3) = self.constants();
        let c2 = q[1].cos();
        [[a1 + 2.0 * a2 * c2, a3 + a2 * c2], [a3 + a2 * c2, a3]]
    }

    fn bias(&self, q: &[f64], qd: &[f64]) -> [f64; 2] {
        let (_, a2, _) = self.constants();
        let h = a2 * q[1].sin();
        [
            -h * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]),
            h * qd[0] * qd[0],
        ]
    }
}

#[test]
fn rnea_and_crba_match_the_two_link_closed_form() {
    let mut rng = Rng::new(2);
    for _ in 0..20 {
        let arm = TwoLink::random(&mut rng);
        let robot = Robot::from_urdf_str(&arm.urdf(), "two_link.urdf").unwrap();
        let mut ws = robot.workspace();
        let mut m = DMatrix::zeros(2, 2);
        let mut tau = [0.0; 2];
        for _ in 0..25 {
            let (q, qd, qdd) = (rng.vector(2, 3.0), rng.vector(2, 5.0), rng.vector(2, 20.0));
            robot.mass_matrix(&mut ws, &q, &mut m);
            let want_m = arm.mass_matrix(&q);
            for i in 0..2 {
                assert_close("M row", &[m[(i, 0)], m[(i, 1)]], &want_m[i], 1e-12);
            }
            let c = arm.bias(&q, &qd);
            let want: Vec<f64> = (0..2)
                .map(|i| want_m[i][0] * qdd[0] + want_m[i][1] * qdd[1] + c[i])
                .collect();
            // The axes are vertical: gravity must not change a thing.
            robot.rnea(&mut ws, &q, &qd, &qdd, Gravity::On, &mut tau);
            assert_close("rnea", &tau, &want, 1e-12);
            robot.bias_torques(&mut ws, &q, &qd, &mut tau);
            assert_close("bias", &tau, &c, 1e-12);
        }
    }
}

#[test]
fn shipped_scara_matches_its_documented_constants() {
    // gmf_a500.urdf documents a1 = 4.079, a2 = 0.84, a3 = 0.541 kg m^2.
    let robot = load("gmf_a500.urdf");
    assert_eq!(
        robot.joint_names().collect::<Vec<_>>(),
        ["shoulder", "elbow"]
    );
    let mut ws = robot.workspace();
    let mut m = DMatrix::zeros(2, 2);
    let q = [0.3, 1.1];
    robot.mass_matrix(&mut ws, &q, &mut m);
    let c2 = q[1].cos();
    assert!((m[(0, 0)] - (4.079 + 2.0 * 0.84 * c2)).abs() < 1e-12);
    assert!((m[(0, 1)] - (0.541 + 0.84 * c2)).abs() < 1e-12);
    assert!((m[(1, 1)] - 0.541).abs() < 1e-12);
}

/// M(q) by central differences of CRBA, for derivatives of the mass matrix.
fn dm_dq(robot: &Robot, q: &[f64], k: usize) -> DMatrix<f64> {
    let n = robot.dof();
    let h = 1e-6;
    let mut ws = robot.workspace();
    let (mut plus, mut minus) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n));
    let mut qp = q.to_vec();
    qp[k] += h;
    robot.mass_matrix(&mut ws, &qp, &mut plus);
    qp[k] -= 2.0 * h;
    robot.mass_matrix(&mut ws, &qp, &mut minus);
    (plus - minus) / (2.0 * h)
}

/// The paper's appendix prints c_{1,2} of the three-link planar arm (masses at the link
/// tips). Its convention is c_{1,j} = sum_k dM_{1k}/dq_j qd_k: row 1 of a planar arm's
/// C(q,qd)qd is row 1 of Mdot qd (the kinetic energy does not depend on q1), split by
/// the velocity differentiated. We check the printed element against the model's M(q), and
/// that the convention's row sums to the model's independent RNEA bias.
#[test]
fn three_link_coriolis_element_matches_the_paper_appendix() {
    let robot = load("planar3.urdf");
    let (l1, l2, l3, m2, m3) = (0.40, 0.30, 0.20, 2.0, 1.0);
    let mut ws = robot.workspace();
    let mut rng = Rng::new(3);
    for _ in 0..50 {
        let q = rng.vector(3, 3.1);
        let qd = rng.vector(3, 4.0);
        let s2 = q[1].sin();
        let s23 = (q[1] + q[2]).sin();
        let paper_c12 = -2.0 * l1 * l2 * m2 * qd[0] * s2
            - l1 * l2 * m2 * qd[1] * s2
            - 2.0 * l1 * l2 * m3 * qd[0] * s2
            - l1 * l2 * m3 * qd[1] * s2
            - 2.0 * l1 * l3 * m3 * qd[0] * s23
            - l1 * l3 * m3 * qd[1] * s23
            - l1 * l3 * m3 * qd[2] * s23;
        let c1: Vec<f64> = (0..3)
            .map(|j| {
                let d = dm_dq(&robot, &q, j);
                (0..3).map(|k| d[(0, k)] * qd[k]).sum()
            })
            .collect();
        assert!(
            (c1[1] - paper_c12).abs() < 1e-7,
            "c12 model {} vs paper {paper_c12}",
            c1[1]
        );
        let mut bias = [0.0; 3];
        robot.bias_torques(&mut ws, &q, &qd, &mut bias);
        let row: f64 = (0..3).map(|j| c1[j] * qd[j]).sum();
        assert!(
            (row - bias[0]).abs() < 1e-7,
            "row 1 {row} vs RNEA {}",
            bias[0]
        );
    }
}

#[test]
fn puma_mass_matrix_is_symmetric_positive_definite() {
    let robot = load("puma560.urdf");
    let mut ws = robot.workspace();
    let mut m = DMatrix::zeros(6, 6);
    let mut rng = Rng::new(5);
    for _ in 0..500 {
        let q = rng.vector(6, std::f64::consts::PI);
        robot.mass_matrix(&mut ws, &q, &mut m);
        assert!(
            (&m - m.transpose()).abs().max() < 1e-14,
            "not symmetric at {q:?}"
        );
        let eig = m.clone().symmetric_eigenvalues();
        assert!(eig.min() > 0.0, "eigenvalues {eig} at {q:?}");
        assert!(m.clone().cholesky().is_some());
    }
}

#[test]
fn regressor_times_parameters_equals_rnea() {
    let mut rng = Rng::new(7);
    for name in ROBOTS {
        let robot = load(name);
        let n = robot.dof();
        let mut ws = robot.workspace();
        let mut theta = vec![0.0; PARAMETERS_PER_BODY * n];
        robot.inertial_parameters(&mut theta);
        let theta = DVector::from_vec(theta);
        let mut y = DMatrix::zeros(n, PARAMETERS_PER_BODY * n);
        let mut tau = vec![0.0; n];
        for gravity in [Gravity::On, Gravity::Off] {
            for _ in 0..50 {
                let (q, qd, qdd) = (rng.vector(n, 3.0), rng.vector(n, 4.0), rng.vector(n, 10.0));
                robot.regressor(&mut ws, &q, &qd, &qdd, gravity, &mut y);
                robot.rnea(&mut ws, &q, &qd, &qdd, gravity, &mut tau);
                let y_theta = &y * &theta;
                assert_close(name, y_theta.as_slice(), &tau, 1e-11);
            }
        }
    }
}

#[test]
fn crba_columns_equal_rnea_with_unit_accelerations() {
    let mut rng = Rng::new(11);
    for name in ROBOTS {
        let robot = load(name);
        let n = robot.dof();
        let mut ws = robot.workspace();
        let mut m = DMatrix::zeros(n, n);
        let mut tau = vec![0.0; n];
        let zero = vec![0.0; n];
        for _ in 0..50 {
            let q = rng.vector(n, 3.0);
            robot.mass_matrix(&mut ws, &q, &mut m);
            for j in 0..n {
                let mut unit = zero.clone();
                unit[j] = 1.0;
                robot.rnea(&mut ws, &q, &zero, &unit, Gravity::Off, &mut tau);
                let column: Vec<f64> = m.column(j).iter().copied().collect();
                assert_close(name, &tau, &column, 1e-12);
            }
        }
    }
}

#[test]
fn rnea_splits_into_mass_bias_and_gravity_terms() {
    let mut rng = Rng::new(13);
    for name in ROBOTS {
        let robot = load(name);
        let n = robot.dof();
        let mut ws = robot.workspace();
        let mut m = DMatrix::zeros(n, n);
        let (mut bias, mut g, mut tau) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for _ in 0..50 {
            let (q, qd, qdd) = (rng.vector(n, 3.0), rng.vector(n, 4.0), rng.vector(n, 10.0));
            robot.mass_matrix(&mut ws, &q, &mut m);
            robot.bias_torques(&mut ws, &q, &qd, &mut bias);
            robot.gravity_torques(&mut ws, &q, &mut g);
            robot.rnea(&mut ws, &q, &qd, &qdd, Gravity::On, &mut tau);
            let mqdd = &m * DVector::from_column_slice(&qdd);
            let sum: Vec<f64> = (0..n).map(|i| mqdd[i] + bias[i] + g[i]).collect();
            assert_close(name, &tau, &sum, 1e-11);
        }
    }
}

/// g(q) is the gradient of the potential energy, which only needs forward kinematics: an
/// independent check of gravity and of every link pose.
#[test]
fn gravity_torques_are_the_gradient_of_potential_energy() {
    let robot = load("puma560.urdf");
    let n = robot.dof();
    let mut ws = robot.workspace();
    let potential = |ws: &mut xpdcs_dynamics::Workspace, q: &[f64]| -> f64 {
        let poses = robot.forward_kinematics(ws, q).to_vec();
        robot
            .joints
            .iter()
            .map(|joint| {
                let link = robot
                    .links
                    .iter()
                    .position(|l| l.name == joint.child_link)
                    .unwrap();
                let i = &joint.inertia;
                let com_local = i.first_moment / i.mass;
                let com = poses[link] * xpdcs_dynamics::nalgebra::Point3::from(com_local);
                -i.mass * robot.gravity.dot(&com.coords)
            })
            .sum()
    };
    let mut rng = Rng::new(17);
    let mut g = vec![0.0; n];
    for _ in 0..20 {
        let q = rng.vector(n, 3.0);
        robot.gravity_torques(&mut ws, &q, &mut g);
        let h = 1e-6;
        for k in 0..n {
            let mut qp = q.clone();
            qp[k] += h;
            let up = potential(&mut ws, &qp);
            qp[k] -= 2.0 * h;
            let down = potential(&mut ws, &qp);
            let dv = (up - down) / (2.0 * h);
            assert!(
                (g[k] - dv).abs() < 1e-6,
                "joint {k}: g {} vs dV/dq {dv}",
                g[k]
            );
        }
    }
    // The shoulder holds the heavy upper arm out horizontally at q = 0: a large torque.
    robot.gravity_torques(&mut ws, &[0.0; 6], &mut g);
    assert!(g[1].abs() > 10.0, "shoulder gravity torque {}", g[1]);
    assert!(g[0].abs() < 1e-12, "the waist axis is vertical");
}

#[test]
fn forward_kinematics_places_the_scara_tool() {
    let robot = load("gmf_a500.urdf");
    let mut ws = robot.workspace();
    let q = [0.4, -1.2];
    let poses = robot.forward_kinematics(&mut ws, &q);
    let tool = robot
        .links
        .iter()
        .position(|l| l.name == "tool_flange")
        .unwrap();
    let p = poses[tool].translation.vector;
    let x = 0.40 * q[0].cos() + 0.30 * (q[0] + q[1]).cos();
    let y = 0.40 * q[0].sin() + 0.30 * (q[0] + q[1]).sin();
    assert!((p.x - x).abs() < 1e-12 && (p.y - y).abs() < 1e-12 && (p.z - 0.60).abs() < 1e-12);
}

#[test]
fn welded_links_add_their_inertia_to_the_moving_body() {
    // The same arm twice: the tip mass as part of the link, or on a welded child link.
    let body = |extra: &str, tip: &str| {
        format!(
            r#"<robot name="w"><link name="base"/>
            <link name="arm"><inertial><origin xyz="0.5 0 0"/><mass value="{extra}"/>
              <inertia ixx="0.1" iyy="0.2" izz="0.2" ixy="0" ixz="0" iyz="0"/></inertial></link>
            <joint name="j" type="continuous"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/></joint>
            {tip}</robot>"#
        )
    };
    let welded = body(
        "2",
        r#"<link name="tip"><inertial><origin xyz="0 0.1 0" rpy="0 0 0.3"/><mass value="1"/>
             <inertia ixx="0.01" iyy="0.02" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial></link>
           <joint name="weld" type="fixed"><parent link="arm"/><child link="tip"/>
             <origin xyz="1 0 0" rpy="0 0 0.5"/></joint>"#,
    );
    let robot = Robot::from_urdf_str(&welded, "w.urdf").unwrap();
    assert_eq!(robot.dof(), 1);
    assert!((robot.joints[0].body_mass() - 3.0).abs() < 1e-15);
    let mut ws = robot.workspace();
    let mut tau = [0.0];
    robot.rnea(&mut ws, &[0.0], &[0.0], &[1.0], Gravity::Off, &mut tau);
    // About the z axis: arm 0.2 + 2 * 0.5^2; tip izz 0.03 (its z is unrotated by the yaws)
    // plus 1 kg at distance |(1, 0, 0) + Rz(0.5) (0, 0.1, 0)| from the axis.
    let tip = (1.0 - 0.1 * 0.5f64.sin(), 0.1 * 0.5f64.cos());
    let want = 0.2 + 2.0 * 0.25 + 0.03 + (tip.0 * tip.0 + tip.1 * tip.1);
    assert!((tau[0] - want).abs() < 1e-12, "{} vs {want}", tau[0]);
}

#[test]
fn prismatic_joint_moves_its_mass_linearly() {
    let urdf = r#"<robot name="slider"><link name="base"/>
        <link name="cart"><inertial><mass value="4"/>
          <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
        <joint name="rail" type="prismatic"><parent link="base"/><child link="cart"/>
          <axis xyz="0 0 1"/><limit lower="0" upper="1" effort="100" velocity="1"/></joint>
        </robot>"#;
    let robot = Robot::from_urdf_str(urdf, "slider.urdf").unwrap();
    let mut ws = robot.workspace();
    let mut tau = [0.0];
    robot.rnea(&mut ws, &[0.3], &[2.0], &[1.5], Gravity::On, &mut tau);
    // m (qdd + 9.80665) against gravity along the vertical rail.
    assert!((tau[0] - 4.0 * (1.5 + 9.80665)).abs() < 1e-12, "{}", tau[0]);
    let poses = robot.forward_kinematics(&mut ws, &[0.3]);
    assert!((poses[1].translation.vector.z - 0.3).abs() < 1e-15);
}

/// ABA solves what CRBA and RNEA state: M(q) qdd = tau - C(q, qd) qd - g(q), to 1e-12.
#[test]
fn aba_agrees_with_crba_and_a_solve() {
    let mut rng = Rng::new(11);
    for name in ROBOTS {
        let robot = load(name);
        let n = robot.dof();
        let mut ws = robot.workspace();
        let mut m = DMatrix::zeros(n, n);
        let (mut bias, mut qdd) = (vec![0.0; n], vec![0.0; n]);
        let zero = vec![0.0; n];
        for gravity in [Gravity::On, Gravity::Off] {
            for _ in 0..200 {
                let (q, qd, tau) = (rng.vector(n, 3.0), rng.vector(n, 4.0), rng.vector(n, 50.0));
                robot.forward_dynamics(&mut ws, &q, &qd, &tau, gravity, &mut qdd);
                robot.mass_matrix(&mut ws, &q, &mut m);
                robot.rnea(&mut ws, &q, &qd, &zero, gravity, &mut bias);
                let rhs = DVector::from_iterator(n, tau.iter().zip(&bias).map(|(t, b)| t - b));
                let want = m
                    .clone()
                    .cholesky()
                    .expect("M is positive definite")
                    .solve(&rhs);
                assert_close(name, &qdd, want.as_slice(), 1e-12);
                // And back: RNEA of ABA's accelerations is the torque.
                let mut again = vec![0.0; n];
                robot.rnea(&mut ws, &q, &qd, &qdd, gravity, &mut again);
                assert_close(name, &again, &tau, 1e-10);
            }
        }
    }
}
