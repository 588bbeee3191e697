//! Order statistics: the one quantile definition every summary, experiment
//! and test of seadock uses.

/// The `p`-quantile (0..=1) of `values` by the nearest-rank method: the
/// smallest value with at least a share `p` of the values at or below it.
/// Infinite values (for example trials that did not converge) sort last.
/// `None` when empty.
///
/// ```
/// use seadock_core::stats::quantile;
/// let v = [4.0, 1.0, 3.0, 2.0];
/// assert_eq!(quantile(&v, 0.5), Some(2.0));
/// assert_eq!(quantile(&v, 0.9), Some(4.0));
/// assert_eq!(quantile(&[1.0, f64::INFINITY], 1.0), Some(f64::INFINITY));
/// assert_eq!(quantile(&[], 0.5), None);
/// ```
pub fn quantile(values: &[f64], p: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    let rank = (p.clamp(0.0, 1.0) * v.len() as f64).ceil().max(1.0) as usize;
    Some(v[rank - 1])
}
