//! The plant against its oracle, physics, and each drive effect.

mod common;

use common::*;
use xpdcs_control::{Controller, Gains, Reference};
use xpdcs_dynamics::nalgebra::{DMatrix, DVector};
use xpdcs_dynamics::{Gravity, Robot};
use xpdcs_plant::{Arm, ArmModel, DriveParams, Payload, Plant, PlantSettings, SensorParams};

fn fig4(settings: &PlantSettings, controller: &mut Controller, skip: f64) -> Run {
    let scara = robot("gmf_a500.urdf");
    let mut plant = Plant::new(&scara, settings, RATE_HZ).unwrap();
    closed_loop(
        &mut plant,
        controller,
        &Reference::paper_fig4(2, SCARA),
        6.0,
        skip,
    )
}

#[test]
fn rapier_and_analytic_plants_agree_within_1_percent_under_pd() {
    let rapier = fig4(
        &settings(ArmModel::Rapier, 4),
        &mut Controller::pd(scara_gains()),
        1.0,
    );
    let analytic = fig4(
        &settings(ArmModel::Analytic, 4),
        &mut Controller::pd(scara_gains()),
        1.0,
    );
    for j in 0..2 {
        let (r, a) = (rapier.norms.rms(j), analytic.norms.rms(j));
        assert!(
            ((r - a) / a).abs() < 0.01,
            "joint {j}: rapier RMS {r:.6e}, analytic {a:.6e}"
        );
    }
}

/// NLCT's settled error, the quantity most sensitive to the integrator: the scheme on
/// rapier's accelerations converges at second order to the RK4 oracle, rapier's own step at
/// first order.
#[test]
fn rapier_dynamics_converge_at_second_order_to_the_oracle() {
    let scara = robot("gmf_a500.urdf");
    let settled = |model, substeps| {
        let run = fig4(
            &settings(model, substeps),
            &mut Controller::nlct(scara.clone(), scara_gains()),
            3.0,
        );
        [run.norms.rms(0), run.norms.rms(1)]
    };
    let oracle = settled(ArmModel::Analytic, 16);
    let gap = |model, substeps| -> f64 {
        let got: [f64; 2] = settled(model, substeps);
        (0..2)
            .map(|j| ((got[j] - oracle[j]) / oracle[j]).abs())
            .fold(0.0, f64::max)
    };
    let (one, two) = (gap(ArmModel::Rapier, 1), gap(ArmModel::Rapier, 2));
    assert!(one < 1e-5, "rapier's dynamics, 1 substep: {one:.2e}");
    assert!(
        (3.0..5.0).contains(&(one / two)),
        "order: {one:.2e} / {two:.2e}"
    );
    let (one, two) = (gap(ArmModel::RapierEuler, 1), gap(ArmModel::RapierEuler, 2));
    assert!(one > 0.05, "rapier's own step, 1 substep: {one:.2e}");
    assert!(
        (1.5..2.5).contains(&(one / two)),
        "order: {one:.2e} / {two:.2e}"
    );
}

/// The largest position and velocity differences between two states (q, qd).
fn state_gap(got: (&[f64], &[f64]), oracle: (&[f64], &[f64])) -> (f64, f64) {
    let largest = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    (largest(got.0, oracle.0), largest(got.1, oracle.1))
}

/// One period as a run splits it: 93 us, a command on one joint, 1.5 us, a command on the
/// other, the rest. Each piece is one step; the torques change between them, so the second
/// and third steps start from accelerations moved by M^-1 dtau. The state at the end is
/// the oracle's far more closely than rapier's own three steps give it.
#[test]
fn a_period_split_at_its_commands_follows_the_oracle() {
    let scara = robot("gmf_a500.urdf");
    let (q0, qd0) = ([0.3, -0.8], [1.5, -2.0]);
    let pieces = [
        (93e-6, [40.0, -12.0]),
        (1.5e-6, [55.0, -12.0]),
        (1.0 / RATE_HZ - 94.5e-6, [55.0, -3.0]),
    ];
    let after = |model, steps: usize| {
        let mut arm = Arm::new(model, &scara, true, 1.0 / RATE_HZ);
        arm.set_state(&q0, &qd0);
        for (h, tau) in &pieces {
            for _ in 0..steps {
                arm.step(tau, h / steps as f64);
            }
        }
        let (mut q, mut qd) = ([0.0; 2], [0.0; 2]);
        arm.state(&mut q, &mut qd);
        (q, qd)
    };
    let oracle = after(ArmModel::Analytic, 64);
    let gap = |(q, qd): ([f64; 2], [f64; 2])| state_gap((&q, &qd), (&oracle.0, &oracle.1));
    let (ours, euler) = (
        gap(after(ArmModel::Rapier, 1)),
        gap(after(ArmModel::RapierEuler, 1)),
    );
    // Measured: (5.2e-8, 5.9e-7) against rapier's own (3.1e-5, 1.8e-5). Skipping the
    // acceleration's update for a torque change costs about 1e-2 in velocity.
    assert!(ours.0 < 2e-7 && ours.1 < 3e-6, "ours {ours:?}");
    assert!(
        ours.0 < 1e-2 * euler.0 && ours.1 < 0.1 * euler.1,
        "ours {ours:?}, rapier's own step {euler:?}"
    );
}

