//! Statistics of samples: quantiles and the trajectory fingerprint.

/// The p-quantile (0..1) of sorted values, nearest rank (0 for none).
pub fn quantile(sorted: &[u64], p: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// [p50, p99, max] of `samples` (sorted in place).
pub fn quantiles(samples: &mut [u64]) -> [u64; 3] {
    samples.sort_unstable();
    [
        quantile(samples, 0.5),
        quantile(samples, 0.99),
        samples.last().copied().unwrap_or(0),
    ]
}

/// FNV-1a over the bit patterns of `values`.
pub fn fingerprint<'a>(values: impl IntoIterator<Item = &'a f64>) -> u64 {
    values.into_iter().fold(0xcbf2_9ce4_8422_2325u64, |h, v| {
        v.to_bits().to_le_bytes().iter().fold(h, |h, b| {
            (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_use_nearest_rank() {
        let v: Vec<u64> = (1..=100).collect();
        assert_eq!(quantile(&v, 0.5), 50);
        assert_eq!(quantile(&v, 0.99), 99);
        assert_eq!(quantile(&[7], 0.99), 7);
        assert_eq!(quantile(&[], 0.5), 0);
        assert_eq!(quantiles(&mut [3, 1, 2]), [2, 3, 3]);
    }
}
