//! Flat neighbourhoods: where the pixels in a small box around a pixel agree
//! to within the sensor's noise, their mean is a better estimate of its
//! colour than the pixel alone; where the box holds an edge, it is not.
//!
//! Through turbid water a ball keeps 5–15 levels of contrast to the veiling
//! light at 0.5 m, no more than a few times the sensor noise, and forward
//! scatter has already blurred its outline over ten pixels and more: a
//! pixel's own colour says little, the mean of its neighbours (noise down by
//! the box's side) says enough, and averaging loses nothing the water has
//! not blurred already. In clear water the same box across a sharp outline
//! would drag the ball's colour outward; there the box is not flat and the
//! pixel keeps its own colour. Which regime holds is decided per pixel by
//! the box's variance against the frame's measured noise, not per water.
//!
//! The box sums run eight columns at a time with AVX2 where the CPU has it
//! (`avx2.rs`, exact integer sums), the code here being the fallback and
//! the reference.

use std::ops::Range;

use image::RgbImage;

#[cfg(target_arch = "x86_64")]
pub(super) mod avx2;

/// How much more than the sensor's own variance a box may vary and still
/// count as flat: room for the gentle gradient of a blurred ball, none for
/// an edge of ten noise levels.
const FLAT_VARIANCE_FACTOR: f32 = 3.0;
/// The largest box the AVX2 sums serve: for `n = side²` pixels the spread
/// `n · Σ v² − (Σ v)²` of each channel is at most `n² · 255²`, and the three
/// channels' together stay below 2³² up to 11 × 11 (3 · 121² · 255² ≈
/// 2.9 · 10⁹).
const MAX_AVX2_SIDE: usize = 11;
/// The least sensor noise assumed, in 8-bit levels: quantisation alone
/// leaves 0.29, and a clean render must not make every box an edge.
const MIN_NOISE_LEVELS: f32 = 1.0;

/// The sensor noise of an image per channel, standard deviation in 8-bit
/// levels, from the median absolute difference of horizontal neighbours
/// (robust to the edges, which are few).
pub(super) fn noise_levels(image: &RgbImage) -> [f32; 3] {
    let w = image.width() as usize;
    let mut histograms = [[0u32; 256]; 3];
    // A row's differences first, a loop the compiler vectorises; then
    // counted by channel.
    let mut differences = vec![0u8; w.saturating_sub(1) * 3];
    // Every second row is plenty for a median and halves the cost.
    for row in image.as_raw().chunks_exact(w * 3).step_by(2) {
        for (d, (a, b)) in differences.iter_mut().zip(row.iter().zip(&row[3..])) {
            *d = a.abs_diff(*b);
        }
        for pixel in differences.chunks_exact(3) {
            for k in 0..3 {
                histograms[k][pixel[k] as usize] += 1;
            }
        }
    }
    histograms.map(|h| {
        // Median of |d| for d ~ N(0, 2σ²) is 0.6745·√2·σ.
        (interpolated_median(&h) / (0.6745 * std::f32::consts::SQRT_2)).max(MIN_NOISE_LEVELS)
    })
}

/// The median of integer samples, interpolated within its bin (bin `k`
/// spans `k − ½ … k + ½`, bin 0 only `0 … ½`: absolute values).
fn interpolated_median(histogram: &[u32; 256]) -> f32 {
    let total: u32 = histogram.iter().sum();
    if total == 0 {
        return 0.0;
    }
    let half = total as f32 / 2.0;
    let mut below = 0.0;
    for (k, &n) in histogram.iter().enumerate() {
        let n = n as f32;
        if below + n >= half && n > 0.0 {
            let (lo, width) = if k == 0 {
                (0.0, 0.5)
            } else {
                (k as f32 - 0.5, 1.0)
            };
            return lo + width * (half - below) / n;
        }
        below += n;
    }
    255.0
}

/// The side of the averaging box for an image: about 1 % of its longer
/// side, odd, at least 3 (7 at 640 × 480, 5 at 320 × 240), a fraction of a
/// ball's image at the farthest working range.
pub(super) fn box_side(width: u32, height: u32) -> usize {
    2 * (width.max(height) as f32 / 200.0).round().max(1.0) as usize + 1
}