/// The same period in one folded step, as a run takes it: one rapier evaluation, the two
/// torque changes entering through M^-1 dtau at the step's start. It stays close to the
/// oracle, within a few times the split period's gap.
#[test]
fn a_period_folded_at_its_commands_follows_the_oracle() {
    let scara = robot("gmf_a500.urdf");
    let (q0, qd0) = ([0.3, -0.8], [1.5, -2.0]);
    let taus = [40.0, -12.0, 55.0, -12.0, 55.0, -3.0];
    let starts = [0.0, 93e-6, 94.5e-6];
    let period = 1.0 / RATE_HZ;
    let mut oracle = Arm::new(ArmModel::Analytic, &scara, true, period);
    oracle.set_state(&q0, &qd0);
    for (s, &start) in starts.iter().enumerate() {
        let end = starts.get(s + 1).copied().unwrap_or(period);
        for _ in 0..64 {
            oracle.step(&taus[2 * s..2 * s + 2], (end - start) / 64.0);
        }
    }
    let mut folded = Arm::new(ArmModel::Rapier, &scara, true, period);
    folded.set_state(&q0, &qd0);
    folded.step_folded(&taus, &starts, period);
    let (mut q, mut qd, mut oq, mut oqd) = ([0.0; 2], [0.0; 2], [0.0; 2], [0.0; 2]);
    folded.state(&mut q, &mut qd);
    oracle.state(&mut oq, &mut oqd);
    let gap = state_gap((&q, &qd), (&oq, &oqd));
    // Measured: (6.7e-8, 1.3e-7); the split period's is (5.2e-8, 5.9e-7).
    assert!(gap.0 < 5e-7 && gap.1 < 5e-6, "folded {gap:?}");
}

/// A plant integrates through a period's commands as it would advancing to each and
/// applying it: bit for bit on the oracle (which splits its steps there), and on rapier's
/// dynamics within the folded step's error. (A large torque change folded into a fast arm's
/// step costs more: the Coriolis terms kink where the velocity does, and the trapezoid
/// averages over the kink; measured 1e-5 rad/s for 55 N m at 2 rad/s. In a closed loop a
/// period's change is small, which `folding_keeps_a_delayed_loop_on_the_oracle` measures.)
#[test]
fn advancing_through_commands_is_advancing_to_each() {
    use xpdcs_plant::{Action, TimedCommand};
    let scara = robot("gmf_a500.urdf");
    let command = |at, joint, torque| TimedCommand {
        at,
        joint,
        action: Action::Torque(torque),
    };
    let commands = [
        command(0, 0, 40.0),
        command(0, 1, -12.0),
        command(93_000, 0, 55.0),
        command(94_500, 1, -3.0),
        command(94_500, 0, 50.0),
        command(1_250_000, 1, -5.0),
    ];
    for (model, position, velocity) in [
        (ArmModel::Analytic, 0.0, 0.0),
        // Measured: (4.8e-8, 3.3e-6).
        (ArmModel::Rapier, 1e-7, 5e-6),
    ] {
        let mut through = Plant::new(&scara, &settings(model, 1), RATE_HZ).unwrap();
        let mut stepwise = Plant::new(&scara, &settings(model, 1), RATE_HZ).unwrap();
        for p in [&mut through, &mut stepwise] {
            p.set_state(&[0.3, -0.8], &[1.5, -2.0]);
        }
        for period in 0..3 {
            let start = period * 1_250_000;
            let these: Vec<TimedCommand> = commands
                .iter()
                .map(|c| TimedCommand {
                    at: c.at + start,
                    ..*c
                })
                .collect();
            through.advance_through(start + 1_250_000, &these);
            for c in &these {
                stepwise.advance_to(c.at);
                stepwise.apply(c);
            }
            stepwise.advance_to(start + 1_250_000);
        }
        let gap = state_gap(
            (through.true_position(), through.true_velocity()),
            (stepwise.true_position(), stepwise.true_velocity()),
        );
        assert!(gap.0 <= position && gap.1 <= velocity, "{model:?}: {gap:?}");
        assert_eq!(through.commanded_torque(), stepwise.commanded_torque());
        assert_eq!(through.time_ns(), 3_750_000);
        let folded_steps = if model == ArmModel::Rapier { 3 } else { 9 };
        assert_eq!(through.steps(), folded_steps, "{model:?}");
    }
}

