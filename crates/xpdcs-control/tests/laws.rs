//! The laws in closed loop on an analytic plant, and the factorization they rely on.

mod common;

use common::{Rk4Plant, robot, run};
use xpdcs_control::planar::PlanarChain;
use xpdcs_control::reference::PaperJoints;
use xpdcs_control::{Adaptation, Controller, Gains, InitialEstimate, Reference};
use xpdcs_dynamics::nalgebra::{DMatrix, DVector};

/// Chain order of gmf_a500.urdf is (shoulder, elbow); the paper's link 0 is the elbow.
const SCARA: PaperJoints = PaperJoints { link0: 1, link1: 0 };
const ELBOW: usize = 1;

/// The same gains for every law, as in the paper: shoulder kp 2500, kd 200; elbow kp 500, kd 30.
fn scara_gains() -> Gains {
    Gains::diagonal(&[2500.0, 500.0], &[200.0, 30.0])
}

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    fn vector(&mut self, n: usize, scale: f64) -> Vec<f64> {
        (0..n).map(|_| scale * self.next()).collect()
    }
}

#[test]
fn factorization_is_exact_for_planar_chains_of_two_and_three_links() {
    let mut rng = Lcg(42);
    for name in ["gmf_a500.urdf", "planar3.urdf"] {
        let r = robot(name);
        let n = r.dof();
        let chain = PlanarChain::from_robot(&r).expect("planar");
        let (m_hat, c_hat) = (chain.m_hat(), chain.c_hat());
        let mut ws = r.workspace();
        let (mut m, mut m_tilde) = (DMatrix::zeros(n, n), DMatrix::zeros(chain.m_rows(), n));
        let (mut bias, mut v) = (vec![0.0; n], vec![0.0; chain.c_rows()]);
        let mut scratch = chain.scratch();
        for _ in 0..200 {
            let (q, qd) = (rng.vector(n, 3.1), rng.vector(n, 5.0));
            r.mass_matrix(&mut ws, &q, &mut m);
            chain.m_tilde(&q, &mut m_tilde);
            assert!(
                (&m_hat * &m_tilde - &m).abs().max() < 1e-12,
                "{name}: M^ M~ != M at {q:?}"
            );
            r.bias_torques(&mut ws, &q, &qd, &mut bias);
            chain.prepare(&q, &qd, &mut scratch);
            chain.c_tilde_times(&scratch, &qd, &mut v);
            let cv = &c_hat * DVector::from_column_slice(&v);
            for i in 0..n {
                assert!(
                    (cv[i] - bias[i]).abs() < 1e-11,
                    "{name}: C^ C~ qd != C qd at {q:?} {qd:?}"
                );
            }
        }
    }
}

#[test]
fn two_link_factorization_is_design_md_s() {
    let chain = PlanarChain::from_robot(&robot("gmf_a500.urdf")).unwrap();
    let (a1, a2, a3) = (4.079, 0.84, 0.541);
    let want = DMatrix::from_row_slice(2, 4, &[a1, a3, 2.0 * a2, a2, a3, a3, a2, 0.0]);
    assert!(
        (chain.m_hat() - want).abs().max() < 1e-12,
        "{}",
        chain.m_hat()
    );
    assert!((chain.c_hat() - DMatrix::identity(2, 2) * a2).abs().max() < 1e-12);
    // C~ = sin(q2) [-qd2, -(qd1 + qd2); qd1, 0]: check it column by column.
    let (q, qd): ([f64; 2], [f64; 2]) = ([0.3, 0.9], [1.5, -0.7]);
    let s = q[1].sin();
    let mut col = [0.0; 2];
    let mut scratch = chain.scratch();
    chain.prepare(&q, &qd, &mut scratch);
    chain.c_tilde_times(&scratch, &[1.0, 0.0], &mut col);
    assert!((col[0] + s * qd[1]).abs() < 1e-15 && (col[1] - s * qd[0]).abs() < 1e-15);
    chain.c_tilde_times(&scratch, &[0.0, 1.0], &mut col);
    assert!((col[0] + s * (qd[0] + qd[1])).abs() < 1e-15 && col[1].abs() < 1e-15);
}