/// Row by row, the mean colour of each pixel's box where that box is flat.
pub(super) struct FlatMeans<'a> {
    pixels: &'a [u8],
    width: usize,
    height: usize,
    side: usize,
    /// The columns whose means are asked for, and those the boxes of these
    /// reach (where the column sums are kept).
    wanted: Range<usize>,
    summed: Range<usize>,
    /// Per channel then per channel's square, by column, the sums over the
    /// rows of the current box.
    columns: [Vec<u32>; 6],
    /// The rows summed into `columns`: `first .. first + side`.
    first: Option<usize>,
    /// The largest variance, summed over channels, of a flat box.
    limit: f32,
    /// The current row's means per channel, by column (meaningful where
    /// `flat`), and whether each column's box is flat.
    means: [Vec<f32>; 3],
    flat: Vec<bool>,
    /// Whether to sum eight columns at a time with AVX2 (set only where the
    /// CPU has it and the box is small enough for its 32-bit sums).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    avx2: bool,
}

/// One row of [`FlatMeans`], channel by channel: the mean colour of each
/// column's box where `flat` says the box is flat (elsewhere `means` holds
/// nothing of meaning), indexed by image column.
pub(super) struct FlatRow<'a> {
    pub(super) means: [&'a [f32]; 3],
    pub(super) flat: &'a [bool],
}

impl FlatRow<'_> {
    /// Column `x`'s mean, `None` where its box is not flat or does not fit
    /// in the image.
    #[cfg(test)]
    pub(super) fn get(&self, x: usize) -> Option<[f32; 3]> {
        self.flat[x].then(|| std::array::from_fn(|k| self.means[k][x]))
    }
}

impl<'a> FlatMeans<'a> {
    /// The means of `image`'s boxes of `side` (odd) pixels in `columns`,
    /// flat to within `noise` (per channel, levels).
    /// With AVX2 if `avx2` (set only where the CPU has it), where the box is
    /// small enough: the same means either way.
    pub(super) fn new(
        image: &'a RgbImage,
        side: usize,
        noise: [f32; 3],
        columns: Range<usize>,
        avx2: bool,
    ) -> Self {
        let width = image.width() as usize;
        let half = side / 2;
        // Only boxes that fit in the image have a mean (none, not a reversed
        // range, for columns all within half a box of the image's edge).
        let start = columns.start.max(half);
        let wanted = start..columns.end.min(width.saturating_sub(half)).max(start);
        let summed = if wanted.is_empty() {
            0..0
        } else {
            wanted.start - half..wanted.end + half
        };
        FlatMeans {
            pixels: image.as_raw(),
            width,
            height: image.height() as usize,
            side,
            wanted,
            summed,
            columns: std::array::from_fn(|_| vec![0; width]),
            first: None,
            limit: FLAT_VARIANCE_FACTOR * noise.iter().map(|s| s * s).sum::<f32>(),
            means: std::array::from_fn(|_| vec![0.0; width]),
            flat: vec![false; width],
            avx2: avx2 && side <= MAX_AVX2_SIDE,
        }
    }