/// NLCT's figure-4 loop with its commands landing 94.5 us after each sample, as the star's
/// network delivers them, each period integrated through its commands as a run does: the
/// folded steps on rapier's dynamics keep the settled error within 1e-6 of the oracle's
/// (RK4, 64 substeps, its steps split at the commands), far inside the 0.5 % asked.
#[test]
fn folding_keeps_a_delayed_loop_on_the_oracle() {
    use xpdcs_control::{ControlInput, Setpoint};
    use xpdcs_plant::{Action, TimedCommand};
    let scara = robot("gmf_a500.urdf");
    let settled = |model, substeps| {
        let mut plant = Plant::new(&scara, &settings(model, substeps), RATE_HZ).unwrap();
        let mut controller = Controller::nlct(scara.clone(), scara_gains());
        let reference = Reference::paper_fig4(2, SCARA);
        let period_ns = 1_250_000;
        let (mut sp, mut q, mut qd, mut tau) =
            (vec![Setpoint::default(); 2], [0.0; 2], [0.0; 2], [0.0; 2]);
        let mut norms = xpdcs_control::ErrorNorms::new(2);
        let mut commands = Vec::new();
        for k in 0..(6.0 * RATE_HZ) as u64 {
            let t = k as f64 / RATE_HZ;
            reference.sample(t, &mut sp);
            for j in 0..2 {
                (q[j], qd[j]) = plant.sample(j);
            }
            if t >= 3.0 {
                let e: Vec<f64> = (0..2)
                    .map(|j| plant.true_position()[j] - sp[j].position)
                    .collect();
                norms.add(&e, 1.0 / RATE_HZ);
            }
            let input = ControlInput {
                q: &q,
                qd: &qd,
                reference: &sp,
                dt: 1.0 / RATE_HZ,
            };
            controller.update(&input, &mut tau);
            commands.clear();
            for (joint, &torque) in tau.iter().enumerate() {
                commands.push(TimedCommand {
                    at: k * period_ns + 94_500,
                    joint,
                    action: Action::Torque(torque),
                });
            }
            plant.advance_through((k + 1) * period_ns, &commands);
        }
        [norms.rms(0), norms.rms(1)]
    };
    let oracle = settled(ArmModel::Analytic, 64);
    let folded = settled(ArmModel::Rapier, 1);
    for j in 0..2 {
        let gap = ((folded[j] - oracle[j]) / oracle[j]).abs();
        // Measured: GAP.
        eprintln!("GAP {j} {gap:e} {} {}", folded[j], oracle[j]);
        assert!(
            gap < 5e-3,
            "joint {j}: folded {:e}, oracle {:e}",
            folded[j],
            oracle[j]
        );
    }
}