#[test]
fn the_puma_is_not_planar() {
    let err = PlanarChain::from_robot(&robot("puma560.urdf")).unwrap_err();
    assert!(
        err.to_string().contains("not a planar revolute chain"),
        "{err}"
    );
}

#[test]
fn pd_shows_the_papers_steady_coupling_error_on_link_0() {
    let scara = robot("gmf_a500.urdf");
    let mut plant = Rk4Plant::new(scara.clone(), 2);
    let mut pd = Controller::pd(scara_gains());
    let mut late_max: f64 = 0.0;
    run(
        &mut plant,
        &mut pd,
        &Reference::paper_fig4(2, SCARA),
        6.0,
        |t, e| {
            if t > 2.0 {
                late_max = late_max.max(e[ELBOW].abs());
            }
        },
    );
    eprintln!("PD link-0 steady error (t > 2 s): {late_max:.4} rad");
    // The paper reports "about 0.025 radian" on link 0; these gains were chosen for it.
    assert!(
        (0.015..0.04).contains(&late_max),
        "PD link-0 error {late_max}"
    );
}

#[test]
fn nlct_with_the_exact_model_tracks_figure_4_within_1e_4() {
    let scara = robot("gmf_a500.urdf");
    let mut plant = Rk4Plant::new(scara.clone(), 4);
    let mut nlct = Controller::nlct(scara.clone(), scara_gains());
    let mut max_after_1s: f64 = 0.0;
    run(
        &mut plant,
        &mut nlct,
        &Reference::paper_fig4(2, SCARA),
        6.0,
        |t, e| {
            if t >= 1.0 {
                max_after_1s = max_after_1s.max(e[0].abs()).max(e[1].abs());
            }
        },
    );
    eprintln!("NLCT exact model, max error after 1 s: {max_after_1s:.3e} rad");
    assert!(
        max_after_1s < 1e-4,
        "NLCT max error after 1 s: {max_after_1s:.3e} rad"
    );
}

fn adaptation(initial: InitialEstimate) -> Adaptation {
    Adaptation {
        gamma_m: 2.0,
        gamma_c: 2.0,
        epsilon: 5.0,
        initial,
    }
}

/// RMS error vectors over [0, 10) s and over the last 10 s.
fn first_and_last_rms(controller: &mut Controller, duration: f64, omega: f64) -> (f64, f64) {
    let mut plant = Rk4Plant::new(robot("gmf_a500.urdf"), 2);
    let (mut first, mut last) = (0.0, 0.0);
    run(
        &mut plant,
        controller,
        &Reference::paper_fig5(2, SCARA, omega),
        duration,
        |t, e| {
            let sq = e[0] * e[0] + e[1] * e[1];
            if t < 10.0 {
                first += sq;
            }
            if t >= duration - 10.0 {
                last += sq;
            }
        },
    );
    let cycles = 10.0 * common::RATE_HZ;
    ((first / cycles).sqrt(), (last / cycles).sqrt())
}

#[test]
fn anlct_from_zero_estimates_learns_on_figure_5_at_omega_8() {
    let scara = robot("gmf_a500.urdf");
    let mut anlct =
        Controller::anlct_planar(&scara, scara_gains(), adaptation(InitialEstimate::Zero)).unwrap();
    let (first, last) = first_and_last_rms(&mut anlct, 60.0, 8.0);
    eprintln!("ANLCT from zero: RMS first 10 s {first:.3e}, last 10 s {last:.3e} rad");
    assert!(
        last <= 0.5 * first,
        "RMS first 10 s {first:.3e}, last 10 s {last:.3e}"
    );
}

#[test]
fn anlct_beats_nlct_when_the_model_is_20_percent_light() {
    let scara = robot("gmf_a500.urdf");
    let wrong = scara.with_scaled_inertia(0.8);
    let mut nlct = Controller::nlct(wrong.clone(), scara_gains());
    let mut anlct =
        Controller::anlct_planar(&wrong, scara_gains(), adaptation(InitialEstimate::Model))
            .unwrap();
    let (_, nlct_last) = first_and_last_rms(&mut nlct, 60.0, 8.0);
    let (_, anlct_last) = first_and_last_rms(&mut anlct, 60.0, 8.0);
    eprintln!("20 % light model, last 10 s RMS: ANLCT {anlct_last:.3e}, NLCT {nlct_last:.3e} rad");
    assert!(
        anlct_last < nlct_last,
        "last 10 s RMS: ANLCT {anlct_last:.3e}, NLCT {nlct_last:.3e}"
    );
}