    /// Row `y`'s flat means (none where the box is not flat or does not
    /// fit in the image). Rows must be asked for in increasing order.
    pub(super) fn row(&mut self, y: usize) -> FlatRow<'_> {
        let half = self.side / 2;
        // Only the wanted columns are ever written: by `compute`, each of
        // them, or here where no box fits.
        if y < half || y + half >= self.height || self.wanted.is_empty() {
            self.flat[self.wanted.clone()].fill(false);
        } else {
            self.compute(y);
        }
        FlatRow {
            means: [&self.means[0], &self.means[1], &self.means[2]],
            flat: &self.flat,
        }
    }

    /// Fills in row `y`'s flat means, its box fitting in the image.
    fn compute(&mut self, y: usize) {
        let half = self.side / 2;
        let top = y - half;
        match self.first {
            // A few rows on: slide the box down row by row.
            Some(first) if first <= top && top - first < self.side => {
                for r in first..top {
                    self.slide(r, r + self.side);
                }
            }
            _ => {
                self.columns.iter_mut().for_each(|c| c.fill(0));
                for r in top..top + self.side {
                    self.add_row(r);
                }
            }
        }
        self.first = Some(top);
        let n = (self.side * self.side) as u64;
        let inverse_n = 1.0 / n as f32;
        // n² · (the variance limit): the test below stays in integers.
        let limit = (self.limit * (n * n) as f32) as u64;
        #[cfg(target_arch = "x86_64")]
        let done = if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU has AVX2, and only for
            // boxes of at most MAX_AVX2_SIDE.
            unsafe { avx2::box_means(self, n as u32, limit, inverse_n) }
        } else {
            0
        };
        #[cfg(not(target_arch = "x86_64"))]
        let done = 0;
        self.box_means(
            self.wanted.start + done..self.wanted.end,
            n,
            limit,
            inverse_n,
        );
    }

    /// The boxes' means and flatness in `columns` (inside the wanted ones),
    /// their boxes having `n` pixels, flat up to `limit` (n² times the
    /// variance summed over the channels): the reference of the AVX2 build.
    fn box_means(&mut self, columns: Range<usize>, n: u64, limit: u64, inverse_n: f32) {
        let half = self.side / 2;
        let Some(first_x) = columns.clone().next() else {
            return;
        };
        let mut sums = [0u32; 6];
        for x in first_x - half..first_x + half + 1 {
            for (sum, column) in sums.iter_mut().zip(&self.columns) {
                *sum += column[x];
            }
        }
        for x in columns {
            if x > first_x {
                for (sum, column) in sums.iter_mut().zip(&self.columns) {
                    *sum = *sum + column[x + half] - column[x - half - 1];
                }
            }
            // n² · variance, summed over the channels.
            let spread: u64 = (0..3)
                .map(|k| n * u64::from(sums[k + 3]) - u64::from(sums[k]).pow(2))
                .sum();
            self.flat[x] = spread <= limit;
            if self.flat[x] {
                for (mean, &sum) in self.means.iter_mut().zip(&sums) {
                    mean[x] = sum as f32 * inverse_n;
                }
            }
        }
    }

    /// The pixels of row `r` in the summed columns.
    fn line(&self, r: usize) -> &'a [u8] {
        let (x0, x1) = (self.summed.start, self.summed.end);
        &self.pixels[(r * self.width + x0) * 3..(r * self.width + x1) * 3]
    }

    /// Adds row `r` to the column sums.
    fn add_row(&mut self, r: usize) {
        self.update(None, r);
    }

    /// Moves the box down a row: takes row `out` out of the column sums and
    /// adds row `into`, in one pass over the columns.
    fn slide(&mut self, out: usize, into: usize) {
        self.update(Some(out), into);
    }

    /// Takes row `out` (if any) out of the column sums and adds row `into`,
    /// eight columns at a time with AVX2 where enabled.
    fn update(&mut self, out: Option<usize>, into: usize) {
        let (old, new) = (out.map(|r| self.line(r)), self.line(into));
        let x0 = self.summed.start;
        #[cfg(target_arch = "x86_64")]
        let done = if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU has AVX2.
            unsafe { avx2::update(&mut self.columns, x0, old, new) }
        } else {
            0
        };
        #[cfg(not(target_arch = "x86_64"))]
        let done = 0;
        for i in done..new.len() / 3 {
            for k in 0..3 {
                let n = u32::from(new[3 * i + k]);
                let o = old.map_or(0, |old| u32::from(old[3 * i + k]));
                // The sums hold `o` already: adding first never wraps.
                let sum = &mut self.columns[k][x0 + i];
                *sum = *sum + n - o;
                let squares = &mut self.columns[k + 3][x0 + i];
                *squares = *squares + n * n - o * o;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;
    use rand::{RngExt, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    /// A row's means as options, column by column.
    fn options(row: FlatRow<'_>) -> Vec<Option<[f32; 3]>> {
        (0..row.flat.len()).map(|x| row.get(x)).collect()
    }

    fn noisy(w: u32, h: u32, sigma: f32, colour: impl Fn(u32, u32) -> [f32; 3]) -> RgbImage {
        let mut rng = Pcg64Mcg::seed_from_u64(3);
        // Box–Muller: one normal deviate from two uniforms.
        let mut normal = move || {
            let (u, v): (f32, f32) = (rng.random::<f32>().max(1e-9), rng.random());
            (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos() * sigma
        };
        RgbImage::from_fn(w, h, |x, y| {
            let c = colour(x, y);
            Rgb(c.map(|v| (v + normal()).round().clamp(0.0, 255.0) as u8))
        })
    }

    #[test]
    fn the_noise_is_measured_per_channel() {
        let image = noisy(320, 240, 3.0, |x, _| [90.0, 100.0 + x as f32 / 8.0, 110.0]);
        let noise = noise_levels(&image);
        for s in noise {
            assert!((s - 3.0).abs() < 0.3, "{noise:?}");
        }
        let clean = RgbImage::from_pixel(64, 48, Rgb([10, 20, 30]));
        assert_eq!(noise_levels(&clean), [MIN_NOISE_LEVELS; 3]);
    }

    #[test]
    fn a_faint_blob_is_flat_and_a_sharp_edge_is_not() {
        // A faint disc 6 levels redder than the water, and a sharp bright
        // square; noise of 2 levels.
        let image = noisy(200, 100, 2.0, |x, y| {
            let (dx, dy) = (x as f32 - 50.0, y as f32 - 50.0);
            if (dx * dx + dy * dy).sqrt() < 20.0 {
                [86.0, 80.0, 80.0]
            } else if (130..170).contains(&x) && (30..70).contains(&y) {
                [200.0, 40.0, 40.0]
            } else {
                [80.0, 80.0, 80.0]
            }
        });
        let noise = noise_levels(&image);
        let mut flat = FlatMeans::new(&image, 7, noise, 0..200, false);
        let row = options(flat.row(50));
        let centre = row[50].expect("the blob's centre is flat");
        assert!((centre[0] - 86.0).abs() < 1.5 && (centre[1] - 80.0).abs() < 1.5);
        assert!(
            row[128].is_none() && row[172].is_none(),
            "the square's edges"
        );
        assert!(row[150].is_some(), "the square's inside");
        assert!(row[1].is_none(), "the box does not fit");
        // Rows out of step still give the same answer.
        let again = options(FlatMeans::new(&image, 7, noise, 0..200, false).row(50));
        assert_eq!(row, again);
        let mut stepping = FlatMeans::new(&image, 7, noise, 0..200, false);
        let stepped = (0..=50).map(|y| options(stepping.row(y))).last().unwrap();
        assert_eq!(row, stepped);
        let mut skipping = FlatMeans::new(&image, 7, noise, 0..200, false);
        skipping.row(46);
        assert_eq!(row, options(skipping.row(50)), "four rows on");
        // A window of columns: the same means inside it, none outside.
        let mut windowed = FlatMeans::new(&image, 7, noise, 120..180, false);
        let inside = (0..=50).map(|y| options(windowed.row(y))).last().unwrap();
        assert_eq!(inside[120..180], row[120..180]);
        assert!(
            inside[..120]
                .iter()
                .chain(&inside[180..])
                .all(Option::is_none)
        );
    }

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn the_avx2_sums_are_the_scalar_ones() {
        if !crate::cpu::has_avx2() {
            eprintln!("no AVX2 on this CPU: only the scalar sums run");
            return;
        }
        let mut rng = Pcg64Mcg::seed_from_u64(11);
        let mut flats = 0;
        // Sizes no multiple of 8; noise from none to all 256 levels, and
        // sprinkled 0 and 255; boxes up to the largest the AVX2 sums serve.
        for (w, h, side) in [
            (37, 23, 3),
            (101, 77, 5),
            (171, 130, 7),
            (64, 48, MAX_AVX2_SIDE),
        ] {
            for sigma in [0.0, 2.0, 200.0] {
                let mut image = noisy(w, h, sigma, |x, y| {
                    [90.0, 100.0 + (x + y) as f32 / 8.0, 110.0]
                });
                for _ in 0..w * h / 40 {
                    let v = if rng.random::<bool>() { 255 } else { 0 };
                    image.put_pixel(rng.random_range(0..w), rng.random_range(0..h), Rgb([v; 3]));
                }
                let noise = noise_levels(&image);
                let (w, h) = (w as usize, h as usize);
                for columns in [0..w, 1..w - 2, w / 2..w / 2 + 9, w - 4..w] {
                    let mut scalar = FlatMeans::new(&image, side, noise, columns.clone(), false);
                    let mut simd = FlatMeans::new(&image, side, noise, columns.clone(), true);
                    // Rows one by one and, further down, skipping a few.
                    for y in (0..h / 2).chain((h / 2..h).step_by(3)) {
                        let (a, b) = (options(scalar.row(y)), options(simd.row(y)));
                        assert_eq!(a, b, "{w} x {h}, σ {sigma}, columns {columns:?}, row {y}");
                        flats += a.iter().flatten().count();
                    }
                }
            }
        }
        assert!(flats > 1_000, "{flats} flat boxes");
    }

    #[test]
    fn the_box_grows_with_the_image() {
        assert_eq!(box_side(640, 480), 7);
        assert_eq!(box_side(320, 240), 5);
        assert_eq!(box_side(160, 120), 3);
        assert_eq!(box_side(1280, 960), 13);
    }
}