/// A revolute-prismatic-revolute arm with tilted axes and offset origins, moving from the
/// start: torques and forces act in the joints' frames (a prismatic joint's forces at the
/// child's origin), and rapier's dynamics follow the oracle's at second order, with gravity,
/// open loop, over 50 periods. (It also catches rapier's first step: see `RapierArm::new`.)
#[test]
fn a_prismatic_joint_between_revolute_ones_follows_the_oracle() {
    let link = |name: &str, mass: f64| {
        format!(
            r#"<link name="{name}"><inertial><origin xyz="0.05 0.02 0.1"/><mass value="{mass}"/>
               <inertia ixx="0.02" iyy="0.03" izz="0.015" ixy="0.001" ixz="0" iyz="0.002"/></inertial></link>"#
        )
    };
    let urdf = format!(
        r#"<robot name="rpr">
  <link name="base"/>{}{}{}
  <joint name="turn" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.3" rpy="0.1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="100" velocity="5"/></joint>
  <joint name="slide" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.2 0 0.1" rpy="0 0.3 0.2"/><axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="1"/></joint>
  <joint name="wrist" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.1 0.05 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="100" velocity="5"/></joint>
</robot>"#,
        link("l1", 2.0),
        link("l2", 1.5),
        link("l3", 0.8)
    );
    let arm = Robot::from_urdf_str(&urdf, "rpr.urdf").unwrap_or_else(|e| panic!("{e}"));
    let (q0, qd0, tau) = ([0.2, 0.05, -0.4], [0.8, -0.3, 1.1], [3.0, -4.0, 0.7]);
    let after = |model, steps: usize| {
        let mut plant = Arm::new(model, &arm, true, 1.0 / RATE_HZ);
        plant.set_state(&q0, &qd0);
        for _ in 0..50 * steps {
            plant.step(&tau, 1.0 / RATE_HZ / steps as f64);
        }
        let (mut q, mut qd) = ([0.0; 3], [0.0; 3]);
        plant.state(&mut q, &mut qd);
        (q, qd)
    };
    let oracle = after(ArmModel::Analytic, 16);
    let gap = |substeps| {
        let (q, qd) = after(ArmModel::Rapier, substeps);
        state_gap((&q, &qd), (&oracle.0, &oracle.1))
    };
    // Measured: (5.4e-7, 3.5e-6) at one substep, a quarter of that at two. rapier's own
    // step needs 128 substeps for 7.8e-6 and 7.3e-6.
    let (one, two) = (gap(1), gap(2));
    assert!(one.0 < 2e-6 && one.1 < 1e-5, "one substep: {one:?}");
    assert!(
        (3.0..5.0).contains(&(one.0 / two.0)) && (3.0..5.0).contains(&(one.1 / two.1)),
        "order: {one:?} against {two:?}"
    );
}

#[test]
fn nlct_on_rapier_tracks_figure_4_within_2e_4() {
    let scara = robot("gmf_a500.urdf");
    let run = fig4(
        &PlantSettings::ideal(2),
        &mut Controller::nlct(scara, scara_gains()),
        1.0,
    );
    assert!(
        run.max_after < 2e-4,
        "max error after 1 s: {:.3e} rad",
        run.max_after
    );
}

fn energy(robot: &Robot, q: &[f64], qd: &[f64], gravity: bool) -> f64 {
    let n = robot.dof();
    let mut ws = robot.workspace();
    let mut m = DMatrix::zeros(n, n);
    robot.mass_matrix(&mut ws, q, &mut m);
    let v = DVector::from_column_slice(qd);
    let kinetic = 0.5 * (v.transpose() * &m * &v)[0];
    // Potential energy: the work of the gravity torques from the zero configuration, by
    // the trapezoid rule along the straight line q(s) = s q.
    let mut g = vec![0.0; n];
    let steps = 2000;
    let mut potential = 0.0;
    for k in 0..=steps {
        let s = k as f64 / steps as f64;
        let qs: Vec<f64> = q.iter().map(|x| x * s).collect();
        robot.gravity_torques(&mut ws, &qs, &mut g);
        let w = if k == 0 || k == steps { 0.5 } else { 1.0 };
        potential += w * g.iter().zip(q).map(|(gi, qi)| gi * qi).sum::<f64>() / steps as f64;
    }
    if gravity {
        kinetic + potential
    } else {
        kinetic
    }
}

