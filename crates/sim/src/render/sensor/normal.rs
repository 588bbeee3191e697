//! Standard normal draws for the sensor noise, by a table of the normal's
//! quantiles: four draws from each 64-bit word of the stream.
//!
//! A frame takes one draw per pixel and channel (230,400 at 320×240, two
//! frames a 33 ms period in the docking loop); the ziggurat took ≈ 4 ns a
//! draw, an eighth of the whole docking simulation. A word's four 16-bit
//! parts each index a table of the 2¹⁶ quantiles Φ⁻¹((i + ½)/2¹⁶), ≈ 0.6 ns
//! a draw. The table is the normal to well within what 8-bit digital
//! numbers resolve: its steps are under 10⁻⁴ σ in the centre and 0.1 σ at
//! 3.5 σ, its variance is 1 to 10⁻⁴, and its tails stop at ±4.33 σ, beyond
//! which a normal puts 1.5·10⁻⁵ of its draws (and a real sensor's read
//! noise is not Gaussian anyway).

use std::sync::LazyLock;

use rand::Rng;

/// The table's size: one quantile per 16-bit index.
const LEVELS: usize = 1 << 16;

/// The normal's quantiles at the centres of [`LEVELS`] equal shares.
static QUANTILES: LazyLock<Box<[f32; LEVELS]>> = LazyLock::new(|| {
    let table: Box<[f32]> = (0..LEVELS)
        .map(|i| inverse_normal_cdf((i as f64 + 0.5) / LEVELS as f64) as f32)
        .collect();
    table.try_into().expect("one quantile per level")
});

/// A stream of standard normal draws from a random number generator.
pub(super) struct Normals<'r, R: Rng> {
    rng: &'r mut R,
    table: &'static [f32; LEVELS],
    /// The current word's parts not yet drawn, lowest first.
    word: u64,
    /// How many 16-bit parts of `word` are left.
    left: u32,
}

impl<'r, R: Rng> Normals<'r, R> {
    pub(super) fn new(rng: &'r mut R) -> Self {
        Normals {
            rng,
            table: &QUANTILES,
            word: 0,
            left: 0,
        }
    }

    /// The next draw.
    #[inline]
    pub(super) fn next(&mut self) -> f32 {
        if self.left == 0 {
            self.word = self.rng.next_u64();
            self.left = 4;
        }
        let z = self.table[(self.word & 0xffff) as usize];
        self.word >>= 16;
        self.left -= 1;
        z
    }

    /// Fills `out` with draws, in the order [`Normals::next`] gives them.
    pub(super) fn fill(&mut self, out: &mut [f32]) {
        let mut out = out.iter_mut();
        while self.left > 0 {
            match out.next() {
                Some(z) => *z = self.next(),
                None => return,
            }
        }
        let rest = out.into_slice();
        let mut words = rest.chunks_exact_mut(4);
        let table = self.table;
        for four in &mut words {
            let w = self.rng.next_u64();
            four[0] = table[(w & 0xffff) as usize];
            four[1] = table[(w >> 16 & 0xffff) as usize];
            four[2] = table[(w >> 32 & 0xffff) as usize];
            four[3] = table[(w >> 48) as usize];
        }
        for z in words.into_remainder() {
            *z = self.next();
        }
    }
}

/// Φ⁻¹(p) for p in (0, 1), to a relative error of 1.15·10⁻⁹: P. J. Acklam's
/// rational approximations, central for p in [0.02425, 0.97575] and in
/// √(−2 ln p) in the tails (Acklam 2003, "An algorithm for computing the
/// inverse normal cumulative distribution function"; the coefficients as
/// he published them).
fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    const LOW: f64 = 0.02425;
    let horner = |c: &[f64], x: f64| c.iter().fold(0.0, |acc, &k| acc * x + k);
    if p < LOW {
        let q = (-2.0 * p.ln()).sqrt();
        horner(&C, q) / (horner(&D, q) * q + 1.0)
    } else if p <= 1.0 - LOW {
        let q = p - 0.5;
        let r = q * q;
        horner(&A, r) * q / (horner(&B, r) * r + 1.0)
    } else {
        -inverse_normal_cdf(1.0 - p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_pcg::Pcg64Mcg;

    #[test]
    fn the_quantiles_are_the_normals() {
        // Φ⁻¹ at tabulated points (Abramowitz & Stegun, table 26.5).
        for (p, z) in [
            (0.5, 0.0),
            (0.841_344_746, 1.0),
            (0.975, 1.959_963_985),
            (0.998_650_102, 3.0),
            (1e-6, -4.753_424_309),
        ] {
            assert!((inverse_normal_cdf(p) - z).abs() < 1e-6, "Φ⁻¹({p})");
        }
        let table = &*QUANTILES;
        assert!(table.windows(2).all(|q| q[0] < q[1]), "increasing");
        assert!(table.iter().zip(table.iter().rev()).all(|(a, b)| a == &-b));
        let mean_square = table.iter().map(|&z| (z as f64).powi(2)).sum::<f64>() / LEVELS as f64;
        assert!((mean_square - 1.0).abs() < 2e-4, "variance {mean_square}");
    }

    #[test]
    fn fill_gives_the_draws_next_gives() {
        let (mut a, mut b) = (Pcg64Mcg::seed_from_u64(9), Pcg64Mcg::seed_from_u64(9));
        let mut filled = vec![0.0; 23];
        let mut normals = Normals::new(&mut a);
        // A part word first, then whole words and a remainder.
        let first = normals.next();
        normals.fill(&mut filled);
        let mut one = Normals::new(&mut b);
        let expected: Vec<f32> = (0..24).map(|_| one.next()).collect();
        assert_eq!(first, expected[0]);
        assert_eq!(filled, expected[1..]);
    }
}
