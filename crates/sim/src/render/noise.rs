//! The sensor's Gaussian draws, by table: a ziggurat draw per channel was
//! the larger part of the sensor's time.
//!
//! The table holds the standard normal's quantiles at the centres of
//! [`SIZE`] equally likely bins (Acklam's inverse of the normal CDF, relative
//! error 1.2·10⁻⁹), scaled to a variance of exactly 1; a draw is a table
//! entry picked by 12 bits of a seeded PCG stream, five draws to a 64-bit
//! output. The draws are normal to the bin (their tails stop at ±3.7σ, where
//! a 2-level noise is 7 levels) and as deterministic as the stream.

use rand::Rng;
use rand_pcg::Pcg64Mcg;

/// Bits of a draw's index.
const BITS: u32 = 12;
/// Entries of the table.
const SIZE: usize = 1 << BITS;
/// Draws per 64-bit output.
const PER_WORD: u32 = 64 / BITS;

/// The quantiles of the standard normal, scaled to unit variance.
pub(super) struct NormalTable {
    values: Vec<f32>,
}

impl NormalTable {
    pub fn new() -> Self {
        let quantiles: Vec<f64> = (0..SIZE)
            .map(|i| inverse_normal_cdf((i as f64 + 0.5) / SIZE as f64))
            .collect();
        let variance = quantiles.iter().map(|q| q * q).sum::<f64>() / SIZE as f64;
        let scale = 1.0 / variance.sqrt();
        NormalTable {
            values: quantiles.iter().map(|q| (q * scale) as f32).collect(),
        }
    }
}

/// A stream of standard normal draws from one seeded PCG stream.
pub(super) struct Normals<'a> {
    table: &'a NormalTable,
    rng: Pcg64Mcg,
    word: u64,
    left: u32,
}

impl<'a> Normals<'a> {
    pub fn new(table: &'a NormalTable, rng: Pcg64Mcg) -> Self {
        Normals {
            table,
            rng,
            word: 0,
            left: 0,
        }
    }

    /// The next draw.
    #[inline]
    pub fn next(&mut self) -> f32 {
        if self.left == 0 {
            self.word = self.rng.next_u64();
            self.left = PER_WORD;
        }
        let i = (self.word & (SIZE as u64 - 1)) as usize;
        self.word >>= BITS;
        self.left -= 1;
        self.table.values[i]
    }
}

/// Acklam's (2003) rational approximation of the standard normal's inverse
/// CDF at `p` in (0, 1), relative error below 1.15·10⁻⁹.
fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const LOW: f64 = 0.02425;
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - LOW {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_draws_are_standard_normal_and_seeded() {
        // Known quantiles of the standard normal.
        assert!((inverse_normal_cdf(0.975) - 1.959_964).abs() < 1e-6);
        assert!((inverse_normal_cdf(0.001) + 3.090_232).abs() < 1e-6);
        let table = NormalTable::new();
        let draw = |seed| {
            let mut n = Normals::new(&table, Pcg64Mcg::seed_from_u64(seed));
            (0..200_000).map(|_| n.next() as f64).collect::<Vec<_>>()
        };
        let z = draw(7);
        assert_eq!(z, draw(7));
        assert_ne!(z[..10], draw(8)[..10]);
        let mean = z.iter().sum::<f64>() / z.len() as f64;
        let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / z.len() as f64;
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.01,
            "{mean} {var}"
        );
        // The share beyond 1σ and 2σ, as a normal's: 31.7 % and 4.55 %.
        let beyond = |k: f64| z.iter().filter(|x| x.abs() > k).count() as f64 / z.len() as f64;
        assert!((beyond(1.0) - 0.3173).abs() < 0.005, "{}", beyond(1.0));
        assert!((beyond(2.0) - 0.0455).abs() < 0.002, "{}", beyond(2.0));
    }
}