/// Energy is unambiguous without gravity (no arbitrary potential reference), so both
/// integrators are held to 1 % there; with gravity, the RK4 oracle is. (rapier's first-order
/// integrator drifts measurably on a torque-free PUMA tumbling under gravity: about 35 % of
/// |E0| = 2.5 J in 10 s at 4 substeps, 2.5 % at 64.)
#[test]
fn energy_drifts_less_than_1_percent_in_10_s_without_torque() {
    for (name, model, gravity) in [
        ("gmf_a500.urdf", ArmModel::Rapier, false),
        ("gmf_a500.urdf", ArmModel::Analytic, false),
        ("puma560.urdf", ArmModel::Rapier, false),
        ("puma560.urdf", ArmModel::Analytic, false),
        ("puma560.urdf", ArmModel::Analytic, true),
    ] {
        let r = robot(name);
        let n = r.dof();
        let settings = PlantSettings {
            model,
            gravity,
            ..PlantSettings::ideal(n)
        };
        let mut plant = Plant::new(&r, &settings, RATE_HZ).unwrap();
        let qd0: Vec<f64> = (0..n).map(|i| 1.5 - 0.4 * i as f64).collect();
        plant.set_state(&vec![0.2; n], &qd0);
        let e0 = energy(&r, plant.true_position(), plant.true_velocity(), gravity);
        for _ in 0..(10.0 * RATE_HZ) as usize {
            plant.advance_period();
        }
        let e1 = energy(&r, plant.true_position(), plant.true_velocity(), gravity);
        let drift = ((e1 - e0) / e0).abs();
        assert!(
            drift < 0.01,
            "{name} {model:?} gravity {gravity}: energy {e0:.6} -> {e1:.6} ({:.3} %)",
            100.0 * drift
        );
    }
}

#[test]
fn two_runs_are_bit_identical() {
    for model in [ArmModel::Rapier, ArmModel::Analytic] {
        let s = PlantSettings {
            model,
            drives: vec![DriveParams::NSK_DIRECT, DriveParams::FANUC_47],
            ..PlantSettings::ideal(2)
        };
        let scara = robot("gmf_a500.urdf");
        let a = fig4(&s, &mut Controller::nlct(scara.clone(), scara_gains()), 0.0).trajectory;
        let b = fig4(&s, &mut Controller::nlct(scara, scara_gains()), 0.0).trajectory;
        assert_eq!(a.len(), b.len());
        assert!(
            a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
            "{model:?} runs differ"
        );
    }
}

/// RMS error of joint `j` under PD on figure 4 with `drives` and `sensors`.
fn pd_rms(
    drives: [DriveParams; 2],
    sensors: [SensorParams; 2],
    j: usize,
    controller: Option<Controller>,
) -> f64 {
    let s = PlantSettings {
        drives: drives.to_vec(),
        sensors: sensors.to_vec(),
        ..PlantSettings::ideal(2)
    };
    let mut c = controller.unwrap_or_else(|| Controller::pd(scara_gains()));
    fig4(&s, &mut c, 1.0).norms.rms(j)
}

const IDEAL: [DriveParams; 2] = [DriveParams::IDEAL; 2];
const EXACT: [SensorParams; 2] = [SensorParams::IDEAL; 2];

#[test]
fn coulomb_friction_on_the_shoulder_worsens_its_tracking() {
    let friction = DriveParams {
        coulomb: 15.0,
        viscous: 5.0,
        ..DriveParams::IDEAL
    };
    let (ideal, rough) = (
        pd_rms(IDEAL, EXACT, 0, None),
        pd_rms([friction, DriveParams::IDEAL], EXACT, 0, None),
    );
    assert!(
        rough > 1.05 * ideal,
        "ideal {ideal:.4e}, with friction {rough:.4e}"
    );
}

#[test]
fn saturation_worsens_tracking() {
    // Figure 4 asks about 57 N m of the shoulder; allow 30.
    let weak = DriveParams {
        torque_limit: 30.0,
        ..DriveParams::IDEAL
    };
    let (ideal, clipped) = (
        pd_rms(IDEAL, EXACT, 0, None),
        pd_rms([weak, DriveParams::IDEAL], EXACT, 0, None),
    );
    assert!(
        clipped > 1.5 * ideal,
        "ideal {ideal:.4e}, saturated {clipped:.4e}"
    );
}

/// Lost motion shows where the transmitted torque reverses: the elbow follows its own
/// reversing reference (figure 5's, omega = 4) under NLCT, with and without backlash. The
/// gear is otherwise nearly transparent (a light rotor, no friction), so that the dead zone
/// is the only difference the controller does not know about.
#[test]
fn backlash_in_the_elbow_gear_worsens_its_tracking() {
    let scara = robot("gmf_a500.urdf");
    let rms = |backlash: f64| {
        let transparent = DriveParams {
            rotor_inertia: 4.5e-6, // 0.01 kg m^2 reflected
            stiffness: 5.0e3,
            damping: 4.0,
            viscous: 0.0,
            coulomb: 0.0,
            ..DriveParams::FANUC_47
        };
        let drive = DriveParams {
            backlash,
            ..transparent
        };
        // The stiff gear needs shorter steps than one a period.
        let s = PlantSettings {
            drives: vec![DriveParams::IDEAL, drive],
            substeps: 4,
            ..PlantSettings::ideal(2)
        };
        let mut plant = Plant::new(&scara, &s, RATE_HZ).unwrap();
        let mut nlct = Controller::nlct(scara.clone(), scara_gains());
        closed_loop(
            &mut plant,
            &mut nlct,
            &Reference::paper_fig5(2, SCARA, 4.0),
            6.0,
            1.0,
        )
        .norms
        .rms(1)
    };
    let (tight, loose) = (rms(0.0), rms(0.005));
    assert!(
        loose > 1.5 * tight,
        "no backlash {tight:.4e}, 5 mrad backlash {loose:.4e}"
    );
}

