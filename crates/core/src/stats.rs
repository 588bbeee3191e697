//! Order statistics: the one quantile definition every summary, experiment
//! and test of seadock uses, exact on a slice ([`quantile`]) or to a stated
//! resolution on a stream of any length in fixed memory ([`Histogram`]).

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

/// Quantiles of a stream of values in fixed memory: counts in bins of a
/// fixed width, either linear over a range or logarithmic (a fixed relative
/// width) between two positive bounds, plus the exact minimum and maximum.
/// A long run (a soak of 100,000 frames) is summarised without keeping its
/// values; a quantile is the nearest-rank one of [`quantile`], to within half
/// a bin.
///
/// ```
/// use seadock_core::stats::Histogram;
/// let mut h = Histogram::linear(-1.0, 1.0, 1e-4);
/// for v in [0.1, 0.9, 0.8, 0.95] {
///     h.add(v);
/// }
/// assert!((h.quantile(0.5).unwrap() - 0.8).abs() <= 1e-4);
/// assert_eq!(h.quantile(1.0), Some(0.95), "the maximum is exact");
/// let mut e = Histogram::logarithmic(1e-3, 1e5, 1e-3);
/// e.add(0.25);
/// assert!((e.quantile(0.5).unwrap() - 0.25).abs() <= 0.25 * 1e-3);
/// ```
#[derive(Debug, Clone)]
pub struct Histogram {
    counts: Vec<u64>,
    scale: Scale,
    /// Values below the first bin, and above the last (infinite ones too).
    under: u64,
    over: u64,
    n: u64,
    min: f64,
    max: f64,
}

#[derive(Debug, Clone, Copy)]
enum Scale {
    Linear { lo: f64, width: f64 },
    Log { ln_lo: f64, width: f64 },
}

impl Histogram {
    /// Bins of `width` from `lo` to `hi`.
    pub fn linear(lo: f64, hi: f64, width: f64) -> Self {
        let bins = ((hi - lo) / width).ceil().max(1.0) as usize;
        Self::with(bins, Scale::Linear { lo, width })
    }

    /// Bins of relative width `relative` (1e-3: 0.1 %) from `lo` to `hi`,
    /// both positive.
    pub fn logarithmic(lo: f64, hi: f64, relative: f64) -> Self {
        let width = relative.ln_1p();
        let bins = ((hi / lo).ln() / width).ceil().max(1.0) as usize;
        Self::with(
            bins,
            Scale::Log {
                ln_lo: lo.ln(),
                width,
            },
        )
    }

    fn with(bins: usize, scale: Scale) -> Self {
        Histogram {
            counts: vec![0; bins],
            scale,
            under: 0,
            over: 0,
            n: 0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }

    /// Counts `value`; NaN is not a value and is ignored.
    pub fn add(&mut self, value: f64) {
        if value.is_nan() {
            return;
        }
        self.n += 1;
        self.min = self.min.min(value);
        self.max = self.max.max(value);
        let at = match self.scale {
            Scale::Linear { lo, width } => (value - lo) / width,
            Scale::Log { ln_lo, width } if value > 0.0 => (value.ln() - ln_lo) / width,
            Scale::Log { .. } => -1.0,
        };
        if at < 0.0 {
            self.under += 1;
        } else if at >= self.counts.len() as f64 {
            self.over += 1;
        } else {
            self.counts[at as usize] += 1;
        }
    }

    /// Values counted.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// Whether no value was counted.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The `p`-quantile (0..=1) by the nearest rank, as [`quantile`] gives
    /// it, to within half a bin (exact at 0 and 1, and for values outside the
    /// bins, whose ranks give the minimum or the maximum); `None` when empty.
    pub fn quantile(&self, p: f64) -> Option<f64> {
        if self.n == 0 {
            return None;
        }
        let rank = ((p.clamp(0.0, 1.0) * self.n as f64).ceil() as u64).max(1);
        if rank == self.n {
            return Some(self.max);
        }
        if rank <= self.under.max(1) {
            return Some(self.min);
        }
        let mut seen = self.under;
        for (bin, &count) in self.counts.iter().enumerate() {
            seen += count;
            if seen >= rank {
                let centre = match self.scale {
                    Scale::Linear { lo, width } => lo + (bin as f64 + 0.5) * width,
                    Scale::Log { ln_lo, width } => (ln_lo + (bin as f64 + 0.5) * width).exp(),
                };
                return Some(centre.clamp(self.min, self.max));
            }
        }
        Some(self.max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_histogram_agrees_with_the_exact_quantile_to_half_a_bin() {
        // A deterministic spread of values, some outside the bins.
        let values: Vec<f64> = (0..5000u64)
            .map(|i| ((i * 7919) % 5003) as f64 / 2000.0 - 0.3)
            .collect();
        let mut h = Histogram::linear(-0.5, 2.5, 1e-3);
        let mut g = Histogram::logarithmic(1e-2, 10.0, 1e-3);
        for &v in &values {
            h.add(v);
            g.add(v);
        }
        h.add(f64::NAN);
        assert_eq!(h.len(), 5000);
        for p in [0.5, 0.9, 0.99] {
            let exact = quantile(&values, p).unwrap();
            assert!((h.quantile(p).unwrap() - exact).abs() <= 0.5e-3, "p {p}");
            assert!(
                (g.quantile(p).unwrap() / exact - 1.0).abs() <= 0.6e-3,
                "p {p}"
            );
        }
        assert_eq!(h.quantile(0.0), quantile(&values, 0.0));
        assert_eq!(h.quantile(1.0), quantile(&values, 1.0));
        assert_eq!(Histogram::linear(0.0, 1.0, 0.1).quantile(0.5), None);
        // Beyond the bins a rank gives the minimum or the maximum.
        let mut narrow = Histogram::linear(0.0, 1.0, 0.1);
        [-5.0, -4.0, 0.55, 7.0, 9.0]
            .iter()
            .for_each(|&v| narrow.add(v));
        assert_eq!(narrow.quantile(0.4), Some(-5.0));
        assert!((narrow.quantile(0.6).unwrap() - 0.55).abs() <= 0.05);
        assert_eq!(narrow.quantile(0.8), Some(9.0));
    }
}
