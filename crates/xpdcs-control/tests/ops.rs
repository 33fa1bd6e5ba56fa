//! The built-in laws' declared counts against a counting scalar, where their arithmetic is
//! written over `ops::Real`: the feedback every law ends with, diagonal and full.

use xpdcs_control::Gains;
use xpdcs_control::laws::feedback;
use xpdcs_control::ops::{self, Counted};
use xpdcs_dynamics::nalgebra::DMatrix;

fn counted(values: &[f64]) -> Vec<Counted> {
    values.iter().copied().map(Counted).collect()
}

#[test]
fn the_feedback_costs_what_gains_declare() {
    for n in [1, 2, 6] {
        let diagonal = Gains::diagonal(&vec![3.0; n], &vec![0.5; n]);
        let full = Gains::full(
            DMatrix::from_fn(n, n, |i, j| 1.0 + (i * n + j) as f64),
            DMatrix::from_fn(n, n, |i, j| 0.1 * (1 + i + j) as f64),
        );
        for gains in [diagonal, full] {
            let (e, de) = (vec![0.01; n], vec![-0.2; n]);
            let mut tau = counted(&vec![1.0; n]);
            let count = ops::count(|| {
                feedback(
                    &counted(gains.kp.as_slice()),
                    &counted(gains.kd.as_slice()),
                    gains.is_diagonal(),
                    &counted(&e),
                    &counted(&de),
                    &mut tau,
                )
            });
            assert_eq!(
                count,
                gains.ops(),
                "{n} joints, diagonal {}",
                gains.is_diagonal()
            );
            // And the counted arithmetic is the law's: the same torques to the bit.
            let mut plain = vec![1.0; n];
            gains.subtract_feedback(&e, &de, &mut plain);
            let bits: Vec<u64> = tau.iter().map(|t| t.0.to_bits()).collect();
            assert_eq!(bits, plain.iter().map(|t| t.to_bits()).collect::<Vec<_>>());
        }
    }
}