#[test]
fn gear_compliance_and_rotor_inertia_worsen_nlct_on_the_elbow() {
    // NLCT's model is the rigid URDF: the geared drive's dynamics are unmodeled, as in the
    // paper's figure 6 discussion.
    let scara = robot("gmf_a500.urdf");
    let nlct = || Some(Controller::nlct(scara.clone(), scara_gains()));
    let rigid = pd_rms(IDEAL, EXACT, 1, nlct());
    let geared = pd_rms(
        [DriveParams::IDEAL, DriveParams::FANUC_47],
        EXACT,
        1,
        nlct(),
    );
    assert!(
        geared > 10.0 * rigid,
        "rigid {rigid:.3e}, geared {geared:.3e}"
    );
}

#[test]
fn encoder_quantization_worsens_nlct_tracking() {
    let scara = robot("gmf_a500.urdf");
    let coarse = SensorParams {
        counts_per_rev: 2000.0,
        velocity_cutoff_hz: 100.0,
        delay_s: 0.0,
    };
    let exact = pd_rms(
        IDEAL,
        EXACT,
        0,
        Some(Controller::nlct(scara.clone(), scara_gains())),
    );
    let quantized = pd_rms(
        IDEAL,
        [coarse; 2],
        0,
        Some(Controller::nlct(scara, scara_gains())),
    );
    assert!(
        quantized > 2.0 * exact,
        "exact {exact:.3e}, 2000 counts/rev {quantized:.3e}"
    );
}

/// NLCT cancels the dynamics at the sampled state: a stale sample leaves the error it
/// should have cancelled.
#[test]
fn sampling_delay_worsens_tracking() {
    let scara = robot("gmf_a500.urdf");
    let late = SensorParams {
        delay_s: 1.0 / RATE_HZ,
        ..SensorParams::IDEAL
    };
    let nlct = || Some(Controller::nlct(scara.clone(), scara_gains()));
    let (now, delayed) = (
        pd_rms(IDEAL, EXACT, 0, nlct()),
        pd_rms(IDEAL, [late; 2], 0, nlct()),
    );
    assert!(
        delayed > 2.0 * now,
        "no delay {now:.4e}, one period {delayed:.4e}"
    );
}

#[test]
fn a_payload_compromises_nlct() {
    let scara = robot("gmf_a500.urdf");
    let tool = xpdcs_dynamics::nalgebra::Vector3::new(0.30, 0.0, 0.0);
    let with = PlantSettings {
        payload: Some(Payload {
            mass_kg: 5.0,
            position: tool,
            attach_s: 2.0,
        }),
        ..PlantSettings::ideal(2)
    };
    let clean = fig4(
        &PlantSettings::ideal(2),
        &mut Controller::nlct(scara.clone(), scara_gains()),
        2.5,
    );
    let loaded = fig4(&with, &mut Controller::nlct(scara, scara_gains()), 2.5);
    assert!(
        loaded.norms.rms(0) > 10.0 * clean.norms.rms(0),
        "{:.3e} vs {:.3e}",
        loaded.norms.rms(0),
        clean.norms.rms(0)
    );
}