#[test]
fn regressor_anlct_with_true_estimates_equals_nlct_at_the_first_sample() {
    // Both compute M qdd_d + C qd + g - K's from the same parameters.
    let puma = robot("puma560.urdf");
    let gains = Gains::diagonal(&[400.0; 6], &[40.0; 6]);
    let mut nlct = Controller::nlct(puma.clone(), gains.clone());
    let mut anlct = Controller::anlct_regressor(puma, gains, adaptation(InitialEstimate::Model));
    let reference = Reference::paper_fig5(6, PaperJoints { link0: 2, link1: 1 }, 4.0);
    let mut sp = vec![xpdcs_control::Setpoint::default(); 6];
    reference.sample(0.3, &mut sp);
    let (q, qd) = (
        [0.1, -0.2, 0.3, 0.4, -0.5, 0.6],
        [0.5, 0.4, -0.3, 0.2, 0.1, -0.1],
    );
    let input = xpdcs_control::ControlInput {
        q: &q,
        qd: &qd,
        reference: &sp,
        dt: 1.0 / 800.0,
    };
    let (mut t1, mut t2) = ([0.0; 6], [0.0; 6]);
    nlct.update(&input, &mut t1);
    anlct.update(&input, &mut t2);
    for i in 0..6 {
        assert!(
            (t1[i] - t2[i]).abs() < 1e-10,
            "joint {i}: {} vs {}",
            t1[i],
            t2[i]
        );
    }
    assert!(t1.iter().any(|t| t.abs() > 1.0), "a real torque, not zeros");
}

#[test]
fn nlct_closed_form_equals_nlct_by_rnea() {
    let scara = robot("gmf_a500.urdf").with_scaled_inertia(0.8);
    let mut closed = Controller::nlct(scara.clone(), scara_gains());
    let mut rnea = Controller::nlct_rnea(scara, scara_gains());
    assert!(
        closed.ops() < rnea.ops(),
        "{} vs {}",
        closed.ops(),
        rnea.ops()
    );
    let reference = Reference::paper_fig5(2, SCARA, 6.0);
    let mut sp = vec![xpdcs_control::Setpoint::default(); 2];
    let mut rng = Lcg(9);
    for k in 0..100 {
        reference.sample(k as f64 * 0.013, &mut sp);
        let (q, qd) = (rng.vector(2, 3.0), rng.vector(2, 4.0));
        let input = xpdcs_control::ControlInput {
            q: &q,
            qd: &qd,
            reference: &sp,
            dt: 1.0 / 800.0,
        };
        let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
        closed.update(&input, &mut a);
        rnea.update(&input, &mut b);
        assert!(
            (a[0] - b[0]).abs() < 1e-10 && (a[1] - b[1]).abs() < 1e-10,
            "{a:?} vs {b:?}"
        );
    }
}

#[test]
fn flop_counts_grow_with_the_law_and_the_robot() {
    let scara = robot("gmf_a500.urdf");
    let puma = robot("puma560.urdf");
    let pd = Controller::pd(scara_gains());
    let nlct2 = Controller::nlct(scara.clone(), scara_gains());
    let nlct6 = Controller::nlct(puma.clone(), Gains::diagonal(&[1.0; 6], &[1.0; 6]));
    let nlct2_rnea = Controller::nlct_rnea(scara.clone(), scara_gains());
    assert!(nlct2_rnea.ops() < nlct6.ops());
    let anlct6 = Controller::anlct_regressor(
        puma,
        Gains::diagonal(&[1.0; 6], &[1.0; 6]),
        adaptation(InitialEstimate::Zero),
    );
    assert!(pd.ops() < nlct2.ops() && nlct2.ops() < nlct6.ops() && nlct6.ops() < anlct6.ops());
    // The paper ran NLCT for two joints at 800 Hz on one T800 (about 1.5 Mflop/s): our count
    // must fit the 1.25 ms period, or the model of the machine would contradict the paper.
    assert!(
        (nlct2.ops() as f64) / 1.5e6 < 1.25e-3,
        "{} flops",
        nlct2.ops()
    );
}
