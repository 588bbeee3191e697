//! Order statistics of convergence times, where a trial that never converged
//! counts as infinitely slow, and the Mann–Whitney test between two sets.

use seadock_core::stats::quantile;

/// Median, first and third quartile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quartiles {
    /// 25 %.
    pub q1: f64,
    /// 50 %.
    pub median: f64,
    /// 75 %.
    pub q3: f64,
}

/// The quartiles of `values` (infinite when more than that share did not converge).
///
/// ```
/// use seadock_lab::stats::quartiles;
/// let q = quartiles(&[0.2, 0.1, f64::INFINITY, 0.3]).unwrap();
/// assert_eq!((q.q1, q.median, q.q3), (0.1, 0.2, 0.3));
/// assert_eq!(quartiles(&[]), None);
/// ```
pub fn quartiles(values: &[f64]) -> Option<Quartiles> {
    Some(Quartiles {
        q1: quantile(values, 0.25)?,
        median: quantile(values, 0.5)?,
        q3: quantile(values, 0.75)?,
    })
}

/// The two-sided p-value of the Mann–Whitney U test that `a` and `b` come
/// from the same distribution (normal approximation with tie correction;
/// non-converged trials tie with each other and rank above all others).
/// `None` when either set is empty or all values tie.
///
/// ```
/// use seadock_lab::stats::mann_whitney_p;
/// let fast = [0.1, 0.12, 0.15, 0.11, 0.13, 0.14, 0.1, 0.12];
/// let slow = [0.3, 0.25, f64::INFINITY, 0.28, 0.35, 0.4, 0.27, f64::INFINITY];
/// assert!(mann_whitney_p(&fast, &slow).unwrap() < 0.01);
/// assert!(mann_whitney_p(&fast, &fast).unwrap() > 0.9);
/// assert_eq!(mann_whitney_p(&[f64::INFINITY; 4], &[f64::INFINITY; 4]), None);
/// ```
pub fn mann_whitney_p(a: &[f64], b: &[f64]) -> Option<f64> {
    let (n1, n2) = (a.len() as f64, b.len() as f64);
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let mut all: Vec<(f64, bool)> = a
        .iter()
        .map(|&x| (x, true))
        .chain(b.iter().map(|&x| (x, false)))
        .collect();
    all.sort_by(|x, y| x.0.total_cmp(&y.0));
    let n = all.len();
    let (mut rank_a, mut tie_term) = (0.0, 0.0);
    let mut i = 0;
    while i < n {
        let mut j = i;
        while j + 1 < n && all[j + 1].0 == all[i].0 {
            j += 1;
        }
        let average_rank = (i + j) as f64 / 2.0 + 1.0;
        let t = (j - i + 1) as f64;
        tie_term += t * t * t - t;
        rank_a += all[i..=j].iter().filter(|x| x.1).count() as f64 * average_rank;
        i = j + 1;
    }
    let u = rank_a - n1 * (n1 + 1.0) / 2.0;
    let nn = n1 + n2;
    let variance = n1 * n2 / 12.0 * ((nn + 1.0) - tie_term / (nn * (nn - 1.0)));
    if variance <= 0.0 {
        return None;
    }
    let z = (u - n1 * n2 / 2.0).abs() / variance.sqrt();
    Some((2.0 * standard_normal_cdf(-z)).clamp(0.0, 1.0))
}

/// Φ(z), the standard normal distribution function, through libm's erfc
/// (accurate in the tails, where 1 − erf would cancel).
fn standard_normal_cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z / std::f64::consts::SQRT_2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_put_non_converged_last() {
        let v = [0.3, f64::INFINITY, 0.1, 0.2];
        assert_eq!(quantile(&v, 0.5), Some(0.2));
        assert_eq!(quantile(&v, 1.0), Some(f64::INFINITY));
        assert_eq!(quantile(&v, 0.0), Some(0.1));
        assert_eq!(quantile(&[], 0.5), None);
    }

    #[test]
    fn mann_whitney_separates_shifted_samples_and_not_identical_ones() {
        let a: Vec<f64> = (0..30).map(|i| i as f64).collect();
        let b: Vec<f64> = (0..30).map(|i| i as f64 + 15.0).collect();
        assert!(mann_whitney_p(&a, &b).unwrap() < 0.01);
        assert!(mann_whitney_p(&a, &a).unwrap() > 0.99);
        // Ties among non-converged trials are handled.
        let c = vec![f64::INFINITY; 10];
        let d: Vec<f64> = (0..10).map(|i| i as f64).collect();
        assert!(mann_whitney_p(&c, &d).unwrap() < 0.001);
        assert_eq!(mann_whitney_p(&c, &c), None);
    }

    #[test]
    fn normal_cdf_matches_tables() {
        assert!((standard_normal_cdf(1.959964) - 0.975).abs() < 1e-6);
        assert!((standard_normal_cdf(-1.959964) - 0.025).abs() < 1e-6);
        assert!((standard_normal_cdf(0.0) - 0.5).abs() < 1e-15);
        // Deep in the lower tail, where 1 - erf(x) would round to nothing.
        assert!((standard_normal_cdf(-9.0) / 1.128_588e-19 - 1.0).abs() < 1e-5);
    }
}