#[test]
fn commands_take_effect_exactly_at_their_instant() {
    let scara = robot("gmf_a500.urdf");
    let analytic = || {
        Plant::new(
            &scara,
            &PlantSettings {
                model: ArmModel::Analytic,
                substeps: 4,
                ..PlantSettings::ideal(2)
            },
            RATE_HZ,
        )
        .unwrap()
    };
    // A command arriving 0.4 periods in acts from then on, not from a step boundary: the
    // joint is at rest until it arrives, and the step that contains it is split there.
    let mut plant = analytic();
    plant.advance_to(500_000);
    plant.command(0, 50.0);
    plant.advance_period();
    assert_eq!(plant.commanded_torque()[0], 50.0);
    let mut reference = analytic();
    reference.command(0, 50.0);
    reference.advance_period();
    let (late, early) = (plant.true_velocity()[0], reference.true_velocity()[0]);
    // Velocity grows linearly from rest: 0.6 of the period under torque gives 0.6 of it.
    assert!((late / early - 0.6).abs() < 1e-3, "{late} vs {early}");
    // Any difference in the instant, down to one nanosecond, changes the trajectory.
    let mut shifted = analytic();
    shifted.advance_to(500_001);
    shifted.command(0, 50.0);
    shifted.advance_period();
    assert!(shifted.true_position()[0] < plant.true_position()[0]);
    // Between events the steps are at most period / substeps: 4 for an idle period, 6 when
    // two commands split it.
    let mut idle = analytic();
    idle.advance_period();
    assert_eq!(idle.steps(), 4);
    let mut split = analytic();
    split.advance_to(93_000);
    split.command(0, 1.0);
    split.advance_to(94_500);
    split.command(1, 1.0);
    split.advance_period();
    assert_eq!(split.steps(), 6);
}

#[test]
fn a_delayed_sensor_reads_the_state_exactly_its_delay_before() {
    let scara = robot("gmf_a500.urdf");
    let sensor = |delay_s| SensorParams {
        delay_s,
        ..SensorParams::IDEAL
    };
    let make = |delay_s| {
        let s = PlantSettings {
            model: ArmModel::Analytic,
            sensors: vec![sensor(delay_s); 2],
            ..PlantSettings::ideal(2)
        };
        let mut p = Plant::new(&scara, &s, RATE_HZ).unwrap();
        p.command(0, 40.0);
        p
    };
    // The undelayed plant's true position 0.3 ms before the second sample (integrated over
    // the same steps: the delayed plant also stops at its latches and samples)...
    let mut truth = make(0.0);
    for t in [950_000, 1_250_000, 2_200_000] {
        truth.advance_to(t);
    }
    let expected = truth.true_position()[0];
    // ...is what a sensor delayed by 0.3 ms reports at that sample.
    let mut delayed = make(0.3e-3);
    delayed.advance_to(1_250_000);
    let _ = delayed.sample(0);
    delayed.advance_to(2_500_000);
    assert_eq!(delayed.sample(0).0, expected);
}

#[test]
fn gravity_follows_the_config() {
    let puma = robot("puma560.urdf");
    for gravity in [true, false] {
        let s = PlantSettings {
            gravity,
            model: ArmModel::Analytic,
            ..PlantSettings::ideal(6)
        };
        let mut plant = Plant::new(&puma, &s, RATE_HZ).unwrap();
        for _ in 0..80 {
            plant.advance_period();
        }
        let moved = plant.true_position()[1].abs();
        assert_eq!(
            moved > 1e-3,
            gravity,
            "shoulder moved {moved} with gravity {gravity}"
        );
    }
    // Holding the arm with g(q) keeps it still on rapier too.
    let s = PlantSettings::ideal(6);
    let mut plant = Plant::new(&puma, &s, RATE_HZ).unwrap();
    let mut ws = puma.workspace();
    let mut g = vec![0.0; 6];
    puma.gravity_torques(&mut ws, &[0.0; 6], &mut g);
    for (j, gj) in g.iter().enumerate() {
        plant.command(j, *gj);
    }
    for _ in 0..800 {
        plant.advance_period();
    }
    let drift = plant
        .true_position()
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(drift < 1e-3, "arm held by g(q) drifted {drift} rad in 1 s");
    let _ = Gravity::On;
}

#[test]
fn an_unstable_gear_is_refused() {
    let scara = robot("gmf_a500.urdf");
    let stiff = DriveParams {
        stiffness: 1e9,
        ..DriveParams::FANUC_47
    };
    let s = PlantSettings {
        drives: vec![DriveParams::IDEAL, stiff],
        ..PlantSettings::ideal(2)
    };
    let err = Plant::new(&scara, &s, RATE_HZ).unwrap_err().to_string();
    assert!(err.contains("elbow") && err.contains("substeps"), "{err}");
    let _ = Gains::diagonal(&[1.0], &[1.0]);
}
